"""Fused per-path kernels of the wavefront tracer, compiled with numba.

The work between two Embree calls is three loops over the live paths, each compiled once (``nogil=True``: chunks traced on several
threads run these kernels in parallel, as they do Embree's ``run``).

The kernels take the named records of :mod:`.state` (``PathState``, ``ShadowRays``,
``SceneTables``) and read a bounce's sample array by the offsets of :mod:`.layout`.
Every operation is float32 in the order the numpy oracles in
:mod:`harness.renderers.embree.reference` use (``square_to_cosine_hemisphere`` etc.),
except where a comment says otherwise; numba compiles without fast-math, so there is
no reassociation or FMA contraction and each lane's result depends on that lane
only: any chunk split or thread count gives the same bits.

The compiled code is cached next to this file (``cache=True``); where no cache
location is writable (read-only checkout without a writable home), the kernels are
compiled in memory on first use instead.

Measured and not adopted (cornell-box 256^2, 64 spp, one thread): ``fastmath`` (a
vectorized loop body and its scalar remainder could then round differently, so an
image would depend on the chunk size); LLVM does not vectorize these loops anyway
(it avoids the gathers from the per-triangle tables on this CPU); sorting rays by
origin cell and direction octant before Embree (Embree 7% faster per ray, the sort
costs as much); branch-free concentric-map wedges and one division fewer in the MIS
weight (no change); chunk sizes 4k-128k paths (2^15 best, 4k 20% slower).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from . import layout as L
from .constants import (INV_PI, ONE, ONE_MINUS_SHADOW_EPS, PI_2, PI_4, RAY_EPS, RR_MAX, TWO,
                        ZERO)

f32 = np.float32


def _jit(fn):
    """``numba.njit(nogil, cache)``, without the on-disk cache where none can be written."""
    opts = dict(nogil=True, error_model="numpy", boundscheck=False)
    try:
        return numba.njit(cache=True, **opts)(fn)
    except RuntimeError:
        # numba raises "cannot cache function ...: no locator available" at decoration
        # when neither __pycache__ nor the user cache directory is writable
        return numba.njit(**opts)(fn)


@_jit
def fmax(a, b):
    """``np.maximum`` on scalars: NaN if either is NaN (Python's ``max`` is order-dependent)."""
    return a if (a >= b or a != a) else b


@_jit
def cosine_hemisphere(u0, u1):
    """Concentric disk map lifted to the hemisphere (scalar version of the numpy reference)."""
    x = u0 * TWO - ONE
    y = u1 * TWO - ONE
    if abs(x) > abs(y):
        r = x
        t = y / (r + (ONE if r == ZERO else ZERO))
        t = t * PI_4
        phi = t
    else:
        r = y
        t = x / (r + (ONE if r == ZERO else ZERO))
        t = t * PI_4
        phi = PI_2 - t
    dx = np.float32(math.cos(phi)) * r
    dy = np.float32(math.sin(phi)) * r
    z = ONE - dx * dx
    z = z - dy * dy
    z = max(z, ZERO)
    return dx, dy, np.float32(math.sqrt(z))


@_jit
def cosine_hemisphere_array(u0, u1):
    """Kernel entry for tests: (3, N) directions from (N,) samples."""
    n = len(u0)
    out = np.empty((3, n), np.float32)
    for i in range(n):
        a, b, c = cosine_hemisphere(u0[i], u1[i])
        out[0, i] = a
        out[1, i] = b
        out[2, i] = c
    return out


@_jit
def choose_light(uc, n_em, light_cdf, light_start, light_end):
    """Index into the light-triangle table for one light-choice sample (oracle: reference.choose_light_triangle)."""
    nl = len(light_cdf)
    if nl == 1:
        return 0
    x = np.float64(uc) * n_em
    # searchsorted(side="right"): number of entries <= x (the last, n_em, exceeds x)
    if nl <= 16:
        # a branch-free count beats the binary search's mispredicted branches
        k = 0
        for c in range(nl - 1):
            k += np.int64(light_cdf[c] <= x)
    else:
        lo, hi = 0, nl
        while lo < hi:
            mid = (lo + hi) >> 1
            if light_cdf[mid] <= x:
                lo = mid + 1
            else:
                hi = mid
        k = lo
    if n_em > 1:
        e = min(int(x), n_em - 1)
        k = min(max(k, light_start[e]), light_end[e] - 1)
    else:
        k = min(k, nl - 1)
    return k


@_jit
def choose_light_array(uc, n_em, light_cdf, light_start, light_end):
    """Kernel entry for tests."""
    out = np.empty(len(uc), np.int64)
    for i in range(len(uc)):
        out[i] = choose_light(uc[i], n_em, light_cdf, light_start, light_end)
    return out


@_jit
def init_paths(n, u, width, cam, origin, ps):
    """Camera paths of Mitsuba's ``perspective`` sensor at film ``pixel + u`` (oracle: reference.camera_rays).

    ``cam`` = (c_x, s_x, c_y, s_y) float32 with film x -> ``c_x - (x + u0) s_x`` and
    y likewise, then the (left, up, forward) columns of the camera frame (3 x 3).
    """
    cx0, sx, cy0, sy = cam[0, 0], cam[0, 1], cam[0, 2], cam[0, 3]
    pixel, O, D, beta, acc = ps.pixel, ps.O, ps.D, ps.beta, ps.acc
    for i in range(n):
        x = np.float32(pixel[i] % width)
        y = np.float32(pixel[i] // width)
        cx = cx0 - (x + u[i, 0]) * sx
        cy = cy0 - (y + u[i, 1]) * sy
        dx = cam[1, 0] * cx + cam[1, 1] * cy + cam[1, 2]
        dy = cam[2, 0] * cx + cam[2, 1] * cy + cam[2, 2]
        dz = cam[3, 0] * cx + cam[3, 1] * cy + cam[3, 2]
        inv = ONE / np.float32(math.sqrt(dx * dx + dy * dy + dz * dz))
        D[i, 0], D[i, 1], D[i, 2] = dx * inv, dy * inv, dz * inv
        for c in range(3):
            O[i, c] = origin[c]
            beta[i, c] = ONE
            acc[i, c] = ZERO
        ps.prev_pdf[i] = ONE
        ps.lane[i] = i


@_jit
def accumulate(rad, pixel, acc, count):
    """Add path radiance (N, 3) to per-pixel float64 sums in sample order; non-finite samples add 0.

    Sequential additions from the sums' current values: the same sequence of float64
    additions as ``np.bincount`` / ``np.add.at`` in sample order, so pixel sums do not
    depend on how samples are split into chunks.
    """
    for i in range(len(pixel)):
        p = pixel[i]
        r0, r1, r2 = np.float64(rad[i, 0]), np.float64(rad[i, 1]), np.float64(rad[i, 2])
        if np.isfinite(r0) and np.isfinite(r1) and np.isfinite(r2):
            count[p] += 1
        else:
            r0 = r1 = r2 = 0.0
        acc[p, 0] += r0
        acc[p, 1] += r1
        acc[p, 2] += r2


@_jit
def hits(n, prim, depth, ps, out, st):
    """Retire missed paths, compact the hits to the front, add emitted radiance.

    On return, for the first ``m`` (returned) lanes: ``O`` holds the hit point
    ``o + t d``, ``tri`` the triangle, ``cos_o = -n_g . d`` (``D`` and ``prev_pdf`` are left
    stale: :func:`shade` overwrites them without reading them) and ``bu``, ``bv`` the
    barycentrics (``textured`` only).  Embree is asked for the triangle only (its
    cheapest query); the distance comes from that triangle's plane (``plane``: float64
    unit normal and offset), or with the barycentrics from a float64 Moeller-Trumbore
    test where textures need them.
    """
    O, D, beta, acc, prev_pdf, lane = ps.O, ps.D, ps.beta, ps.acc, ps.prev_pdf, ps.lane
    pixel, index, tri, cos_o, bu, bv = ps.pixel, ps.index, ps.tri, ps.cos_o, ps.bu, ps.bv
    v0, e1, e2, plane, normal = st.v0_f64, st.e1, st.e2, st.plane, st.normal
    is_emitter, le, pdf_area, textured = st.is_emitter, st.le, st.pdf_area, st.textured
    j = 0
    for i in range(n):
        t_id = prim[i]
        if t_id < 0:
            out[lane[i], 0] = acc[i, 0]
            out[lane[i], 1] = acc[i, 1]
            out[lane[i], 2] = acc[i, 2]
            continue
        ox, oy, oz = O[i, 0], O[i, 1], O[i, 2]
        dx, dy, dz = D[i, 0], D[i, 1], D[i, 2]
        if textured:
            # Moeller-Trumbore in float64 (the ray is known to hit this triangle): the
            # distance and the barycentrics the texture lookup needs
            ax, ay, az = np.float64(e1[t_id, 0]), np.float64(e1[t_id, 1]), np.float64(e1[t_id, 2])
            bx, by, bz = np.float64(e2[t_id, 0]), np.float64(e2[t_id, 1]), np.float64(e2[t_id, 2])
            ddx, ddy, ddz = np.float64(dx), np.float64(dy), np.float64(dz)
            px = ddy * bz - ddz * by
            py = ddz * bx - ddx * bz
            pz = ddx * by - ddy * bx
            inv = 1.0 / (ax * px + ay * py + az * pz)
            sx = np.float64(ox) - v0[t_id, 0]
            sy = np.float64(oy) - v0[t_id, 1]
            sz = np.float64(oz) - v0[t_id, 2]
            qx = sy * az - sz * ay
            qy = sz * ax - sx * az
            qz = sx * ay - sy * ax
            t = np.float32((bx * qx + by * qy + bz * qz) * inv)
            bu[j] = np.float32((sx * px + sy * py + sz * pz) * inv)
            bv[j] = np.float32((ddx * qx + ddy * qy + ddz * qz) * inv)
        else:
            # distance to the triangle's plane n . x = n . v0, in float64
            t = np.float32((plane[t_id, 3] - (plane[t_id, 0] * ox + plane[t_id, 1] * oy + plane[t_id, 2] * oz))
                           / (plane[t_id, 0] * dx + plane[t_id, 1] * dy + plane[t_id, 2] * dz))
        # hit point from the ray (the offset of the next ray dwarfs its float32 error)
        O[j, 0] = dx * t + ox
        O[j, 1] = dy * t + oy
        O[j, 2] = dz * t + oz
        nx, ny, nz = normal[t_id, 0], normal[t_id, 1], normal[t_id, 2]
        co = -(nx * dx + ny * dy + nz * dz)
        b0, b1, b2 = beta[i, 0], beta[i, 1], beta[i, 2]
        a0, a1, a2 = acc[i, 0], acc[i, 1], acc[i, 2]
        pp = prev_pdf[i]
        # emitter hit: one-sided; MIS-weighted against NEE except on the camera ray
        if is_emitter[t_id] and co > ZERO:
            if depth == 0:
                a0 += b0 * le[t_id, 0]
                a1 += b1 * le[t_id, 1]
                a2 += b2 * le[t_id, 2]
            else:
                pdf_em = pdf_area[t_id] * t * t / co
                w = pp * pp / (pp * pp + pdf_em * pdf_em)
                a0 += b0 * (w * le[t_id, 0])
                a1 += b1 * (w * le[t_id, 1])
                a2 += b2 * (w * le[t_id, 2])
        beta[j, 0], beta[j, 1], beta[j, 2] = b0, b1, b2
        acc[j, 0], acc[j, 1], acc[j, 2] = a0, a1, a2
        lane[j] = lane[i]
        pixel[j] = pixel[i]
        index[j] = index[i]
        tri[j] = t_id
        cos_o[j] = co
        j += 1
    return j


@_jit
def retire(n, ps, out):
    """Write the radiance of the first ``n`` paths to their output rows."""
    acc, lane = ps.acc, ps.lane
    for i in range(n):
        out[lane[i], 0] = acc[i, 0]
        out[lane[i], 1] = acc[i, 1]
        out[lane[i], 2] = acc[i, 2]


@_jit
def shade(m, ps, u, tex_albedo, st, sr):
    """Scatter at the hit points: next-event estimation and cosine-weighted BSDF sampling.

    For the first ``m`` lanes (as left by :func:`hits`): multiplies ``beta`` by the
    albedo, writes the valid light samples as shadow rays (``sr``, compacted; their
    unoccluded contribution in ``sr.contrib``) and replaces ``O``, ``D``, ``prev_pdf``
    with the next ray.  ``u`` holds the bounce's samples, column = block offset
    (:func:`layout.bounce_offsets`).  ``tex_albedo`` (m, 3) overrides the per-triangle albedo when
    it has rows (textured scenes).  Returns the number of shadow rays.
    """
    O, D, beta, prev_pdf, tri, cos_o = ps.O, ps.D, ps.beta, ps.prev_pdf, ps.tri, ps.cos_o
    normal, tan_s, tan_t, albedo = st.normal, st.tan_s, st.tan_t, st.albedo
    n_em, light_cdf, light_start, light_end = st.num_emitters, st.light_cdf, st.light_start, st.light_end
    light_table = st.light_table
    s_org, s_dir, s_tfar, s_lane, s_contrib = sr.org, sr.dir, sr.tfar, sr.lane, sr.contrib
    textured = tex_albedo.shape[0] > 0
    s = 0
    for i in range(m):
        k = tri[i]
        px, py, pz = O[i, 0], O[i, 1], O[i, 2]
        nx, ny, nz = normal[k, 0], normal[k, 1], normal[k, 2]
        if math.copysign(1.0, cos_o[i]) < 0:   # the normal facing the incoming ray
            nx, ny, nz = -nx, -ny, -nz
        mm = fmax(fmax(abs(px), abs(py)), abs(pz))
        mm = (mm + ONE) * RAY_EPS
        ox = nx * mm + px
        oy = ny * mm + py
        oz = nz * mm + pz
        if textured:
            r0, r1, r2 = tex_albedo[i, 0], tex_albedo[i, 1], tex_albedo[i, 2]
        else:
            r0, r1, r2 = albedo[k, 0], albedo[k, 1], albedo[k, 2]
        # beta * albedo serves both the NEE contribution and the next throughput
        b0 = beta[i, 0] * r0
        b1 = beta[i, 1] * r1
        b2 = beta[i, 2] * r2
        beta[i, 0], beta[i, 1], beta[i, 2] = b0, b1, b2

        # next-event estimation: uniform point on an area-sampled light triangle
        li = choose_light(u[i, L.LIGHT_CHOICE], n_em, light_cdf, light_start, light_end)
        sq = np.float32(math.sqrt(max(ONE - u[i, L.LIGHT_POINT], ZERO)))
        w1 = ONE - sq
        w2 = sq * u[i, L.LIGHT_POINT + 1]
        wx = light_table[li, 3] * w1 + light_table[li, 6] * w2 + light_table[li, 0] - ox
        wy = light_table[li, 4] * w1 + light_table[li, 7] * w2 + light_table[li, 1] - oy
        wz = light_table[li, 5] * w1 + light_table[li, 8] * w2 + light_table[li, 2] - oz
        dist2 = wx * wx + wy * wy + wz * wz
        dist = np.float32(math.sqrt(dist2))
        inv = ONE / dist
        wx *= inv
        wy *= inv
        wz *= inv
        cos_l = -(light_table[li, 9] * wx + light_table[li, 10] * wy + light_table[li, 11] * wz)
        cos_x = nx * wx + ny * wy + nz * wz
        if cos_l > ZERO and cos_x > ZERO and dist > ZERO:
            pdf_em = dist2 * light_table[li, 12]
            pdf_em = pdf_em / cos_l
            pb = cos_x * INV_PI
            # f cos / pdf_em * w_mis, f = albedo / pi, power heuristic:
            # (pb / pdf_em) pdf_em^2 / (pdf_em^2 + pb^2) = pb pdf_em / (pdf_em^2 + pb^2)
            scale = pb * pdf_em / (pdf_em * pdf_em + pb * pb)
            s_org[s, 0], s_org[s, 1], s_org[s, 2] = ox, oy, oz
            s_dir[s, 0], s_dir[s, 1], s_dir[s, 2] = wx, wy, wz
            s_tfar[s] = dist * ONE_MINUS_SHADOW_EPS
            s_lane[s] = i
            s_contrib[s, 0] = b0 * (scale * light_table[li, 13])
            s_contrib[s, 1] = b1 * (scale * light_table[li, 14])
            s_contrib[s, 2] = b2 * (scale * light_table[li, 15])
            s += 1

        # BSDF sampling: cosine-weighted in the frame of the (unflipped) face normal,
        # mirrored to the incoming side as Mitsuba's twosided BSDF does
        lx, ly, lz = cosine_hemisphere(u[i, L.BSDF_DIR], u[i, L.BSDF_DIR + 1])
        D[i, 0] = tan_s[k, 0] * lx + tan_t[k, 0] * ly + nx * lz
        D[i, 1] = tan_s[k, 1] * lx + tan_t[k, 1] * ly + ny * lz
        D[i, 2] = tan_s[k, 2] * lx + tan_t[k, 2] * ly + nz * lz
        O[i, 0], O[i, 1], O[i, 2] = ox, oy, oz
        prev_pdf[i] = lz * INV_PI
    return s


@_jit
def finish(m, ns, occluded, sr, use_rr, u, ps, out):
    """Add unoccluded light samples, apply Russian roulette, retire ended paths, compact.

    Returns the number of live paths (now the first lanes).
    """
    O, D, beta, acc, prev_pdf, lane = ps.O, ps.D, ps.beta, ps.acc, ps.prev_pdf, ps.lane
    pixel, index = ps.pixel, ps.index
    s_lane, s_contrib = sr.lane, sr.contrib
    for s in range(ns):
        if occluded[s] == -1:
            i = s_lane[s]
            acc[i, 0] += s_contrib[s, 0]
            acc[i, 1] += s_contrib[s, 1]
            acc[i, 2] += s_contrib[s, 2]
    j = 0
    for i in range(m):
        b0, b1, b2 = beta[i, 0], beta[i, 1], beta[i, 2]
        bmax = fmax(fmax(b0, b1), b2)
        alive = bmax > ZERO
        if use_rr:
            q = min(bmax, RR_MAX)
            alive = alive and u[i, L.RUSSIAN_ROULETTE] < q
            b0 /= q
            b1 /= q
            b2 /= q
        if not alive:
            out[lane[i], 0] = acc[i, 0]
            out[lane[i], 1] = acc[i, 1]
            out[lane[i], 2] = acc[i, 2]
            continue
        for c in range(3):
            O[j, c] = O[i, c]
            D[j, c] = D[i, c]
            acc[j, c] = acc[i, c]
        beta[j, 0], beta[j, 1], beta[j, 2] = b0, b1, b2
        prev_pdf[j] = prev_pdf[i]
        lane[j] = lane[i]
        pixel[j] = pixel[i]
        index[j] = index[i]
        j += 1
    return j
