"""Wavefront unidirectional path tracer over numpy arrays and Embree (embreex).

All paths of a chunk advance together, bounce by bounce: one Embree call intersects
every live path, one shades them, one traces all shadow rays.  The estimator matches
Mitsuba 3's ``path`` integrator in expectation: next-event estimation on area lights
and BSDF sampling combined by multiple importance sampling with the power heuristic
[Veach & Guibas 1995], cosine-weighted diffuse sampling, Russian roulette from
``rr_depth`` with survival probability ``min(max(throughput), 0.95)``, and
``max_depth`` counting path segments (1: emitters seen directly; 2: direct light).

Every random decision reads the shared sampler at the fixed dimension given by
:mod:`harness.renderers.embree.layout`.

References
----------
.. [1] E. Veach, L. J. Guibas, "Optimally Combining Sampling Techniques for Monte
   Carlo Rendering", SIGGRAPH 1995.
.. [2] P. Shirley, K. Chiu, "A Low Distortion Map Between Disk and Square",
   Journal of Graphics Tools 2(3), 1997.
.. [3] T. Duff et al., "Building an Orthonormal Basis, Revisited", JCGT 6(1), 2017.
.. [4] S. Laine, T. Karras, T. Aila, "Megakernels Considered Harmful: Wavefront Path
   Tracing on GPUs", HPG 2013.
"""
from __future__ import annotations

import numpy as np

from . import layout as L

# Mitsuba 3's float32 ray epsilons (math::RayEpsilon = 1500 ulp(1), ShadowEpsilon = 10x):
# secondary rays start off the surface by (1 + max|p|) * RAY_EPS along the normal, and
# shadow rays stop SHADOW_EPS short of the light point, so neither re-hits its own surface.
RAY_EPS = np.float32(1500 * 2.0 ** -23 / 2)
SHADOW_EPS = np.float32(10 * RAY_EPS)
INV_PI = np.float32(1 / np.pi)


def _dot(a, b):
    return np.einsum("ij,ij->i", a, b)


def coordinate_frames(n: np.ndarray):
    """Tangents (s, t) with (s, t, n) orthonormal, Duff et al. 2017 (Mitsuba's coordinate_system)."""
    n = n.astype(np.float64)
    sign = np.where(n[:, 2] >= 0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    s = np.stack([1 + sign * n[:, 0] ** 2 * a, sign * b, -sign * n[:, 0]], axis=1)
    t = np.stack([b, sign + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return s.astype(np.float32), t.astype(np.float32)


def square_to_cosine_hemisphere(u: np.ndarray):
    """Concentric disk map [2] lifted to the hemisphere; returns local (x, y, z) and pdf z/pi."""
    x = 2 * u[:, 0] - 1
    y = 2 * u[:, 1] - 1
    ax, ay = np.abs(x), np.abs(y)
    big_x = ax > ay
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(big_x, x, y)
        phi = np.where(big_x, np.float32(np.pi / 4) * (y / x),
                       np.float32(np.pi / 2) - np.float32(np.pi / 4) * (x / y))
    phi = np.where((ax == 0) & (ay == 0), np.float32(0), phi)
    dx = r * np.cos(phi)
    dy = r * np.sin(phi)
    z = np.sqrt(np.maximum(1 - dx * dx - dy * dy, 0))
    return dx, dy, z


class SceneData:
    """The scene flattened to per-triangle arrays plus one Embree BVH."""

    def __init__(self, scene):
        from embreex import rtcore_scene as rtcs
        from embreex.mesh_construction import TriangleMesh

        from harness.scenes.spec import Checkerboard

        tris, shape_of, uvs = [], [], []
        albedo, checker_id, le = [], [], []
        self.checkers: list[Checkerboard] = []
        emitter_shapes = []
        for i, sh in enumerate(scene.shapes):
            f = sh.faces
            tris.append(sh.vertices[f])
            nf = len(f)
            shape_of.append(np.full(nf, i, np.int32))
            uvs.append(sh.uv[f] if sh.uv is not None else np.zeros((nf, 3, 2), np.float32))
            if isinstance(sh.material, Checkerboard):
                checker_id.append(np.full(nf, len(self.checkers), np.int32))
                self.checkers.append(sh.material)
                albedo.append(np.zeros((nf, 3), np.float32))
            else:
                checker_id.append(np.full(nf, -1, np.int32))
                albedo.append(np.tile(np.asarray(sh.material.albedo, np.float32), (nf, 1)))
            le.append(np.tile(sh.emitter if sh.emitter is not None else np.zeros(3, np.float32), (nf, 1)))
            if sh.emitter is not None and np.any(sh.emitter > 0):
                emitter_shapes.append(i)
        tri = np.concatenate(tris).astype(np.float32)          # (F, 3, 3)
        self.num_triangles = len(tri)
        self.v0 = np.ascontiguousarray(tri[:, 0])
        self.e1 = np.ascontiguousarray(tri[:, 1] - tri[:, 0])
        self.e2 = np.ascontiguousarray(tri[:, 2] - tri[:, 0])
        cross = np.cross(self.e1.astype(np.float64), self.e2.astype(np.float64))
        area = 0.5 * np.linalg.norm(cross, axis=1)
        self.normal = (cross / (2 * area[:, None])).astype(np.float32)
        self.tan_s, self.tan_t = coordinate_frames(self.normal)
        self.shape_of = np.concatenate(shape_of)
        self.uv = np.concatenate(uvs).astype(np.float32)
        self.albedo = np.concatenate(albedo)
        self.checker_id = np.concatenate(checker_id)
        self.has_checker = bool(self.checkers)
        self.le = np.concatenate(le).astype(np.float32)
        self.num_emitters = len(emitter_shapes)
        self.is_emitter = np.isin(self.shape_of, emitter_shapes) & np.any(self.le > 0, axis=1)

        # Emitter sampling: uniform choice of the emitter (as Mitsuba's Scene::sample_emitter),
        # then a triangle in proportion to its area, then a uniform point on it; the area
        # density over the chosen shape is 1 / A_shape.  cdf_shift holds emitter e's
        # normalized cumulative triangle areas shifted by e, so u * num_emitters finds both
        # the emitter (integer part) and the triangle (fraction, reused) in one search.
        self.pdf_area = np.zeros(self.num_triangles, np.float32)
        cdfs, ids, starts, ends = [], [], [], []
        for e, i in enumerate(emitter_shapes):
            t_ids = np.nonzero(self.shape_of == i)[0]
            a = area[t_ids]
            total = a.sum()
            self.pdf_area[t_ids] = 1.0 / (self.num_emitters * total)
            c = np.cumsum(a) / total
            c[-1] = 1.0
            starts.append(len(np.concatenate(ids)) if ids else 0)
            cdfs.append(e + c)
            ids.append(t_ids)
            ends.append(starts[-1] + len(t_ids))
        self.light_cdf = np.concatenate(cdfs)
        self.light_tri = np.concatenate(ids).astype(np.int32)
        self.light_start = np.asarray(starts, np.int64)
        self.light_end = np.asarray(ends, np.int64)

        self.embree = rtcs.EmbreeScene()
        TriangleMesh(self.embree, tri)
        self.ray_count = 0
        self.embree_seconds = 0.0

    # -- Embree calls (timed: the benchmark reports the share of wall time inside them)
    def intersect(self, o, d):
        import time

        t0 = time.perf_counter()
        r = self.embree.run(o, d, output=1)
        self.embree_seconds += time.perf_counter() - t0
        self.ray_count += len(o)
        return r

    def occluded(self, o, d, tfar):
        import time

        t0 = time.perf_counter()
        r = self.embree.run(o, d, dists=tfar, query="OCCLUDED")
        self.embree_seconds += time.perf_counter() - t0
        self.ray_count += len(o)
        return r != -1

    def surface_albedo(self, tri, bu, bv):
        a = self.albedo[tri]
        if self.has_checker:
            cid = self.checker_id[tri]
            for k, chk in enumerate(self.checkers):
                m = cid == k
                if m.any():
                    uvt = self.uv[tri[m]]
                    uv = (uvt[:, 0] * (1 - bu[m] - bv[m])[:, None] + uvt[:, 1] * bu[m][:, None]
                          + uvt[:, 2] * bv[m][:, None])
                    a[m] = chk.eval(uv)
        return a


def camera_rays(camera, pixel, u):
    """Primary rays of Mitsuba's ``perspective`` sensor for film samples ``pixel + u``.

    Film position (fx, fy) in [0,1)^2 maps to camera-space direction
    ``((1 - 2 fx) tan(fov_x/2), (1 - 2 fy) tan(fov_x/2) / aspect, 1)`` in the
    (left, up, forward) look-at frame.
    """
    w, h = camera.width, camera.height
    x = (pixel % w).astype(np.float64)
    y = (pixel // w).astype(np.float64)
    fx = (x + u[:, 0]) / w
    fy = (y + u[:, 1]) / h
    tx = np.tan(np.radians(camera.x_fov()) / 2)
    aspect = w / h
    local = np.stack([(1 - 2 * fx) * tx, (1 - 2 * fy) * tx / aspect, np.ones_like(fx)], axis=1)
    d = local @ camera.frame().T
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.broadcast_to(np.asarray(camera.origin, np.float32), d.shape)
    return np.ascontiguousarray(o, dtype=np.float32), np.ascontiguousarray(d, dtype=np.float32)


def trace_chunk(sd: SceneData, camera, integrator, sampler, pixel, index):
    """Radiance (N, 3) float32 of the paths (pixel, index); NaN/Inf left in place."""
    n = len(pixel)
    radiance = np.zeros((n, 3), np.float32)
    lane = np.arange(n)
    o, d = camera_rays(camera, pixel, sampler.sample_2d(pixel, index, L.PIXEL_X))
    beta = np.ones((n, 3), np.float32)
    prev_pdf = np.ones(n, np.float32)
    max_depth = integrator.max_depth
    rr_depth = integrator.rr_depth
    depth = 0
    while len(lane):
        r = sd.intersect(o, d)
        tri = r["primID"]
        hit = tri >= 0
        if not hit.all():
            lane, pixel, index, d, beta, prev_pdf, tri = (
                a[hit] for a in (lane, pixel, index, d, beta, prev_pdf, tri))
            r = {k: r[k][hit] for k in ("u", "v", "tfar")}
        if not len(lane):
            break
        ng = sd.normal[tri]
        cos_o = -_dot(ng, d)
        # emitter hit: one-sided; MIS-weighted against NEE except on the camera ray
        em = sd.is_emitter[tri] & (cos_o > 0)
        if em.any():
            le = sd.le[tri[em]]
            if depth == 0:
                radiance[lane[em]] += beta[em] * le
            else:
                t = r["tfar"][em]
                pdf_em = sd.pdf_area[tri[em]] * t * t / cos_o[em]
                pb = prev_pdf[em]
                w = pb * pb / (pb * pb + pdf_em * pdf_em)
                radiance[lane[em]] += beta[em] * (w[:, None] * le)
        if max_depth >= 0 and depth + 1 >= max_depth:
            break

        bu, bv = r["u"], r["v"]
        p = sd.v0[tri] + bu[:, None] * sd.e1[tri] + bv[:, None] * sd.e2[tri]
        side = np.where(cos_o >= 0, np.float32(1), np.float32(-1))
        ns = ng * side[:, None]
        albedo = sd.surface_albedo(tri, bu, bv)
        eps = (1 + np.abs(p).max(axis=1)) * RAY_EPS
        po = p + ns * eps[:, None]

        # next-event estimation
        uc = sampler.sample(pixel, index, L.bounce_dim(depth, L.LIGHT_CHOICE))
        up = sampler.sample_2d(pixel, index, L.bounce_dim(depth, L.LIGHT_POINT))
        x = uc.astype(np.float64) * sd.num_emitters
        e = np.minimum(x.astype(np.int64), sd.num_emitters - 1)
        k = np.searchsorted(sd.light_cdf, x, side="right")
        k = np.clip(k, sd.light_start[e], sd.light_end[e] - 1)
        lt = sd.light_tri[k]
        sq = np.sqrt(np.maximum(1 - up[:, 0], 0))
        b1 = 1 - sq
        b2 = up[:, 1] * sq
        y = sd.v0[lt] + b1[:, None] * sd.e1[lt] + b2[:, None] * sd.e2[lt]
        wv = y - po
        dist2 = _dot(wv, wv)
        dist = np.sqrt(dist2)
        with np.errstate(divide="ignore", invalid="ignore"):
            wi = wv / dist[:, None]
        cos_l = -_dot(sd.normal[lt], wi)
        cos_x = _dot(ns, wi)
        ok = (cos_l > 0) & (cos_x > 0) & (dist > 0)
        if ok.any():
            sel = np.nonzero(ok)[0]
            vis = ~sd.occluded(np.ascontiguousarray(po[sel]), np.ascontiguousarray(wi[sel]),
                               (dist[sel] * (1 - SHADOW_EPS)).astype(np.float32))
            sel = sel[vis]
            if len(sel):
                pdf_em = sd.pdf_area[lt[sel]] * dist2[sel] / cos_l[sel]
                pb = cos_x[sel] * INV_PI
                w = pdf_em * pdf_em / (pdf_em * pdf_em + pb * pb)
                # f * cos / pdf_em * w with f = albedo / pi
                scale = (pb / pdf_em * w)[:, None]
                radiance[lane[sel]] += beta[sel] * albedo[sel] * sd.le[lt[sel]] * scale

        # BSDF sampling: cosine-weighted in the frame of the (unflipped) face normal,
        # mirrored to the incoming side as Mitsuba's twosided BSDF does.
        ub = sampler.sample_2d(pixel, index, L.bounce_dim(depth, L.BSDF_DIR))
        lx, ly, lz = square_to_cosine_hemisphere(ub)
        d = (lx[:, None] * sd.tan_s[tri] + ly[:, None] * sd.tan_t[tri] + lz[:, None] * ns)
        prev_pdf = lz * INV_PI
        beta = beta * albedo
        o = po
        depth += 1
        alive = beta.max(axis=1) > 0
        if depth >= rr_depth:
            q = np.minimum(beta.max(axis=1), np.float32(0.95))
            urr = sampler.sample(pixel, index, L.bounce_dim(depth - 1, L.RUSSIAN_ROULETTE))
            alive &= urr < q
            beta = beta / np.where(q > 0, q, 1)[:, None]
        if not alive.all():
            lane, pixel, index, o, d, beta, prev_pdf = (
                a[alive] for a in (lane, pixel, index, o, d, beta, prev_pdf))
        o = np.ascontiguousarray(o, dtype=np.float32)
        d = np.ascontiguousarray(d, dtype=np.float32)
    return radiance
