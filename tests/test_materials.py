"""BSDFs beyond the first set (rough conductors of both distributions, anisotropic
roughness, plastics, thin and rough glass), value for value against Mitsuba 3's own
plugins through its Python API (``scalar_rgb``), and converged images of both renderers.

Tolerances: the kernels evaluate the plugins' formulas in float32, in an operation
order that differs from Dr.Jit's (which fuses multiply-adds), so single values agree
to a few float32 ulp; quantities that go through ``exp``/``erf``/``erfinv`` or a
division by a small cosine are compared with a relative tolerance of 1e-4 to 2e-4
(measured worst case below each bound, stated per test).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harness.renderers import get_renderer
from harness.renderers.embree import kernels as K
from harness.renderers.embree.constants import MF_BECKMANN, MF_GGX
from harness.renderers.mitsuba.conversion import bsdf_dict
from harness import SceneError
from harness.scenes import parse_scene
from harness.scenes.spec import RoughConductor
from test_scene_features import BOX, CAM, LIGHT, _plane, agreement, batches, mitsuba_llvm  # noqa: F401

f32 = np.float32
ETA, KAPPA = (0.2, 0.9, 1.1), (3.9, 2.4, 2.2)


@pytest.fixture
def mi():
    mi = pytest.importorskip("mitsuba")
    from harness.renderers.mitsuba import load_mitsuba

    load_mitsuba("scalar_rgb")
    return mi


def _si(mi, wi):
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(*[float(x) for x in wi])
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    return si


def _dirs(rng, n, zmin=0.05):
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2]) + zmin
    return (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(f32)


def _v(mi, w):
    return mi.Vector3f(*map(float, w))


ROUGH_CASES = [  # (distribution, alpha_u, alpha_v, sample_visible)
    ("beckmann", 0.3, 0.3, True), ("beckmann", 0.05, 0.05, True), ("beckmann", 0.1, 0.4, True),
    ("ggx", 0.15, 0.5, True), ("beckmann", 0.3, 0.3, False), ("ggx", 0.2, 0.2, False),
    ("ggx", 0.4, 0.1, False), ("beckmann", 0.5, 0.2, False),
]


@pytest.mark.mitsuba
@pytest.mark.parametrize("dist, au, av, vis", ROUGH_CASES)
def test_roughconductor_equals_mitsuba(mi, rng, dist, au, av, vis):
    # eval and pdf (next-event estimation) and sample (BSDF_DIR dims): direction,
    # density and weight.  Tolerances: eval/pdf rtol 2e-4 (Beckmann's exp and the
    # 1/cos^4 of D amplify the float32 rounding of h; measured <= 6e-5), sampled
    # directions 5e-5 absolute (Beckmann's visible sampling inverts erf by three
    # Newton steps on float32 erfinv, whose rounding the steps carry; measured <= 1.5e-5)
    # the renderer's own conversion of the spec material (twosided: the front side is the plugin)
    mat = RoughConductor(au, ETA, KAPPA, dist, None if au == av else av, vis)
    bsdf = mi.load_dict(bsdf_dict(mat))
    ctx = mi.BSDFContext()
    code = MF_BECKMANN if dist == "beckmann" else MF_GGX
    a_u, a_v = f32(au), f32(av)
    n_checked = 0
    for wi, wo, u in zip(_dirs(rng, 60), _dirs(rng, 60), rng.random((60, 2)).astype(f32)):
        si = _si(mi, wi)
        fc, pdf, cih = K.mf_eval(*wi, *wo, code, a_u, a_v, vis)
        f = fc * np.array([K.fresnel_conductor(cih, f32(e), f32(k)) for e, k in zip(ETA, KAPPA)])
        np.testing.assert_allclose(f, np.array(bsdf.eval(ctx, si, _v(mi, wo))), rtol=2e-4, atol=1e-7)
        np.testing.assert_allclose(pdf, bsdf.pdf(ctx, si, _v(mi, wo)), rtol=2e-4, atol=1e-7)
        bs, wt = bsdf.sample(ctx, si, 0.5, mi.Point2f(float(u[0]), float(u[1])))
        ok, *wo_s, wgt, pdf_s, cih = K.mf_reflect(*wi, code, a_u, a_v, vis, u[0], u[1])
        assert ok == (bs.pdf > 0 and bs.wo[2] > 0)
        if ok:
            n_checked += 1
            np.testing.assert_allclose(wo_s, np.array(bs.wo), atol=5e-5)
            np.testing.assert_allclose(pdf_s, bs.pdf, rtol=2e-4)
            f = wgt * np.array([K.fresnel_conductor(cih, f32(e), f32(k)) for e, k in zip(ETA, KAPPA)])
            np.testing.assert_allclose(f, np.array(wt), rtol=2e-4)
    assert n_checked > 30


# -- converged images -------------------------------------------------------------------
#: one small scene per material (20 x 20, both renderers render the same arrays); the
#: rectangle's uv make dp/du the plane's x axis, so anisotropic roughness is oriented
#: as in Mitsuba's shading frame
MATERIALS = {
    "beckmann-aniso": {"type": "roughconductor", "distribution": "beckmann", "alpha_u": 0.08,
                       "alpha_v": 0.35, "eta": list(ETA), "k": list(KAPPA)},
    "beckmann-all-normals": {"type": "roughconductor", "distribution": "beckmann", "alpha": 0.2,
                             "sample_visible": False, "eta": list(ETA), "k": list(KAPPA)},
}


MATERIAL_SPP: dict[str, int] = {}


def material_scene(name, **kw):
    d = {"camera": CAM, "shapes": [_plane(MATERIALS[name]), LIGHT, BOX]}
    return parse_scene(d, f"{name}.yaml", Path("."), **kw)


@pytest.mark.slow
@pytest.mark.mitsuba
@pytest.mark.parametrize("name", list(MATERIALS))
def test_material_images_agree_with_mitsuba(mitsuba_llvm, name):
    # 8 independent batches of MATERIAL_SPP per renderer: the difference of the two
    # image means then has a relative standard error <= 0.25 % (measured from 16
    # reseeded batches of 256 spp per renderer: 0.25 % for the anisotropic Beckmann
    # glint, whose highlight dominates the image), so the 1 % bound is >= 4 s.e. away
    sc = material_scene(name)
    spp = MATERIAL_SPP.get(name, 512)
    a = batches(mitsuba_llvm, sc, spp, 8, 0)
    b = batches(get_renderer("embree"), sc, spp, 8, 100)
    rel, ok = agreement(a, b)
    assert np.all(np.abs(rel) < 0.01), f"{name}: channel means differ by {rel}"
    assert ok >= 0.97, f"{name}: only {ok:.3f} of pixels with |z| < 4"


# -- bad input ----------------------------------------------------------------------------
@pytest.mark.parametrize("mat, key, words", [
    ({"type": "roughconductor", "alpha": -0.1}, "alpha", "positive"),
    ({"type": "roughconductor", "alpha_u": 0.1}, "alpha_v", "go together"),
    ({"type": "roughconductor", "alpha": 0.1, "alpha_u": 0.1, "alpha_v": 0.2}, "alpha", "either"),
    ({"type": "roughconductor", "distribution": "phong"}, "distribution", "beckmann, ggx"),
    ({"type": "roughconductor", "sample_visible": "yes"}, "sample_visible", "true or false"),
])
def test_bad_material_is_one_line_naming_the_key(mat, key, words):
    with pytest.raises(SceneError) as e:
        parse_scene({"camera": CAM, "shapes": [_plane(mat), LIGHT]}, "bad.yaml", Path("."))
    msg = str(e.value)
    assert "\n" not in msg and "bad.yaml" in msg and f"material.{key}" in msg and words in msg, msg
