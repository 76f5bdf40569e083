"""Materials, emitters, thin lens and shapes, in both renderers.

Three kinds of checks:

* the tracer's BSDF, emitter and camera functions against Mitsuba 3's own plugins
  (``scalar_rgb``), value by value for the same inputs (float32 tolerances);
* the dimension layout of a thin-lens camera in both renderers (pinned);
* converged-image agreement of the embree tracer and Mitsuba on small scenes per
  feature: channel means within 1 % and >= 97 % of pixels with |z| < 4 (Welch, each
  image's variance of the mean from K independent batches), the bar for converged images.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import samplers
from harness.renderers import get_renderer
from harness.renderers.embree import kernels as K, layout
from harness.renderers.embree.tracer import SceneData, trace_chunk
from harness.scenes import parse_scene

f32 = np.float32
ETA, KAPPA = (0.2, 0.9, 1.1), (3.9, 2.4, 2.2)


@pytest.fixture
def mi():
    # per test: a test rendering with the LLVM renderer switches Mitsuba's global variant
    mi = pytest.importorskip("mitsuba")
    from harness.renderers.mitsuba import load_mitsuba

    load_mitsuba("scalar_rgb")
    return mi


def _plane(mat, scale=2):
    return {
        "type": "rectangle",
        "to_world": [{"scale": scale}, {"rotate": {"axis": [1, 0, 0], "angle": -90}}],
        "material": mat,
    }


LIGHT = {
    "type": "rectangle",
    "material": {"type": "diffuse", "albedo": 0},
    "to_world": [{"scale": 0.5}, {"rotate": {"axis": [1, 0, 0], "angle": 90}}, {"translate": [0.3, 1.5, 0.2]}],
    "emitter": {"radiance": 8},
}
CAM = {"origin": [0, 1.5, 3], "target": [0, 0, 0], "fov": 45, "resolution": 20}
BOX = {
    "type": "cube",
    "to_world": [{"scale": 0.3}, {"translate": [0, 0.3, 0]}],
    "material": {"type": "diffuse", "albedo": [0.8, 0.3, 0.2]},
}

#: a box 0.6 in front of the camera (CAM), 0.2 wide: about 40 % of the image width
NEAR_BOX = {
    "type": "cube",
    "to_world": [{"scale": 0.1}, {"translate": [0, 1.232, 2.463]}],
    "material": {"type": "diffuse", "albedo": [0.1, 0.9, 0.1]},
}

#: one small scene per feature (both renderers render the same arrays)
FEATURES = {
    "conductor": {"camera": CAM, "shapes": [_plane({"type": "conductor", "eta": ETA, "k": KAPPA}), LIGHT, BOX]},
    "roughconductor": {
        "camera": CAM,
        "shapes": [_plane({"type": "roughconductor", "alpha": 0.3, "eta": ETA, "k": KAPPA}), LIGHT, BOX],
    },
    "dielectric": {
        "camera": CAM,
        "integrator": {"max_depth": 10},
        "shapes": [
            _plane({"type": "diffuse", "albedo": 0.7}),
            LIGHT,
            {
                "type": "sphere",
                "to_world": [{"scale": 0.5}, {"translate": [0, 0.6, 0]}],
                "material": {"type": "dielectric", "int_ior": 1.5, "ext_ior": 1.0},
            },
        ],
    },
    "point": {
        "camera": CAM,
        "emitters": [{"type": "point", "position": [0.5, 1.0, 0.5], "intensity": [3, 2, 1]}],
        "shapes": [
            _plane({"type": "roughconductor", "alpha": 0.2}),
            {
                "type": "disk",
                "to_world": [
                    {"scale": 0.4},
                    {"rotate": {"axis": [1, 0, 0], "angle": -90}},
                    {"translate": [-0.5, 0.3, 0]},
                ],
                "material": {"type": "diffuse", "albedo": 0.6},
            },
        ],
    },
    "constant": {
        "camera": CAM,
        "integrator": {"max_depth": 5},
        "emitters": [{"type": "constant", "radiance": [0.8, 1.0, 1.2]}],
        "shapes": [
            _plane({"type": "diffuse", "albedo": 0.5}),
            {**BOX, "material": {"type": "roughconductor", "alpha": 0.1}},
        ],
    },
    # with a box inside the near-clip plane (depth 0.46-0.74 of 1.0): neither renderer sees it
    "thinlens": {
        "camera": {**CAM, "type": "thinlens", "aperture_radius": 0.1, "focus_distance": 2.5, "near_clip": 1.0},
        "shapes": [_plane({"type": "checkerboard", "uv_scale": 8}), LIGHT, NEAR_BOX],
    },
}


def feature_scene(name, tmp_path=Path("."), **kw):
    return parse_scene(FEATURES[name], f"{name}.yaml", tmp_path, **kw)


# -- value-by-value against Mitsuba's plugins -------------------------------------------
def _si(mi, wi):
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(*[float(x) for x in wi])
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    return si


def _dirs(rng, n):
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.05
    return (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(f32)


@pytest.mark.mitsuba
def test_conductor_fresnel_and_ggx_equal_mitsuba(mi, rng):
    # Same formulas in float32: values agree to float32 rounding (rtol 1e-5 allows
    # a few ulp of the different operation order in Dr.Jit's fused multiply-adds)
    from harness.renderers.mitsuba import conversion as mconv
    from harness.scenes import Conductor, RoughConductor

    smooth = mi.load_dict(mconv.bsdf_dict(Conductor(ETA, KAPPA)))
    rough = mi.load_dict(mconv.bsdf_dict(RoughConductor(0.3, ETA, KAPPA)))
    ctx = mi.BSDFContext()
    for wi, wo, u in zip(_dirs(rng, 40), _dirs(rng, 40), rng.random((40, 2)).astype(f32)):
        si = _si(mi, wi)
        _, w = smooth.sample(ctx, si, 0.5, mi.Point2f(0.5, 0.5))
        ours = [K.fresnel_conductor(wi[2], f32(e), f32(k)) for e, k in zip(ETA, KAPPA)]
        np.testing.assert_allclose(ours, np.array(w), rtol=1e-5)
        # GGX eval / pdf (NEE) and visible-normal sampling (BSDF_DIR dims)
        fc, pdf, cih = K.ggx_eval(*wi, *wo, f32(0.3))
        f = fc * np.array([K.fresnel_conductor(cih, f32(e), f32(k)) for e, k in zip(ETA, KAPPA)])
        np.testing.assert_allclose(f, np.array(rough.eval(ctx, si, mi.Vector3f(*map(float, wo)))), rtol=1e-4, atol=1e-7)
        np.testing.assert_allclose(pdf, rough.pdf(ctx, si, mi.Vector3f(*map(float, wo))), rtol=1e-4)
        bs, wt = rough.sample(ctx, si, 0.5, mi.Point2f(float(u[0]), float(u[1])))
        m = np.array(K.ggx_sample_visible(*wi, f32(0.3), u[0], u[1]))
        wo_s = 2 * (wi @ m) * m - wi
        if bs.pdf > 0:
            np.testing.assert_allclose(wo_s, np.array(bs.wo), atol=2e-5)


@pytest.mark.mitsuba
def test_dielectric_lobes_equal_mitsuba(mi, rng):
    # reflect / refract choice on the lobe sample, directions and weights (radiance
    # compression eta_ti^2 on transmission) as Mitsuba's dielectric samples them
    bsdf = mi.load_dict({"type": "dielectric", "int_ior": 1.5, "ext_ior": 1.0})
    ctx = mi.BSDFContext()
    for wi, u in zip(_dirs(rng, 30), rng.random(30).astype(f32)):
        for side in (1, -1):
            w_in = wi * np.array([1, 1, side], f32)
            bs, wt = bsdf.sample(ctx, _si(mi, w_in), float(u), mi.Point2f(0.5, 0.5))
            r, cos_t, eta_it, eta_ti = K.fresnel_dielectric(w_in[2], f32(1.5))
            if u <= r:
                wo, weight, eta = np.array([-w_in[0], -w_in[1], w_in[2]]), 1.0, 1.0
            else:
                wo, weight, eta = np.array([-eta_ti * w_in[0], -eta_ti * w_in[1], cos_t]), eta_ti**2, eta_it
            np.testing.assert_allclose(wo, np.array(bs.wo), atol=2e-6)
            np.testing.assert_allclose(weight, np.array(wt)[0], rtol=2e-6)
            assert bs.eta == pytest.approx(eta, rel=1e-6)


@pytest.mark.mitsuba
def test_thinlens_rays_equal_mitsuba(mi, rng):
    # kernels.init_paths' thin-lens rays = Mitsuba's thinlens.sample_ray for the same
    # film and aperture samples (Mitsuba also moves the origin to its near clip plane,
    # 1e-2 along the ray: compare the lines, i.e. directions and origin + t d)
    from harness.renderers.embree.state import allocate
    from harness.renderers.embree.tracer import camera_constants
    from harness.renderers.mitsuba import conversion as mconv

    sc = feature_scene("thinlens", resolution=(12, 8))
    cam = sc.camera
    sensor = mi.load_dict(mconv.sensor_dict(mi, cam))
    n = 64
    pixel = rng.integers(0, 96, n).astype(np.uint32)
    u = rng.random((n, 4)).astype(f32)
    ps, _ = allocate(n)
    ps.pixel[:] = pixel
    K.init_paths(
        n, u, cam.width, camera_constants(cam), f32(cam.origin), f32([cam.aperture_radius, cam.focus_distance]), ps
    )
    for i in range(n):
        fx = (pixel[i] % 12 + u[i, 0]) / 12
        fy = (pixel[i] // 12 + u[i, 1]) / 8
        ray, _ = sensor.sample_ray(
            0.0, 0.5, mi.Point2f(float(fx), float(fy)), mi.Point2f(float(u[i, 2]), float(u[i, 3]))
        )
        d = np.array(ray.d)
        np.testing.assert_allclose(ps.D[i], d, atol=2e-6)
        o = np.array(ray.o)
        t = (o - ps.O[i]) @ d
        np.testing.assert_allclose(ps.O[i] + t * d, o, atol=2e-6)


def test_near_clip_starts_camera_rays_on_the_clip_plane():
    # camera rays whose first hit (the near box) lies before the plane z = near_clip
    # start again on that plane and see the floor behind it, as Mitsuba's sensors
    # start every ray there; with the default near_clip (1e-2) the box is seen
    from harness.renderers.embree.state import allocate
    from harness.renderers.embree.tracer import RayStats, camera_constants

    for near, box_seen in ((1.0, False), (None, True)):
        d = {
            **FEATURES["thinlens"],
            "camera": {k: v for k, v in FEATURES["thinlens"]["camera"].items() if k != "near_clip" or near},
        }
        sc = parse_scene(d, "near.yaml", Path("."), resolution=(20, 20))
        cam, sd = sc.camera, SceneData(sc)
        assert sd.reaches_near_clip(cam) is not box_seen
        n = 64
        ps, _ = allocate(n)
        ps.pixel[:] = 10 * 20 + 10  # the image centre: the box covers it
        u = np.full((n, 4), 0.5, f32)
        u[:, 2:] = np.random.default_rng(1).random((n, 2))
        K.init_paths(
            n, u, cam.width, camera_constants(cam), f32(cam.origin), f32([cam.aperture_radius, cam.focus_distance]), ps
        )
        o0 = ps.O.copy()
        prim = sd.intersect(ps.O, ps.D, RayStats())
        if sd.reaches_near_clip(cam):
            prim = sd.clip_camera_rays(cam, ps, prim, RayStats())
        shape = sd.shape_of[prim]
        assert np.all(shape == 2) == box_seen and (box_seen or np.all(shape == 0))
        if not box_seen:  # origins moved onto the plane: camera-space depth 1.0
            depth = (ps.O - f32(cam.origin)) @ cam.frame()[:, 2]
            np.testing.assert_allclose(depth, 1.0, rtol=1e-5)
            assert not np.allclose(ps.O, o0)


# -- the dimension layout with a thin lens ------------------------------------------------
class _Recording:
    def __init__(self, inner):
        self.inner, self.dims = inner, []

    def sample_dims(self, pixel, index, dims):
        self.dims += list(dims)
        return self.inner.sample_dims(pixel, index, dims)


def test_thinlens_dimension_layout_pinned():
    # pixel 0-1, lens 2-3, then the bounce blocks from 4 (Mitsuba's render_sample
    # draws the aperture sample right after the film position)
    assert layout.camera_dims(True) == [0, 1, 2, 3] and layout.bounce_base(True) == 4
    assert layout.bounce_dim(1, layout.BSDF_DIR, lens=True) == 4 + 6 + 3
    assert layout.dims_used(3, lens=True) == 16
    sc = feature_scene("thinlens", max_depth=3, rr_depth=1)
    rec = _Recording(samplers.create("random", seed=0, spp=1))
    k = np.arange(400)
    trace_chunk(SceneData(sc), sc.camera, sc.integrator, rec, k.astype(np.uint32), np.zeros(400, np.uint32))
    assert rec.dims[:4] == [0, 1, 2, 3] and rec.dims[4:10] == list(range(4, 10))


@pytest.mark.mitsuba
def test_mitsuba_thinlens_draws_the_lens_after_the_pixel(mitsuba_llvm, mitsuba_sampler_calls):
    # Mitsuba (llvm variant, the renderer's): 2D film position, 2D aperture, then the
    # path integrator's per-bounce body (2, 1, 2, 1) -- the embree layout above
    log = mitsuba_sampler_calls(mitsuba_llvm, feature_scene("thinlens", resolution=4))
    body = [2, 1, 2, 1]
    assert log[:2] == [2, 2]
    assert log[2:] == body * ((len(log) - 2) // len(body)) and len(log) > 2
    assert layout.bounce_base(True) == 2 + 2 and layout.BOUNCE_STRIDE == sum(body)


# -- converged images ---------------------------------------------------------------------
def agreement(a, b, rel_floor=1e-5):
    """(relative channel-mean differences (3,), share of pixels with all |z| < 4).

    ``a``, ``b``: (K, H, W, 3) independent batches of the two renderers.  Pixels
    whose value has no variance (an emitter or the environment seen directly, the same
    number in every batch) get a variance floor of ``(rel_floor * value)^2``: the two
    renderers' float32 arithmetic differs by ~1e-6 relative there.
    """
    k = len(a)
    ma, mb = a.mean(0), b.mean(0)
    var = a.var(0, ddof=1) / k + b.var(0, ddof=1) / len(b)
    var = var + (rel_floor * np.maximum(np.abs(ma), np.abs(mb))) ** 2 + 1e-30
    z = (ma - mb) / np.sqrt(var)
    ok = (np.abs(z) < 4).all(axis=2).mean()
    rel = a.mean((0, 1, 2)) / b.mean((0, 1, 2)) - 1
    return rel, float(ok)


def batches(renderer, sc, spp, k, seed0):
    return np.stack([renderer.render(sc, "random", {}, spp, seed0 + i).pixels for i in range(k)])


@pytest.fixture(scope="module")
def mitsuba_llvm():
    from harness import RendererError

    try:
        r = get_renderer("mitsuba")
        r.version()
    except RendererError as e:
        pytest.skip(str(e))
    return r


#: spp per batch (8 batches).  The image mean's relative standard error per renderer,
#: measured on the embree batches at these counts, is 0.04-0.15 % (0.18 % for the
#: glass caustic at 512 spp), so the difference of the two means has s.e. <= 0.26 %
#: and the 1 % bound is >= 3.8 standard errors away.
FEATURE_SPP = {"dielectric": 512}


@pytest.mark.slow
@pytest.mark.mitsuba
@pytest.mark.parametrize("name", list(FEATURES))
def test_feature_images_agree_with_mitsuba(mitsuba_llvm, name):
    sc = feature_scene(name)
    spp = FEATURE_SPP.get(name, 128)
    a = batches(mitsuba_llvm, sc, spp, 8, 0)
    b = batches(get_renderer("embree"), sc, spp, 8, 100)
    rel, ok = agreement(a, b)
    assert np.all(np.abs(rel) < 0.01), f"{name}: channel means differ by {rel}"
    assert ok >= 0.97, f"{name}: only {ok:.3f} of pixels with |z| < 4"


# -- textures and environment maps ---------------------------------------------------------
def _assets(tmp_path, rng):
    from PIL import Image as PILImage

    from harness.images import write_exr

    PILImage.fromarray((rng.random((6, 10, 3)) * 255).astype(np.uint8)).save(tmp_path / "tex.png")
    env = rng.random((8, 16, 3)).astype(f32) * 2
    env[2, 5] = 40.0  # a small bright "sun"
    write_exr(tmp_path / "sky.exr", env)
    return tmp_path


@pytest.mark.mitsuba
def test_bitmap_lookup_equals_mitsuba(mi, rng, tmp_path):
    # Mitsuba reads the PNG itself (sRGB-decoded, bilinear, repeat, row 0 at v = 0);
    # ours decodes it in the loader: same values to float32 rounding
    from harness.scenes import Bitmap
    from harness.scenes.loader import _Ctx, load_texture

    _assets(tmp_path, rng)
    ours = Bitmap("tex.png", load_texture(_Ctx("t"), tmp_path / "tex.png", "file"), (2.0, 3.0))
    tex = mi.load_dict(
        {
            "type": "bitmap",
            "filename": str(tmp_path / "tex.png"),
            "to_uv": mi.ScalarTransform4f().scale([2.0, 3.0, 1.0]),
        }
    )
    uv = rng.random((300, 2)).astype(f32)
    si = mi.SurfaceInteraction3f()
    theirs = []
    for u, v in uv:
        si.uv = mi.Point2f(float(u), float(v))
        theirs.append(np.array(tex.eval(si)))
    np.testing.assert_allclose(ours.eval(uv), np.array(theirs), rtol=2e-5, atol=2e-6)


@pytest.mark.mitsuba
def test_envmap_lookup_equals_mitsuba_and_kernel(mi, rng, tmp_path):
    # spec.EnvironmentMap.eval (numpy oracle) = Mitsuba's envmap.eval from the same EXR
    # under a rotation, and the kernel's env_radiance = the oracle
    from harness.scenes import EnvironmentMap
    from harness.scenes.loader import _Ctx, _rotation, load_texture

    _assets(tmp_path, rng)
    rot = _rotation([0.3, 1, 0.2], 40)
    env = EnvironmentMap("sky.exr", load_texture(_Ctx("t"), tmp_path / "sky.exr", "file"), rot[:3, :3], 1.5)
    em = mi.load_dict(
        {"type": "envmap", "filename": str(tmp_path / "sky.exr"), "scale": 1.5, "to_world": mi.ScalarTransform4f(rot)}
    )
    d = rng.normal(size=(300, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    si = mi.SurfaceInteraction3f()
    theirs = []
    for x in d:
        si.wi = mi.Vector3f(*(-x))
        theirs.append(np.array(em.eval(si)))
    want = env.eval(d)
    np.testing.assert_allclose(want, np.array(theirs), rtol=1e-4, atol=1e-5)
    sc = _env_scene(
        tmp_path,
        env_spec={
            "type": "envmap",
            "file": "sky.exr",
            "scale": 1.5,
            "to_world": [{"rotate": {"axis": [0.3, 1, 0.2], "angle": 40}}],
        },
    )
    env = K.env_tables(SceneData(sc).tables)
    got = np.array([K.env_radiance(*x.astype(f32), env) for x in d])
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5)


def _env_scene(tmp_path, env_spec, material=None, **kw):
    d = {
        "camera": CAM,
        "integrator": {"max_depth": 4},
        "emitters": [env_spec],
        "shapes": [
            _plane(material or {"type": "diffuse", "albedo": 0.6}),
            {**BOX, "material": {"type": "roughconductor", "alpha": 0.15}},
        ],
    }
    return parse_scene(d, "env.yaml", tmp_path, **kw)


def test_envmap_sampling_density_is_normalized_and_consistent(rng, tmp_path):
    # env_sample's density equals env_pdf at the sampled direction, and integrates to
    # 1 over the sphere (Monte Carlo with uniform directions: 4 pi E[pdf] = 1 within 4
    # standard errors of the 40k-sample mean)
    _assets(tmp_path, rng)
    sc = _env_scene(
        tmp_path, {"type": "envmap", "file": "sky.exr", "to_world": [{"rotate": {"axis": [1, 0, 0], "angle": 30}}]}
    )
    env = K.env_tables(SceneData(sc).tables)
    u = rng.random((2000, 2)).astype(f32)
    for u1, u2 in u:
        dx, dy, dz, pdf = K.env_sample(u1, u2, env)
        assert abs(np.sqrt(dx * dx + dy * dy + dz * dz) - 1) < 1e-5
        assert pdf == pytest.approx(K.env_pdf(dx, dy, dz, env), rel=2e-3)
    d = rng.normal(size=(40000, 3)).astype(f32)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p = 4 * np.pi * np.array([K.env_pdf(*x, env) for x in d])
    assert abs(p.mean() - 1) < 4 * p.std() / np.sqrt(len(p)) < 0.05


@pytest.mark.slow
@pytest.mark.mitsuba
@pytest.mark.parametrize("which", ["bitmap", "envmap"])
def test_texture_and_envmap_images_agree_with_mitsuba(mitsuba_llvm, rng, tmp_path, which):
    _assets(tmp_path, rng)
    if which == "bitmap":
        sc = parse_scene(
            {"camera": CAM, "shapes": [_plane({"type": "bitmap", "file": "tex.png", "uv_scale": 2}), LIGHT, BOX]},
            "bitmap.yaml",
            tmp_path,
        )
    else:
        sc = _env_scene(
            tmp_path, {"type": "envmap", "file": "sky.exr", "to_world": [{"rotate": {"axis": [0, 1, 0], "angle": 70}}]}
        )
    a = batches(mitsuba_llvm, sc, 128, 8, 0)
    b = batches(get_renderer("embree"), sc, 128, 8, 100)
    rel, ok = agreement(a, b)
    assert np.all(np.abs(rel) < 0.01), f"{which}: channel means differ by {rel}"
    assert ok >= 0.97, f"{which}: only {ok:.3f} of pixels with |z| < 4"
