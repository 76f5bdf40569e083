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

import threading
import time

import numpy as np

from . import layout as L

# Mitsuba 3's float32 ray epsilons (RayEpsilon = 1500 * 2^-24, ShadowEpsilon = 10x that):
# secondary rays start off the surface by (1 + max|p|) * RAY_EPS along the normal, and
# shadow rays stop SHADOW_EPS short of the light point, so neither re-hits its own surface.
RAY_EPS = np.float32(1500 * 2.0 ** -24)
SHADOW_EPS = np.float32(10 * RAY_EPS)
INV_PI = np.float32(1 / np.pi)


def coordinate_frames(n: np.ndarray):
    """Tangents (s, t) with (s, t, n) orthonormal, Duff et al. 2017 (Mitsuba's coordinate_system)."""
    n = n.astype(np.float64)
    sign = np.where(n[:, 2] >= 0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    s = np.stack([1 + sign * n[:, 0] ** 2 * a, sign * b, -sign * n[:, 0]], axis=1)
    t = np.stack([b, sign + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return s.astype(np.float32), t.astype(np.float32)


def _select(m, a, b):
    """``where(m, a, b)`` for float32 arrays, ``m`` = -(condition) as uint32: exact, branch-free."""
    ab, bb = a.view(np.uint32), b.view(np.uint32)
    return (bb ^ ((ab ^ bb) & m)).view(np.float32)


def square_to_cosine_hemisphere(u0: np.ndarray, u1: np.ndarray):
    """Concentric disk map [2] lifted to the hemisphere; returns local (x, y, z), pdf z/pi.

    Branch-free: the two wedges of the map are chosen by bit masks (exact), which is
    several times faster than ``np.where`` on random conditions; in-place arithmetic
    keeps the temporaries few (this runs on every path vertex).
    """
    f32 = np.float32
    x = u0 * f32(2)
    x -= 1
    y = u1 * f32(2)
    y -= 1
    m = -((np.abs(x) > np.abs(y)).view(np.uint8).astype(np.uint32))  # |x| > |y| wedge
    r = _select(m, x, y)
    other = _select(m, y, x)
    t = other / (r + (r == 0))                     # r = 0 only at the center: t = 0
    t *= f32(np.pi / 4)
    phi = _select(m, t, f32(np.pi / 2) - t)        # phi = pi/4 y/x, or pi/2 - pi/4 x/y
    dx = np.cos(phi)
    dx *= r
    dy = np.sin(phi)
    dy *= r
    z = dx * dx
    np.subtract(1, z, out=z)
    z -= dy * dy
    np.maximum(z, 0, out=z)
    np.sqrt(z, out=z)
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
        # density over the chosen shape is 1 / A_shape.  light_cdf holds emitter e's
        # normalized cumulative triangle areas shifted by e, so u * num_emitters finds both
        # the emitter (integer part) and the triangle (fraction, reused) in one search.
        self.pdf_area = np.zeros(self.num_triangles, np.float32)
        cdfs, ids, starts, ends = [], [], [], []
        offset = 0
        for e, i in enumerate(emitter_shapes):
            t_ids = np.nonzero(self.shape_of == i)[0]
            a = area[t_ids]
            total = a.sum()
            self.pdf_area[t_ids] = 1.0 / (self.num_emitters * total)
            c = np.cumsum(a) / total
            c[-1] = 1.0
            cdfs.append(e + c)
            ids.append(t_ids)
            starts.append(offset)
            offset += len(t_ids)
            ends.append(offset)
        self.light_cdf = np.concatenate(cdfs)
        self.light_tri = np.concatenate(ids).astype(np.int32)
        self.light_start = np.asarray(starts, np.int64)
        self.light_end = np.asarray(ends, np.int64)

        self.embree = rtcs.EmbreeScene()
        TriangleMesh(self.embree, tri)
        self.ray_count = 0
        self._lock = threading.Lock()
        self.embree_seconds = 0.0
        self.embree_cpu_seconds = 0.0
        # benchmarks set this to a ray budget to keep copies of the traced batches
        self.record_budget = 0
        self.recorded: list[tuple] = []

        # Packed per-triangle tables (rows = attributes, columns = triangles): one
        # np.take gathers everything shading needs for a batch of hits.
        self.normal_t = np.ascontiguousarray(self.normal.T)                       # (3, F)
        self.shade_table = np.ascontiguousarray(np.concatenate(
            [self.tan_s.T, self.tan_t.T, self.albedo.T], axis=0), dtype=np.float32)  # (9, F)
        self.le_t = np.ascontiguousarray(self.le.T)                               # (3, F)
        lt = self.light_tri
        self.light_table = np.ascontiguousarray(np.concatenate(
            [self.v0[lt].T, self.e1[lt].T, self.e2[lt].T, self.normal[lt].T,
             self.pdf_area[lt][None], self.le[lt].T], axis=0), dtype=np.float32)  # (16, L)
        # common case (one planar emitter, or several with one normal/radiance/density):
        # only the triangle corners vary per light sample
        lt_rows = self.light_table[9:16]
        self.light_uniform = bool(np.all(lt_rows == lt_rows[:, :1]))
        self.light_geom = np.ascontiguousarray(self.light_table[0:9])
        self.light_const = np.ascontiguousarray(self.light_table[9:16, :1])   # (7, 1)
        self.light_geom_bits = self.light_geom.view(np.uint32)

    # -- Embree calls (timed: the benchmark reports the share of wall time inside them)
    def _count(self, rays, seconds, cpu_seconds):
        # chunks are traced from several threads: += on attributes is not atomic
        with self._lock:
            self.ray_count += rays
            self.embree_seconds += seconds
            self.embree_cpu_seconds += cpu_seconds

    def intersect_aos(self, o, d):
        """Closest hits of rays given as (N, 3) C-contiguous float32 arrays (Embree's layout)."""
        t0, c0 = time.perf_counter(), time.thread_time()
        r = self.embree.run(o, d, output=1)
        self._count(len(o), time.perf_counter() - t0, time.thread_time() - c0)
        if self.record_budget > 0:
            self._record("INTERSECT", o, d, None)
        return r

    def occluded_aos(self, o, d, tfar):
        """Occlusion of rays given as (N, 3) C-contiguous float32 arrays with lengths ``tfar``."""
        t0, c0 = time.perf_counter(), time.thread_time()
        r = self.embree.run(o, d, dists=tfar, query="OCCLUDED")
        self._count(len(o), time.perf_counter() - t0, time.thread_time() - c0)
        if self.record_budget > 0:
            self._record("OCCLUDED", o, d, tfar)
        return r != -1

    def _record(self, query, o, d, tfar):
        n = min(len(o), self.record_budget)
        self.record_budget -= n
        self.recorded.append((query, o[:n].copy(), d[:n].copy(),
                              None if tfar is None else np.array(tfar[:n], np.float32)))

    def apply_textures(self, albedo, tri, bu, bv):
        """Overwrite ``albedo`` (3, N) where the hit triangle has a checkerboard."""
        if not self.has_checker:
            return albedo
        cid = self.checker_id[tri]
        for k, chk in enumerate(self.checkers):
            m = np.flatnonzero(cid == k)
            if len(m):
                uvt = self.uv[tri[m]]
                a, b = bu[m][:, None], bv[m][:, None]
                uv = uvt[:, 0] * (1 - a - b) + uvt[:, 1] * a + uvt[:, 2] * b
                albedo[:, m] = chk.eval(uv).T
        return albedo


def camera_rays(camera, pixel, u0, u1):
    """Primary ray directions (3, N) of Mitsuba's ``perspective`` sensor at film ``pixel + u``.

    Film position (fx, fy) in [0,1)^2 maps to camera-space direction
    ``((1 - 2 fx) tan(fov_x/2), (1 - 2 fy) tan(fov_x/2) / aspect, 1)`` in the
    (left, up, forward) look-at frame.
    """
    w, h = camera.width, camera.height
    f32 = np.float32
    x = (pixel % np.uint32(w)).astype(f32)
    y = (pixel // np.uint32(w)).astype(f32)
    tx = np.tan(np.radians(camera.x_fov()) / 2)
    cx = f32(tx) - (x + u0) * f32(2 * tx / w)
    cy = f32(tx / (w / h)) - (y + u1) * f32(2 * tx / (w / h) / h)
    fr = camera.frame().astype(f32)       # columns: left, up, forward
    d = fr[:, 0:1] * cx + fr[:, 1:2] * cy + fr[:, 2:3]
    d *= 1 / np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    return d


def _dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _max3(a):
    return np.maximum(np.maximum(a[0], a[1]), a[2])


def choose_light_triangle(sd: SceneData, uc: np.ndarray) -> np.ndarray:
    """Index into ``sd.light_tri`` for light-choice samples ``uc`` in [0, 1).

    The integer part of ``uc * num_emitters`` picks the emitter uniformly (Mitsuba's
    ``Scene::sample_emitter``), its fraction picks a triangle of that emitter in
    proportion to area (sample reuse), so the density over the emitter is 1 / A.
    """
    n_em = sd.num_emitters
    if len(sd.light_tri) == 1:
        return np.zeros(len(uc), np.intp)
    x = uc.astype(np.float64) * n_em
    if len(sd.light_cdf) <= 16:
        # searchsorted(side="right") = number of cdf entries <= x; a few comparisons
        # beat the binary search's per-call cost on small tables
        k = np.zeros(len(x), np.intp)
        for c in sd.light_cdf[:-1]:
            k += x >= c
    else:
        k = np.searchsorted(sd.light_cdf, x, side="right")
    if n_em > 1:
        e = np.minimum(x.astype(np.intp), n_em - 1)
        return np.clip(k, sd.light_start[e], sd.light_end[e] - 1)
    return np.minimum(k, len(sd.light_tri) - 1)


def _retire(out, acc, lane, dead):
    """Write the radiance of ending paths to their output rows (row-wise: faster than 2-D)."""
    rows = np.take(lane, dead)
    for c in range(3):
        # 1-D take + 1-D fancy store: ~2x faster than 2-D fancy indexing on both sides
        out[c][rows] = np.take(acc[c], dead)


_SIGN = np.uint32(0x80000000)


def _flip_to(ng, cos_o):
    """``ng * sign(cos_o)`` (sign bit of ``cos_o``, as ``copysign``) by one xor per row: exact."""
    s = cos_o.view(np.uint32) & _SIGN
    return (ng.view(np.uint32) ^ s).view(np.float32)


def _zero_unless(x, ok):
    """``where(ok, x, 0)`` for float32 ``x`` (NaN/Inf safe) by a bit mask: no mispredicted branches."""
    m = -(ok.view(np.uint8).astype(np.uint32))
    return (x.view(np.uint32) & m).view(np.float32)


def _light_vertices(sd: SceneData, k: np.ndarray):
    """Rows 0-8 (v0, e1, e2) of ``sd.light_geom`` for the chosen light triangles ``k``."""
    g = sd.light_geom
    nl = g.shape[1]
    if nl == 1:
        return g
    if nl <= 4:
        # A 9-row gather costs ~6x a bitwise pass: select by xor-telescoping instead,
        # out = g_0 ^ sum_{1 <= j <= k} (g_{j-1} ^ g_j) = g_k, exact (bit patterns).
        gb = sd.light_geom_bits
        out = None
        for j in range(1, nl):
            m = -((k >= j).view(np.uint8).astype(np.uint32))
            step = (gb[:, j - 1:j] ^ gb[:, j:j + 1]) & m
            out = step if out is None else out ^ step
        out ^= gb[:, :1]
        return out.view(np.float32)
    return np.take(g, k, axis=1)


def _aos(a, idx=None):
    """(3, N) rows -> (N, 3) C-contiguous float32 (Embree's ray layout), optionally at ``idx``."""
    o = np.stack((a[0], a[1], a[2]), axis=1)
    return o if idx is None else np.take(o, idx, axis=0)


def trace_chunk(sd: SceneData, camera, integrator, sampler, pixel, index, defer_misses=16):
    """Radiance (N, 3) float32 of the paths (pixel, index); NaN/Inf left in place.

    Path state is kept as (3, N) arrays (structure of arrays) and compacted after
    every bounce, so work is proportional to the live paths.  Each live path keeps
    its radiance in ``acc`` (aligned with the live lanes, so contributions are plain
    element-wise adds); a path's sum is written to its output row when it ends.
    """
    f32 = np.float32
    n = len(pixel)
    out = np.zeros((3, n), f32)
    lane = np.arange(n)
    D = camera_rays(camera, pixel, sampler.sample(pixel, index, L.PIXEL_X),
                    sampler.sample(pixel, index, L.PIXEL_Y))
    O = np.empty_like(D)
    O[:] = np.asarray(camera.origin, f32)[:, None]
    beta = np.ones((3, n), f32)
    acc = np.zeros((3, n), f32)
    prev_pdf = np.ones(n, f32)
    max_depth = integrator.max_depth
    rr_depth = integrator.rr_depth
    depth = 0
    # inf/NaN on lanes that are discarded (invalid light samples, q = 0, deferred
    # misses) is expected
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        while len(lane):
            r = sd.intersect_aos(_aos(O), _aos(D))
            tri = r["primID"]
            tfar, bu, bv = r["tfar"], r["u"], r["v"]
            hit = tri >= 0
            # the hit point from the ray (the offset below dwarfs its float32 error);
            # computed before any compaction, which then moves p instead of O
            p = D * tfar
            p += O
            deferred = False
            n_miss = len(hit) - np.count_nonzero(hit)
            if 0 < n_miss and n_miss * defer_misses <= len(hit):
                # Few misses: keep them in the batch (their shading is garbage, masked
                # out below) and drop them with the end-of-bounce compaction, saving
                # one full compaction of the path state.
                deferred = True
            elif n_miss:
                _retire(out, acc, lane, np.flatnonzero(~hit))
                idx = np.flatnonzero(hit)
                if not len(idx):
                    lane = lane[:0]
                    break
                tri, tfar = np.take(tri, idx), np.take(tfar, idx)
                if sd.has_checker:
                    bu, bv = np.take(bu, idx), np.take(bv, idx)
                lane, pixel, index, prev_pdf = (np.take(a, idx) for a in (lane, pixel, index, prev_pdf))
                p, D, beta, acc = (np.take(a, idx, axis=1) for a in (p, D, beta, acc))
            # np.take converts int32 indices to intp on every call: once here
            tri = tri.astype(np.intp)
            ng = np.take(sd.normal_t, tri, axis=1)
            cos_o = -_dot3(ng, D)
            # emitter hit: one-sided; MIS-weighted against NEE except on the camera ray
            em = np.take(sd.is_emitter, tri) & (cos_o > 0)
            if deferred:
                em &= hit
            ei = np.flatnonzero(em)
            if len(ei):
                te = tri[ei]
                le = np.take(sd.le_t, te, axis=1)
                if depth == 0:
                    acc[:, ei] += np.take(beta, ei, axis=1) * le
                else:
                    t = tfar[ei]
                    pdf_em = sd.pdf_area[te] * t * t / cos_o[ei]
                    pb = prev_pdf[ei]
                    w = pb * pb / (pb * pb + pdf_em * pdf_em)
                    acc[:, ei] += np.take(beta, ei, axis=1) * (w * le)
            if max_depth >= 0 and depth + 1 >= max_depth:
                break

            G = np.take(sd.shade_table, tri, axis=1)    # tangents and albedo
            ns = _flip_to(ng, cos_o)
            albedo = G[6:9]
            if sd.has_checker:
                albedo = sd.apply_textures(albedo, tri, bu, bv)
            ap = np.abs(p)
            m = np.maximum(ap[0], ap[1])
            np.maximum(m, ap[2], out=m)
            m += 1
            m *= RAY_EPS
            po = ns * m
            po += p
            # beta * albedo serves both the NEE contribution and the next throughput
            beta = beta * albedo

            # next-event estimation
            uc = sampler.sample(pixel, index, L.bounce_dim(depth, L.LIGHT_CHOICE))
            u1 = sampler.sample(pixel, index, L.bounce_dim(depth, L.LIGHT_POINT))
            u2 = sampler.sample(pixel, index, L.bounce_dim(depth, L.LIGHT_POINT) + 1)
            k = choose_light_triangle(sd, uc)
            if sd.light_uniform:
                LV = _light_vertices(sd, k)
                LC = sd.light_const
            else:
                LV = LC = np.take(sd.light_table, k, axis=1)
                LC = LC[9:16]
            sq = np.sqrt(np.maximum(1 - u1, 0))
            b1 = 1 - sq
            sq *= u2
            wv = LV[3:6] * b1
            wv += LV[6:9] * sq
            wv += LV[0:3]
            wv -= po
            dist2 = _dot3(wv, wv)
            dist = np.sqrt(dist2)
            wi = wv
            wi *= 1 / dist
            cos_l = -_dot3(LC[0:3], wi)
            cos_x = _dot3(ns, wi)
            ok = (cos_l > 0) & (cos_x > 0) & (dist > 0)
            if deferred:
                ok &= hit
            sel = np.flatnonzero(ok)
            if len(sel):
                dist *= 1 - SHADOW_EPS
                blocked = sd.occluded_aos(_aos(po, sel), _aos(wi, sel), np.take(dist, sel))
                ok[sel[blocked]] = False
                pdf_em = dist2 * LC[3]
                pdf_em /= cos_l
                pb = cos_x * INV_PI
                # f * cos / pdf_em * w_mis with f = albedo / pi, power heuristic:
                # (pb / pdf_em) * pdf_em^2 / (pdf_em^2 + pb^2) = pb pdf_em / (pdf_em^2 + pb^2)
                den = pdf_em * pdf_em
                den += pb * pb
                scale = pb * pdf_em
                scale /= den
                scale = _zero_unless(scale, ok)
                if LC.shape[1] == 1:
                    for c in range(3):
                        acc[c] += beta[c] * (scale * LC[4 + c, 0])
                else:
                    acc += beta * LC[4:7] * scale

            # BSDF sampling: cosine-weighted in the frame of the (unflipped) face normal,
            # mirrored to the incoming side as Mitsuba's twosided BSDF does.
            lx, ly, lz = square_to_cosine_hemisphere(
                sampler.sample(pixel, index, L.bounce_dim(depth, L.BSDF_DIR)),
                sampler.sample(pixel, index, L.bounce_dim(depth, L.BSDF_DIR) + 1))
            D = G[0:3] * lx
            D += G[3:6] * ly
            D += ns * lz
            prev_pdf = lz * INV_PI
            O = po
            depth += 1
            bmax = np.maximum(beta[0], beta[1])
            np.maximum(bmax, beta[2], out=bmax)
            alive = bmax > 0
            if deferred:
                alive &= hit
            if depth >= rr_depth:
                q = np.minimum(bmax, f32(0.95))
                urr = sampler.sample(pixel, index, L.bounce_dim(depth - 1, L.RUSSIAN_ROULETTE))
                alive &= urr < q
                beta /= q      # q = 0 only on lanes that die here
            if not alive.all():
                _retire(out, acc, lane, np.flatnonzero(~alive))
                idx = np.flatnonzero(alive)
                lane, pixel, index, prev_pdf = (np.take(a, idx) for a in (lane, pixel, index, prev_pdf))
                O, D, beta, acc = (np.take(a, idx, axis=1) for a in (O, D, beta, acc))
        if len(lane):
            out[:, lane] = acc
    return np.ascontiguousarray(out.T)
