"""Embree's non-robust triangle test (``tracer.EMBREE_ROBUST = False``) against the robust one.

The tracer builds its BVH without Embree's robust (watertight) flag, as Mitsuba does.
The two modes differ only on rays that meet a triangle edge up to float32 rounding
(which of the two triangles sharing it is hit, or whether a ray slips through or
grazes it); these tests replay every ray of real renders of the built-in scenes
through both and check that differences are that rare and only at edges.
"""

from __future__ import annotations

import numpy as np
import pytest

from harness.renderers import get_renderer
from harness.renderers.embree import tracer
from harness.scenes import load_scene


def _query(sd, query, o, d, tfar):
    if query == "INTERSECT":
        return sd.embree.run(o, d)
    return sd.embree.run(o, d, dists=tfar, query="OCCLUDED")


def test_tracer_builds_the_non_robust_bvh():
    assert tracer.EMBREE_ROBUST is False


def _min_barycentric(sd, t, o, d):
    """Smallest barycentric coordinate of ray (o, d)'s crossing of triangle ``t`` (float64)."""
    o, d = o.astype(np.float64), d.astype(np.float64)
    v0, e1, e2 = (a[t].astype(np.float64) for a in (sd.v0, sd.e1, sd.e2))
    p = np.cross(d, e2)
    det = e1 @ p
    s = o - v0
    u = (s @ p) / det
    v = (d @ np.cross(s, e1)) / det
    return min(u, v, 1 - u - v)


@pytest.mark.parametrize(
    "name,resolution,spp", [("cornell-box", 32, 64), ("checker-plane", 32, 16), ("soft-shadow", 32, 16)]
)
def test_recorded_rays_hit_the_same_triangles_as_robust_mode(name, resolution, spp, monkeypatch):
    sc = load_scene(name, resolution=resolution)
    r = get_renderer("embree", threads=1)
    stats = tracer.RayStats(record_budget=10**7)
    r.render(sc, "random", {}, spp, 0, ray_stats=stats)
    recorded, fast = stats.recorded, tracer.scene_data(sc)
    assert {q for q, *_ in recorded} == {"INTERSECT", "OCCLUDED"}
    monkeypatch.setattr(tracer, "EMBREE_ROBUST", True)
    robust = tracer.SceneData(sc)  # uncached: the scene cache keeps the fast one
    n, differ = 0, 0
    for query, o, d, tfar in recorded:
        a, b = _query(fast, query, o, d, tfar), _query(robust, query, o, d, tfar)
        for i in np.flatnonzero(a != b):
            differ += 1
            # Measured (Cornell box 64^2, 512 spp, 12.6 M rays): 4 ids differ, each a
            # triangle met within 9e-5 (barycentric) of an edge: 2 ties between the two
            # triangles sharing an edge, a ray leaving a corner, a grazing shadow ray.
            # 1e-3 leaves 10x room; an occlusion id is 0 in embreex, so only
            # intersection ids can be located.
            if query == "INTERSECT":
                for t in (a[i], b[i]):
                    if t >= 0:
                        assert abs(_min_barycentric(fast, t, o[i], d[i])) < 1e-3, (name, t)
        n += len(o)
    assert n == stats.ray_count  # every ray of the render was compared
    # measured rate 3e-7 (4 of 12.6 M); 1e-5 would flag a systematic difference
    assert differ <= 1e-5 * n, (differ, n)


def test_rays_through_a_shared_edge_hit_one_of_its_triangles():
    # The documented difference: a ray aimed exactly at the diagonal shared by a quad's
    # two triangles may be reported on either triangle (same distance), in either mode;
    # it never falls through the crack on this flat quad.
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    tri = np.float32([[[-1, -1, 0], [1, -1, 0], [1, 1, 0]], [[-1, -1, 0], [1, 1, 0], [-1, 1, 0]]])
    rng = np.random.default_rng(0)
    n = 20000
    t = rng.uniform(-0.99, 0.99, n).astype(np.float32)
    target = np.stack([t, t, np.zeros(n, np.float32)], 1)
    org = rng.uniform(-3, 3, (n, 3)).astype(np.float32)
    org[:, 2] = np.abs(org[:, 2]) + 0.5
    d = (target - org).astype(np.float64)
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    for robust in (True, False):
        sc = rtcs.EmbreeScene(robust=robust)
        TriangleMesh(sc, tri)
        ids = sc.run(org, d)
        assert set(np.unique(ids)) <= {0, 1}, robust
