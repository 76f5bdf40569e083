"""Normal and bump maps (Mitsuba's ``normalmap`` and ``bumpmap``): import, conversion,
the tracer's perturbed frames value for value against Mitsuba's plugins, and converged
images of both renderers.

The test scene is written per test: a UV sphere (12 x 24 quads, texture coordinates and
radial vertex normals, an OBJ read by Mitsuba's own reader) on a floor, under a quad
area light, with a 16 x 16 normal map (a smooth tilt field) and a 16 x 16 height map
written as PNGs.  The value tests intersect the same rays with Mitsuba's copy of the
mesh (``scalar_rgb``) and with the tracer's tables, and compare Mitsuba's ``eval`` and
``pdf`` of the map around a diffuse or an anisotropic rough conductor with the
tracer's frame (``kernels.perturbed_frame``) and factor (``kernels.perturbed_factor``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.scenes import load_scene

f32 = np.float32

SCENE = """<scene version="3.0.0">
<sensor type="perspective"><float name="fov" value="30"/>
<transform name="to_world"><lookat origin="0, 1.2, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
<film type="hdrfilm"><integer name="width" value="{w}"/><integer name="height" value="{h}"/></film></sensor>
<integrator type="path"><integer name="max_depth" value="3"/></integrator>
<shape type="obj"><string name="filename" value="ball.obj"/>
<transform name="to_world"><rotate x="1" angle="25"/><rotate y="1" angle="40"/></transform>
{bsdf}</shape>
<shape type="obj"><string name="filename" value="quad.obj"/>
<transform name="to_world"><scale value="4"/><translate value="0, -1, 0"/></transform>
<bsdf type="diffuse"/></shape>
<shape type="obj"><string name="filename" value="quad.obj"/>
<transform name="to_world"><rotate x="1" angle="-150"/><translate value="1, 3, 2"/></transform>
<emitter type="area"><rgb name="radiance" value="4, 4, 4"/></emitter></shape>
</scene>"""

NESTED = {
    "diffuse": '<bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.5, 0.3"/></bsdf>',
    "roughconductor": '<bsdf type="roughconductor"><string name="distribution" value="ggx"/>'
    '<float name="alpha_u" value="0.25"/><float name="alpha_v" value="0.05"/>'
    '<rgb name="eta" value="0.2, 0.9, 1.1"/><rgb name="k" value="3.9, 2.4, 2.2"/></bsdf>',
}


def bsdf_xml(kind: str, nested: str, twosided: bool = False) -> str:
    inner = NESTED[nested]
    if kind == "normalmap":
        d = (
            '<bsdf type="normalmap"><texture name="normalmap" type="bitmap"><boolean name="raw" value="true"/>'
            f'<string name="filename" value="nmap.png"/></texture>{inner}</bsdf>'
        )
    elif kind == "rawconstant":
        d = (
            '<bsdf type="normalmap"><texture name="normalmap" type="rawconstant">'
            f'<vector name="value" value="0.7, 0.4, 0.9"/></texture>{inner}</bsdf>'
        )
    else:
        d = (
            '<bsdf type="bumpmap"><float name="scale" value="1.5"/><texture name="bumps" type="bitmap">'
            f'<boolean name="raw" value="true"/><string name="filename" value="height.png"/></texture>{inner}</bsdf>'
        )
    return f'<bsdf type="twosided">{d}</bsdf>' if twosided else d


def uv_sphere(nu=24, nv=12) -> str:
    """OBJ text of a UV sphere with texture coordinates and radial normals."""
    lines, idx = [], {}
    for j in range(nv + 1):
        th = math.pi * j / nv
        for i in range(nu + 1):
            ph = 2 * math.pi * i / nu
            p = (math.sin(th) * math.cos(ph), math.cos(th), -math.sin(th) * math.sin(ph))
            idx[i, j] = len(idx) + 1
            lines.append("v {:.7f} {:.7f} {:.7f}".format(*p))
            lines.append(f"vt {i / nu:.7f} {1 - j / nv:.7f}")
            lines.append("vn {:.7f} {:.7f} {:.7f}".format(*p))
    for j in range(nv):
        for i in range(nu):
            a, b, c, d = idx[i, j], idx[i, j + 1], idx[i + 1, j + 1], idx[i + 1, j]
            if j > 0:
                lines.append(f"f {a}/{a}/{a} {b}/{b}/{b} {d}/{d}/{d}")
            if j < nv - 1:
                lines.append(f"f {b}/{b}/{b} {c}/{c}/{c} {d}/{d}/{d}")
    return "\n".join(lines) + "\n"


def write_scene(tmp_path, kind="normalmap", nested="diffuse", twosided=False, w=16, h=12):
    from PIL import Image

    (tmp_path / "ball.obj").write_text(uv_sphere())
    (tmp_path / "quad.obj").write_text("v -1 0 -1\nv -1 0 1\nv 1 0 1\nv 1 0 -1\nf 1 2 3 4\n")
    y, x = np.mgrid[0:16, 0:16] / 16.0
    n = np.stack([0.5 * np.sin(2 * np.pi * x), 0.4 * np.cos(2 * np.pi * y), np.ones_like(x)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    Image.fromarray(np.round((n + 1) / 2 * 255).astype(np.uint8)).save(tmp_path / "nmap.png")
    hgt = 0.5 + 0.25 * np.sin(2 * np.pi * (x + y)) + 0.2 * np.cos(4 * np.pi * x)
    Image.fromarray(np.round(hgt * 255).astype(np.uint8)).convert("RGB").save(tmp_path / "height.png")
    p = tmp_path / f"{kind}-{nested}.xml"
    p.write_text(SCENE.format(w=w, h=h, bsdf=bsdf_xml(kind, nested, twosided)))
    return p


def test_import_keeps_the_map_and_its_nested_bsdf(tmp_path):
    sc = load_scene(write_scene(tmp_path, "normalmap", "roughconductor"))
    m = sc.shapes[0].material
    assert m.type == "normalmap" and m.bsdf.type == "roughconductor" and m.one_sided
    assert m.normalmap.raw and m.normalmap.data.shape == (16, 16, 3)
    sc = load_scene(write_scene(tmp_path, "rawconstant", "diffuse", twosided=True))
    m = sc.shapes[0].material
    assert m.normalmap is None and m.value == (0.7, 0.4, 0.9) and not m.one_sided
    sc = load_scene(write_scene(tmp_path, "bumpmap", "diffuse"))
    m = sc.shapes[0].material
    assert m.type == "bumpmap" and m.scale == 1.5 and m.height.data.shape == (16, 16, 3)
    assert "bumpmap" in sc.content_hash() or sc.shapes[0].to_dict(arrays=False)["material"]["type"] == "bumpmap"


def test_twosided_inside_a_map_is_refused(tmp_path):
    from harness import SceneError

    p = write_scene(tmp_path)
    p.write_text(p.read_text().replace(NESTED["diffuse"], f'<bsdf type="twosided">{NESTED["diffuse"]}</bsdf>'))
    with pytest.raises(SceneError, match="twosided BSDF inside a normalmap"):
        load_scene(p)


@pytest.fixture
def mi():
    mi = pytest.importorskip("mitsuba")
    from harness.renderers.mitsuba import load_mitsuba

    load_mitsuba("scalar_rgb")
    return mi


def _rays(n, seed):
    """Rays from around the camera side toward points of the sphere (unit, rotated)."""
    rng = np.random.default_rng(seed)
    o = rng.normal(size=(n, 3)) * 0.6 + np.array([0.0, 1.5, 4.0])
    tgt = rng.normal(size=(n, 3))
    tgt /= np.linalg.norm(tgt, axis=1, keepdims=True)
    d = tgt * 0.9 - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    wo = rng.normal(size=(n, 3))
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    return o.astype(f32), d.astype(f32), wo.astype(f32)


CASES = [
    ("normalmap", "diffuse", False),
    ("normalmap", "roughconductor", False),
    ("rawconstant", "roughconductor", False),
    ("bumpmap", "diffuse", False),
    ("bumpmap", "roughconductor", False),
    ("normalmap", "roughconductor", True),
    ("bumpmap", "roughconductor", True),
]


@pytest.mark.mitsuba
@pytest.mark.parametrize(("kind", "nested", "twosided"), CASES)
def test_perturbed_frames_evaluate_as_mitsubas_plugins(tmp_path, mi, kind, nested, twosided):
    # Mitsuba's eval and pdf of the map (around its nested BSDF) at the hits of 400 rays,
    # against the tracer's value in its perturbed frame: the diffuse f cos, the rough
    # conductor's D G F / (4 cos_i), times perturbed_factor.  Both in float32: Mitsuba's
    # dp/du from float32 vertex differences, the tracer's from float64 ones rounded, and
    # Dr.Jit's fused multiply-adds, so the frames differ by a few ulp, which the GGX lobe
    # (alpha 0.05) amplifies to a relative 2e-4 at most (measured 6e-5); directions within
    # 1e-3 of either normal's plane (where the side test can go either way) are left out.
    from harness.renderers.embree import kernels as K
    from harness.renderers.embree.tracer import RayStats, SceneData
    from harness.renderers.mitsuba.conversion import mesh_from_shape

    if twosided and kind == "rawconstant":
        pytest.skip("covered by the bitmap cases")
    sc = load_scene(write_scene(tmp_path, kind, nested, twosided))
    ball = sc.shapes[0]
    scene = mi.load_dict({"type": "scene", "ball": mesh_from_shape(mi, ball)})
    sc.shapes = [ball]
    sd = SceneData(sc)
    o, d, wo = _rays(400, 7)
    if twosided:  # rays from inside the sphere too
        o[::2] = 0.3 * o[::2] / np.linalg.norm(o[::2], axis=1, keepdims=True)
    tri = sd.intersect(o, d, RayStats()).astype(np.int64)
    hit = np.flatnonzero(tri >= 0)
    assert len(hit) > 200
    o, d, wo, tri = o[hit], d[hit], wo[hit], tri[hit]
    # barycentrics of the hits (float64 Moeller-Trumbore)
    e1, e2 = sd.e1[tri].astype(np.float64), sd.e2[tri].astype(np.float64)
    s = o.astype(np.float64) - sd.v0_f64[tri]
    pv = np.cross(d.astype(np.float64), e2)
    inv = 1.0 / np.einsum("ij,ij->i", e1, pv)
    b1 = np.einsum("ij,ij->i", s, pv) * inv
    q = np.cross(s, e1)
    b2 = np.einsum("ij,ij->i", d.astype(np.float64), q) * inv
    b1, b2 = b1.astype(f32), b2.astype(f32)
    tex = sd.texture_frame(tri, b1, b2)
    fr = K.perturbed_frame_array(tri, b1, b2, d, sd.frame_kind[tri], tex, twosided, sd.tables)
    fac = K.perturbed_factor_array(fr, wo)
    S, T, N = fr[:, 0:3], fr[:, 3:6], fr[:, 6:9]
    nested_mat = ball.material.bsdf
    ctx = mi.BSDFContext()
    got_v, got_p, want_v, want_p = [], [], [], []
    for i in range(len(tri)):
        si = scene.ray_intersect(mi.Ray3f(mi.Point3f(*map(float, o[i])), mi.Vector3f(*map(float, d[i]))))
        if int(si.prim_index) != tri[i]:
            continue
        w_loc = si.to_local(mi.Vector3f(*map(float, wo[i])))
        cb = fr[i, 9:12] @ wo[i]
        wi = -d[i]
        cw, ci = N[i] @ wo[i], N[i] @ wi
        if min(abs(cb), abs(cw), abs(ci), abs(fr[i, 9:12] @ wi)) < 1e-3:
            continue
        bsdf = si.bsdf()
        want_v.append(np.asarray(bsdf.eval(ctx, si, w_loc), np.float64).ravel())
        want_p.append(float(bsdf.pdf(ctx, si, w_loc)))
        if ci <= 0 or cw <= 0 or fac[i] == 0:
            got_v.append(np.zeros(3))
            got_p.append(0.0)
            continue
        if nested == "diffuse":
            got_v.append(np.asarray(nested_mat.albedo) / np.pi * cw * fac[i])
            got_p.append(cw / np.pi)
        else:
            wi_l = [S[i] @ wi, T[i] @ wi, ci]
            wo_l = [S[i] @ wo[i], T[i] @ wo[i], cw]
            fc, pdf, cih = K.mf_eval(*map(f32, wi_l), *map(f32, wo_l), 0, f32(0.25), f32(0.05), True)
            F = [K.fresnel_conductor(f32(cih), f32(e), f32(k)) for e, k in zip(nested_mat.eta, nested_mat.k)]
            got_v.append(np.asarray(F) * fc * fac[i])
            got_p.append(pdf)
    assert len(want_v) > 150
    got_v, want_v = np.asarray(got_v), np.asarray(want_v)
    scale = np.abs(want_v).max()
    np.testing.assert_allclose(got_v, want_v, rtol=2e-4, atol=2e-5 * scale)
    np.testing.assert_allclose(got_p, want_p, rtol=2e-4, atol=2e-5 * max(want_p))
    assert np.count_nonzero(want_v.max(axis=1) > 0) > 50  # the comparison sees lit values


@pytest.mark.mitsuba
def test_height_gradient_is_mitsubas_eval_1_grad(tmp_path, mi):
    # the bitmap's bilinear gradient, texel for texel: float32 both sides, differences of
    # neighbouring texels times the resolution (16), so a few ulp of 16 (measured 4e-6)
    from harness.renderers.embree.tracer import height_gradient

    sc = load_scene(write_scene(tmp_path, "bumpmap"))
    tex = sc.shapes[0].material.height
    t = mi.load_dict(
        {
            "type": "bitmap",
            "filename": str(tmp_path / "height.png"),
            "raw": True,
            "to_uv": mi.ScalarTransform4f().scale([2.0, 3.0, 1.0]),
        }
    )
    tex = type(tex)(tex.filename, tex.data, (2.0, 3.0), True)
    rng = np.random.default_rng(3)
    uv = rng.uniform(-1, 2, size=(200, 2)).astype(f32)
    got = height_gradient(tex, uv)
    want = []
    for u, v in uv:
        si = mi.SurfaceInteraction3f()
        si.uv = mi.Point2f(float(u), float(v))
        want.append(list(t.eval_1_grad(si)))
    np.testing.assert_allclose(got, np.asarray(want), rtol=1e-4, atol=1e-4)


@pytest.mark.mitsuba
@pytest.mark.parametrize("kind", ["normalmap", "bumpmap"])
def test_converted_scene_renders_as_mitsuba_renders_the_file(tmp_path, kind):
    # Mitsuba on the converted scene against Mitsuba on the file, same sampler and seed:
    # the same paths, so only the conversion differs; bound 1e-4, the conversion check's
    from harness.renderers.mitsuba import MitsubaRenderer
    from harness.survey.checks import rel_rmse

    sc = load_scene(write_scene(tmp_path, kind, "roughconductor"))
    conv = MitsubaRenderer().render(sc, "random", {}, 16, 3)
    orig = MitsubaRenderer(scene_source="xml").render(sc, "random", {}, 16, 3)
    assert rel_rmse(conv.pixels, orig.pixels) <= 1e-4


@pytest.mark.mitsuba
@pytest.mark.parametrize(("kind", "nested"), [("normalmap", "roughconductor"), ("bumpmap", "diffuse")])
def test_embree_maps_agree_with_mitsuba(tmp_path, kind, nested):
    # converged agreement, the feature tests' criterion and helpers: 8 independent
    # batches of 128 spp per renderer on 16 x 12 pixels, channel means within 1 %, >= 97 %
    # of pixels with |z| < 4 (the image mean's standard error over the batches is ~0.3 %
    # per renderer, so 1 % is > 2 s.e. of the difference away).  The same scene without
    # the map misses the criterion against Mitsuba's render with it (asserted), so the
    # test sees the perturbation.
    import dataclasses

    from test_scene_features import agreement, batches

    from harness.renderers import get_renderer

    sc = load_scene(write_scene(tmp_path, kind, nested))
    a = batches(get_renderer("mitsuba"), sc, 128, 8, 0)
    b = batches(get_renderer("embree"), sc, 128, 8, 100)
    rel, ok = agreement(a, b)
    assert np.all(np.abs(rel) < 0.01), f"channel means differ by {rel}"
    assert ok >= 0.97, f"only {ok:.3f} of pixels with |z| < 4"
    plain = load_scene(write_scene(tmp_path, kind, nested))
    plain.shapes[0] = dataclasses.replace(plain.shapes[0], material=plain.shapes[0].material.bsdf)
    flat = batches(get_renderer("embree"), plain, 128, 8, 100)
    rel_f, ok_f = agreement(a, flat)
    assert ok_f < 0.97 or np.any(np.abs(rel_f) >= 0.01), (rel_f, ok_f)


def test_yaml_maps_and_their_bad_input(tmp_path):
    # the YAML keys (spec.NormalMap / BumpMap) and a refusal naming the key and what is allowed
    from harness import SceneError

    write_scene(tmp_path)
    head = (
        "camera: {origin: [0, 0, 5], target: [0, 0, 0], fov: 40}\n"
        "emitters: [{type: point, position: [0, 0, 5], intensity: 1}]\n"
        "shapes:\n  - {type: mesh, file: ball.obj, material: "
    )
    (tmp_path / "n.yaml").write_text(
        head + "{type: normalmap, normalmap: {file: nmap.png}, bsdf: {type: diffuse, one_sided: true}}}\n"
    )
    m = load_scene(tmp_path / "n.yaml").shapes[0].material
    assert m.type == "normalmap" and m.normalmap.raw and m.one_sided
    (tmp_path / "b.yaml").write_text(
        head + "{type: bumpmap, height: {file: height.png, uv_scale: 2}, scale: 0.5, bsdf: {type: roughplastic}}}\n"
    )
    m = load_scene(tmp_path / "b.yaml").shapes[0].material
    assert m.type == "bumpmap" and m.scale == 0.5 and m.height.uv_scale == (2.0, 2.0) and not m.one_sided
    (tmp_path / "bad.yaml").write_text(head + "{type: normalmap, bsdf: {type: dielectric}}}\n")
    with pytest.raises(SceneError, match=r"bsdf\.type.*dielectric") as e:
        load_scene(tmp_path / "bad.yaml")
    assert "\n" not in str(e.value) and "roughconductor" in str(e.value)
