"""Mitsuba 3 renderer adapter, native samplers and the shared-sampler bridge.

Statistical image comparisons follow Mitsuba's ``src/python/python/testing.py``:
a per-pixel two-sample test of the means with a Šidák-corrected significance level
over all pixel channels.  We estimate each pixel's variance from K independent
batches (different seeds), so the per-pixel statistic is Welch's t (the Z-test with
an estimated variance; t tails are heavier than normal at small K, and using normal
tails would inflate false alarms at the Šidák level of ~3e-6).  Seeds are fixed, so
every run computes the same p-values.
"""

import json

import numpy as np
import pytest
import scipy.stats

import samplers
from harness import RendererError
from harness.llvm import ensure_llvm
from harness.renderers import get_renderer
from harness.renderers.mitsuba import (
    bridge as mbridge,
    conversion as mconv,
    loading as mload,
    native as mnative,
    renderer as mrend,
)
from harness.scenes import Camera, Checkerboard, Diffuse, Integrator, Scene, Shape, builtin_names, load_scene

try:
    # ``import drjit`` (hence ``import mitsuba``) loads libLLVM at import time, so the
    # variable must be set before any test of the test session imports them; doing it at
    # collection (none of the imports above loads drjit) also covers tests elsewhere
    # that call pytest.importorskip("mitsuba").
    ensure_llvm()
except RendererError:  # no usable LLVM: the renderer fixture skips with the reason
    pass

pytestmark = pytest.mark.mitsuba

ALPHA = 0.01  # family-wise false-alarm rate of each image comparison


@pytest.fixture(scope="module")
def renderer():
    try:
        r = get_renderer("mitsuba")
        r.version()
    except RendererError as e:  # no LLVM library on this machine
        pytest.skip(str(e))
    return r


@pytest.fixture(scope="module")
def mi(renderer):
    return mload.load_mitsuba(renderer.variant)


def batches(renderer, scene, sampler, spp, k, params=None, seed0=0):
    """K independent renders (seeds seed0 .. seed0+k-1), stacked (K, H, W, 3)."""
    return np.stack([renderer.render(scene, sampler, params or {}, spp, seed0 + i).pixels for i in range(k)])


def pixel_test(a, b, alpha=ALPHA):
    """Smallest per-pixel Welch p-value and the Šidák-corrected level.

    Pixel channels with zero variance in both sets carry no information (p is NaN)
    and are left out of the count; they are checked for equality by the caller.
    """
    _, p = scipy.stats.ttest_ind(a, b, axis=0, equal_var=False)
    p = p[np.isfinite(p)]
    return float(p.min()), 1.0 - (1.0 - alpha) ** (1.0 / p.size)


def quad(name, corners, material, emitter=None):
    v = np.asarray(corners, np.float32)
    return Shape(
        name,
        v,
        np.array([[0, 1, 2], [0, 2, 3]], np.int32),
        np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32),
        material,
        None if emitter is None else np.asarray(emitter, np.float32),
    )


def furnace(albedo, max_depth, inward=True, res=16):
    """A closed cube [-1, 1]^3 whose six faces all emit radiance 1 and reflect ``albedo``;
    the camera sits at the centre.  ``inward``: faces wound so normals point inside."""
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, w = [a for a in range(3) if a != axis]
            c = []
            for du, dw in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = [0.0, 0.0, 0.0]
                p[axis], p[u], p[w] = sign, du, dw
                c.append(p)
            n = np.cross(np.subtract(c[1], c[0]), np.subtract(c[2], c[0]))
            points_in = n[axis] * sign < 0
            if points_in != inward:
                c = c[::-1]
            faces.append(quad(f"f{axis}{int(sign)}", c, Diffuse((albedo,) * 3), (1.0, 1.0, 1.0)))
    cam = Camera((0.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0), 90.0, "x", res, res)
    return Scene("furnace", "test", cam, faces, Integrator(max_depth, 1000))


# ---------------------------------------------------------------------------
# Variants, sampler names, errors
# ---------------------------------------------------------------------------


def test_supports_and_allowed(renderer):
    for name in samplers.names():
        assert renderer.supports_sampler(name)
    for name in mnative.native_sampler_names():
        assert renderer.supports_sampler(name)
    assert not renderer.supports_sampler("mitsuba:nosuch")
    assert not renderer.supports_sampler("nosuch")
    assert set(mnative.native_sampler_names()) == {
        "mitsuba:independent",
        "mitsuba:stratified",
        "mitsuba:multijitter",
        "mitsuba:orthogonal",
        "mitsuba:ldsampler",
    }


def test_version_names_variant(renderer, mi):
    import drjit

    v = renderer.version()
    assert mi.__version__ in v and drjit.__version__ in v and "llvm_ad_rgb" in v


def test_scalar_variant_refuses_shared_samplers():
    r = mrend.MitsubaRenderer(variant="scalar_rgb")
    assert not r.supports_sampler("random")
    assert r.supports_sampler("mitsuba:independent")
    with pytest.raises(RendererError, match="once per sample") as e:
        r.render(furnace(0.5, 1), "random", {}, 4, 0)
    assert "\n" not in str(e.value)


def test_non_rgb_and_missing_variants_refused():
    with pytest.raises(RendererError, match="not an RGB variant"):
        mload.load_mitsuba("llvm_ad_spectral")


def test_cuda_variant_needs_a_gpu():
    import drjit as dr

    if dr.has_backend(dr.JitBackend.CUDA):
        pytest.skip("not applicable here: a CUDA device is present")
    with pytest.raises(RendererError, match="GPU"):
        mload.load_mitsuba("cuda_ad_rgb")


@pytest.mark.parametrize(
    "name, spp, rule",
    [
        ("mitsuba:orthogonal", 16, "prime"),  # Mitsuba would round 16 up to 25
        ("mitsuba:stratified", 20, "square"),  # ... 20 up to 25
        ("mitsuba:ldsampler", 32, "power of 4"),
    ],
)
def test_native_sample_count_rules(renderer, name, spp, rule):
    with pytest.raises(RendererError, match=rule):
        renderer.render(furnace(0.5, 1, res=4), name, {}, spp, 0)


def test_native_spp_rules_match_mitsuba(mi):
    # The pure-Python rule (used by config validation without importing Mitsuba)
    # against the plugins themselves.
    with mload._quiet_log(mi):
        for plugin in mnative.NATIVE_SAMPLERS:
            for n in range(1, 301):
                kept = mi.load_dict({"type": plugin, "sample_count": n}).sample_count() == n
                assert mnative.native_spp_ok(plugin, n) == kept, (plugin, n)


def test_unknown_names_and_params(renderer):
    sc = furnace(0.5, 1, res=4)
    with pytest.raises(RendererError, match="mitsuba:independent"):
        renderer.render(sc, "mitsuba:nosuch", {}, 4, 0)
    with pytest.raises(RendererError, match="jitter"):
        renderer.render(sc, "mitsuba:stratified", {"bogus": 1}, 4, 0)
    with pytest.raises(RendererError, match="allowed"):
        renderer.render(sc, "nosuch", {}, 4, 0)
    with pytest.raises(samplers.SamplerError):
        renderer.render(sc, "random", {"bogus": 1}, 4, 0)


# ---------------------------------------------------------------------------
# Scene conversion
# ---------------------------------------------------------------------------


def test_conversion_geometry_film_integrator(renderer, mi):
    scene = load_scene("cornell-box", resolution=(24, 16))
    ms = renderer.mitsuba_scene(scene)
    shapes = {s.id(): s for s in ms.shapes()}
    assert len(shapes) == len(scene.shapes)
    params = mi.traverse(ms)
    for i, shape in enumerate(scene.shapes):
        key = f"shape_{i:03d}_{shape.name}"
        # Exactly the scene's arrays: geometry is identical to the embree tracer's.
        pos = np.array(params[f"{key}.vertex_positions"]).reshape(-1, 3)
        np.testing.assert_array_equal(pos, shape.vertices)
        np.testing.assert_array_equal(np.array(params[f"{key}.faces"]).reshape(-1, 3), shape.faces)
        assert not shapes[key].has_vertex_normals()
        assert shapes[key].is_emitter() == (shape.emitter is not None)
    sensor = mi.load_dict(mconv.sensor_dict(mi, scene.camera))
    film = sensor.film()
    assert film.rfilter().is_box_filter()
    assert tuple(film.size()) == (24, 16)
    integ = mi.load_dict(mconv.integrator_dict(scene.integrator))
    text = str(integ)
    assert f"max_depth = {scene.integrator.max_depth}" in text
    assert f"rr_depth = {scene.integrator.rr_depth}" in text


def test_checkerboard_texture_matches_spec(renderer, mi):
    # Mitsuba's texture evaluated through the converted BSDF equals the spec's
    # numpy definition (color order and to_uv scale) at random texture coordinates.
    mat = Checkerboard((0.8, 0.7, 0.6), (0.1, 0.2, 0.3), (3.0, 5.0))
    bsdf = mi.load_dict(mconv.bsdf_dict(mat))
    uv = np.random.default_rng(3).random((2000, 2)).astype(np.float32)
    si = mi.SurfaceInteraction3f()
    si.uv = mi.Point2f(uv[:, 0], uv[:, 1])
    si.wi = mi.Vector3f(0, 0, 1)
    got = np.array(bsdf.eval_diffuse_reflectance(si)).T
    np.testing.assert_allclose(got, mat.eval(uv), rtol=1e-6)


@pytest.mark.parametrize("max_depth", [1, 2, 4])
def test_furnace_closed_form(renderer, max_depth):
    # All faces emit 1 and reflect a = 0.5 toward a camera inside: radiance is
    # sum_{k < max_depth} a^k (Mitsuba's max_depth counts path segments).  Tolerance:
    # at 1024 spp over 256 pixels the image mean's relative standard deviation
    # across seeds is 0.02 % (measured over 8 seeds), so 0.5 % is > 20 sigma while a
    # missing or extra bounce (>= 6 %) fails.
    a = 0.5
    expected = (1 - a**max_depth) / (1 - a)
    img = renderer.render(furnace(a, max_depth), "random", {}, 1024, 1).pixels
    if max_depth == 1:
        np.testing.assert_allclose(img, 1.0, rtol=1e-6)  # emitters only: no noise
    else:
        assert abs(img.mean() / expected - 1) < 0.005


def test_emitters_are_one_sided(renderer):
    # The same cube wound outward: every emitter faces away from the camera and
    # nothing inside emits, so the image is exactly black.
    img = renderer.render(furnace(0.5, 4, inward=False), "random", {}, 16, 1).pixels
    assert img.max() == 0.0


def test_agrees_with_mitsubas_own_cornell_box(renderer, mi):
    # Peer: Mitsuba's built-in cornell_box() dict (rectangle/cube plugins, its own
    # transforms), with the box filter.  Our built-in cornell-box is converted from
    # the same numbers into raw triangle meshes.
    d = mi.cornell_box()
    d["sensor"]["film"].update(width=32, height=32, rfilter={"type": "box"})
    peer = mi.load_dict(d)
    a = np.stack([np.array(mi.render(peer, spp=64, seed=1000 + k)) for k in range(32)])
    b = batches(renderer, load_scene("cornell-box", resolution=32), "mitsuba:independent", 64, 32)
    pmin, level = pixel_test(a, b)
    assert pmin > level
    # Image means: 32*64 spp per pixel on 1024 pixels; the relative standard error
    # of each mean is ~0.2 % (measured at a similar sample budget), so 1 % is ~3.5
    # standard errors of the difference.
    np.testing.assert_allclose(a.mean(axis=(0, 1, 2)), b.mean(axis=(0, 1, 2)), rtol=0.01)


# ---------------------------------------------------------------------------
# The bridge
# ---------------------------------------------------------------------------


def _size_params(name):
    # Samplers that take the image size (zsobol) get the 8 x 8 image of the test.
    names = samplers.get_class(name).param_names
    return {k: 8 for k in ("width", "height") if k in names}


def _bridge_cases():
    # ``points`` needs a file: its bridge run is in tests/test_samplers_plugins.py (the mixed
    # run) and its numpy = Dr.Jit bits in the contract (TestPoints)
    cases = [(n, _size_params(n)) for n in samplers.names(with_data=False)]
    if "halton" in samplers.names():
        cases += [("halton", {"randomization": r}) for r in ("none", "rotation", "permute", "owen")]
    return cases


@pytest.mark.parametrize("name, params", _bridge_cases(), ids=lambda x: json.dumps(x) if isinstance(x, dict) else x)
def test_bridge_values_equal_numpy(renderer, mi, name, params):
    # 64 pixels x 64 samples = 4096 lanes, 12 dimensions through next_1d/next_2d:
    # the Dr.Jit evaluation must be bit-identical to the numpy one.
    mbridge.bridge_class(mi)
    npix, spp, seed = 64, 64, 12345
    smp = mi.load_dict(
        {
            "type": mbridge.BRIDGE_PLUGIN,
            "shared": name,
            "params": json.dumps(params),
            "seed": seed,
            "sample_count": spp,
            "pixel_count": npix,
        }
    )
    smp.seed(0, npix * spp)
    ref = samplers.create(name, seed=seed, spp=spp, **params)
    lane = np.arange(npix * spp, dtype=np.uint32)
    pixel, index = lane // spp, lane % spp
    dim = 0
    for step in range(8):
        if step % 2:
            u = np.array(smp.next_2d()).T
            want = ref.sample_2d(pixel, index, dim)
            dim += 2
        else:
            u = np.array(smp.next_1d())
            want = ref.sample(pixel, index, dim)
            dim += 1
        np.testing.assert_array_equal(u, want)


def test_bridge_offset_advance_and_clone(renderer, mi):
    # A second pass (advance) and an explicit sample_offset both continue the index.
    mbridge.bridge_class(mi)
    npix, spp = 16, 8
    ref = samplers.create("random", seed=3, spp=2 * spp)
    lane = np.arange(npix * spp, dtype=np.uint32)
    want = ref.sample(lane // spp, lane % spp + spp, 0)
    s = mi.load_dict(
        {
            "type": mbridge.BRIDGE_PLUGIN,
            "shared": "random",
            "seed": 3,
            "sample_count": spp,
            "pixel_count": npix,
            "total_spp": 2 * spp,
        }
    )
    s.seed(0, npix * spp)
    s.advance()
    np.testing.assert_array_equal(np.array(s.next_1d()), want)
    t = mi.load_dict(
        {
            "type": mbridge.BRIDGE_PLUGIN,
            "shared": "random",
            "seed": 3,
            "sample_count": spp,
            "pixel_count": npix,
            "sample_offset": spp,
            "total_spp": 2 * spp,
        }
    )
    t.seed(0, npix * spp)
    c = t.clone()
    assert c.sample_count() == spp
    np.testing.assert_array_equal(np.array(t.next_1d()), want)
    np.testing.assert_array_equal(np.array(c.next_1d()), want)  # clone copied the state
    np.testing.assert_array_equal(np.array(c.next_1d()), ref.sample(lane // spp, lane % spp + spp, 1))


def test_new_seed_reuses_compiled_kernels(renderer):
    # Seeds are opaque Dr.Jit values: a second seed must hit the kernel cache for
    # every shared sampler (a literal seed would compile a new kernel per seed).
    import drjit as dr

    sc = load_scene("soft-shadow", resolution=8)
    for name in samplers.names(with_data=False):
        renderer.render(sc, name, {}, 4, 1)
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        try:
            dr.kernel_history()  # clear
            renderer.render(sc, name, {}, 4, 2)
            hist = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
        finally:
            dr.set_flag(dr.JitFlag.KernelHistory, False)
        assert hist, name
        assert all(k.get("cache_hit") for k in hist), (name, hist)


def test_image_size_params_injected(renderer):
    sc = load_scene("soft-shadow", resolution=(8, 4))
    img = renderer.render(sc, "zsobol", {}, 4, 0)
    assert img.metadata["sampler_params"] == {}
    assert img.metadata["sampler_params_effective"] == {"width": 8, "height": 4}


def test_path_integrator_dimension_order(renderer, mitsuba_sampler_calls):
    # The order in which Mitsuba's `path` integrator draws from the sampler: pixel
    # position (2D), then per bounce emitter (2D), BSDF lobe (1D), BSDF direction
    # (2D), Russian roulette (1D).  Dr.Jit may trace the loop body more than once.
    # The embree tracer's fixed layout is built to match this block (6 dims).
    log = mitsuba_sampler_calls(renderer, load_scene("cornell-box", resolution=4))
    body = [2, 1, 2, 1]
    assert log[0] == 2 and len(log) > 1 and (len(log) - 1) % len(body) == 0
    assert log[1:] == body * ((len(log) - 1) // len(body))
    try:
        from harness.renderers.embree import layout
    except ImportError:
        return
    assert layout.BOUNCE_BASE == 2 and layout.BOUNCE_STRIDE == sum(body)
    assert layout.BSDF_DIR == 3 and layout.RUSSIAN_ROULETTE == 5


def test_render_deterministic_and_seeded(renderer):
    sc = load_scene("cornell-box", resolution=16)
    a = renderer.render(sc, "random", {}, 8, 7)
    b = renderer.render(sc, "random", {}, 8, 7)
    c = renderer.render(sc, "random", {}, 8, 8)
    np.testing.assert_array_equal(a.pixels, b.pixels)
    assert not np.array_equal(a.pixels, c.pixels)
    assert a.pixels.dtype == np.float32 and a.pixels.shape == (16, 16, 3)
    m = a.metadata
    for key in (
        "scene",
        "scene_hash",
        "renderer",
        "renderer_version",
        "sampler",
        "sampler_params",
        "spp",
        "seed",
        "max_depth",
        "rr_depth",
        "width",
        "height",
        "versions",
    ):
        assert key in m
    assert m["renderer"] == "mitsuba" and m["spp"] == 8 and m["seed"] == 7
    assert m["scene_hash"] == sc.content_hash()
    assert a.nan_count == 0 and a.render_seconds > 0


@pytest.mark.parametrize("spp, lanes_spp, passes", [(16, 4, 4), (15, 4, 4), (7, 16, 1)])
def test_chunked_bridge_equals_single_pass(renderer, spp, lanes_spp, passes):
    # Chunks of samples, each given its sample offset, draw exactly the samples of
    # one pass (15 = 4+4+4+3 too); only float summation order differs.
    sc = load_scene("cornell-box", resolution=16)
    one = renderer.render(sc, "random", {}, spp, 2)
    multi = mrend.MitsubaRenderer(max_lanes=16 * 16 * lanes_spp).render(sc, "random", {}, spp, 2)
    assert multi.metadata["passes"] == passes and one.metadata["passes"] == 1
    np.testing.assert_allclose(multi.pixels, one.pixels, rtol=1e-5, atol=1e-6)


def test_mitsuba_passes_call_advance(renderer, mi):
    # Mitsuba's own multi-pass rendering (integrator samples_per_pass) calls
    # advance() between passes; the bridge continues the index there, so 4 passes
    # of 4 equal one pass of 16.
    sc = load_scene("cornell-box", resolution=16)
    ms = renderer.mitsuba_scene(sc)
    out = []
    with mload._quiet_log(mi):
        for spp_pass in (None, 4):
            sd = renderer.sampler_dict("random", {}, 16, 5, 256)
            sensor = mi.load_dict(mconv.sensor_dict(mi, sc.camera, sd))
            integ = mi.load_dict(mconv.integrator_dict(sc.integrator, spp_pass))
            out.append(np.array(mi.render(ms, sensor=sensor, integrator=integ, spp=16, seed=5)))
    np.testing.assert_allclose(out[1], out[0], rtol=1e-5, atol=1e-6)


def test_native_multipass(renderer):
    # Natives render in Mitsuba's equal passes; 64 spp in 4 passes of 16 has the
    # same expectation.  The image mean at 32x32 x 64 spp has a standard deviation
    # of ~1 % across seeds (measured: 0.0015 / 0.147), so 5 % is ~5 sigma.
    sc = load_scene("cornell-box", resolution=32)
    one = renderer.render(sc, "mitsuba:independent", {}, 64, 2)
    multi = mrend.MitsubaRenderer(max_lanes=32 * 32 * 16).render(sc, "mitsuba:independent", {}, 64, 2)
    assert multi.metadata["passes"] == 4
    assert abs(multi.pixels.mean() / one.pixels.mean() - 1) < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("scene_name", ["cornell-box", "soft-shadow"])
def test_bridged_random_matches_native_independent(renderer, scene_name):
    # Same expectation at equal spp: 32 batches x 64 spp per sampler.  The check has
    # power: scaling one image by 2 % makes it fail on both scenes (see below).
    sc = load_scene(scene_name, resolution=32)
    a = batches(renderer, sc, "random", 64, 32)
    b = batches(renderer, sc, "mitsuba:independent", 64, 32, seed0=100)
    pmin, level = pixel_test(a, b)
    assert pmin > level
    assert pixel_test(a * 1.02, b)[0] < level  # the same test rejects a 2 % bias


@pytest.mark.slow
def test_python_int_dimension_counter_is_caught(renderer, mi):
    # The pitfall the bridge avoids: a plain Python int dimension counter is traced
    # once inside Mitsuba's symbolic loop, so every bounce reuses the same
    # dimensions.  The image comes out biased (about 2 % dark on cornell-box) and the
    # per-pixel test above rejects it, i.e. that test guards the bridge's design.
    base = mbridge.bridge_class(mi)

    class IntCounter(base):
        def seed(self, seed, wavefront_size=0xFFFFFFFF):
            super().seed(seed, wavefront_size)
            self.k = 0

        def next_1d(self, active=True):
            u = self.shared.sample(self.pixel, self.index, self.k)
            self.k += 1
            return mi.Float(u)

    sc = load_scene("cornell-box", resolution=32)
    ms = renderer.mitsuba_scene(sc)
    integ = mi.load_dict(mconv.integrator_dict(sc.integrator))

    def render(seed):
        props = mi.Properties(mbridge.BRIDGE_PLUGIN)
        for k, v in renderer.sampler_dict("random", {}, 64, seed, 32 * 32).items():
            if k != "type":
                props[k] = v
        sensor = mi.load_dict(mconv.sensor_dict(mi, sc.camera, IntCounter(props)))
        return np.array(mi.render(ms, sensor=sensor, integrator=integ, spp=64, seed=seed))

    a = np.stack([render(k) for k in range(16)])
    b = batches(renderer, sc, "mitsuba:independent", 64, 16, seed0=100)
    pmin, level = pixel_test(a, b)
    assert pmin < level


@pytest.mark.slow
@pytest.mark.parametrize("better", ["stratified", "halton"])
def test_bridged_stratified_beats_random(renderer, better):
    # soft-shadow (direct lighting, 5-dim integrand with a visibility edge) at 16 spp:
    # stratification lowers the error (theory: O(N^-0.75) vs O(N^-0.5) at edges).
    # The reference (native independent, 4096 spp) adds the same noise floor
    # (~1/256 of the 16-spp variance) to both RMSEs; averaged over 4 seeds.
    sc = load_scene("soft-shadow", resolution=32)
    ref = renderer.render(sc, "mitsuba:independent", {}, 4096, 999).pixels

    def rmse(name):
        return np.mean([np.sqrt(np.mean((renderer.render(sc, name, {}, 16, s).pixels - ref) ** 2)) for s in range(4)])

    assert rmse(better) < rmse("random")


def _embree():
    return get_renderer("embree")


#: Samples per pixel per batch in the embree agreement test.  The image mean's
#: relative standard error with 16 batches at 24x24 was measured at 0.06 %
#: (checker-plane), 0.03 % (soft-shadow) and 0.17-0.24 % (cornell-box, light paths
#: with heavy tails) at 256 spp; cornell-box gets 512 spp so that the 1 % bound on
#: the difference of two renderers' means is >= 4 standard errors everywhere.  The
#: s.e. of the *difference* of the two means, measured at 256 spp: dof 0.04-0.10 %,
#: env-glossy 0.06-0.19 %, glass 0.19 %, veach-mis 0.34 % (hence 512 spp: 0.24 %).
AGREEMENT_SPP = {"cornell-box": 512, "veach-mis": 512}


@pytest.mark.slow
@pytest.mark.parametrize("scene_name", builtin_names())
def test_converged_images_agree_with_embree(renderer, scene_name):
    # Peer renderer: the in-repo embree tracer, same scene arrays, same shared
    # sampler, 16 independent batches each; per-pixel Welch test (Šidák) and
    # per-channel image means within 1 % (see AGREEMENT_SPP for why 1 % is safe).
    emb = _embree()
    sc = load_scene(scene_name, resolution=24)
    spp = AGREEMENT_SPP.get(scene_name, 256)
    a = batches(renderer, sc, "random", spp, 16)
    b = batches(emb, sc, "random", spp, 16, seed0=500)
    # Channels that are the same number in every batch of both renderers up to float32
    # rounding (an emitter or a constant environment seen directly: Mitsuba's RGB
    # conversion gives 0.0799999 for 0.08) carry no statistical information; a Welch
    # test on their ulp-level spread would flag a 5e-7 relative difference.  They
    # must agree to 1e-5 relative and are left out of the per-pixel test.
    scale = np.maximum(np.abs(a).max(0), np.abs(b).max(0))
    exact = (np.ptp(a, 0) <= 1e-5 * scale) & (np.ptp(b, 0) <= 1e-5 * scale)
    np.testing.assert_allclose(a.mean(0)[exact], b.mean(0)[exact], rtol=1e-5, atol=1e-7)
    a0, b0 = a.copy(), b.copy()
    a0[:, exact] = b0[:, exact] = 0.0  # zero variance in both: p is NaN, not counted
    pmin, level = pixel_test(a0, b0)
    assert pmin > level, f"{scene_name}: per-pixel test p={pmin:.3g} <= {level:.3g}"
    ma, mb = a.mean(axis=(1, 2)), b.mean(axis=(1, 2))  # (16, 3) batch image means
    se = np.sqrt(ma.var(0, ddof=1) / 16 + mb.var(0, ddof=1) / 16) / mb.mean(0)
    rel = ma.mean(0) / mb.mean(0) - 1
    assert np.all(np.abs(rel) < 0.01), f"{scene_name}: mean ratio - 1 = {rel} (s.e. {se})"


def test_scalar_variant_renders_native_samplers(renderer):
    # Last in this file: it switches Mitsuba's global variant (every render of the
    # LLVM renderer switches back).  Emitters only (max_depth 1): exactly radiance 1.
    r = mrend.MitsubaRenderer(variant="scalar_rgb")
    img = r.render(furnace(0.5, 1, res=4), "mitsuba:independent", {}, 4, 0)
    np.testing.assert_allclose(img.pixels, 1.0, rtol=1e-6)
    assert "scalar_rgb" in img.metadata["renderer_version"]
    again = renderer.render(furnace(0.5, 1, res=4), "random", {}, 4, 0)
    np.testing.assert_allclose(again.pixels, 1.0, rtol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, params", [("stratified", {}), ("halton", {"randomization": "owen"}), ("sobol", {}), ("random", {})]
)
def test_bridge_pairs_and_specialised_dims_leave_images_unchanged(renderer, monkeypatch, name, params):
    # Drawing dimensions two at a time and tracing constant-dimension branches are
    # pure optimisations: the image must be bit-identical to the plain bridge that
    # calls sample() once per dimension with the per-lane counter (cornell box: the
    # path loop runs several bounces, so loop-state dimensions are exercised).
    sc = load_scene("cornell-box", resolution=8)
    assert mrend.bounce_blocks("halton", sc.integrator, 1 << 20) == sc.integrator.max_depth
    assert mrend.bounce_blocks("random", sc.integrator, 1 << 30) == 0
    monkeypatch.setattr(mrend, "SPECIALISE_MIN_LANES", 1)
    fast = renderer.render(sc, name, params, 16, 3)
    monkeypatch.setattr(mrend, "BRIDGE_PAIRS", False)
    monkeypatch.setattr(mrend, "SPECIALISED_SAMPLERS", frozenset())
    plain = renderer.render(sc, name, params, 16, 3)
    np.testing.assert_array_equal(fast.pixels, plain.pixels)
