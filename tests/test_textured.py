"""Textured BSDF parameters and mesh-attribute textures, in both renderers.

* a plastic's ``diffuse_reflectance`` as a texture, a rough conductor's or rough
  dielectric's roughness (``alpha``, ``alpha_u``, ``alpha_v``) as a texture read per hit
  (Mitsuba's ``eval_1``), and the ``mesh_attribute`` texture (PLY vertex and face
  attributes): value by value against Mitsuba 3's own plugins (``scalar_rgb``);
* converged images of both renderers per construct (channel means within 1 %, >= 97 %
  of pixels with |z| < 4, as tests/test_materials.py);
* the XML import of each construct, and Mitsuba rendering the converted scene tracing
  the same paths as Mitsuba rendering the file (relative RMSE <= 1e-4).

Tolerances: a checkerboard's value is one of its two float32 colours, chosen by the
same float32 products on both sides, so it is compared exactly; a bitmap's bilinear
lookup is float64 here and float32 in Mitsuba (the float32 rounding of the scaled
coordinates moves Mitsuba's lookup by up to ~3e-6 of a texel: atol 5e-6); BSDF
values carry the float32 tolerances of tests/test_materials.py (rtol 2e-4).
"""

from __future__ import annotations

import struct
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from test_scene_features import BOX, CAM, LIGHT, _plane, agreement, batches, mitsuba_llvm  # noqa: F401

from harness import SceneError
from harness.renderers import get_renderer
from harness.renderers.embree import kernels as K
from harness.renderers.embree.constants import MF_BECKMANN, MF_GGX
from harness.renderers.embree.textures import SLOT_PAIR, SLOT_RGB, TextureTables, texture_albedo, texture_albedo_kernel
from harness.renderers.embree.tracer import material_row, mesh_attribute_corners
from harness.renderers.mitsuba.conversion import bsdf_dict, texture_dict
from harness.scenes import load_scene, parse_scene
from harness.scenes.spec import (
    Bitmap,
    Checkerboard,
    MeshAttribute,
    Plastic,
    RoughConductor,
    RoughPlastic,
    texture_mean,
)

f32 = np.float32
ETA, KAPPA = (0.2, 0.9, 1.1), (3.9, 2.4, 2.2)


@pytest.fixture
def mi():
    mi = pytest.importorskip("mitsuba")
    from harness.renderers.mitsuba import load_mitsuba

    load_mitsuba("scalar_rgb")
    return mi


def _lookup(textures, slot, uv):
    """The tracer's texture slot at texture coordinates ``uv`` (N, 2): (N, 3) float32.

    Each lookup is a triangle whose three corners carry ``uv``, hit at barycentrics
    (0, 0), so the interpolated coordinates are ``uv`` exactly."""
    n = len(uv)
    sd = SimpleNamespace(
        albedo=np.zeros((n, 3), f32),
        checker_id=np.zeros(n, np.int32),
        uv=np.repeat(np.asarray(uv, f32)[:, None, :], 3, axis=1),
        checkers=list(textures),
        tex_slots=[slot],
    )
    z = np.zeros(n, f32)
    return texture_albedo(sd, np.arange(n), z, z)


def _si(mi, wi=(0.0, 0.0, 1.0), uv=(0.0, 0.0)):
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(*[float(x) for x in wi])
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    si.uv = mi.Point2f(float(uv[0]), float(uv[1]))
    return si


def _dirs(rng, n, zmin=0.05):
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2]) + zmin
    return (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(f32)


CHECKERS = [
    Checkerboard((0.05, 0.05, 0.05), (0.3, 0.3, 0.3), (25.0, 25.0)),  # the corpus's carbon roughness
    Checkerboard((0.0, 0.0, 0.0), (0.4, 0.4, 0.4), (5.0, 5.0), (0.25, 0.5)),
    Checkerboard((0.1, 0.5, 0.2), (0.9, 0.3, 0.6), (3.0, 7.0)),  # RGB colours: eval_1 is their mean
]


@pytest.mark.mitsuba
@pytest.mark.parametrize("scalar", [False, True], ids=["rgb", "eval_1"])
def test_texture_values_and_means_equal_mitsubas(mi, rng, scalar):
    # every texture kind through the renderer's own conversion, looked up at random uv:
    # eval (RGB) or eval_1 (a roughness), and mean() (a plastic's sampling weight)
    bmp = Bitmap("t.exr", rng.random((5, 7, 3), dtype=f32), (2.0, 3.0), True, (0.1, 0.3))
    uv = rng.uniform(-2, 2, (400, 2)).astype(f32)
    for tex in [*CHECKERS, bmp]:
        m = mi.load_dict(texture_dict(mi, tex, scalar))
        slot = (SLOT_PAIR, (0, 0), (0.0, 0.0)) if scalar else (SLOT_RGB, (0, -1), (0.0, 0.0))
        got = _lookup([tex], slot, uv)
        want = np.array([m.eval_1(_si(mi, uv=x)) if scalar else list(m.eval(_si(mi, uv=x))) for x in uv], f32)
        got = got[:, 0] if scalar else got
        if tex.type == "checkerboard":
            np.testing.assert_array_equal(got, want)
        else:
            # Mitsuba rounds s = u * scale + offset to float32 (|s| <= 6.3: ulp 4.8e-7),
            # 7 texels wide: up to 3.4e-6 of a texel, texels in [0, 1]: atol 5e-6
            np.testing.assert_allclose(got, want, rtol=1e-5, atol=5e-6)
        if scalar:
            np.testing.assert_array_equal(_lookup([tex], slot, uv)[:, 1], got)  # alpha_v from the same texture
        # mean(): a float32 sum over the texels in both (rtol 1e-6: the sum's rounding)
        np.testing.assert_allclose(texture_mean(tex), m.mean(), rtol=1e-6)


@pytest.mark.mitsuba
@pytest.mark.parametrize("dist", ["beckmann", "ggx"])
def test_roughconductor_with_textured_roughness_equals_mitsuba(mi, rng, dist):
    # Mitsuba builds the microfacet distribution per hit from the textures' eval_1 at the
    # hit's uv; the tracer evaluates its BSDF with the slot's (alpha_u, alpha_v), clamped
    # to >= 1e-4 (the second checkerboard has a colour 0: the clamp is exercised)
    au_tex, av_tex = CHECKERS[0], CHECKERS[1]
    mat = RoughConductor(au_tex, ETA, KAPPA, dist, av_tex)
    bsdf = mi.load_dict(bsdf_dict(mat))
    ctx = mi.BSDFContext()
    code = MF_BECKMANN if dist == "beckmann" else MF_GGX
    n = 150
    uv = rng.uniform(0, 1, (n, 2)).astype(f32)
    alpha = _lookup([au_tex, av_tex], (SLOT_PAIR, (0, 1), (0.0, 0.0)), uv)
    checked = 0
    for wi, wo, x, a in zip(_dirs(rng, n), _dirs(rng, n), uv, alpha):
        au, av = max(a[0], K.ALPHA_MIN), max(a[1], K.ALPHA_MIN)
        fc, pdf, cih = K.mf_eval(*wi, *wo, code, au, av, True)
        f = fc * np.array([K.fresnel_conductor(cih, f32(e), f32(k)) for e, k in zip(ETA, KAPPA)])
        si = _si(mi, wi, x)
        want = np.array(bsdf.eval(ctx, si, mi.Vector3f(*map(float, wo))))
        np.testing.assert_allclose(f, want, rtol=2e-4, atol=1e-7)
        np.testing.assert_allclose(pdf, bsdf.pdf(ctx, si, mi.Vector3f(*map(float, wo))), rtol=2e-4, atol=1e-7)
        checked += bool(np.any(want > 0))
    assert checked > n // 5  # random pairs mostly miss the narrow lobes (alpha 0.05, 1e-4): zeros there


@pytest.mark.mitsuba
def test_roughdielectric_with_textured_roughness_equals_mitsuba(mi, rng):
    # both sides and both lobes, alpha from a checkerboard (one colour 0, clamped)
    from harness.scenes.spec import RoughDielectric

    tex = CHECKERS[1]
    mat = RoughDielectric(tex, 1.5, 1.0, "beckmann")
    bsdf = mi.load_dict(bsdf_dict(mat))
    ctx = mi.BSDFContext()
    _, mp = material_row(mat)
    n = 200
    uv = rng.uniform(0, 1, (n, 2)).astype(f32)
    alpha = _lookup([tex], (SLOT_PAIR, (0, 0), (0.0, 0.0)), uv)
    wi_all = _dirs(rng, n)
    wi_all[::2, 2] *= -1  # from inside
    wo_all = _dirs(rng, n)
    wo_all[::3, 2] *= -1  # transmission pairs
    for wi, wo, x, a in zip(wi_all, wo_all, uv, alpha):
        au = max(a[0], K.ALPHA_MIN)
        *f, pdf = K.rough_dielectric_eval_alpha(*wi, *wo, mp, au, au)
        si = _si(mi, wi, x)
        v = mi.Vector3f(*map(float, wo))
        np.testing.assert_allclose(f, np.array(bsdf.eval(ctx, si, v)), rtol=2e-4, atol=1e-6)
        np.testing.assert_allclose(pdf, bsdf.pdf(ctx, si, v), rtol=2e-4, atol=1e-6)


@pytest.mark.mitsuba
@pytest.mark.parametrize("rough", [False, True], ids=["plastic", "roughplastic"])
def test_plastic_with_textured_diffuse_reflectance_equals_mitsuba(mi, rng, rough):
    # the texture's value at the hit replaces the constant albedo; the lobe-sampling
    # weight takes the texture's mean() (a bitmap's mean luminance), as Mitsuba's
    tex = Bitmap("t.exr", rng.random((6, 4, 3), dtype=f32), (3.0, 2.0), True)
    mat = RoughPlastic(tex, alpha=0.2) if rough else Plastic(tex, nonlinear=True)
    bsdf = mi.load_dict(bsdf_dict(mat))
    ctx = mi.BSDFContext()
    rows = {}
    _, mp = material_row(mat, rows)
    table = rows[next(iter(rows))][1] if rows else np.zeros(64, f32)
    n = 120
    uv = rng.uniform(0, 1, (n, 2)).astype(f32)
    refl = _lookup([tex], (SLOT_RGB, (0, -1), (0.0, 0.0)), uv)
    for wi, wo, x, r, u in zip(_dirs(rng, n), _dirs(rng, n), uv, refl, rng.random((n, 3)).astype(f32)):
        si = _si(mi, wi, x)
        v = mi.Vector3f(*map(float, wo))
        *f, pdf = K.plastic_eval(rough, *wi, *wo, mp, table, *r)
        np.testing.assert_allclose(f, np.array(bsdf.eval(ctx, si, v)), rtol=2e-4, atol=1e-7)
        np.testing.assert_allclose(pdf, bsdf.pdf(ctx, si, v), rtol=2e-4, atol=1e-7)
        # the lobe choice uses the sampling weight: same lobe, same weight
        bs, wt = bsdf.sample(ctx, si, float(u[0]), mi.Point2f(float(u[1]), float(u[2])))
        ok, *rest = K.plastic_sample(rough, *wi, u[0], u[1], u[2], mp, table, *r)
        if ok and bs.pdf > 0:
            np.testing.assert_allclose(rest[:3], np.array(bs.wo), atol=5e-5)
            np.testing.assert_allclose(rest[3:6], np.array(wt), rtol=2e-4, atol=1e-6)


# -- mesh attributes ------------------------------------------------------------------------
def write_ply(path: Path, n: int = 3, seed: int = 1) -> None:
    """A binary PLY grid of (n + 1)^2 vertices in [-1, 1]^2 (z = 0, facing +z) with
    texture coordinates, a 3-channel vertex colour (``color_0..2``: Mitsuba's
    ``vertex_color``), and per face a 3-channel colour and a 1-channel weight
    (``face_color``, ``face_weight``)."""
    rng = np.random.default_rng(seed)
    g = np.linspace(-1, 1, n + 1)
    x, y = np.meshgrid(g, g)
    v = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], 1)
    uv = (v[:, :2] + 1) / 2
    col = rng.uniform(0.05, 0.95, (len(v), 3))
    faces = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            faces += [(a, a + 1, a + n + 2), (a, a + n + 2, a + n + 1)]
    fcol = rng.uniform(0.05, 0.95, (len(faces), 3))
    fw = rng.uniform(0.05, 0.5, len(faces))
    head = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(v)}\n"
        + "".join(f"property float {p}\n" for p in ("x", "y", "z", "u", "v", "color_0", "color_1", "color_2"))
        + f"element face {len(faces)}\nproperty list uchar int vertex_indices\n"
        + "".join(f"property float {p}\n" for p in ("color_0", "color_1", "color_2", "weight_0"))
        + "end_header\n"
    )
    body = b"".join(struct.pack("<8f", *v[k], *uv[k], *col[k]) for k in range(len(v)))
    body += b"".join(struct.pack("<B3i4f", 3, *f, *fcol[k], fw[k]) for k, f in enumerate(faces))
    path.write_bytes(head.encode() + body)


def _attribute_scene(path: Path, name: str, **kw):
    mesh = {
        "type": "mesh",
        "file": path.name,
        "to_world": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 1.5}],
        "material": {"type": "mesh_attribute", "name": name},
    }
    return parse_scene({"camera": CAM, "shapes": [mesh, LIGHT, BOX]}, str(path.with_suffix(".yaml")), path.parent, **kw)


@pytest.mark.mitsuba
@pytest.mark.parametrize("name", ["vertex_color", "face_color", "face_weight"])
def test_mesh_attribute_values_equal_mitsubas(mi, tmp_path, rng, name):
    # rays onto the PLY grid in Mitsuba (its own ply plugin and mesh_attribute texture):
    # the texture at the hit against the tracer's lookup on the same triangle at the
    # hit's barycentrics (computed here in float64 from the hit point: atol 2e-6)
    write_ply(tmp_path / "grid.ply")
    sc = _attribute_scene(tmp_path / "grid.ply", name)
    shape = sc.shapes[0]
    assert shape.attributes[name].shape[1] == (1 if name == "face_weight" else 3)
    scene = mi.load_dict(
        {
            "type": "scene",
            "m": {
                "type": "ply",
                "filename": str(tmp_path / "grid.ply"),
                "bsdf": {"type": "diffuse", "reflectance": {"type": "mesh_attribute", "name": name}},
            },
        }
    )
    mesh = scene.shapes()[0]
    bsdf = mesh.bsdf()
    faces = np.array(mi.traverse(mesh)["faces"]).reshape(-1, 3)
    pos = np.array(mi.traverse(mesh)["vertex_positions"]).reshape(-1, 3).astype(np.float64)
    np.testing.assert_array_equal(faces, shape.faces)  # the loader keeps Mitsuba's triangles
    n = 200
    p = np.column_stack([rng.uniform(-0.98, 0.98, (n, 2)), np.zeros(n)])
    corners = mesh_attribute_corners(shape, name)
    tables = TextureTables.pack([MeshAttribute(name)])
    for x in p:
        si = scene.ray_intersect(mi.Ray3f(mi.Point3f(float(x[0]), float(x[1]), 1.0), mi.Vector3f(0, 0, -1)))
        t = int(si.prim_index)
        want = np.array(bsdf.eval_diffuse_reflectance(si))
        q = pos[faces[t]]
        b = np.linalg.lstsq(np.column_stack([q[1] - q[0], q[2] - q[0]]), np.array(si.p) - q[0], rcond=None)[0]
        got = texture_albedo_kernel(
            np.array([t]),
            np.array([b[0]], f32),
            np.array([b[1]], f32),
            np.zeros((len(corners), 3), f32),
            np.zeros(len(corners), np.int32),
            np.zeros((len(corners), 3, 2), f32),
            tables.kind,
            tables.p32,
            tables.p64,
            tables.texels,
            tables.shape,
            tables.slot_kind,
            tables.slot_tex,
            tables.slot_const,
            corners,
        )[0]
        np.testing.assert_allclose(got, want, atol=2e-6)


# -- converged images ---------------------------------------------------------------------
CHK = {"type": "checkerboard", "color0": 0.05, "color1": 0.3, "uv_scale": 6}
CHK2 = {"type": "checkerboard", "color0": 0.3, "color1": 0.05, "uv_scale": 6}
IMAGES = {
    "plastic-checkerboard": {
        "type": "plastic",
        "diffuse_reflectance": {"type": "checkerboard", "color0": [0.8, 0.3, 0.1], "color1": [0.1, 0.3, 0.9]},
        "nonlinear": True,
    },
    "roughplastic-bitmap": {"type": "roughplastic", "diffuse_reflectance": {"type": "bitmap", "file": "tex.png"}},
    "roughconductor-textured-alpha": {
        "type": "roughconductor",
        "distribution": "beckmann",
        "alpha_u": CHK,
        "alpha_v": CHK2,
        "eta": list(ETA),
        "k": list(KAPPA),
    },
    "roughdielectric-textured-alpha": {
        "type": "roughdielectric",
        "alpha": {"type": "checkerboard", "color0": 0.0, "color1": 0.4, "uv_scale": 5},
        "int_ior": 1.5,
        "ext_ior": 1.0,
    },
}


def _png(path: Path, rng) -> None:
    from PIL import Image

    Image.fromarray((rng.uniform(0.1, 0.9, (8, 8, 3)) * 255).astype(np.uint8)).save(path)


def image_scene(name, tmp_path, rng):
    if name.startswith("mesh-attribute"):
        write_ply(tmp_path / "grid.ply")
        return _attribute_scene(tmp_path / "grid.ply", "vertex_color" if name.endswith("vertex") else "face_color")
    _png(tmp_path / "tex.png", rng)
    mat = IMAGES[name]
    if name.startswith("roughdielectric"):
        d = {
            "camera": CAM,
            "integrator": {"max_depth": 10},
            "shapes": [
                _plane({"type": "diffuse", "albedo": 0.7}),
                LIGHT,
                {"type": "sphere", "to_world": [{"scale": 0.5}, {"translate": [0, 0.6, 0]}], "material": mat},
            ],
        }
    else:
        d = {"camera": CAM, "shapes": [_plane(mat), LIGHT, BOX]}
    return parse_scene(d, str(tmp_path / f"{name}.yaml"), tmp_path)


@pytest.mark.slow
@pytest.mark.mitsuba
@pytest.mark.parametrize("name", [*IMAGES, "mesh-attribute-vertex", "mesh-attribute-face"])
def test_textured_images_agree_with_mitsuba(mitsuba_llvm, tmp_path, rng, name):
    # 8 independent batches per renderer (512 spp; the glass sphere 1024, its caustic
    # is the noisiest part, as in tests/test_materials.py): the relative standard error
    # of the difference of the image means stays <= 0.25 % there, so 1 % is >= 4 s.e.
    sc = image_scene(name, tmp_path, rng)
    spp = 1024 if name.startswith("roughdielectric") else 512
    a = batches(mitsuba_llvm, sc, spp, 8, 0)
    b = batches(get_renderer("embree"), sc, spp, 8, 100)
    rel, ok = agreement(a, b)
    assert np.all(np.abs(rel) < 0.01), f"{name}: channel means differ by {rel}"
    assert ok >= 0.97, f"{name}: only {ok:.3f} of pixels with |z| < 4"


# -- Mitsuba XML ------------------------------------------------------------------------------
XML = """<scene version="3.0.0">
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="0, 1.5, 3" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="12"/><integer name="height" value="12"/></film>
    </sensor>
    <integrator type="path"><integer name="max_depth" value="6"/></integrator>
    <shape type="rectangle">
        <transform name="to_world"><scale value="2"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="twosided"><bsdf type="plastic">
            <texture name="diffuse_reflectance" type="bitmap"><string name="filename" value="tex.png"/></texture>
            <boolean name="nonlinear" value="true"/>
        </bsdf></bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="0.4"/><translate x="-0.6" y="0.5" z="0"/></transform>
        <bsdf type="roughconductor">
            <texture name="alpha_u" type="checkerboard">
                <transform name="to_uv"><scale x="5" y="5"/></transform>
                <float name="color0" value="0.05"/><float name="color1" value="0.3"/>
            </texture>
            <float name="alpha_v" value="0.2"/>
            <string name="material" value="Au"/>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="0.4"/><translate x="0.6" y="0.5" z="0.2"/></transform>
        <bsdf type="roughdielectric">
            <texture name="alpha" type="checkerboard">
                <float name="color0" value="0.0"/><float name="color1" value="0.4"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="ply">
        <string name="filename" value="grid.ply"/>
        <transform name="to_world"><scale value="0.3"/><translate x="0" y="0.4" z="0.6"/></transform>
        <bsdf type="roughplastic">
            <texture name="diffuse_reflectance" type="checkerboard">
                <rgb name="color0" value="0.7, 0.2, 0.1"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="ply">
        <string name="filename" value="grid.ply"/>
        <transform name="to_world"><scale value="0.3"/><translate x="0.6" y="0.2" z="0.9"/></transform>
        <bsdf type="diffuse"><texture name="reflectance" type="mesh_attribute">
            <string name="name" value="vertex_color"/></texture></bsdf>
    </shape>
    <shape type="ply">
        <string name="filename" value="grid.ply"/>
        <transform name="to_world"><scale value="0.3"/><translate x="-0.6" y="0.2" z="0.9"/></transform>
        <bsdf type="twosided"><bsdf type="diffuse"><texture name="reflectance" type="mesh_attribute">
            <string name="name" value="face_color"/></texture></bsdf></bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="90"/><translate x="0.3" y="1.5" z="0.2"/></transform>
        <emitter type="area"><rgb name="radiance" value="8"/></emitter>
    </shape>
</scene>
"""


def _xml(tmp_path, rng, text=XML):
    _png(tmp_path / "tex.png", rng)
    write_ply(tmp_path / "grid.ply")
    (tmp_path / "t.xml").write_text(text)
    return tmp_path / "t.xml"


def test_xml_textured_parameters_convert(tmp_path, rng):
    sc = load_scene(_xml(tmp_path, rng))
    pl, rc, rd, rp, va, fa = (s.material for s in sc.shapes[:6])
    assert pl.type == "plastic" and pl.diffuse_reflectance.type == "bitmap" and pl.nonlinear
    assert rc.type == "roughconductor" and rc.alpha.type == "checkerboard" and rc.alpha_v == 0.2
    assert (rc.alpha.color0, rc.alpha.color1, rc.alpha.uv_scale) == ((0.05,) * 3, (0.3,) * 3, (5.0, 5.0))
    assert rd.type == "roughdielectric" and rd.alpha.type == "checkerboard" and rd.alpha_v is None
    # the checkerboard's colour1 is Mitsuba's default (0.2)
    assert rp.diffuse_reflectance.color1 == pytest.approx((0.2,) * 3)
    assert (va.type, va.name, fa.name) == ("mesh_attribute", "vertex_color", "face_color")
    assert sc.shapes[4].attributes["vertex_color"].shape == (16, 3)
    assert sc.shapes[5].attributes["face_color"].shape == (18, 3)


@pytest.mark.mitsuba
def test_xml_textured_conversion_traces_the_files_paths(tmp_path, rng):
    # the survey's conversion check (harness.survey.conversion.measure: 16 x 16, 4 spp;
    # the rectangles, which Mitsuba keeps analytic, swapped for the converted meshes):
    # Mitsuba on the converted scene and on the file itself trace the same paths up to
    # float rounding (bound 1e-4)
    from harness.survey.conversion import measure

    got = measure(_xml(tmp_path, rng))
    assert got["conversion_ok"] and got["conversion_rel_rmse"] < 1e-4, got


# -- bad input ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "mat, key, words",
    [
        ({"type": "roughconductor", "alpha_u": CHK, "alpha_v": -0.1}, "alpha_v", "positive"),
        (
            {"type": "roughdielectric", "alpha": {"type": "checkerboard", "color0": -0.1}},
            "alpha.color0",
            "non-negative",
        ),
        ({"type": "roughplastic", "alpha": CHK}, "alpha", "a number"),
        ({"type": "plastic", "diffuse_reflectance": {"type": "wood"}}, "diffuse_reflectance.type", "checkerboard"),
        (
            {"type": "plastic", "diffuse_reflectance": {"type": "checkerboard", "color0": 1.5}},
            "diffuse_reflectance.color0",
            "[0.0, 1.0]",
        ),
        ({"type": "mesh_attribute", "name": "color"}, "name", "vertex_"),
    ],
)
def test_bad_textured_parameter_is_one_line_naming_the_key(mat, key, words):
    with pytest.raises(SceneError) as e:
        parse_scene({"camera": CAM, "shapes": [_plane(mat), LIGHT]}, "bad.yaml", Path("."))
    msg = str(e.value)
    assert "\n" not in msg and "bad.yaml" in msg and f"material.{key}" in msg and words in msg, msg


def test_missing_mesh_attribute_and_plastic_attribute_are_one_line(tmp_path):
    write_ply(tmp_path / "grid.ply")
    with pytest.raises(SceneError) as e:
        _attribute_scene(tmp_path / "grid.ply", "vertex_weight")
    msg = str(e.value)
    assert "\n" not in msg and "no attribute 'vertex_weight'" in msg and "vertex_color" in msg, msg
    with pytest.raises(SceneError) as e:
        parse_scene(
            {
                "camera": CAM,
                "shapes": [
                    {
                        "type": "rectangle",
                        "material": {
                            "type": "plastic",
                            "diffuse_reflectance": {"type": "mesh_attribute", "name": "face_color"},
                        },
                    },
                    LIGHT,
                ],
            },
            "bad.yaml",
            Path("."),
        )
    assert "mean" in str(e.value) and "\n" not in str(e.value)


def test_xml_rawconstant_is_its_constant(tmp_path):
    # Mitsuba's rawconstant returns its value as it is (no colour conversion): a
    # diffuse reflectance (vector or number) and a roughness (a number)
    text = XML.replace(
        '<bsdf type="diffuse"><texture name="reflectance" type="mesh_attribute">\n'
        '            <string name="name" value="vertex_color"/></texture></bsdf>',
        '<bsdf type="diffuse"><texture name="reflectance" type="rawconstant">'
        '<vector name="value" value="0.1, 0.2, 0.3"/></texture></bsdf>',
    ).replace(
        '<float name="alpha_v" value="0.2"/>',
        '<texture name="alpha_v" type="rawconstant"><float name="value" value="0.15"/></texture>',
    )
    assert text.count("rawconstant") == 2
    sc = load_scene(_xml(tmp_path, np.random.default_rng(3), text))
    assert sc.shapes[4].material.type == "diffuse" and sc.shapes[4].material.albedo == (0.1, 0.2, 0.3)
    assert sc.shapes[1].material.alpha_v == 0.15 and sc.shapes[1].material.alpha.type == "checkerboard"
