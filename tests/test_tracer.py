"""The in-repo path tracer: closed forms, conventions, determinism, convergence, bookkeeping.

Statistical assertions use the per-pixel spread of the image itself: with the
``random`` sampler pixels are independent estimates, so the standard error of the
image mean is ``std(pixels) / sqrt(num_pixels)``; tolerances are 4-5 standard
errors (false-failure probability < 1e-4 with the fixed seeds anyway).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import samplers
from harness import RendererError
from harness.renderers import get_renderer
from harness.renderers.embree import layout
from harness.renderers.embree.tracer import SceneData, trace_chunk
from harness.scenes import load_scene, parse_scene


def scene(d: dict, **kw):
    return parse_scene(d, "test.yaml", Path("."), **kw)


def render(sc, sampler="random", spp=16, seed=0, params=None, **opts):
    return get_renderer("embree", **opts).render(sc, sampler, params or {}, spp, seed)


def inward_box(albedo, radiance):
    """Closed [-1,1]^3 box of six emitting rectangles, normals pointing inward."""
    walls = [
        ([{"translate": [0, 0, -1]}], False),
        ([{"translate": [0, 0, 1]}], True),
        ([{"rotate": {"axis": [0, 1, 0], "angle": 90}}, {"translate": [-1, 0, 0]}], False),
        ([{"rotate": {"axis": [0, 1, 0], "angle": -90}}, {"translate": [1, 0, 0]}], False),
        ([{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"translate": [0, -1, 0]}], False),
        ([{"rotate": {"axis": [1, 0, 0], "angle": 90}}, {"translate": [0, 1, 0]}], False),
    ]
    return [
        {
            "type": "rectangle",
            "to_world": tw,
            "flip_normals": flip,
            "material": {"type": "diffuse", "albedo": albedo},
            "emitter": {"radiance": radiance},
        }
        for tw, flip in walls
    ]


CAM_INSIDE = {"origin": [0.1, -0.2, 0.05], "target": [1, 0.3, 0.2], "fov": 70, "resolution": 16}


# -- the dimension layout ----------------------------------------------------------
def test_layout_constants_pinned():
    # docs/ARCHITECTURE.md "Dimension layout of a path": changing these changes every sampler's results
    assert (layout.PIXEL_X, layout.PIXEL_Y, layout.BOUNCE_BASE, layout.BOUNCE_STRIDE) == (0, 1, 2, 6)
    assert (layout.LIGHT_CHOICE, layout.LIGHT_POINT, layout.BSDF_DIR, layout.RUSSIAN_ROULETTE) == (0, 1, 3, 5)
    assert layout.bounce_dim(0, layout.LIGHT_CHOICE) == 2
    assert layout.bounce_dim(2, layout.RUSSIAN_ROULETTE) == 2 + 12 + 5
    assert layout.dims_used(1) == 2 and layout.dims_used(3) == 14 and layout.dims_used(-1) is None


class RecordingSampler:
    """Wraps a sampler and records the dimensions the tracer asks for."""

    def __init__(self, inner):
        self.inner = inner
        self.dims = []

    def sample(self, pixel, index, dim):
        self.dims.append(dim)
        return self.inner.sample(pixel, index, dim)

    def sample_2d(self, pixel, index, dim):
        self.dims += [dim, dim + 1]
        return self.inner.sample_2d(pixel, index, dim)

    def sample_dims(self, pixel, index, dims):
        self.dims += list(dims)
        return self.inner.sample_dims(pixel, index, dims)


@pytest.mark.parametrize(
    "max_depth, rr_depth, expected",
    [
        (1, 5, [0, 1]),
        (3, 5, [0, 1, *range(2, 7), *range(8, 13)]),  # no RR before depth 5
        (3, 1, [0, 1, *range(2, 8), *range(8, 14)]),  # RR after every bounce
        (3, 2, [0, 1, *range(2, 7), *range(8, 14)]),  # RR from the 2nd bounce on
    ],
)
def test_tracer_reads_layout_dimensions(max_depth, rr_depth, expected):
    # in a closed box every path hits a surface at every vertex, so it reads every dim
    sc = scene(
        {
            "camera": CAM_INSIDE,
            "shapes": inward_box(0.9, 1.0),
            "integrator": {"max_depth": max_depth, "rr_depth": rr_depth},
        }
    )
    rec = RecordingSampler(samplers.create("random", seed=0, spp=4))
    pixel = np.arange(64, dtype=np.uint32)
    trace_chunk(SceneData(sc), sc.camera, sc.integrator, rec, pixel, np.zeros(64, np.uint32))
    assert sorted(set(rec.dims)) == expected


# -- closed forms ------------------------------------------------------------------
def test_emitter_seen_directly_is_exact():
    radiance = [0.25, 0.5, 2.0]
    d = {
        "camera": {"origin": [0, 0, 1], "target": [0, 0, 0], "fov": 30, "resolution": [12, 8]},
        "shapes": [
            {"type": "rectangle", "material": {"type": "diffuse", "albedo": 0.0}, "emitter": {"radiance": radiance}}
        ],
    }
    for md in (1, 2, 5):  # black material: deeper paths add exactly zero
        img = render(scene(d, max_depth=md), spp=8)
        # every sample returns the radiance exactly (float32)
        assert np.array_equal(img.pixels, np.broadcast_to(np.float32(radiance), img.pixels.shape))
        assert img.nan_count == 0
    # one-sided: seen from behind, the emitter is black
    d["camera"]["origin"] = [0, 0, -1]
    assert not render(scene(d), spp=4).pixels.any()


def test_camera_pixel_footprint_and_orientation():
    # fov 90 along x, 4x4 film, emitter in the plane z=-1: film x = (1 - tan_x)/2 * 4.
    # The emitter spans world x in [-1, -0.25], y in [0.25, 1] (image left is world -x,
    # image top is +y): film x in [0, 1.5), film y in [0, 1.5).  Box filter: pixel (0,0)
    # is fully covered, (1,0) and (0,1) half, (1,1) a quarter, the rest not at all.
    d = {
        "camera": {"origin": [0, 0, 0], "target": [0, 0, -1], "up": [0, 1, 0], "fov": 90, "resolution": 4},
        "shapes": [
            {
                "type": "rectangle",
                "material": {"type": "diffuse", "albedo": 0.0},
                "to_world": [{"scale": [0.375, 0.375, 1]}, {"translate": [-0.625, 0.625, -1]}],
                "emitter": {"radiance": 1.0},
            }
        ],
        "integrator": {"max_depth": 1},
    }
    spp = 4096
    img = render(scene(d), spp=spp).pixels[..., 0]
    expected = np.zeros((4, 4))
    expected[0, 0], expected[0, 1], expected[1, 0], expected[1, 1] = 1, 0.5, 0.5, 0.25
    assert img[0, 0] == 1.0
    mask = expected == 0
    assert not img[mask].any()
    # Bernoulli coverage: std sqrt(p(1-p)/spp) <= 0.0078; 5 sigma
    np.testing.assert_allclose(img[~mask], expected[~mask], atol=5 * 0.5 / np.sqrt(spp))


def _corner_form_factor(a, b, h):
    """Point-to-parallel-rectangle form factor, point beneath a corner (Howell's catalog C-11)."""
    x, y = a / h, b / h
    sx, sy = np.sqrt(1 + x * x), np.sqrt(1 + y * y)
    return (x / sx * np.arctan(y / sx) + y / sy * np.arctan(x / sy)) / (2 * np.pi)


def _plane_under_light():
    rho, le = 0.5, 3.0
    d = {
        "camera": {"origin": [0, 0, 0.5], "target": [0, 0, 0], "fov": 2, "resolution": 16},
        "shapes": [
            {"type": "rectangle", "to_world": [{"scale": 10}], "material": {"type": "diffuse", "albedo": rho}},
            {
                "type": "rectangle",
                "to_world": [{"translate": [0, 0, 1]}],
                "flip_normals": True,
                "material": {"type": "diffuse", "albedo": 0.0},
                "emitter": {"radiance": le},
            },
        ],
        "integrator": {"max_depth": 2},
    }
    return scene(d), rho * le * 4 * _corner_form_factor(1.0, 1.0, 1.0)


@pytest.mark.parametrize("sampler", ["random", "stratified"])
def test_diffuse_plane_under_parallel_rectangular_light(sampler):
    # plane z=0 (albedo 0.5) under a 2x2 light at height h=1 facing down, radiance 3;
    # the camera looks straight down at a patch of radius 0.5*tan(1 deg) around the point
    # below the light's center, where E varies by < 1e-4 relative.
    # L = rho/pi * E = rho/pi * pi * Le * 4 * F_corner(1, 1, 1).
    sc, expected = _plane_under_light()
    img = render(sc, sampler=sampler, spp=64, seed=3).pixels[..., 0].astype(np.float64)
    se = img.std() / np.sqrt(img.size)
    assert abs(img.mean() - expected) < 5 * se + 1e-4 * expected, (img.mean(), expected, se)
    # and the estimate is not trivially noise-free (both MIS strategies contribute noise)
    assert se > 0


@pytest.mark.parametrize(
    "max_depth, rr_depth, expected",
    [
        (4, 5, 1 + 0.5 + 0.25 + 0.125),  # sum_{k<4} rho^k, no roulette
        (6, 2, sum(0.5**k for k in range(6))),  # with roulette: still unbiased
        (-1, 3, 2.0),  # unbounded: Le / (1 - rho)
    ],
)
def test_furnace_closed_box(max_depth, rr_depth, expected):
    # A closed box whose six walls all emit Le=1 and reflect rho=0.5: radiance is
    # sum_{k<max_depth} rho^k everywhere.  Six emitters exercise the uniform emitter
    # choice and MIS weights summing to one; rays leaking through walls or re-hitting
    # their own surface would change the answer.
    sc = scene(
        {
            "camera": CAM_INSIDE,
            "shapes": inward_box(0.5, 1.0),
            "integrator": {"max_depth": max_depth, "rr_depth": rr_depth},
        }
    )
    img = render(sc, spp=32, seed=5).pixels.astype(np.float64)
    se = img.std() / np.sqrt(img.size / 3)  # channels identical: 256 independent pixels
    assert abs(img.mean() - expected) < 5 * se + 1e-6, (img.mean(), expected, se)


def test_max_depth_one_shows_only_the_light():
    sc = load_scene("cornell-box", resolution=32, max_depth=1)
    img = render(sc, spp=4).pixels
    le = np.float32([18.387, 13.9873, 6.75357])
    lit = img.any(axis=2)
    assert 0 < lit.sum() < 20  # the 0.46 x 0.38 light covers a few pixels at 32^2
    # every lit value is Le times a coverage fraction in {1/4, ..., 1}
    cover = img[lit] / le
    np.testing.assert_allclose(cover, cover[:, :1].repeat(3, 1), rtol=1e-6)
    assert set(np.round(cover[:, 0] * 4, 5)) <= {1.0, 2.0, 3.0, 4.0}


# -- determinism and bookkeeping -----------------------------------------------------
def test_determinism_across_runs_chunks_and_threads():
    sc = load_scene("cornell-box", resolution=(20, 12))
    a = render(sc, spp=6, seed=7, threads=1)
    b = render(sc, spp=6, seed=7, threads=1)
    assert np.array_equal(a.pixels, b.pixels)
    # chunk 4 < spp: pixels straddle chunks (add.at path); the others hold whole pixels
    for chunk, threads in ((4, 1), (7, 1), (5000, 2), (1 << 16, 2)):
        c = render(sc, spp=6, seed=7, threads=threads, chunk_size=chunk)
        assert np.array_equal(a.pixels, c.pixels), (chunk, threads)
    assert not np.array_equal(a.pixels, render(sc, spp=6, seed=8).pixels)


def test_random_rmse_falls_as_inverse_sqrt_spp():
    # E|A - B|^2 = 2 sigma^2 / spp for two independent renders A, B: RMSE without a
    # reference.  1024 pixels per estimate -> ~4% error on each MSE, ~0.015 on the slope.
    sc = load_scene("soft-shadow", resolution=32)
    spps = [2, 8, 32]
    rmse = []
    for spp in spps:
        a = render(sc, spp=spp, seed=1).pixels.astype(np.float64)
        b = render(sc, spp=spp, seed=2).pixels.astype(np.float64)
        rmse.append(np.sqrt(np.mean((a - b) ** 2) / 2))
    slope = np.polyfit(np.log(spps), np.log(rmse), 1)[0]
    assert abs(slope + 0.5) < 0.06, (slope, rmse)


def test_nan_samples_are_counted_and_excluded(monkeypatch):
    import harness.renderers.embree as emb

    sc = load_scene("soft-shadow", resolution=8)
    clean = render(sc, spp=4, seed=0, threads=1)
    real = emb.trace_chunk

    def poisoned(sd, cam, integ, sampler, pixel, index, *rest):
        out = real(sd, cam, integ, sampler, pixel, index, *rest)
        bad = (index == 0) & (pixel % 3 == 0)
        out[bad, 1] = np.nan
        out[bad & (pixel % 2 == 0), 0] = np.inf
        return out

    monkeypatch.setattr(emb, "trace_chunk", poisoned)
    img = render(sc, spp=4, seed=0, threads=1)
    n_bad = len(range(0, 64, 3))
    assert img.nan_count == n_bad and img.metadata["nan_count"] == n_bad
    assert np.isfinite(img.pixels).all()
    # poisoned pixels average their 3 finite samples, the others are untouched
    assert np.array_equal(img.pixels.reshape(-1, 3)[1::3], clean.pixels.reshape(-1, 3)[1::3])
    assert not np.array_equal(img.pixels.reshape(-1, 3)[0::3], clean.pixels.reshape(-1, 3)[0::3])


def test_renderer_interface_and_metadata():
    r = get_renderer("embree")
    assert r.name == "embree" and "embreex" in r.version()
    for name in samplers.names():
        assert r.supports_sampler(name)
    assert not r.supports_sampler("mitsuba:independent") and not r.supports_sampler("nope")
    sc = load_scene("checker-plane", resolution=(16, 12))
    img = r.render(sc, "random", {}, 2, 3)
    assert img.pixels.shape == (12, 16, 3) and img.pixels.dtype == np.float32
    m = img.metadata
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
    assert (m["scene"], m["spp"], m["seed"], m["scene_hash"]) == ("checker-plane", 2, 3, sc.content_hash())
    assert img.render_seconds > 0
    with pytest.raises(RendererError, match="spp"):
        r.render(sc, "random", {}, 0, 0)
    with pytest.raises(RendererError, match="native to Mitsuba"):
        r.render(sc, "mitsuba:independent", {}, 1, 0)
    with pytest.raises(samplers.SamplerError):
        r.render(sc, "no-such-sampler", {}, 1, 0)
    with pytest.raises(RendererError, match="chunk_size"):
        get_renderer("embree", chunk_size=0)


def test_cli_render_writes_exr_and_png(tmp_path):
    from harness.cli import main
    from harness.images import read_exr

    out = tmp_path / "img.exr"
    rc = main(
        [
            "render",
            "--scene",
            "soft-shadow",
            "--renderer",
            "embree",
            "--sampler",
            "random",
            "--spp",
            "2",
            "--seed",
            "4",
            "--resolution",
            "16x8",
            "--max-depth",
            "2",
            "-o",
            str(out),
            "--png",
            str(tmp_path / "img.png"),
        ]
    )
    assert rc == 0 and (tmp_path / "img.png").exists()
    pixels, meta = read_exr(out)
    ref = render(load_scene("soft-shadow", resolution=(16, 8)), spp=2, seed=4)
    assert np.array_equal(pixels, ref.pixels)
    assert meta["seed"] == 4 and meta["width"] == 16 and meta["renderer"] == "embree"
    assert main(["render", "--scene", "soft-shadow", "--spp", "0", "-o", str(out)]) == 2
    assert main(["render", "--scene", "soft-shadow", "--resolution", "0x4", "-o", str(out)]) == 2


def test_memory_bound_chunks_in_flight(monkeypatch):
    # Paths are traced in chunks of at most chunk_size, and at most `threads` chunks are
    # alive at once (submitted but not yet accumulated): memory is bounded by
    # threads * chunk_size paths whatever the resolution and spp.
    import threading

    import harness.renderers.embree as emb

    real = emb.trace_chunk
    sizes, live, peak = [], [0], [0]
    lock = threading.Lock()

    def counting(sd, cam, integ, sampler, pixel, index, *rest):
        with lock:
            live[0] += 1
            peak[0] = max(peak[0], live[0])
        sizes.append(len(pixel))
        try:
            return real(sd, cam, integ, sampler, pixel, index, *rest)
        finally:
            with lock:
                live[0] -= 1

    monkeypatch.setattr(emb, "trace_chunk", counting)
    sc = load_scene("soft-shadow", resolution=(30, 20))
    render(sc, spp=7, chunk_size=500, threads=2)
    assert max(sizes) <= 500 and sum(sizes) == 30 * 20 * 7
    assert peak[0] <= 2


@pytest.mark.parametrize("name", samplers.names(with_data=False))
def test_every_shared_sampler_renders(name):
    # Smoke test over the registry: each sampler drives every dimension of the layout.
    # Per-pixel relative error at 64 spp is ~5 % with independent samples (measured
    # std); samplers that reuse one point set in every pixel (fixed, halton_fixed)
    # make the image mean as uncertain as one pixel, so the bound is 3 x 5 %.
    sc, expected = _plane_under_light()
    img = render(sc, sampler=name, spp=64, seed=1)
    assert img.nan_count == 0 and np.isfinite(img.pixels).all()
    assert abs(img.pixels[..., 0].mean() / expected - 1) < 0.15
    if "width" in samplers.get_class(name).param_names:
        assert img.metadata["sampler_params_effective"]["width"] == 16


def test_cosine_hemisphere_map_and_frames():
    from harness.renderers.embree.reference import square_to_cosine_hemisphere
    from harness.renderers.embree.tracer import coordinate_frames

    # a 512^2 midpoint grid: the concentric map is area-preserving onto the disk, so
    # E[z] under the cosine density is 2/3 and E[z^2] = 1/2 (grid error ~1e-5)
    g = (np.arange(512, dtype=np.float32) + 0.5) / 512
    u0, u1 = (a.ravel() for a in np.meshgrid(g, g))
    x, y, z = square_to_cosine_hemisphere(u0, u1)
    np.testing.assert_allclose(x * x + y * y + z * z, 1, atol=2e-6)
    assert (z >= 0).all()
    assert abs(z.mean() - 2 / 3) < 1e-4 and abs((z * z).mean() - 0.5) < 1e-4
    # Shirley-Chiu wedges: (1, 0.5) on the square's edge maps to angle pi/8 on the rim
    xs, ys, _ = square_to_cosine_hemisphere(np.float32([1.0, 0.5, 0.75]), np.float32([0.75, 1.0, 0.5]))
    np.testing.assert_allclose(np.arctan2(ys[0], xs[0]), np.pi / 8, atol=1e-6)
    np.testing.assert_allclose([xs[1], ys[1]], [0, 1], atol=1e-6)
    np.testing.assert_allclose([xs[2], ys[2]], [0.5, 0], atol=1e-6)
    # Duff et al. frames are orthonormal and right-handed for every normal, incl. -z
    rng = np.random.default_rng(0)
    n = rng.normal(size=(1000, 3))
    n[0] = [0, 0, -1]
    n[1] = [0, 0, 1]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    s, t = coordinate_frames(n)
    np.testing.assert_allclose(np.cross(s, t), n, atol=1e-6)
    np.testing.assert_allclose(np.einsum("ij,ij->i", s, n), 0, atol=1e-6)


def _grid_square_obj(path):
    """[-1,1]^2 at z=0 (normal +z) cut on a non-uniform 4x3 grid: 24 unequal triangles."""
    xs, ys = [-1, -0.6, 0.1, 0.3, 1], [-1, -0.2, 0.5, 1]
    lines = [f"v {x} {y} 0" for y in ys for x in xs]
    nx = len(xs)
    for j in range(len(ys) - 1):
        for i in range(nx - 1):
            a = j * nx + i + 1
            lines += [f"f {a} {a + 1} {a + nx + 1}", f"f {a} {a + nx + 1} {a + nx}"]
    path.write_text("\n".join(lines) + "\n")


def test_furnace_with_many_emitter_triangles(tmp_path):
    # Same closed form as test_furnace_closed_box with each wall an OBJ of 24 unequal
    # triangles: 144 light triangles go through the binary-search path (a furnace is
    # blind to the triangle-choice density; see the light-choice test for that).
    _grid_square_obj(tmp_path / "wall.obj")
    walls = inward_box(0.5, 1.0)
    for w in walls:
        w.update(type="mesh", file="wall.obj")
    sc = parse_scene(
        {"camera": CAM_INSIDE, "shapes": walls, "integrator": {"max_depth": 4, "rr_depth": 5}}, "t.yaml", tmp_path
    )
    sd = SceneData(sc)
    assert len(sd.light_tri) == 144 and sd.num_emitters == 6
    img = render(sc, spp=32, seed=9).pixels.astype(np.float64)
    se = img.std() / np.sqrt(img.size / 3)
    assert abs(img.mean() - 1.875) < 5 * se + 1e-6, (img.mean(), se)


def test_parallel_light_closed_form_with_a_mesh_light(tmp_path):
    # The parallel-light closed form with the 2x2 light made of 24 unequal triangles:
    # the mesh-emitter path end to end.  (A wrong triangle choice would bias this by
    # only ~0.2 % -- MIS leans on BSDF samples here -- so the choice itself is pinned
    # by test_light_choice_is_uniform_over_emitters_and_area_proportional.)
    _grid_square_obj(tmp_path / "light.obj")
    _, expected = _plane_under_light()
    d = {
        "camera": {"origin": [0, 0, 0.5], "target": [0, 0, 0], "fov": 2, "resolution": 16},
        "shapes": [
            {"type": "rectangle", "to_world": [{"scale": 10}], "material": {"type": "diffuse", "albedo": 0.5}},
            {
                "type": "mesh",
                "file": "light.obj",
                "to_world": [{"translate": [0, 0, 1]}],
                "flip_normals": True,
                "material": {"type": "diffuse", "albedo": 0.0},
                "emitter": {"radiance": 3.0},
            },
        ],
        "integrator": {"max_depth": 2},
    }
    sc = parse_scene(d, "t.yaml", tmp_path)
    img = render(sc, spp=256, seed=4).pixels[..., 0].astype(np.float64)
    se = img.std() / np.sqrt(img.size)
    assert abs(img.mean() - expected) < 5 * se + 1e-4 * expected, (img.mean(), expected, se)


@pytest.mark.parametrize("mesh_walls", [False, True])
def test_light_choice_is_uniform_over_emitters_and_area_proportional(tmp_path, mesh_walls):
    # On a grid of 2^20 light-choice values, triangle t of emitter e is chosen with
    # frequency (1 / num_emitters) * area_t / area_e up to the grid step (2^-20 per
    # cdf boundary): the two code paths (comparisons for <= 16 light triangles, binary
    # search beyond) must both implement it.
    from harness.renderers.embree.reference import choose_light_triangle

    walls = inward_box(0.5, 1.0)
    if mesh_walls:
        _grid_square_obj(tmp_path / "wall.obj")
        for w in walls:
            w.update(type="mesh", file="wall.obj")
    sd = SceneData(parse_scene({"camera": CAM_INSIDE, "shapes": walls}, "t.yaml", tmp_path))
    n = 1 << 20
    k = choose_light_triangle(sd, (np.arange(n) + 0.5).astype(np.float32) / n)
    freq = np.bincount(k, minlength=len(sd.light_tri)) / n
    tri = sd.light_tri
    area = 0.5 * np.linalg.norm(np.cross(sd.e1[tri].astype(float), sd.e2[tri].astype(float)), axis=1)
    shape_area = np.bincount(sd.shape_of[tri], weights=area)[sd.shape_of[tri]]
    expected = area / shape_area / sd.num_emitters
    np.testing.assert_allclose(freq, expected, atol=3.0 / n)
    # and the density the MIS weights assume matches: pdf_area = 1 / (num_emitters * A_e)
    np.testing.assert_allclose(sd.pdf_area[tri], 1 / (sd.num_emitters * shape_area), rtol=1e-6)


# -- the numba kernels against plain numpy --------------------------------------------
def test_kernel_light_choice_equals_numpy_reference(tmp_path):
    # the kernels' scalar binary search must pick exactly the triangle the numpy
    # reference (searchsorted, clipped to the emitter) picks, for 1, 2 and 144 triangles
    from harness.renderers.embree import kernels as K
    from harness.renderers.embree.reference import choose_light_triangle

    _grid_square_obj(tmp_path / "wall.obj")
    mesh_walls = inward_box(0.5, 1.0)
    for w in mesh_walls:
        w.update(type="mesh", file="wall.obj")
    scenes = [
        load_scene("soft-shadow"),
        load_scene("cornell-box"),
        parse_scene({"camera": CAM_INSIDE, "shapes": inward_box(0.5, 1.0)}, "t.yaml", tmp_path),
        parse_scene({"camera": CAM_INSIDE, "shapes": mesh_walls}, "t.yaml", tmp_path),
    ]
    u = np.random.default_rng(0).random(20000, dtype=np.float32)
    u[:3] = [0.0, np.nextafter(np.float32(1), np.float32(0)), 0.5]
    for sc in scenes:
        sd = SceneData(sc)
        got = K.choose_light_array(u, sd.num_emitters, sd.light_cdf, sd.light_start, sd.light_end)
        assert np.array_equal(got, choose_light_triangle(sd, u)), sc.name


def test_kernel_cosine_hemisphere_equals_numpy_reference():
    # same float32 operations in the same order; only cos/sin come from different
    # libraries (numpy's SIMD vs libm), so x and y agree to a few ulp
    from harness.renderers.embree import kernels as K
    from harness.renderers.embree.reference import square_to_cosine_hemisphere

    rng = np.random.default_rng(1)
    u0, u1 = rng.random(100000, dtype=np.float32), rng.random(100000, dtype=np.float32)
    u0[:4], u1[:4] = [0.5, 0.5, 0.0, 1 - 2**-24], [0.5, 0.0, 0.5, 0.25]  # center, edges
    got = K.cosine_hemisphere_array(u0, u1)
    want = np.stack(square_to_cosine_hemisphere(u0, u1))
    np.testing.assert_allclose(got[:2], want[:2], rtol=0, atol=4e-7)
    # z = sqrt(1 - x^2 - y^2) amplifies those ulp near the rim: compare z^2
    np.testing.assert_allclose(got[2] ** 2, want[2] ** 2, rtol=0, atol=2e-6)
    assert np.array_equal(got[:, 0], want[:, 0])  # the center maps to (0, 0, 1)


def _numpy_reference_paths(sc, sampler, pixel, index):
    """Plain numpy version of the estimator (one array op per formula, no compaction).

    Independent of the kernels: Embree's own hit distance (output=1), numpy's
    searchsorted light choice and cosine map; every lane runs all bounces (dead lanes
    are masked).  Returns radiance (N, 3) float64.
    """
    from harness.renderers.embree import constants as C, reference as R

    sd = SceneData(sc)
    cam, integ = sc.camera, sc.integrator
    n = len(pixel)
    D = R.camera_rays(cam, pixel, sampler.sample(pixel, index, 0), sampler.sample(pixel, index, 1)).T
    O = np.broadcast_to(np.asarray(cam.origin, np.float32), (n, 3)).copy()
    beta, L = np.ones((n, 3)), np.zeros((n, 3))
    prev_pdf = np.ones(n)
    alive = np.ones(n, bool)
    depth = 0
    while alive.any() and not 0 <= integ.max_depth <= depth:
        r = sd.embree.run(np.ascontiguousarray(O, np.float32), np.ascontiguousarray(D, np.float32), output=1)
        tri = r["primID"]
        alive &= tri >= 0
        tri = np.maximum(tri, 0)
        t = r["tfar"].astype(np.float64)
        p = O + D * t[:, None]
        ng = sd.normal[tri].astype(np.float64)
        cos_o = -np.einsum("ij,ij->i", ng, D)
        em = alive & sd.is_emitter[tri] & (cos_o > 0)
        pdf_hit = sd.pdf_area[tri] * t * t / np.where(em, cos_o, 1)
        w = np.ones(n) if depth == 0 else prev_pdf**2 / (prev_pdf**2 + pdf_hit**2)
        L += np.where(em[:, None], beta * w[:, None] * sd.le[tri], 0)
        if 0 <= integ.max_depth <= depth + 1:
            break
        ns = np.where(cos_o[:, None] < 0, -ng, ng)
        po = p + ns * ((np.abs(p).max(axis=1) + 1) * C.RAY_EPS)[:, None]
        beta = beta * sd.albedo[tri]
        u = [sampler.sample(pixel, index, layout.bounce_dim(depth, k)) for k in range(6)]
        k = R.choose_light_triangle(sd, u[0])
        lt = sd.light_tri[k]
        b1, b2 = 1 - np.sqrt(1 - u[1]), np.sqrt(1 - u[1]) * u[2]
        q = sd.v0[lt] + sd.e1[lt] * b1[:, None] + sd.e2[lt] * b2[:, None]
        wv = q - po
        dist = np.linalg.norm(wv, axis=1)
        wi = wv / dist[:, None]
        cos_l = -np.einsum("ij,ij->i", sd.normal[lt], wi)
        cos_x = np.einsum("ij,ij->i", ns, wi)
        ok = alive & (cos_l > 0) & (cos_x > 0)
        blocked = (
            sd.embree.run(
                np.ascontiguousarray(po, np.float32),
                np.ascontiguousarray(wi, np.float32),
                dists=(dist * (1 - C.SHADOW_EPS)).astype(np.float32),
                query="OCCLUDED",
            )
            != -1
        )
        ok &= ~blocked
        pdf_l = dist**2 * sd.pdf_area[lt] / np.where(ok, cos_l, 1)
        pb = cos_x / np.pi
        L += np.where(ok[:, None], beta * sd.le[lt] * (pb * pdf_l / (pdf_l**2 + pb**2))[:, None], 0)
        x, y, z = R.square_to_cosine_hemisphere(u[3], u[4])
        D = (sd.tan_s[tri] * x[:, None] + sd.tan_t[tri] * y[:, None] + ns * z[:, None]).astype(np.float32)
        O = po.astype(np.float32)
        prev_pdf = z / np.pi
        depth += 1
        bmax = beta.max(axis=1)
        alive &= bmax > 0
        if depth >= integ.rr_depth:
            qrr = np.minimum(bmax, 0.95)
            alive &= u[5] < qrr
            beta = beta / np.where(alive, qrr, 1)[:, None]
    return L


@pytest.mark.parametrize("name", ["cornell-box", "soft-shadow"])
def test_kernels_match_a_plain_numpy_reference_path_by_path(name):
    # Same sampler values, same formulas: the float32 kernels and the float64 numpy
    # reference agree on (almost) every path.  The few that may differ are paths where
    # float rounding flips a discrete decision (RR test u < q, a grazing shadow ray);
    # allow 0.5 % of them and require the rest within 1e-4 relative.
    sc = load_scene(name, resolution=24, max_depth=6, rr_depth=2)
    sampler = samplers.create("random", seed=3, spp=8)
    k = np.arange(24 * 24 * 8)
    pixel, index = (k // 8).astype(np.uint32), (k % 8).astype(np.uint32)
    got = trace_chunk(SceneData(sc), sc.camera, sc.integrator, sampler, pixel, index).astype(np.float64)
    want = _numpy_reference_paths(sc, sampler, pixel, index)
    close = np.all(np.abs(got - want) <= 1e-4 * np.abs(want) + 1e-6, axis=1)
    assert close.mean() > 0.995, close.mean()
    assert (want > 0).any(axis=1).mean() > 0.3  # a meaningful share of paths carries light


def test_scene_data_is_cached_per_content_hash():
    from harness.renderers.embree import tracer as T

    a = load_scene("soft-shadow", resolution=8)
    b = load_scene("soft-shadow", resolution=8)
    sd = T.scene_data(a)
    assert T.scene_data(b) is sd  # same content, other object: one BVH
    assert not sd.normal.flags.writeable  # shared: read-only tables
    first = render(a, spp=2, seed=1)
    assert np.array_equal(first.pixels, render(b, spp=2, seed=1).pixels)
    # bounded LRU: older scenes fall out
    for res in range(9, 9 + T.SCENE_CACHE_SIZE + 1):
        T.scene_data(load_scene("soft-shadow", resolution=res))
    assert len(T._SCENE_CACHE) == T.SCENE_CACHE_SIZE
    assert T.scene_data(a) is not sd
    # ray counters are per render, not per (shared) scene
    r = get_renderer("embree", threads=1)
    rays = r.render(a, "random", {}, 2, 0).metadata["rays"]
    assert r.render(a, "random", {}, 2, 0).metadata["rays"] == rays


def test_kernels_compile_without_a_writable_cache():
    # numba refuses cache=True at decoration when no cache directory is usable (here: a
    # function without a source file); _jit then compiles in memory instead
    from harness.renderers.embree import kernels as K

    ns: dict = {}
    exec("def twice(x):\n    return 2 * x\n", ns)
    f = K._jit(ns["twice"])
    assert f(21) == 42


def test_kernel_camera_rays_and_accumulate_equal_numpy_reference():
    # init_paths computes the camera rays with camera_rays' float32 operations in its
    # order: bit-identical; accumulate is np.bincount's sequential float64 sum
    from harness.renderers.embree import kernels as K
    from harness.renderers.embree.reference import camera_rays
    from harness.renderers.embree.state import allocate
    from harness.renderers.embree.tracer import camera_constants

    sc = load_scene("cornell-box", resolution=(24, 16))
    cam = sc.camera
    n = 24 * 16 * 3
    pixel = (np.arange(n) // 3).astype(np.uint32)
    u = np.random.default_rng(2).random((n, 2), dtype=np.float32)
    ps, _ = allocate(n)
    ps.pixel[:] = pixel
    K.init_paths(n, u, cam.width, camera_constants(cam), np.asarray(cam.origin, np.float32), np.float32([0, 0]), ps)
    O, D, beta, acc, prev_pdf = ps.O, ps.D, ps.beta, ps.acc, ps.prev_pdf
    assert np.array_equal(D, camera_rays(cam, pixel, u[:, 0], u[:, 1]).T)
    assert np.array_equal(O, np.broadcast_to(np.float32(cam.origin), O.shape))
    assert (beta == 1).all() and (acc == 0).all() and (prev_pdf == 1).all()

    rad = np.random.default_rng(3).normal(size=(n, 3)).astype(np.float32)
    rad[5, 1] = np.nan
    rad[7, 0] = np.inf
    sums, count = np.zeros((24 * 16, 3)), np.zeros(24 * 16, np.int64)
    K.accumulate(rad, pixel, sums, count)
    finite = np.isfinite(rad).all(axis=1)
    for c in range(3):
        want = np.bincount(pixel, weights=np.where(finite, rad[:, c].astype(np.float64), 0.0))
        assert np.array_equal(sums[:, c], want)
    assert np.array_equal(count, np.bincount(pixel, weights=finite).astype(np.int64))


def test_concurrent_renders_share_the_cached_scene():
    # two renders of one scene on two threads (each with 2 chunk threads) use one
    # cached SceneData: same images as sequential renders, ray counts kept apart
    from concurrent.futures import ThreadPoolExecutor

    from harness.renderers.embree import tracer as T

    sc = load_scene("cornell-box", resolution=(20, 12))
    want = [render(sc, spp=6, seed=s, threads=1) for s in (1, 2)]
    renderers = [get_renderer("embree", threads=2, chunk_size=96) for _ in range(2)]
    stats = [T.RayStats() for _ in renderers]
    with ThreadPoolExecutor(2) as ex:
        got = list(
            ex.map(lambda rs: rs[0].render(sc, "random", {}, 6, rs[1], ray_stats=rs[2]), zip(renderers, (1, 2), stats))
        )
    for w, g, st in zip(want, got, stats):
        assert np.array_equal(w.pixels, g.pixels)
        assert st.ray_count == w.metadata["rays"] == g.metadata["rays"]


# sha256 of the float32 pixels of 32x32, 8 spp, seed 3 renders (threads=2, chunk 4096),
# recorded before the kernels took named records (PathState, ShadowRays, SceneTables):
# a restructuring of the tracer must leave every bit of these images in place.  An
# intended image change bumps TRACER_VERSION and re-records them.
PINNED_IMAGES = {
    ("cornell-box", "random", None): "c95c774ce8b3a7630c690a321f0ecd80117460c2304f9e64da8390010b280496",
    ("cornell-box", "sobol", 12): "f7a3a13da783f927d4df690b91c6d0c4f73f2606c114b4e640a936ccfc7003ab",
    ("soft-shadow", "random", None): "ea347f9d3d3355f8c9d0323191b8e1a36e60930f84e69732d3c92ccff44d94d8",
    ("checker-plane", "halton", None): "a64e42eb7a0b0e1cc48493f3910daf46ebed986cb8e12a81e030aa3a6aa0ac2f",
}


@pytest.mark.parametrize("name, sampler, max_depth", list(PINNED_IMAGES))
def test_images_pinned_bit_for_bit(name, sampler, max_depth):
    import hashlib

    sc = load_scene(name, resolution=32, max_depth=max_depth, rr_depth=2 if max_depth else None)
    img = render(sc, sampler, spp=8, seed=3, threads=2, chunk_size=4096)
    got = hashlib.sha256(np.ascontiguousarray(img.pixels).tobytes()).hexdigest()
    assert got == PINNED_IMAGES[name, sampler, max_depth]


def test_kernel_records_are_named_and_layout_defined_once():
    # the kernels take named records, and a bounce's sample columns are the block
    # offsets of layout.py (one definition): column c of u is offset c
    from harness.renderers.embree import state

    assert state.PathState._fields[:4] == ("pixel", "index", "O", "D")
    ps, sr = state.allocate(5)
    assert ps.O.shape == (5, 3) and ps.lane.dtype == np.int64 and sr.tfar.shape == (5,)
    assert list(layout.bounce_offsets(True)) == list(range(layout.BOUNCE_STRIDE))
    assert list(layout.bounce_offsets(False)) == list(range(layout.RUSSIAN_ROULETTE))
    src = (Path(state.__file__).parent / "kernels.py").read_text()
    assert "from .tracer" not in src and "import tracer" not in src
