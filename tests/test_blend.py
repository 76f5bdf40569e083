"""Mitsuba's ``blendbsdf``, in both renderers.

A blend of two diffuse children is exactly a diffuse BSDF whose reflectance is
``(1 - w) r_0 + w r_1`` (``w`` the weight's ``eval_1`` clipped to [0, 1]): the children's
densities are equal, so Mitsuba's mixture density is the diffuse one, its sample weight
the blended reflectance, and a diffuse child ignores the lobe sample Mitsuba's blend
uses to pick a child (the tracer's diffuse BSDF ignores it too).  Other pairs of opaque
children go through the tracer's ``kernels.blend_eval`` / ``blend_sample``.

* ``eval``, ``pdf`` and ``sample`` of Mitsuba 3's plugin (``scalar_rgb``) against the
  tracer's diffuse BSDF with its blended reflectance, value by value, for constant
  weights, a checkerboard weight (clipped above 1) with a checkerboard child, and a
  ``mesh_attribute`` face weight on a PLY mesh; and against ``blend_eval`` /
  ``blend_sample`` for three other pairs (the corpus' rough plastic and conductor
  among them) at three weights;
* converged images of both renderers (channel means within 1 %, >= 97 % of pixels
  with |z| < 4, the functions of tests/test_scene_features.py);
* the XML import (Mitsuba on the converted scene traces the file's paths) and the
  one-line refusal of children the tracer does not blend.

Tolerances: the two sides form the same products and sums in float32 in another order
(Mitsuba blends the children's values ``r_i cos / pi``, the tracer their reflectances):
a few ulps apart, rtol 1e-5.  Sampled directions: the cosine-hemisphere map in
float32 with float64 (tracer) or float32 (Dr.Jit) sine and cosine, atol 2e-6.  The
other pairs carry the float32 tolerances of tests/test_materials.py (rtol 2e-4: the
microfacet and Fresnel terms' transcendental functions round differently).
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from test_scene_features import BOX, CAM, LIGHT, _plane, agreement, batches, mitsuba_llvm  # noqa: F401
from test_textured import write_ply

from harness import SceneError
from harness.renderers import get_renderer
from harness.renderers.embree import kernels as K
from harness.renderers.embree.textures import texture_albedo
from harness.renderers.embree.tracer import SceneData
from harness.renderers.mitsuba.conversion import bsdf_dict
from harness.scenes import load_scene, parse_scene

f32 = np.float32
INV_PI = f32(1 / np.pi)
R0, R1 = [0.8, 0.2, 0.1], [0.1, 0.5, 0.9]


@pytest.fixture
def mi():
    mi = pytest.importorskip("mitsuba")
    from harness.renderers.mitsuba import load_mitsuba

    load_mitsuba("scalar_rgb")
    return mi


def _blend(weight, c0=None, c1=None):
    return {
        "type": "blendbsdf",
        "weight": weight,
        "bsdf_0": c0 or {"type": "diffuse", "albedo": R0},
        "bsdf_1": c1 or {"type": "diffuse", "albedo": R1},
    }


def _scene(mat, tmp_path=Path("."), name="blend.yaml"):
    return parse_scene({"camera": CAM, "shapes": [_plane(mat), LIGHT, BOX]}, name, tmp_path)


def _dirs(rng, n):
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.05
    return (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(f32)


def _si(mi, wi, uv=(0.0, 0.0)):
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(*[float(x) for x in wi])
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    si.uv = mi.Point2f(float(uv[0]), float(uv[1]))
    return si


def _compare_diffuse(mi, bsdf, si, albedo, rng, n=64):
    """Mitsuba's eval, pdf and sample of ``bsdf`` at ``si`` against a diffuse BSDF of
    reflectance ``albedo`` (3,) float32 as the tracer evaluates and samples it."""
    ctx = mi.BSDFContext()
    for wo in _dirs(rng, n):
        cos = wo[2]
        want = np.array(bsdf.eval(ctx, si, mi.Vector3f(*[float(x) for x in wo])))
        np.testing.assert_allclose(want, albedo * (cos * INV_PI), rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(bsdf.pdf(ctx, si, mi.Vector3f(*[float(x) for x in wo])), cos * INV_PI, rtol=1e-5)
    u = rng.random((n, 3)).astype(f32)
    lx = K.cosine_hemisphere_array(u[:, 1].copy(), u[:, 2].copy())
    for j in range(n):
        bs, wt = bsdf.sample(ctx, si, float(u[j, 0]), mi.Point2f(float(u[j, 1]), float(u[j, 2])))
        np.testing.assert_allclose(np.array(bs.wo), lx[:, j], atol=2e-6)
        np.testing.assert_allclose(bs.pdf, lx[2, j] * INV_PI, rtol=1e-5)
        np.testing.assert_allclose(np.array(wt), albedo, rtol=1e-5, atol=1e-7)
        assert mi.has_flag(bs.sampled_type, mi.BSDFFlags.DiffuseReflection)


# -- value by value against Mitsuba's plugin ------------------------------------------------
@pytest.mark.mitsuba
@pytest.mark.parametrize("w", [0.0, 0.3, 0.75, 1.0])
def test_constant_weight_blend_equals_mitsubas(mi, rng, w):
    sc = _scene(_blend(w))
    blend = sc.shapes[0].material
    assert blend.type == "blendbsdf" and not blend.textured
    sd = SceneData(sc)
    albedo = sd.albedo[0]  # the plane's first triangle: the blended reflectance
    bsdf = mi.load_dict(bsdf_dict(blend))
    for wi in _dirs(rng, 4):
        _compare_diffuse(mi, bsdf, _si(mi, wi), albedo, rng, n=16)


@pytest.mark.mitsuba
def test_textured_weight_and_child_equal_mitsubas(mi, rng):
    # a checkerboard weight with a colour above 1 (clipped to 1 by Mitsuba and the
    # tracer) and a checkerboard child: the tracer's texture slot at uv against
    # Mitsuba's plugin at the same uv (checkerboard values are exact float32 choices)
    weight = {"type": "checkerboard", "color0": 1.5, "color1": 0.25, "uv_scale": 3}
    child = {"type": "checkerboard", "color0": [0.9, 0.6, 0.1], "color1": [0.2, 0.1, 0.7], "uv_scale": 5}
    sc = _scene(_blend(weight, child))
    blend = sc.shapes[0].material
    sd = SceneData(sc)
    slot = int(sd.checker_id[0])
    bsdf = mi.load_dict(bsdf_dict(blend))
    uv = rng.random((48, 2)).astype(f32)
    fake = SimpleNamespace(
        albedo=np.zeros((len(uv), 3), f32),
        checker_id=np.full(len(uv), slot, np.int32),
        uv=np.repeat(uv[:, None, :], 3, axis=1),
        checkers=sd.checkers,
        tex_slots=sd.tex_slots,
    )
    z = np.zeros(len(uv), f32)
    got = texture_albedo(fake, np.arange(len(uv)), z, z)
    for j in range(len(uv)):
        si = _si(mi, _dirs(rng, 1)[0], uv[j])
        want = np.array(bsdf.eval_diffuse_reflectance(si))
        np.testing.assert_allclose(got[j], want, rtol=1e-6, atol=1e-7)
        if j < 8:
            _compare_diffuse(mi, bsdf, si, got[j], rng, n=8)
    # both cells met: the weight clipped to 1 (bsdf_1 itself) and the weight 0.25
    clipped = np.all(got == np.asarray(R1, f32), axis=1)
    assert 0 < clipped.sum() < len(uv)


@pytest.mark.mitsuba
def test_mesh_attribute_weight_equals_mitsubas(mi, tmp_path, rng):
    # the corpus' construct: a face attribute as the weight of two constant diffuse
    # children on Mitsuba's own ply plugin; the tracer's slot at the hit's barycentrics
    # (computed here in float64 from the hit point) against Mitsuba's
    # eval_diffuse_reflectance (the blend's weighted sum) at the hit
    write_ply(tmp_path / "grid.ply")
    mat = _blend({"type": "mesh_attribute", "name": "face_weight", "scale": 2.5})
    mesh = {"type": "mesh", "file": "grid.ply", "material": mat}
    sc = parse_scene({"camera": CAM, "shapes": [mesh, LIGHT]}, str(tmp_path / "m.yaml"), tmp_path)
    sd = SceneData(sc)
    scene = mi.load_dict(
        {
            "type": "scene",
            "m": {"type": "ply", "filename": str(tmp_path / "grid.ply"), "bsdf": bsdf_dict(sc.shapes[0].material)},
        }
    )
    m = scene.shapes()[0]
    bsdf = m.bsdf()
    faces = np.array(mi.traverse(m)["faces"]).reshape(-1, 3)
    pos = np.array(mi.traverse(m)["vertex_positions"]).reshape(-1, 3).astype(np.float64)
    np.testing.assert_array_equal(faces, sc.shapes[0].faces)
    clipped = 0
    for x in rng.uniform(-0.98, 0.98, (120, 2)):
        si = scene.ray_intersect(mi.Ray3f(mi.Point3f(float(x[0]), float(x[1]), 1.0), mi.Vector3f(0, 0, -1)))
        t = int(si.prim_index)
        q = pos[faces[t]]
        b = np.linalg.lstsq(np.column_stack([q[1] - q[0], q[2] - q[0]]), np.array(si.p) - q[0], rcond=None)[0]
        got = sd.texture_albedo(np.array([t]), np.array([b[0]], f32), np.array([b[1]], f32))[0]
        np.testing.assert_allclose(got, np.array(bsdf.eval_diffuse_reflectance(si)), rtol=1e-6, atol=1e-7)
        clipped += bool(np.allclose(got, R1))
    # face weights 0.05-0.5 times 2.5: some above 1 (clipped to bsdf_1), most inside
    assert 0 < clipped < 120


# -- converged images ---------------------------------------------------------------------
def _png(path: Path, rng) -> None:
    from PIL import Image

    Image.fromarray((rng.uniform(0.1, 0.9, (8, 8, 3)) * 255).astype(np.uint8)).save(path)


def image_scene(name, tmp_path, rng):
    if name in GENERAL:
        weight = {"type": "checkerboard", "color0": 1.2, "color1": 0.3, "uv_scale": 4}
        return _scene(_blend(weight, *GENERAL[name]), tmp_path, str(tmp_path / "g.yaml"))
    if name == "face-weight":
        write_ply(tmp_path / "grid.ply")
        mat = _blend({"type": "mesh_attribute", "name": "face_weight", "scale": 2.0})
        mesh = {
            "type": "mesh",
            "file": "grid.ply",
            "to_world": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 1.5}],
            "material": mat,
        }
        return parse_scene({"camera": CAM, "shapes": [mesh, LIGHT, BOX]}, str(tmp_path / "m.yaml"), tmp_path)
    _png(tmp_path / "tex.png", rng)
    weight = {"type": "checkerboard", "color0": 0.9, "color1": 0.15, "uv_scale": 6}
    return _scene(_blend(weight, c1={"type": "bitmap", "file": "tex.png"}), tmp_path, str(tmp_path / "b.yaml"))


@pytest.mark.slow
@pytest.mark.mitsuba
@pytest.mark.parametrize(
    "name", ["checkerboard-bitmap", "face-weight", "roughplastic-conductor", "diffuse-roughconductor"]
)
def test_blend_images_agree_with_mitsuba(mitsuba_llvm, tmp_path, rng, name):
    # 8 independent batches of 512 spp per renderer, as tests/test_textured.py's
    # scenes (relative standard error of the difference of the means <= 0.25 %); the
    # blends of other children with a checkerboard weight (one cell clipped to 1)
    sc = image_scene(name, tmp_path, rng)
    a = batches(mitsuba_llvm, sc, 512, 8, 0)
    b = batches(get_renderer("embree"), sc, 512, 8, 100)
    rel, ok = agreement(a, b)
    assert np.all(np.abs(rel) < 0.01), f"{name}: channel means differ by {rel}"
    assert ok >= 0.97, f"{name}: only {ok:.3f} of pixels with |z| < 4"


@pytest.mark.slow
@pytest.mark.mitsuba
def test_blend_under_direct_with_sample_counts_agrees_with_mitsuba(mitsuba_llvm, tmp_path):
    # Mitsuba's direct with 2 emitter and 3 BSDF samples weights each light sample
    # mis(n_e p_l, n_b p_b) / n_e: a blend's light samples take the same weights as every
    # other BSDF's (without them the image was 2.00x Mitsuba's); 8 x 512 spp per renderer
    # as the blend images above, so 1 % is >= 4 standard errors
    mat = _blend(
        {"type": "checkerboard", "color0": 0.8, "color1": 0.3, "uv_scale": 4}, *GENERAL["diffuse-roughconductor"]
    )
    sc = parse_scene(
        {
            "camera": CAM,
            "integrator": {"type": "direct", "emitter_samples": 2, "bsdf_samples": 3},
            "shapes": [_plane(mat), LIGHT, BOX],
        },
        str(tmp_path / "d.yaml"),
        tmp_path,
    )
    a = batches(mitsuba_llvm, sc, 512, 8, 0)
    b = batches(get_renderer("embree"), sc, 512, 8, 100)
    rel, ok = agreement(a, b)
    assert np.all(np.abs(rel) < 0.01), f"channel means differ by {rel}"
    assert ok >= 0.97, f"only {ok:.3f} of pixels with |z| < 4"


# -- Mitsuba XML ------------------------------------------------------------------------------
XML = """<scene version="3.0.0">
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="0, 1.5, 3" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="12"/><integer name="height" value="12"/></film>
    </sensor>
    <integrator type="direct"/>
    <texture type="mesh_attribute" id="tex"><string name="name" value="face_weight"/></texture>
    <bsdf type="blendbsdf" id="blend">
        <ref name="weight" id="tex"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0 .5 .5"/></bsdf>
        <bsdf type="diffuse"><rgb name="reflectance" value="1 1 0"/></bsdf>
    </bsdf>
    <shape type="ply">
        <string name="filename" value="grid.ply"/>
        <transform name="to_world"><rotate x="1" angle="-90"/><scale value="1.5"/></transform>
        <ref id="blend"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="0.3"/><translate x="0" y="0.4" z="0.6"/></transform>
        <bsdf type="twosided"><bsdf type="blendbsdf">
            <float name="weight" value="0.3"/>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.9, 0.2, 0.1"/></bsdf>
            <bsdf type="diffuse">
                <texture name="reflectance" type="checkerboard"><rgb name="color0" value="0.1, 0.8, 0.3"/></texture>
            </bsdf>
        </bsdf></bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="90"/><translate x="0.3" y="1.5" z="0.2"/></transform>
        <emitter type="area"><rgb name="radiance" value="8"/></emitter>
    </shape>
</scene>
"""


def _xml(tmp_path, text=XML):
    write_ply(tmp_path / "grid.ply")
    (tmp_path / "t.xml").write_text(text)
    return tmp_path / "t.xml"


def test_xml_blend_converts(tmp_path):
    sc = load_scene(_xml(tmp_path))
    a, b = sc.shapes[0].material, sc.shapes[1].material
    assert a.type == "blendbsdf" and a.weight.type == "mesh_attribute" and a.weight.name == "face_weight"
    # the children in the order given (Mitsuba's bsdf_0, bsdf_1); bare: one-sided
    assert a.bsdf_0.albedo == (0.0, 0.5, 0.5) and a.bsdf_1.albedo == (1.0, 1.0, 0.0) and a.one_sided
    assert b.weight == 0.3 and b.bsdf_0.type == "diffuse" and b.bsdf_1.type == "checkerboard" and not b.one_sided
    assert sc.integrator.type == "direct"


@pytest.mark.mitsuba
def test_xml_blend_children_in_mitsubas_order(tmp_path):
    # Mitsuba's own parse of the file: its blend's bsdf_0 is the first nested <bsdf>
    import mitsuba as mi

    from harness.renderers.mitsuba import load_mitsuba

    load_mitsuba("scalar_rgb")
    params = mi.traverse(mi.load_file(str(_xml(tmp_path))))
    r0 = [k for k in params.keys() if k.endswith("bsdf_0.reflectance.value")]
    r1 = [k for k in params.keys() if k.endswith("bsdf_1.reflectance.value")]
    assert r0 and r1, list(params.keys())
    np.testing.assert_allclose(np.array(params[r0[0]]).ravel(), [0.0, 0.5, 0.5], atol=1e-6)
    np.testing.assert_allclose(np.array(params[r1[0]]).ravel(), [1.0, 1.0, 0.0], atol=1e-6)


@pytest.mark.mitsuba
def test_xml_blend_conversion_traces_the_files_paths(tmp_path):
    # the survey's conversion check (harness.survey.conversion.measure): Mitsuba on the
    # converted scene and on the file itself trace the same paths (bound 1e-4)
    from harness.survey.conversion import measure

    got = measure(_xml(tmp_path))
    assert got["conversion_ok"] and got["conversion_rel_rmse"] < 1e-4, got


# -- bad input ------------------------------------------------------------------------------
REFUSED = '<bsdf type="dielectric"/>\n        <bsdf type="conductor"/>'


def test_unsupported_children_are_one_line(tmp_path):
    mat = _blend(0.5, {"type": "dielectric"}, {"type": "conductor"})
    with pytest.raises(SceneError) as e:
        _scene(mat, name="bad.yaml")
    msg = str(e.value)
    assert "\n" not in msg and "bad.yaml" in msg and "shapes[0].material" in msg, msg
    assert "blendbsdf: children dielectric + conductor are not supported" in msg and "two diffuse children" in msg
    text = XML.replace(
        '<bsdf type="diffuse"><rgb name="reflectance" value="0 .5 .5"/></bsdf>\n'
        '        <bsdf type="diffuse"><rgb name="reflectance" value="1 1 0"/></bsdf>',
        REFUSED,
    )
    assert REFUSED in text
    with pytest.raises(SceneError) as e:
        load_scene(_xml(tmp_path, text))
    msg = str(e.value)
    line = text.splitlines().index('    <bsdf type="blendbsdf" id="blend">') + 1
    assert "\n" not in msg and f"t.xml:{line}" in msg, msg
    assert "blendbsdf: children dielectric + conductor are not supported" in msg and "two diffuse children" in msg


@pytest.mark.parametrize(
    "mat, key, words",
    [
        (_blend(1.5), "material.weight", "[0.0, 1.0]"),
        ({"type": "blendbsdf", "bsdf_0": {"type": "diffuse"}}, "material.bsdf_1", "missing"),
        (_blend(0.5, {"type": "diffuse", "one_sided": True}), "material.bsdf_1.one_sided", "both one-sided"),
        (_blend({"type": "wood"}), "material.weight.type", "checkerboard"),
        (
            _blend(0.5, {"type": "checkerboard"}, {"type": "conductor"}),
            "material",
            "a textured checkerboard child is supported only beside another diffuse one",
        ),
    ],
)
def test_bad_blend_is_one_line_naming_the_key(mat, key, words):
    with pytest.raises(SceneError) as e:
        _scene(mat, name="bad.yaml")
    msg = str(e.value)
    assert "\n" not in msg and "bad.yaml" in msg and key in msg and words in msg, msg


# -- blends of other children (the tracer's blend_eval / blend_sample) ---------------------
ETA, KAPPA = (0.2, 0.9, 1.1), (3.9, 2.4, 2.2)
GENERAL = {
    # the corpus' pair (docs/scenes/bsdf_blendbsdf.xml): a black rough plastic and gold
    "roughplastic-conductor": (
        {"type": "roughplastic", "distribution": "ggx", "alpha": 0.3, "diffuse_reflectance": 0.0},
        {"type": "conductor", "eta": list(ETA), "k": list(KAPPA)},
    ),
    "diffuse-roughconductor": (
        {"type": "diffuse", "albedo": R0},
        {
            "type": "roughconductor",
            "distribution": "beckmann",
            "alpha_u": 0.05,
            "alpha_v": 0.3,
            "eta": list(ETA),
            "k": list(KAPPA),
        },
    ),
    "plastic-roughplastic": (
        {"type": "plastic", "diffuse_reflectance": [0.2, 0.6, 0.3]},
        {"type": "roughplastic", "alpha": 0.2, "diffuse_reflectance": R1, "nonlinear": True},
    ),
}


@pytest.mark.mitsuba
@pytest.mark.parametrize("w", [0.0, 0.35, 1.0])
@pytest.mark.parametrize("pair", list(GENERAL))
def test_general_blend_equals_mitsubas(mi, rng, pair, w):
    # the tracer's mixture against Mitsuba's plugin in the local frame: eval and pdf
    # (weighted sums) and sample (the chosen child, the mixture's density and value,
    # the chosen lobe's delta flag); float32 tolerances of tests/test_materials.py
    sc = _scene(_blend(w, *GENERAL[pair]))
    blend = sc.shapes[0].material
    assert not blend.diffuse_only
    sd = SceneData(sc)
    row = int(sd.mat_param[0, 0])
    bsdf = mi.load_dict(bsdf_dict(blend))
    ctx = mi.BSDFContext()
    n = 96
    wi = _dirs(rng, n)
    wo = _dirs(rng, n)
    ws = np.full(n, w, f32)
    got = K.blend_eval_array(sd.tables, row, ws, wi, wo)
    u = rng.random((n, 3)).astype(f32)
    smp = K.blend_sample_array(sd.tables, row, ws, wi, u)
    deltas = 0
    for j in range(n):
        si = _si(mi, wi[j])
        v = mi.Vector3f(*[float(x) for x in wo[j]])
        np.testing.assert_allclose(got[j, :3], np.array(bsdf.eval(ctx, si, v)), rtol=2e-4, atol=1e-6)
        np.testing.assert_allclose(got[j, 3], bsdf.pdf(ctx, si, v), rtol=2e-4, atol=1e-6)
        bs, wt = bsdf.sample(ctx, si, float(u[j, 0]), mi.Point2f(float(u[j, 1]), float(u[j, 2])))
        ok = bs.pdf > 0 and np.any(np.array(wt) > 0)
        assert bool(smp[j, 0]) == bool(ok), (j, smp[j], bs, wt)
        if ok:
            np.testing.assert_allclose(smp[j, 1:4], np.array(bs.wo), atol=5e-5)
            np.testing.assert_allclose(smp[j, 4:7], np.array(wt), rtol=2e-4, atol=1e-6)
            np.testing.assert_allclose(smp[j, 7], bs.pdf, rtol=2e-4)
            delta = mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)
            assert bool(smp[j, 8]) == bool(delta)
            deltas += bool(delta)
    if pair == "roughplastic-conductor" and w == 0.35:
        assert 0 < deltas < n  # both children chosen
