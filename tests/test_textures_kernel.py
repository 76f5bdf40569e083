"""The compiled texture lookup reproduces the numpy definition bit for bit.

The tracer's images are pinned by hash (tests/test_tracer.py, tests/test_scene_features.py),
so the compiled lookup must give exactly the bits of the numpy one (``Checkerboard.eval``,
``Bitmap.eval`` at the barycentric interpolation of the hit triangles' texture
coordinates): equality is asserted with no tolerance, on random hits and on the
edges where rounding or wrapping could differ (texel centers and borders, the seam
at integer coordinates, negative coordinates, barycentric corners).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from harness.renderers.embree.textures import TextureTables, texture_albedo, texture_albedo_numpy
from harness.scenes import load_scene
from harness.scenes.spec import Bitmap, Checkerboard

f32 = np.float32


def _scene(rng):
    """Scene tables with one untextured triangle and one triangle per texture."""
    textures = [
        Checkerboard((0.4, 0.4, 0.4), (0.2, 0.1, 0.05)),
        Checkerboard((0.9, 0.5, 0.1), (0.3, 0.6, 0.7), (-3.5, 7.25), (0.3, -1.7)),
        Bitmap("a.png", rng.random((5, 7, 3), dtype=f32)),  # odd, non-square
        Bitmap("b.exr", rng.random((1, 4, 3), dtype=f32), (2.5, -0.75), True, (0.125, 0.6)),
        Bitmap("c.png", rng.random((16, 16, 3), dtype=f32), (8.0, 8.0)),
    ]
    n = 1 + len(textures)
    return SimpleNamespace(
        albedo=np.vstack([[0.25, 0.5, 0.75]] + [[0.0, 0.0, 0.0]] * len(textures)).astype(f32),
        checker_id=np.arange(-1, len(textures), dtype=np.int32),
        uv=rng.uniform(-2.5, 2.5, (n, 3, 2)).astype(f32),
        checkers=textures,
    )


def _edge_uv():
    """Texture coordinates on texel centers and borders of the bitmaps above, the
    checker seams, integers and their float32 neighbours, negatives."""
    vals = [0.0, -0.0, 0.5, 1.0, -1.0, 0.25, 2.0, -3.0]
    for w in (1, 4, 5, 7, 16, 128):
        vals += [i / w for i in range(-w, 2 * w + 1)] + [(i + 0.5) / w for i in range(-w, 2 * w)]
    v = np.asarray(vals, f32)
    v = np.concatenate([v, np.nextafter(v, f32(np.inf)), np.nextafter(v, f32(-np.inf))])
    return v


def test_kernel_equals_numpy_on_random_hits():
    rng = np.random.default_rng(7)
    sd = _scene(rng)
    n = 20000
    tri = rng.integers(0, len(sd.albedo), n).astype(np.int32)
    bu = rng.random(n, dtype=f32)
    bv = (rng.random(n, dtype=f32) * (f32(1) - bu)).astype(f32)
    # barycentric corners and edges
    bu[:300], bv[:300] = np.tile(np.asarray([[0, 0], [1, 0], [0, 1]], f32), (100, 1)).T
    got = texture_albedo(sd, tri, bu, bv)
    want = texture_albedo_numpy(sd, tri, bu, bv)
    assert got.dtype == want.dtype == f32 and got.shape == (n, 3)
    np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))
    # every texture and the untextured row were exercised
    assert set(np.unique(sd.checker_id[tri])) == set(range(-1, len(sd.checkers)))


def test_kernel_equals_numpy_on_edges_and_wrap():
    rng = np.random.default_rng(11)
    sd = _scene(rng)
    e = _edge_uv()
    u, v = np.meshgrid(e, e[::7])
    uv = np.stack([u.ravel(), v.ravel()], axis=1).astype(f32)
    n = len(uv)
    # each texel lookup taken at the corner bu = bv = 0, so uv is the triangle's first
    # vertex exactly: one triangle per (texture, lookup), via per-lookup uv rows
    k = len(sd.checkers)
    tid = np.repeat(np.arange(k, dtype=np.int32), n)
    big = SimpleNamespace(
        albedo=np.zeros((k * n, 3), f32),
        checker_id=tid,
        uv=np.repeat(np.tile(uv, (k, 1))[:, None, :], 3, axis=1).astype(f32),
        checkers=sd.checkers,
    )
    tri = np.arange(k * n, dtype=np.int32)
    z = np.zeros(k * n, f32)
    got = texture_albedo(big, tri, z, z)
    want = texture_albedo_numpy(big, tri, z, z)
    np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))
    # the lookups do reach the wrap-around (last texel blended with the first)
    assert (uv < 0).any() and (uv > 1).any()


def test_kernel_equals_numpy_on_the_dof_texture():
    """The built-in dof scene's sRGB-decoded 8-bit bitmap, as the loader decodes it."""
    scene = load_scene("dof", resolution=16)
    tex = [sh.material for sh in scene.shapes if isinstance(sh.material, (Bitmap, Checkerboard))]
    assert any(isinstance(t, Bitmap) for t in tex)
    rng = np.random.default_rng(3)
    n = 5000
    sd = SimpleNamespace(
        albedo=np.zeros((len(tex), 3), f32),
        checker_id=np.arange(len(tex), dtype=np.int32),
        uv=rng.uniform(-1.5, 2.5, (len(tex), 3, 2)).astype(f32),
        checkers=tex,
    )
    tri = rng.integers(0, len(tex), n).astype(np.int32)
    bu = rng.random(n, dtype=f32)
    bv = (rng.random(n, dtype=f32) * (f32(1) - bu)).astype(f32)
    np.testing.assert_array_equal(
        texture_albedo(sd, tri, bu, bv).view(np.uint32), texture_albedo_numpy(sd, tri, bu, bv).view(np.uint32)
    )


def test_empty_hits_and_bad_texels():
    sd = _scene(np.random.default_rng(0))
    e = np.zeros(0, np.int32)
    assert texture_albedo(sd, e, e.astype(f32), e.astype(f32)).shape == (0, 3)
    with pytest.raises(ValueError, match="bad.png"):
        TextureTables.pack([Bitmap("bad.png", np.zeros((2, 2, 4), f32))])
