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

import functools
import math

import numba
import numpy as np

from . import layout as L
from .constants import (
    DL_ASPECT,
    DL_FRAME,
    DL_SCALE,
    DL_TEXTURE,
    DL_UV,
    FILTER_NEAREST,
    HALF,
    INV_FOUR_PI,
    INV_PI,
    LIGHT_PROJECTOR_KIND,
    MAT_BLEND,
    MAT_CONDUCTOR,
    MAT_DIELECTRIC,
    MAT_DIFFUSE,
    MAT_PLASTIC,
    MAT_ROUGH_CONDUCTOR,
    MAT_ROUGH_DIELECTRIC,
    MAT_ROUGH_PLASTIC,
    MAT_THIN_DIELECTRIC,
    MF_BECKMANN,
    MF_GGX,
    ONE,
    ONE_MINUS_SHADOW_EPS,
    P_ONE_SIDED,
    P_ROUGHCONDUCTOR_TEXTURED,
    P_ROUGHDIELECTRIC_TEXTURED,
    PI,
    PI_2,
    PI_4,
    RAY_EPS,
    RR_MAX,
    TWO,
    TWO_PI,
    WRAP_CLAMP,
    WRAP_MIRROR,
    WRAP_REPEAT,
    ZERO,
)
from .state import EnvTables, FrameTables, LightTables

f32 = np.float32


def _jit(fn=None, *, inline: bool = False):
    """``numba.njit(nogil, cache)``, without the on-disk cache where none can be written.

    ``inline``: inline at numba's IR level (``inline="always"``).  Used for the
    per-lane functions that take records of arrays: called out of line, each call would
    copy the struct (with the whole ``SceneTables`` record of ~30 array views: measured
    2-3x slower shading).
    """
    if fn is None:
        return lambda f: _jit(f, inline=inline)
    opts = dict(nogil=True, error_model="numpy", boundscheck=False)
    if inline:
        opts["inline"] = "always"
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
def concentric_disk(u0, u1):
    """Shirley-Chiu concentric map of [0,1)^2 to the unit disk (Mitsuba's square_to_uniform_disk_concentric)."""
    x = u0 * TWO - ONE
    y = u1 * TWO - ONE
    if abs(x) > abs(y):
        r = x
        phi = (y / (r + (ONE if r == ZERO else ZERO))) * PI_4
    else:
        r = y
        phi = PI_2 - (x / (r + (ONE if r == ZERO else ZERO))) * PI_4
    return np.float32(math.cos(phi)) * r, np.float32(math.sin(phi)) * r


@_jit
def init_paths(n, u, width, cam, origin, lens, ps):
    """Camera paths of Mitsuba's ``perspective`` or ``thinlens`` sensor at film ``pixel + u`` (oracle: reference.camera_rays).

    ``cam`` = (c_x, s_x, c_y, s_y) float32 with film x -> ``c_x - (x + u0) s_x`` and
    y likewise, then the (left, up, forward) columns of the camera frame (3 x 3).
    ``lens`` = (aperture radius, focus distance); radius 0 is the pinhole.  The thin
    lens reads its aperture sample from columns 2, 3 of ``u`` (layout.LENS).
    """
    cx0, sx, cy0, sy = cam[0, 0], cam[0, 1], cam[0, 2], cam[0, 3]
    radius, focus = lens[0], lens[1]
    pixel, O, D, beta, acc = ps.pixel, ps.O, ps.D, ps.beta, ps.acc
    if len(lens) > 2 and lens[2] >= ZERO:
        # orthographic (lens[2] = near clip): parallel rays along the view axis from the
        # film point's offset on the near-clip plane (Mitsuba's orthographic.cpp)
        near = lens[2]
        for i in range(n):
            x = np.float32(pixel[i] % width)
            y = np.float32(pixel[i] // width)
            cx = cx0 - (x + u[i, 0]) * sx
            cy = cy0 - (y + u[i, 1]) * sy
            for c in range(3):
                O[i, c] = origin[c] + cam[c + 1, 0] * cx + cam[c + 1, 1] * cy + cam[c + 1, 2] * near
                D[i, c] = cam[c + 1, 2]
                beta[i, c] = ONE
                acc[i, c] = ZERO
            ps.prev_pdf[i] = ONE
            ps.lane[i] = i
            ps.eta[i] = ONE
            ps.prev_delta[i] = 1
        return
    for i in range(n):
        x = np.float32(pixel[i] % width)
        y = np.float32(pixel[i] // width)
        cx = cx0 - (x + u[i, 0]) * sx
        cy = cy0 - (y + u[i, 1]) * sy
        ax = ay = ZERO
        cz = ONE
        if radius > ZERO:
            # thinlens.cpp: from a disk point of the aperture toward the film point's
            # image on the plane z = focus_distance (camera space)
            ax, ay = concentric_disk(u[i, 2], u[i, 3])
            ax *= radius
            ay *= radius
            cx = cx * focus - ax
            cy = cy * focus - ay
            cz = focus
        dx = cam[1, 0] * cx + cam[1, 1] * cy + cam[1, 2] * cz
        dy = cam[2, 0] * cx + cam[2, 1] * cy + cam[2, 2] * cz
        dz = cam[3, 0] * cx + cam[3, 1] * cy + cam[3, 2] * cz
        inv = ONE / np.float32(math.sqrt(dx * dx + dy * dy + dz * dz))
        D[i, 0], D[i, 1], D[i, 2] = dx * inv, dy * inv, dz * inv
        for c in range(3):
            O[i, c] = origin[c]
            beta[i, c] = ONE
            acc[i, c] = ZERO
        if radius > ZERO:
            for c in range(3):
                O[i, c] = origin[c] + cam[c + 1, 0] * ax + cam[c + 1, 1] * ay
        ps.prev_pdf[i] = ONE
        ps.lane[i] = i
        ps.eta[i] = ONE
        ps.prev_delta[i] = 1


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


# -- environment ----------------------------------------------------------------------
@_jit(inline=True)
def env_uv(dx, dy, dz, r):
    """(u, t) of a world direction in the envmap's lat-long parameterization (spec.EnvironmentMap);
    ``r`` the envmap's to_world rotation."""
    vx = r[0, 0] * dx + r[1, 0] * dy + r[2, 0] * dz  # R^T d
    vy = r[0, 1] * dx + r[1, 1] * dy + r[2, 1] * dz
    vz = r[0, 2] * dx + r[1, 2] * dy + r[2, 2] * dz
    u = np.float32(math.atan2(vx, -vz)) / TWO_PI
    u = u - np.float32(math.floor(u))
    t = np.float32(math.acos(min(max(vy, -ONE), ONE))) / PI
    return u, t


@_jit(inline=True)
def env_radiance(dx, dy, dz, env):
    """Radiance arriving from world direction d (constant, or the envmap's bilinear lookup;
    ``env``: :func:`env_tables`)."""
    if env.kind == 1:
        return env.rgb[0], env.rgb[1], env.rgb[2]
    u, t = env_uv(dx, dy, dz, env.rot)
    data = env.data
    h, w = data.shape[0], data.shape[1]
    x = u * np.float32(w) - np.float32(0.5)
    y = t * np.float32(h - 1)
    x0 = math.floor(x)
    y0 = min(math.floor(y), h - 2) if h > 1 else 0
    fx = x - np.float32(x0)
    fy = y - np.float32(y0) if h > 1 else ZERO
    xi = int(x0) % w
    xj = (xi + 1) % w
    yi = int(y0)
    yj = min(yi + 1, h - 1)
    w00, w01 = (ONE - fx) * (ONE - fy), fx * (ONE - fy)
    w10, w11 = (ONE - fx) * fy, fx * fy
    r = data[yi, xi, 0] * w00 + data[yi, xj, 0] * w01 + data[yj, xi, 0] * w10 + data[yj, xj, 0] * w11
    g = data[yi, xi, 1] * w00 + data[yi, xj, 1] * w01 + data[yj, xi, 1] * w10 + data[yj, xj, 1] * w11
    b = data[yi, xi, 2] * w00 + data[yi, xj, 2] * w01 + data[yj, xi, 2] * w10 + data[yj, xj, 2] * w11
    return r, g, b


@_jit(inline=True)
def env_pdf(dx, dy, dz, env):
    """Solid-angle density of the environment's NEE sampling at direction d (emitter choice excluded)."""
    if env.kind == 1:
        return INV_FOUR_PI
    u, t = env_uv(dx, dy, dz, env.rot)
    h, w = env.pdf.shape[0], env.pdf.shape[1]
    sin_t = np.float32(math.sin(t * PI))
    if sin_t <= ZERO:
        return ZERO
    i = min(int(u * w), w - 1)
    j = min(int(t * h), h - 1)
    return env.pdf[j, i] / (TWO_PI * PI * sin_t)


@_jit
def _search(cdf, x):
    """Index of the first entry of the increasing ``cdf`` that exceeds ``x`` (clamped)."""
    lo, hi = 0, len(cdf) - 1
    while lo < hi:
        mid = (lo + hi) >> 1
        if cdf[mid] <= x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@_jit(inline=True)
def env_sample(u1, u2, env):
    """A direction toward the environment and its solid-angle density (emitter choice excluded)."""
    if env.kind == 1:
        # Mitsuba's constant emitter: square_to_uniform_sphere
        z = ONE - TWO * u1
        r = np.float32(math.sqrt(max(ONE - z * z, ZERO)))
        phi = TWO_PI * u2
        return r * np.float32(math.cos(phi)), r * np.float32(math.sin(phi)), z, INV_FOUR_PI
    h, w = env.pdf.shape[0], env.pdf.shape[1]
    rows = env.cdf_rows
    j = _search(rows, np.float64(u1))
    lo = rows[j - 1] if j > 0 else 0.0
    ft = (np.float64(u1) - lo) / max(rows[j] - lo, 1e-300)  # sample reuse within the row
    cols = env.cdf_cols[j]
    i = _search(cols, np.float64(u2))
    lo = cols[i - 1] if i > 0 else 0.0
    fu = (np.float64(u2) - lo) / max(cols[i] - lo, 1e-300)
    u = np.float32((i + min(max(fu, 0.0), 1.0)) / w)
    t = np.float32((j + min(max(ft, 0.0), 1.0)) / h)
    th = t * PI
    ph = u * TWO_PI
    st_ = np.float32(math.sin(th))
    vx = st_ * np.float32(math.sin(ph))
    vy = np.float32(math.cos(th))
    vz = -st_ * np.float32(math.cos(ph))
    r = env.rot
    dx = r[0, 0] * vx + r[0, 1] * vy + r[0, 2] * vz
    dy = r[1, 0] * vx + r[1, 1] * vy + r[1, 2] * vz
    dz = r[2, 0] * vx + r[2, 1] * vy + r[2, 2] * vz
    if st_ <= ZERO:
        return dx, dy, dz, ZERO
    return dx, dy, dz, env.pdf[j, i] / (TWO_PI * PI * st_)


# -- the tables of the inlined functions ------------------------------------------------
# The inlined per-lane functions take these records of SceneTables' arrays
# (state.EnvTables ...), built once per kernel call, not the SceneTables record itself.
# numba binds an inlined function's argument with a reference-count increment of each
# array in it and a decrement after its last use; where the branches that read an array
# are dead for the scene (no environment, no light textures, no normal maps) LLVM merged
# those decrements across the branches and numba's refcount pruning no longer paired
# them, so each array of SceneTables cost two NRT calls per hit in shade's loop, and every
# field added to the record slowed every scene (docs/PERFORMANCE.md).
@_jit
def env_tables(st):
    """The environment's arrays of ``st`` (state.EnvTables) for :func:`env_radiance` ...."""
    return EnvTables(st.env_kind, st.env_rgb, st.env_data, st.env_rot, st.env_cdf_rows, st.env_cdf_cols, st.env_pdf)


@_jit
def light_tables(st):
    """The arrays of ``st`` that :func:`sample_emitter` reads (state.LightTables)."""
    return LightTables(
        st.num_emitters,
        st.num_area,
        st.light_cdf,
        st.light_start,
        st.light_end,
        st.light_table,
        st.light_vnormal,
        st.point_table,
        st.light_tex_p64,
        st.light_tex_shape,
        st.light_texels,
    )


@_jit
def frame_tables(st):
    """The arrays of ``st`` that :func:`perturbed_frame` reads (state.FrameTables)."""
    return FrameTables(st.smooth_tri, st.vnormal, st.normal, st.dpdu, st.dpdv)


# -- emitter sampling -------------------------------------------------------------------
@_jit(inline=True)
def wrap_texel(i, n, mode):
    """Texel index ``i`` (int64) mapped into [0, n) by ``mode`` (``WRAP_*``), as
    Dr.Jit's textures wrap each integer coordinate (spec.wrap_texel)."""
    if mode == WRAP_CLAMP:
        return min(max(i, 0), n - 1)
    r = i % n  # Python modulo: in [0, n) for negative i too
    if mode == WRAP_MIRROR and (i // n) % 2 == 1:
        return n - 1 - r
    return r


@_jit(inline=True)
def bitmap_texel(k, u, v, p64, shape, texels):
    """RGB of bitmap ``k`` of packed tables (``TextureTables``: ``p64`` uv_scale and
    uv_offset, ``shape`` texel start, H, W, wrap mode, filter) at (u, v): the
    arithmetic of ``Bitmap.eval`` operation for operation (bilinear: float64 weights;
    nearest: Mitsuba's float32 coordinates).  Material textures and light textures
    both read their bitmaps through this one function."""
    base, h, w, wrap = shape[k, 0], shape[k, 1], shape[k, 2], shape[k, 3]
    if shape[k, 4] == FILTER_NEAREST:
        s = np.float32(np.float64(u) * np.float64(np.float32(p64[k, 0])) + np.float64(np.float32(p64[k, 2])))
        t = np.float32(np.float64(v) * np.float64(np.float32(p64[k, 1])) + np.float64(np.float32(p64[k, 3])))
        xi = wrap_texel(np.int64(np.floor(s * np.float32(w))), w, wrap)
        yi = wrap_texel(np.int64(np.floor(t * np.float32(h))), h, wrap)
        r = base + (yi * w + xi) * 3
        return texels[r], texels[r + 1], texels[r + 2]
    x = (np.float64(u) * p64[k, 0] + p64[k, 2]) * np.float64(w) - 0.5
    y = (np.float64(v) * p64[k, 1] + p64[k, 3]) * np.float64(h) - 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = x - x0
    fy = y - y0
    if wrap == WRAP_REPEAT:
        xi = np.int64(x0) % w  # Python modulo: in [0, w) for negative x0 too
        yi = np.int64(y0) % h
        xj = xi + 1 if xi + 1 < w else 0  # (xi + 1) % w, one division fewer
        yj = yi + 1 if yi + 1 < h else 0
    else:
        ix = np.int64(x0)
        iy = np.int64(y0)
        xi = wrap_texel(ix, w, wrap)
        yi = wrap_texel(iy, h, wrap)
        xj = wrap_texel(ix + 1, w, wrap)  # each neighbour wrapped on its own (Dr.Jit's)
        yj = wrap_texel(iy + 1, h, wrap)
    r00 = base + (yi * w + xi) * 3
    r01 = base + (yi * w + xj) * 3
    r10 = base + (yj * w + xi) * 3
    r11 = base + (yj * w + xj) * 3
    gx = 1.0 - fx
    gy = 1.0 - fy
    top = np.float64(texels[r00]) * gx + np.float64(texels[r01]) * fx
    bot = np.float64(texels[r10]) * gx + np.float64(texels[r11]) * fx
    c0 = np.float32(top * gy + bot * fy)
    top = np.float64(texels[r00 + 1]) * gx + np.float64(texels[r01 + 1]) * fx
    bot = np.float64(texels[r10 + 1]) * gx + np.float64(texels[r11 + 1]) * fx
    c1 = np.float32(top * gy + bot * fy)
    top = np.float64(texels[r00 + 2]) * gx + np.float64(texels[r01 + 2]) * fx
    bot = np.float64(texels[r10 + 2]) * gx + np.float64(texels[r11 + 2]) * fx
    c2 = np.float32(top * gy + bot * fy)
    return c0, c1, c2


@_jit(inline=True)
def light_texel(lights, k, u, v):
    """RGB of light bitmap ``k`` at (u, v) (:func:`bitmap_texel`; ``lights``: :func:`light_tables`)."""
    return bitmap_texel(k, u, v, lights.tex_p64, lights.tex_shape, lights.texels)


@_jit(inline=True)
def sample_emitter(
    uc,
    u1,
    u2,
    ox,
    oy,
    oz,
    lights,
    env,
    delta_lights=True,
    light_textures=False,
    smooth_lights=False,
    hx=ZERO,
    hy=ZERO,
    hz=ZERO,
    light_only=False,
    weighted=False,
    value_scale=ONE,
    pdf_scale=ONE,
):
    """Next-event sample from shading point o: a uniformly chosen emitter (Mitsuba's
    ``Scene::sample_emitter``), then a point / direction on it (``lights``:
    :func:`light_tables`, ``env``: :func:`env_tables`).

    Returns (valid, w (unit, 3), shadow-ray length, emitted value (3), pdf, delta):
    the value is the radiance for area and environment emitters (``pdf`` their solid-
    angle density, emitter choice included), intensity / dist^2 for point lights (times
    the falloff for spots) and the irradiance for directional lights (``delta``: no MIS).
    ``delta_lights`` False (a constant of a :func:`_shade_kernel` variant): the scene
    has none, and their code is left out; ``light_textures`` True: the code of
    projectors and textured spots is in (Mitsuba's ``projector`` and ``spot``
    ``sample_direction``: a spot's intensity times its texture at the direction's uv in
    the light's frame; a projector's irradiance(uv) pi scale / (z^2 cos)).
    ``smooth_lights``: some area emitter is a smooth mesh, whose interpolated normal at
    the sampled point (Mitsuba's ``Mesh::sample_position``) decides its side and the
    density's cosine.
    A projector's value is that of the hit point (``hx``, ``hy``, ``hz``), as Mitsuba
    evaluates it at ``it.p``, and so is its direction (the shadow ray leaves from ``o``):
    from the offset origin, 1/z^2 and the receiver's cosine would be off by ~(1 + |p|)
    RAY_EPS / z, 0.1 % for a projector 1 away.  ``light_only`` (Mitsuba's ``direct``
    without BSDF samples: MIS weight 1): an area or environment sample comes back as a
    delta one, its value divided by its density and ``pdf`` 1, so every caller weights
    it 1.  ``weighted`` (Mitsuba's ``direct`` with other sample counts, its weights as
    :func:`_shade_kernel` explains): an area or environment sample's value comes back
    times ``value_scale`` and its density times ``pdf_scale`` (with ``light_only``: its
    value times ``value_scale`` over its density); delta samples are left as they are.
    """
    n_em = lights.num_emitters
    e = min(int(np.float64(uc) * n_em), n_em - 1)
    if e < lights.num_area:
        lt = lights.light_table
        li = choose_light(uc, n_em, lights.light_cdf, lights.light_start, lights.light_end)
        sq = np.float32(math.sqrt(max(ONE - u1, ZERO)))
        w1 = ONE - sq
        w2 = sq * u2
        wx = lt[li, 3] * w1 + lt[li, 6] * w2 + lt[li, 0] - ox
        wy = lt[li, 4] * w1 + lt[li, 7] * w2 + lt[li, 1] - oy
        wz = lt[li, 5] * w1 + lt[li, 8] * w2 + lt[li, 2] - oz
        dist2 = wx * wx + wy * wy + wz * wz
        dist = np.float32(math.sqrt(dist2))
        inv = ONE / dist
        wx *= inv
        wy *= inv
        wz *= inv
        cos_l = -(lt[li, 9] * wx + lt[li, 10] * wy + lt[li, 11] * wz)
        if smooth_lights and lights.light_vnormal[li, 9] != ZERO:
            vn = lights.light_vnormal[li]
            w0 = ONE - w1 - w2
            nx = vn[0] * w0 + (vn[3] * w1 + vn[6] * w2)
            ny = vn[1] * w0 + (vn[4] * w1 + vn[7] * w2)
            nz = vn[2] * w0 + (vn[5] * w1 + vn[8] * w2)
            il = np.float32(ONE / math.sqrt(nx * nx + ny * ny + nz * nz))
            cos_l = -(nx * il * wx + ny * il * wy + nz * il * wz)
        valid = cos_l > ZERO and dist > ZERO
        pdf_em = dist2 * lt[li, 12]
        pdf_em = pdf_em / cos_l
        if light_only:
            inv_pdf = ONE / pdf_em if valid else ZERO
            if weighted:
                inv_pdf = inv_pdf * value_scale
            return (
                valid,
                wx,
                wy,
                wz,
                dist * ONE_MINUS_SHADOW_EPS,
                lt[li, 13] * inv_pdf,
                lt[li, 14] * inv_pdf,
                lt[li, 15] * inv_pdf,
                ONE,
                True,
            )
        if weighted:
            return (
                valid,
                wx,
                wy,
                wz,
                dist * ONE_MINUS_SHADOW_EPS,
                lt[li, 13] * value_scale,
                lt[li, 14] * value_scale,
                lt[li, 15] * value_scale,
                pdf_em * pdf_scale,
                False,
            )
        return (valid, wx, wy, wz, dist * ONE_MINUS_SHADOW_EPS, lt[li, 13], lt[li, 14], lt[li, 15], pdf_em, False)
    if delta_lights and e < lights.num_area + lights.point_table.shape[0]:
        p = lights.point_table[e - lights.num_area]
        sel = np.float32(n_em)  # the choice's probability 1 / n_em divides the value
        if p[6] == TWO:
            # directional: from infinitely far against its travel direction, irradiance
            return (True, -p[0], -p[1], -p[2], np.float32(np.inf), p[3] * sel, p[4] * sel, p[5] * sel, ONE, True)
        wx, wy, wz = p[0] - ox, p[1] - oy, p[2] - oz
        dist2 = wx * wx + wy * wy + wz * wz
        dist = np.float32(math.sqrt(dist2))
        inv = ONE / dist
        scale = sel / dist2
        if p[6] == ONE:
            # spot: Mitsuba's falloff, linear in angle from the beam width to the cutoff
            cos_t = -(p[7] * wx + p[8] * wy + p[9] * wz) * inv
            if cos_t > p[10]:
                fall = ONE if cos_t >= p[11] else (p[12] - np.float32(math.acos(min(cos_t, ONE)))) * p[13]
            else:
                fall = ZERO
            scale = scale * fall
            if light_textures and p[DL_TEXTURE] >= ZERO and fall > ZERO:
                # the direction from the light in its frame (x, y, cos_t), as uv
                lx = -(p[DL_FRAME] * wx + p[DL_FRAME + 1] * wy + p[DL_FRAME + 2] * wz) * inv
                ly = -(p[DL_FRAME + 3] * wx + p[DL_FRAME + 4] * wy + p[DL_FRAME + 5] * wz) * inv
                t0, t1, t2 = light_texel(
                    lights,
                    int(p[DL_TEXTURE]),
                    HALF + HALF * lx / (cos_t * p[DL_UV]),
                    HALF + HALF * ly / (cos_t * p[DL_UV]),
                )
                return (
                    dist > ZERO,
                    wx * inv,
                    wy * inv,
                    wz * inv,
                    dist * ONE_MINUS_SHADOW_EPS,
                    p[3] * t0 * scale,
                    p[4] * t1 * scale,
                    p[5] * t2 * scale,
                    ONE,
                    True,
                )
            return (
                dist > ZERO and fall > ZERO,
                wx * inv,
                wy * inv,
                wz * inv,
                dist * ONE_MINUS_SHADOW_EPS,
                p[3] * scale,
                p[4] * scale,
                p[5] * scale,
                ONE,
                True,
            )
        if light_textures and p[6] == LIGHT_PROJECTOR_KIND:
            # the hit point in the projector's frame, its uv on the image plane
            vx, vy, vz = hx - p[0], hy - p[1], hz - p[2]
            lx = p[DL_FRAME] * vx + p[DL_FRAME + 1] * vy + p[DL_FRAME + 2] * vz
            ly = p[DL_FRAME + 3] * vx + p[DL_FRAME + 4] * vy + p[DL_FRAME + 5] * vz
            lz = p[DL_FRAME + 6] * vx + p[DL_FRAME + 7] * vy + p[DL_FRAME + 8] * vz
            ok = lz > ZERO and dist > ZERO
            tu = HALF - HALF * p[DL_UV] * lx / lz if ok else ZERO
            tv = HALF - HALF * (p[DL_ASPECT] * p[DL_UV]) * ly / lz if ok else ZERO
            ok = ok and tu >= ZERO and tu <= ONE and tv >= ZERO and tv <= ONE
            if not ok:
                return (False, ZERO, ZERO, ONE, ZERO, ZERO, ZERO, ZERO, ONE, True)
            t0, t1, t2 = ONE, ONE, ONE
            if p[DL_TEXTURE] >= ZERO:
                t0, t1, t2 = light_texel(lights, int(p[DL_TEXTURE]), tu, tv)
            # the direction and distance from the hit point (Mitsuba's ds.d, ds.dist: the
            # BSDF is evaluated for it; the shadow ray from o ends within the offset of
            # the light); cos between the projector's axis and the direction to the point
            dh = np.float32(math.sqrt(vx * vx + vy * vy + vz * vz))
            ih = ONE / dh
            cos_p = lz * ih
            g = sel * (p[DL_SCALE] / (lz * lz * cos_p))
            return (
                True,
                -vx * ih,
                -vy * ih,
                -vz * ih,
                dh * ONE_MINUS_SHADOW_EPS,
                p[3] * t0 * g,
                p[4] * t1 * g,
                p[5] * t2 * g,
                ONE,
                True,
            )
        return (
            dist > ZERO,
            wx * inv,
            wy * inv,
            wz * inv,
            dist * ONE_MINUS_SHADOW_EPS,
            p[3] * scale,
            p[4] * scale,
            p[5] * scale,
            ONE,
            True,
        )
    dx, dy, dz, pdf = env_sample(u1, u2, env)
    e0, e1, e2 = env_radiance(dx, dy, dz, env)
    if light_only:
        inv_pdf = np.float32(n_em) / pdf if pdf > ZERO else ZERO
        if weighted:
            inv_pdf = inv_pdf * value_scale
        return (pdf > ZERO, dx, dy, dz, np.float32(np.inf), e0 * inv_pdf, e1 * inv_pdf, e2 * inv_pdf, ONE, True)
    if weighted:
        w0, w1, w2 = e0 * value_scale, e1 * value_scale, e2 * value_scale
        return (pdf > ZERO, dx, dy, dz, np.float32(np.inf), w0, w1, w2, pdf / np.float32(n_em) * pdf_scale, False)
    return (pdf > ZERO, dx, dy, dz, np.float32(np.inf), e0, e1, e2, pdf / np.float32(n_em), False)


# -- BSDFs ------------------------------------------------------------------------------
@_jit
def fresnel_conductor(cos_i, eta, k):
    """Unpolarized Fresnel reflectance of a conductor with IOR eta + i k (Mitsuba's fresnel_conductor)."""
    c2 = cos_i * cos_i
    s2 = ONE - c2
    s4 = s2 * s2
    temp_1 = eta * eta - k * k - s2
    a_2_pb_2 = np.float32(math.sqrt(max(temp_1 * temp_1 + np.float32(4) * (k * eta) * (k * eta), ZERO)))
    a = np.float32(math.sqrt(max(np.float32(0.5) * (a_2_pb_2 + temp_1), ZERO)))
    term_1 = a_2_pb_2 + c2
    term_2 = TWO * cos_i * a
    r_s = (term_1 - term_2) / (term_1 + term_2)
    term_3 = a_2_pb_2 * c2 + s4
    term_4 = term_2 * s2
    r_p = r_s * (term_3 - term_4) / (term_3 + term_4)
    return np.float32(0.5) * (r_s + r_p)


@_jit
def fresnel_dielectric(cos_i, eta):
    """(R, cos_t, eta_it, eta_ti) of a dielectric interface, relative IOR ``eta`` (Mitsuba's fresnel)."""
    outside = cos_i >= ZERO
    eta_it = eta if outside else ONE / eta
    eta_ti = ONE / eta if outside else eta
    cos_t_sqr = ONE - (ONE - cos_i * cos_i) * (eta_ti * eta_ti)
    ci = abs(cos_i)
    ct = np.float32(math.sqrt(max(cos_t_sqr, ZERO)))
    if eta == ONE:
        r = ZERO
    elif ci == ZERO:
        r = ONE
    else:
        a_s = (ci - eta_it * ct) / (ci + eta_it * ct)
        a_p = (ct - eta_it * ci) / (ct + eta_it * ci)
        r = np.float32(0.5) * (a_s * a_s + a_p * a_p)
    return r, (-ct if cos_i >= ZERO else ct), eta_it, eta_ti


@_jit
def ggx_sample_visible(wx, wy, wz, alpha, u0, u1):
    """Microfacet normal from isotropic GGX's visible normals (:func:`mf_sample`)."""
    hx, hy, hz, _ = mf_sample(wx, wy, wz, MF_GGX, alpha, alpha, True, u0, u1)
    return hx, hy, hz


@_jit
def ggx_eval(wix, wiy, wiz, wox, woy, woz, alpha):
    """(D G / (4 cos_i), pdf of visible-normal sampling in solid angle, cos(wi, h)) of isotropic GGX."""
    return mf_eval(wix, wiy, wiz, wox, woy, woz, MF_GGX, alpha, alpha, True)


# -- microfacet distributions (Mitsuba's MicrofacetDistribution: Beckmann and GGX,
# anisotropic alpha_u / alpha_v, all-normal or visible-normal sampling) --------------
INV_SQRT_PI = np.float32(1 / math.sqrt(math.pi))
#: Mitsuba's smallest roughness (MicrofacetDistribution::configure clamps alpha to it)
ALPHA_MIN = np.float32(1e-4)


@_jit
def erfinv32(x):
    """Inverse error function, M. Giles' single-precision approximation ("Approximating
    the erfinv function", GPU Computing Gems, 2011), the one Dr.Jit evaluates."""
    w = -np.float32(math.log((ONE - x) * (ONE + x)))
    if w < np.float32(5):
        w = w - np.float32(2.5)
        p = np.float32(2.81022636e-08)
        p = np.float32(3.43273939e-07) + p * w
        p = np.float32(-3.5233877e-06) + p * w
        p = np.float32(-4.39150654e-06) + p * w
        p = np.float32(0.00021858087) + p * w
        p = np.float32(-0.00125372503) + p * w
        p = np.float32(-0.00417768164) + p * w
        p = np.float32(0.246640727) + p * w
        p = np.float32(1.50140941) + p * w
    else:
        w = np.float32(math.sqrt(w)) - np.float32(3)
        p = np.float32(-0.000200214257)
        p = np.float32(0.000100950558) + p * w
        p = np.float32(0.00134934322) + p * w
        p = np.float32(-0.00367342844) + p * w
        p = np.float32(0.00573950773) + p * w
        p = np.float32(-0.0076224613) + p * w
        p = np.float32(0.00943887047) + p * w
        p = np.float32(1.00167406) + p * w
        p = np.float32(2.83297682) + p * w
    return p * x


@_jit
def mf_d(mx, my, mz, dist, au, av):
    """Normal distribution D(m) (Beckmann or GGX, anisotropic), zero where D cos <= 1e-20.

    The GGX branch is :func:`ggx_d`'s arithmetic with ``alpha`` split into (au, av)."""
    if dist == MF_BECKMANN:
        ct2 = mz * mz
        e = -((mx / au) * (mx / au) + (my / av) * (my / av)) / ct2
        d = np.float32(math.exp(e)) / (PI * (au * av) * (ct2 * ct2))
    else:
        a2 = au * av
        q = (mx / au) * (mx / au) + (my / av) * (my / av) + mz * mz
        d = ONE / (PI * a2 * q * q)
    return d if d * mz > np.float32(1e-20) else ZERO


@_jit
def mf_g1(vx, vy, vz, mx, my, mz, dist, au, av):
    """Smith's masking term for direction v and microfacet normal m (Beckmann: Mitsuba's
    rational fit, < 0.35 % from the exact term)."""
    xy = (au * vx) * (au * vx) + (av * vy) * (av * vy)
    if (vx * mx + vy * my + vz * mz) * vz <= ZERO:
        return ZERO
    if xy == ZERO:
        return ONE
    tan2 = xy / (vz * vz)
    if dist == MF_BECKMANN:
        a = ONE / np.float32(math.sqrt(tan2))
        if a >= np.float32(1.6):
            return ONE
        a2 = a * a
        return (np.float32(3.535) * a + np.float32(2.181) * a2) / (ONE + np.float32(2.276) * a + np.float32(2.577) * a2)
    return TWO / (ONE + np.float32(math.sqrt(ONE + tan2)))


@_jit
def _beckmann_visible_11(cos_theta_i, u0, u1):
    """Slopes of the visible Beckmann normals for alpha = 1 (Jakob's numerical inversion,
    three Newton steps in the erf domain, as Mitsuba's sample_visible_11)."""
    tan_t = np.float32(math.sqrt(max(ONE - cos_theta_i * cos_theta_i, ZERO))) / cos_theta_i
    cot_t = ONE / tan_t
    maxval = np.float32(math.erf(cot_t))
    lo, hi = np.float32(1e-6), ONE - np.float32(1e-6)
    u0 = min(max(u0, lo), hi)
    u1 = min(max(u1, lo), hi)
    x = maxval - (maxval + ONE) * np.float32(math.erf(np.float32(math.sqrt(-np.float32(math.log(u0))))))
    u0 = u0 * (ONE + maxval + INV_SQRT_PI * tan_t * np.float32(math.exp(-(cot_t * cot_t))))
    for _ in range(3):
        slope = erfinv32(x)
        value = ONE + x + INV_SQRT_PI * tan_t * np.float32(math.exp(-(slope * slope))) - u0
        deriv = ONE - slope * tan_t
        x = x - value / deriv
    return erfinv32(x), erfinv32(TWO * u1 - ONE)


@_jit
def mf_sample(wx, wy, wz, dist, au, av, visible, u0, u1):
    """(microfacet normal m, its density) for incident w (Mitsuba's MicrofacetDistribution::sample).

    ``visible``: the normals visible from w (Heitz and d'Eon 2014; the density is
    ``D G1(w, m) |w . m| / cos(w)``), else D(m) cos(m) itself.  The GGX visible branch
    is :func:`ggx_sample_visible`'s arithmetic.
    """
    if not visible:
        if au == av:
            phi = TWO_PI * u1
            sin_phi, cos_phi = np.float32(math.sin(phi)), np.float32(math.cos(phi))
            alpha_2 = au * au
        else:
            ratio = av / au
            tmp = ratio * np.float32(math.tan(TWO_PI * u1))
            cos_phi = ONE / np.float32(math.sqrt(tmp * tmp + ONE))
            cos_phi = math.copysign(cos_phi, abs(u1 - np.float32(0.5)) - np.float32(0.25))
            cos_phi = np.float32(cos_phi)
            sin_phi = cos_phi * tmp
            alpha_2 = ONE / ((cos_phi / au) * (cos_phi / au) + (sin_phi / av) * (sin_phi / av))
        if dist == MF_BECKMANN:
            cos_t = ONE / np.float32(math.sqrt(ONE - alpha_2 * np.float32(math.log(ONE - u0))))
            ct2 = cos_t * cos_t
            ct3 = max(ct2 * cos_t, np.float32(1e-20))
            pdf = (ONE - u0) / (PI * au * av * ct3)
        else:
            tan2 = alpha_2 * u0 / (ONE - u0)
            cos_t = ONE / np.float32(math.sqrt(ONE + tan2))
            ct2 = cos_t * cos_t
            temp = ONE + tan2 / alpha_2
            ct3 = max(ct2 * cos_t, np.float32(1e-20))
            pdf = ONE / (PI * au * av * ct3 * (temp * temp))
        sin_t = np.float32(math.sqrt(max(ONE - ct2, ZERO)))
        return cos_phi * sin_t, sin_phi * sin_t, cos_t, pdf
    # visible normals: stretch w, sample the alpha = 1 slopes, rotate and unstretch
    sx, sy, sz = au * wx, av * wy, wz
    inv = ONE / np.float32(math.sqrt(sx * sx + sy * sy + sz * sz))
    sx, sy, sz = sx * inv, sy * inv, sz * inv
    sin_t = np.float32(math.sqrt(sx * sx + sy * sy))
    if sin_t == ZERO:
        sin_phi, cos_phi = ZERO, ONE
    else:
        cos_phi = min(max(sx / sin_t, -ONE), ONE)
        sin_phi = min(max(sy / sin_t, -ONE), ONE)
    cos_theta = sz
    if dist == MF_BECKMANN:
        slope_x, slope_y = _beckmann_visible_11(cos_theta, u0, u1)
    else:
        # GGX: a disk point, warped toward the visible half
        px, py = concentric_disk(u0, u1)
        s = np.float32(0.5) * (ONE + cos_theta)
        py = np.float32(math.sqrt(max(ONE - px * px, ZERO))) * (ONE - s) + py * s
        pz = np.float32(math.sqrt(max(ONE - px * px - py * py, ZERO)))
        sin_theta_i = np.float32(math.sqrt(max(ONE - cos_theta * cos_theta, ZERO)))
        norm = ONE / (sin_theta_i * py + cos_theta * pz)
        slope_x = (cos_theta * py - sin_theta_i * pz) * norm
        slope_y = px * norm
    tx = (cos_phi * slope_x - sin_phi * slope_y) * au
    ty = (sin_phi * slope_x + cos_phi * slope_y) * av
    inv = ONE / np.float32(math.sqrt(tx * tx + ty * ty + ONE))
    hx, hy, hz = -tx * inv, -ty * inv, inv
    cih = wx * hx + wy * hy + wz * hz
    pdf = mf_d(hx, hy, hz, dist, au, av) * mf_g1(wx, wy, wz, hx, hy, hz, dist, au, av) * abs(cih) / wz
    return hx, hy, hz, pdf


@_jit
def mf_reflect(wix, wiy, wiz, dist, au, av, visible, u0, u1):
    """Sampled reflection off a microfacet normal (Mitsuba's roughconductor sample, Fresnel excluded).

    Returns (valid, wo (3), weight = f cos / pdf without F, solid-angle pdf of wo, cos(wi, m)).
    """
    hx, hy, hz, pdf = mf_sample(wix, wiy, wiz, dist, au, av, visible, u0, u1)
    cih = wix * hx + wiy * hy + wiz * hz
    wox, woy, woz = TWO * cih * hx - wix, TWO * cih * hy - wiy, TWO * cih * hz - wiz
    if not (woz > ZERO and pdf > ZERO):
        return False, wox, woy, woz, ZERO, ZERO, cih
    wgt = mf_g1(wox, woy, woz, hx, hy, hz, dist, au, av)
    if not visible:  # all normals sampled: G (wi . m) / (cos_i cos_m)
        wgt = wgt * mf_g1(wix, wiy, wiz, hx, hy, hz, dist, au, av) * cih / (wiz * hz)
    return True, wox, woy, woz, wgt, pdf / (np.float32(4) * cih), cih  # wo . m = wi . m


@_jit
def mf_eval(wix, wiy, wiz, wox, woy, woz, dist, au, av, visible):
    """(D G / (4 cos_i), the solid-angle density of reflecting off a sampled normal, cos(wi, h))
    of a microfacet reflector (Fresnel excluded): Mitsuba's roughconductor eval_pdf."""
    if wiz <= ZERO or woz <= ZERO:
        return ZERO, ZERO, ZERO
    hx, hy, hz = wix + wox, wiy + woy, wiz + woz
    inv = ONE / np.float32(math.sqrt(hx * hx + hy * hy + hz * hz))
    hx, hy, hz = hx * inv, hy * inv, hz * inv
    d = mf_d(hx, hy, hz, dist, au, av)
    if d == ZERO:
        return ZERO, ZERO, ZERO
    g1i = mf_g1(wix, wiy, wiz, hx, hy, hz, dist, au, av)
    g = g1i * mf_g1(wox, woy, woz, hx, hy, hz, dist, au, av)
    cih = wix * hx + wiy * hy + wiz * hz
    coh = wox * hx + woy * hy + woz * hz
    if visible:
        pdf = d * g1i * abs(cih) / wiz / (np.float32(4) * coh)
    elif cih > ZERO and coh > ZERO:
        pdf = d * hz / (np.float32(4) * coh)
    else:
        pdf = ZERO
    return d * g / (np.float32(4) * wiz), pdf, cih


# -- plastics (Mitsuba's plastic and roughplastic: a diffuse base under a dielectric
# coating, its specular lobe smooth or microfacet) ------------------------------------
# mat_param columns (tracer.material_row): 0 eta, 1 1 / eta^2, 2 the internal diffuse
# reflectance (plastic: fresnel_diffuse_reflectance(1 / eta); roughplastic: the
# microfacet integral), 3 specular sampling weight, 4 nonlinear, 5-7 specular
# reflectance, 8 alpha, 9 distribution, 10 1 = all normals sampled, 11 the row of the
# roughplastic's external-transmittance table (SceneTables.rough_table)
@_jit
def lerp_table(table, x):
    """Linear lookup of a table over [0, 1] (Mitsuba's roughplastic lerp_gather)."""
    n = len(table)
    x = x * np.float32(n - 1)
    i = min(np.int64(x), n - 2)
    t = x - np.float32(i)
    return table[i + 1] * t + (table[i] - table[i] * t)


@_jit
def plastic_probs(rough, ci, mp, table):
    """(probability of the specular lobe, of the diffuse lobe) at incident cosine ci."""
    ssw = mp[3]
    if rough:
        t_i = lerp_table(table, ci)
        ps = (ONE - t_i) * ssw
        pd = t_i * (ONE - ssw)
    else:
        f_i = fresnel_dielectric(ci, mp[0])[0]
        ps = f_i * ssw
        pd = (ONE - f_i) * (ONE - ssw)
    p_spec = ps / (ps + pd)
    return p_spec, ONE - p_spec


@_jit
def _plastic_base(r, mp):
    """The diffuse base's albedo after the coating's internal reflections (linear or nonlinear)."""
    return r / (ONE - (r * mp[2] if mp[4] != ZERO else mp[2]))


@_jit
def plastic_eval(rough, wix, wiy, wiz, wox, woy, woz, mp, table, r0, r1, r2):
    """(f cos (3), solid-angle pdf) of a plastic for local wi, wo: Mitsuba's eval_pdf.

    The smooth plastic's value is its diffuse lobe only (the specular one is a delta);
    its pdf is the diffuse lobe's times its probability.
    """
    if wiz <= ZERO or woz <= ZERO:
        return ZERO, ZERO, ZERO, ZERO
    p_spec, p_diff = plastic_probs(rough, wiz, mp, table)
    if not rough:
        f_i = fresnel_dielectric(wiz, mp[0])[0]
        f_o = fresnel_dielectric(woz, mp[0])[0]
        hemi = INV_PI * woz
        c = hemi * mp[1] * (ONE - f_i) * (ONE - f_o)
        return (_plastic_base(r0, mp) * c, _plastic_base(r1, mp) * c, _plastic_base(r2, mp) * c, hemi * p_diff)
    dist, alpha, vis = np.int64(mp[9]), mp[8], mp[10] == ZERO
    dg, pdf_m, cih = mf_eval(wix, wiy, wiz, wox, woy, woz, dist, alpha, alpha, vis)
    spec = fresnel_dielectric(cih, mp[0])[0] * dg if dg > ZERO else ZERO
    t_i = lerp_table(table, wiz)
    t_o = lerp_table(table, woz)
    c = INV_PI * mp[1] * woz * t_i * t_o
    pdf = pdf_m * p_spec + p_diff * (INV_PI * woz)
    return (
        spec * mp[5] + _plastic_base(r0, mp) * c,
        spec * mp[6] + _plastic_base(r1, mp) * c,
        spec * mp[7] + _plastic_base(r2, mp) * c,
        pdf,
    )


@_jit
def plastic_sample(rough, wix, wiy, wiz, u_lobe, u0, u1, mp, table, r0, r1, r2):
    """A sampled direction of a plastic: Mitsuba's sample (lobe chosen by ``u_lobe``).

    Returns (valid, wo (3), weight f cos / pdf (3), solid-angle pdf, delta).
    """
    p_spec, p_diff = plastic_probs(rough, wiz, mp, table)
    if not rough:
        f_i = fresnel_dielectric(wiz, mp[0])[0]
        if u_lobe < p_spec:
            w = f_i / p_spec
            return True, -wix, -wiy, wiz, w * mp[5], w * mp[6], w * mp[7], p_spec, True
        wox, woy, woz = cosine_hemisphere(u0, u1)
        pdf = p_diff * (INV_PI * woz)
        f_o = fresnel_dielectric(woz, mp[0])[0]
        c = mp[1] * (ONE - f_i) * (ONE - f_o) / p_diff
        return (
            pdf > ZERO,
            wox,
            woy,
            woz,
            _plastic_base(r0, mp) * c,
            _plastic_base(r1, mp) * c,
            _plastic_base(r2, mp) * c,
            pdf,
            False,
        )
    if u_lobe < p_spec:
        hx, hy, hz, _ = mf_sample(wix, wiy, wiz, np.int64(mp[9]), mp[8], mp[8], mp[10] == ZERO, u0, u1)
        cih = wix * hx + wiy * hy + wiz * hz
        wox, woy, woz = TWO * cih * hx - wix, TWO * cih * hy - wiy, TWO * cih * hz - wiz
    else:
        wox, woy, woz = cosine_hemisphere(u0, u1)
    f0, f1, f2, pdf = plastic_eval(True, wix, wiy, wiz, wox, woy, woz, mp, table, r0, r1, r2)
    if not pdf > ZERO:
        return False, wox, woy, woz, ZERO, ZERO, ZERO, ZERO, False
    return True, wox, woy, woz, f0 / pdf, f1 / pdf, f2 / pdf, pdf, False


# -- blendbsdf (Mitsuba's blend of two BSDFs; spec.Blend) ----------------------------------
# A triangle of MAT_BLEND reads its children's rows of SceneTables.mat_param (after the
# triangles' rows: tracer.SceneData): each child's material_row parameters, its diffuse
# albedo in columns 12-14 and its material code in 15.  The blend's own columns: 0 the
# first child row, 1 the constant weight, 2 1 = the weight is the texture slot's column 0 (its
# eval_1), 3 1 = some child is anisotropic (Mitsuba's shading frame), 4 1 = some child
# has a smooth lobe (light samples are taken).
@_jit(inline=True)
def blend_child_eval(st, row, c, wix, wiy, wiz, wox, woy, woz):
    """(f cos (3), solid-angle pdf) of child ``c`` of blend ``row`` (Mitsuba's eval_pdf;
    a smooth conductor, a delta, gives 0)."""
    mp = st.mat_param[row + c]
    ct = np.int64(mp[15])
    a = mp[12:15]
    if ct == MAT_DIFFUSE:
        if wiz <= ZERO or woz <= ZERO:
            return ZERO, ZERO, ZERO, ZERO
        return a[0] * INV_PI * woz, a[1] * INV_PI * woz, a[2] * INV_PI * woz, INV_PI * woz
    if ct == MAT_ROUGH_CONDUCTOR:
        fc, pb, cih = mf_eval(wix, wiy, wiz, wox, woy, woz, np.int64(mp[8]), mp[6], mp[7], mp[9] == ZERO)
        if fc == ZERO:
            return ZERO, ZERO, ZERO, pb
        return (
            fc * fresnel_conductor(cih, mp[0], mp[3]),
            fc * fresnel_conductor(cih, mp[1], mp[4]),
            fc * fresnel_conductor(cih, mp[2], mp[5]),
            pb,
        )
    if ct == MAT_PLASTIC or ct == MAT_ROUGH_PLASTIC:
        table = st.rough_table[np.int64(mp[11])]
        return plastic_eval(ct == MAT_ROUGH_PLASTIC, wix, wiy, wiz, wox, woy, woz, mp, table, a[0], a[1], a[2])
    return ZERO, ZERO, ZERO, ZERO


@_jit(inline=True)
def blend_child_sample(st, row, c, wix, wiy, wiz, u_lobe, u0, u1):
    """A sampled direction of child ``c`` of blend ``row``: (valid, wo (3), weight
    f cos / pdf (3), pdf, delta), as that child's Mitsuba plugin samples it."""
    mp = st.mat_param[row + c]
    ct = np.int64(mp[15])
    a = mp[12:15]
    if ct == MAT_DIFFUSE:
        wox, woy, woz = cosine_hemisphere(u0, u1)
        pdf = INV_PI * woz
        return wiz > ZERO and pdf > ZERO, wox, woy, woz, a[0], a[1], a[2], pdf, False
    if ct == MAT_CONDUCTOR:
        return (
            wiz > ZERO,
            -wix,
            -wiy,
            wiz,
            fresnel_conductor(wiz, mp[0], mp[3]),
            fresnel_conductor(wiz, mp[1], mp[4]),
            fresnel_conductor(wiz, mp[2], mp[5]),
            ONE,
            True,
        )
    if ct == MAT_ROUGH_CONDUCTOR:
        valid, wox, woy, woz, wgt, pdf, cih = mf_reflect(
            wix, wiy, wiz, np.int64(mp[8]), mp[6], mp[7], mp[9] == ZERO, u0, u1
        )
        if not valid:
            return False, wox, woy, woz, ZERO, ZERO, ZERO, ZERO, False
        return (
            True,
            wox,
            woy,
            woz,
            wgt * fresnel_conductor(cih, mp[0], mp[3]),
            wgt * fresnel_conductor(cih, mp[1], mp[4]),
            wgt * fresnel_conductor(cih, mp[2], mp[5]),
            pdf,
            False,
        )
    table = st.rough_table[np.int64(mp[11])]
    return plastic_sample(ct == MAT_ROUGH_PLASTIC, wix, wiy, wiz, u_lobe, u0, u1, mp, table, a[0], a[1], a[2])


@_jit(inline=True)
def blend_eval(st, row, w, wix, wiy, wiz, wox, woy, woz):
    """(f cos (3), pdf) of a blend of weight ``w``: ``(1 - w)`` child 0 ``+ w`` child 1 (Mitsuba's eval_pdf)."""
    a0, a1, a2, pa = blend_child_eval(st, row, 0, wix, wiy, wiz, wox, woy, woz)
    b0, b1, b2, pb = blend_child_eval(st, row, 1, wix, wiy, wiz, wox, woy, woz)
    iw = ONE - w
    return a0 * iw + b0 * w, a1 * iw + b1 * w, a2 * iw + b2 * w, pa * iw + pb * w


@_jit(inline=True)
def blend_sample(st, row, w, wix, wiy, wiz, u_lobe, u0, u1):
    """Mitsuba 3.9's blendbsdf sample: child 1 where ``u_lobe <= w`` (else child 0), its
    lobe sample rescaled to [0, 1); the returned density is the mixture's
    ``w pdf_1 + (1 - w) pdf_0`` and the weight the mixture's value over it (the chosen
    child's value taken as weight x pdf, a delta lobe's pdf 1 included); ``delta``: the
    chosen child's lobe was a delta.

    Returns (valid, wo (3), weight (3), pdf, delta).
    """
    first = u_lobe > w
    if first:
        c, o = 0, 1
        us = (u_lobe - w) / (ONE - w)
    else:
        c, o = 1, 0
        us = u_lobe / w
    ok, wox, woy, woz, r0, r1, r2, pdf_c, delta = blend_child_sample(st, row, c, wix, wiy, wiz, us, u0, u1)
    if not ok:
        return False, wox, woy, woz, ZERO, ZERO, ZERO, ZERO, delta
    e0, e1, e2, pdf_o = blend_child_eval(st, row, o, wix, wiy, wiz, wox, woy, woz)
    iw = ONE - w
    if first:
        pw = w * pdf_o + iw * pdf_c
        inv = ONE / pw if pw > ZERO else ZERO
        g0 = (w * e0 + iw * r0 * pdf_c) * inv
        g1 = (w * e1 + iw * r1 * pdf_c) * inv
        g2 = (w * e2 + iw * r2 * pdf_c) * inv
    else:
        pw = w * pdf_c + iw * pdf_o
        inv = ONE / pw if pw > ZERO else ZERO
        g0 = (w * r0 * pdf_c + iw * e0) * inv
        g1 = (w * r1 * pdf_c + iw * e1) * inv
        g2 = (w * r2 * pdf_c + iw * e2) * inv
    return pw > ZERO, wox, woy, woz, g0, g1, g2, pw, delta


@_jit
def blend_eval_array(st, row, w, wi, wo):
    """Kernel entry for tests: (N, 4) rows of :func:`blend_eval` (weights ``w`` (N,))."""
    n = len(wi)
    out = np.empty((n, 4), np.float32)
    for i in range(n):
        r = blend_eval(st, row, w[i], wi[i, 0], wi[i, 1], wi[i, 2], wo[i, 0], wo[i, 1], wo[i, 2])
        for c in range(4):
            out[i, c] = r[c]
    return out


@_jit
def blend_sample_array(st, row, w, wi, u):
    """Kernel entry for tests: (N, 9) rows of :func:`blend_sample` (valid, wo, weight,
    pdf, delta) for weights ``w`` (N,) and samples ``u`` (N, 3): lobe, direction."""
    n = len(wi)
    out = np.empty((n, 9), np.float32)
    for i in range(n):
        r = blend_sample(st, row, w[i], wi[i, 0], wi[i, 1], wi[i, 2], u[i, 0], u[i, 1], u[i, 2])
        out[i, 0] = ONE if r[0] else ZERO
        out[i, 1], out[i, 2], out[i, 3] = r[1], r[2], r[3]
        out[i, 4], out[i, 5], out[i, 6] = r[4], r[5], r[6]
        out[i, 7] = r[7]
        out[i, 8] = ONE if r[8] else ZERO
    return out


@_jit
def refract(wix, wiy, wiz, mx, my, mz, cos_t, eta_ti):
    """Refraction of wi through the microfacet normal m (Mitsuba's refract(wi, m, cos_t, eta_ti))."""
    c = (wix * mx + wiy * my + wiz * mz) * eta_ti + cos_t
    return mx * c - wix * eta_ti, my * c - wiy * eta_ti, mz * c - wiz * eta_ti


@_jit
def rough_interface_integrals(dist, alpha, eta, mu, nodes, weights, transmit):
    """Mitsuba's eval_transmittance / eval_reflectance of a rough dielectric interface.

    For each incident cosine ``mu[i]`` (wi in the xz plane): the visible-normal
    expectation of G1(wo, m) (1 - F) (transmit) or G1(wo, m) F (reflect), by the
    tensor Gauss-Legendre rule ``nodes``/``weights`` over [-1, 1]^2 mapped to the
    sample square, accumulated in float32 in Mitsuba's order.
    """
    n = len(nodes)
    out = np.zeros(len(mu), np.float32)
    for i in range(len(mu)):
        wz = mu[i]
        wx = np.float32(math.sqrt(ONE - wz * wz))
        acc = ZERO
        for b in range(n):
            for a in range(n):
                u0 = nodes[a] * np.float32(0.5) + np.float32(0.5)
                u1 = nodes[b] * np.float32(0.5) + np.float32(0.5)
                w = weights[a] * weights[b]
                mx, my, mz, _ = mf_sample(wx, ZERO, wz, dist, alpha, alpha, True, u0, u1)
                cih = wx * mx + wz * mz
                r, cos_t, eta_it, eta_ti = fresnel_dielectric(cih, eta)
                if transmit:
                    ox, oy, oz = refract(wx, ZERO, wz, mx, my, mz, cos_t, eta_ti)
                    s = mf_g1(ox, oy, oz, mx, my, mz, dist, alpha, alpha) * (ONE - r)
                    if oz * wz >= ZERO:
                        s = ZERO
                else:
                    ox, oy, oz = TWO * cih * mx - wx, TWO * cih * my, TWO * cih * mz - wz
                    s = mf_g1(ox, oy, oz, mx, my, mz, dist, alpha, alpha) * r
                    if oz <= ZERO or wz <= ZERO:
                        s = ZERO
                acc += s * w * np.float32(0.25)
        out[i] = acc
    return out


# -- rough and thin dielectrics ----------------------------------------------------------
# mat_param columns (tracer.material_row): 0 relative IOR int_ior / ext_ior; rough: 1
# alpha_u, 2 alpha_v, 3 distribution, 4 1 = all normals sampled; both: 5-7 specular
# reflectance, 8-10 specular transmittance.  Local directions are in the frame of the
# unflipped face normal (the outside is where it points).
@_jit
def rough_dielectric_eval(wix, wiy, wiz, wox, woy, woz, mp):
    """(f cos (3), solid-angle pdf) of Mitsuba's roughdielectric (radiance transport)."""
    return rough_dielectric_eval_alpha(wix, wiy, wiz, wox, woy, woz, mp, mp[1], mp[2])


@_jit
def rough_dielectric_eval_alpha(wix, wiy, wiz, wox, woy, woz, mp, au, av):
    """:func:`rough_dielectric_eval` with the roughness (au, av) given (a texture's, per hit)."""
    if wiz == ZERO:
        return ZERO, ZERO, ZERO, ZERO
    eta_m, dist, vis = mp[0], np.int64(mp[3]), mp[4] == ZERO
    reflect = wiz * woz > ZERO
    eta = eta_m if wiz > ZERO else ONE / eta_m
    inv_eta = ONE / eta_m if wiz > ZERO else eta_m
    sc = ONE if reflect else eta
    mx, my, mz = wix + wox * sc, wiy + woy * sc, wiz + woz * sc
    inv = ONE / np.float32(math.sqrt(mx * mx + my * my + mz * mz))
    if mz < ZERO:
        inv = -inv
    mx, my, mz = mx * inv, my * inv, mz * inv
    dwi = wix * mx + wiy * my + wiz * mz
    dwo = wox * mx + woy * my + woz * mz
    if not (dwi * wiz > ZERO and dwo * woz > ZERO):
        return ZERO, ZERO, ZERO, ZERO
    d = mf_d(mx, my, mz, dist, au, av)
    f = fresnel_dielectric(dwi, eta_m)[0]
    g = mf_g1(wix, wiy, wiz, mx, my, mz, dist, au, av) * mf_g1(wox, woy, woz, mx, my, mz, dist, au, av)
    if reflect:
        v = f * d * g / (np.float32(4) * abs(wiz))
        c0, c1, c2 = mp[5], mp[6], mp[7]
        dwh = ONE / (np.float32(4) * dwo)
    else:
        den = dwi + eta * dwo
        v = abs((inv_eta * inv_eta) * (ONE - f) * d * g * eta * eta * dwi * dwo / (wiz * (den * den)))
        c0, c1, c2 = mp[8], mp[9], mp[10]
        dwh = eta * eta * dwo / (den * den)
    # the density of sample(): Walter et al.'s widened lobe where all normals are sampled
    ks = ONE if vis else np.float32(1.2) - np.float32(0.2) * np.float32(math.sqrt(abs(wiz)))
    if vis:
        sg = ONE if wiz >= ZERO else -ONE
        sx, sy, sz = wix * sg, wiy * sg, wiz * sg
        prob = d * mf_g1(sx, sy, sz, mx, my, mz, dist, au, av) * abs(sx * mx + sy * my + sz * mz) / sz
    else:
        prob = mf_d(mx, my, mz, dist, au * ks, av * ks) * mz
    prob = prob * (f if reflect else ONE - f)
    return v * c0, v * c1, v * c2, prob * abs(dwh)


@_jit
def rough_dielectric_sample(wix, wiy, wiz, u_lobe, u0, u1, mp):
    """Mitsuba's roughdielectric sample: a microfacet normal (BSDF_DIR), then reflection
    or refraction through it by its Fresnel term (BSDF_LOBE).

    Returns (valid, wo (3), weight (3), solid-angle pdf, relative IOR crossed).
    """
    return rough_dielectric_sample_alpha(wix, wiy, wiz, u_lobe, u0, u1, mp, mp[1], mp[2])


@_jit
def rough_dielectric_sample_alpha(wix, wiy, wiz, u_lobe, u0, u1, mp, au, av):
    """:func:`rough_dielectric_sample` with the roughness (au, av) given (a texture's, per hit)."""
    eta_m, dist, vis = mp[0], np.int64(mp[3]), mp[4] == ZERO
    if wiz == ZERO:
        return False, ZERO, ZERO, ONE, ZERO, ZERO, ZERO, ZERO, ONE
    ks = ONE if vis else np.float32(1.2) - np.float32(0.2) * np.float32(math.sqrt(abs(wiz)))
    sg = ONE if wiz >= ZERO else -ONE
    mx, my, mz, pdf = mf_sample(wix * sg, wiy * sg, wiz * sg, dist, au * ks, av * ks, vis, u0, u1)
    if pdf == ZERO:
        return False, ZERO, ZERO, ONE, ZERO, ZERO, ZERO, ZERO, ONE
    dwi = wix * mx + wiy * my + wiz * mz
    f, cos_t, eta_it, eta_ti = fresnel_dielectric(dwi, eta_m)
    if u_lobe <= f:
        wox, woy, woz = TWO * dwi * mx - wix, TWO * dwi * my - wiy, TWO * dwi * mz - wiz
        pdf = pdf * f
        c0, c1, c2 = mp[5], mp[6], mp[7]
        dwh = ONE / (np.float32(4) * (wox * mx + woy * my + woz * mz))
        eta_sel = ONE
    else:
        wox, woy, woz = refract(wix, wiy, wiz, mx, my, mz, cos_t, eta_ti)
        pdf = pdf * (ONE - f)
        fac = eta_ti * eta_ti
        c0, c1, c2 = fac * mp[8], fac * mp[9], fac * mp[10]
        dwo = wox * mx + woy * my + woz * mz
        den = dwi + eta_it * dwo
        dwh = eta_it * eta_it * dwo / (den * den)
        eta_sel = eta_it
    g = mf_g1(wox, woy, woz, mx, my, mz, dist, au, av)
    if not vis:
        g = g * mf_g1(wix, wiy, wiz, mx, my, mz, dist, au, av) * dwi / (wiz * mz)
    pdf = pdf * abs(dwh)
    valid = pdf > ZERO and g != ZERO
    return valid, wox, woy, woz, c0 * g, c1 * g, c2 * g, pdf, eta_sel


@_jit
def thin_dielectric_reflectance(cos_i, eta):
    """Reflectance of a thin slab with all its internal reflections: R' = 2R / (1 + R)
    (Mitsuba's thindielectric)."""
    r = fresnel_dielectric(abs(cos_i), eta)[0]
    return r * (TWO / (ONE + r))


@_jit
def mis_power(a, b):
    """Power heuristic a^2 / (a^2 + b^2)."""
    return a * a / (a * a + b * b)


# -- smooth shading (meshes with vertex normals) ---------------------------------------
@_jit(inline=True)
def interpolated_normal(vn, b1, b2):
    """Unit interpolated normal at barycentrics (b1, b2) of corner normals ``vn`` (9,)
    (:func:`shading_normal`'s arithmetic, not turned)."""
    x = vn[0] + (vn[3] - vn[0]) * b1 + (vn[6] - vn[0]) * b2
    y = vn[1] + (vn[4] - vn[1]) * b1 + (vn[7] - vn[1]) * b2
    z = vn[2] + (vn[5] - vn[2]) * b1 + (vn[8] - vn[2]) * b2
    il = np.float32(ONE / math.sqrt(x * x + y * y + z * z))
    return np.float32(x * il), np.float32(y * il), np.float32(z * il)


@_jit(inline=True)
def shading_normal(vn, b1, b2, dx, dy, dz):
    """Unit shading normal at barycentrics (b1, b2) of a triangle's corner normals ``vn``
    (9,), as Mitsuba's mesh interpolates it (n0 + b1 (n1 - n0) + b2 (n2 - n0), normalized),
    turned to face the incoming direction d (a two-sided BSDF's side)."""
    x = vn[0] + (vn[3] - vn[0]) * b1 + (vn[6] - vn[0]) * b2
    y = vn[1] + (vn[4] - vn[1]) * b1 + (vn[7] - vn[1]) * b2
    z = vn[2] + (vn[5] - vn[2]) * b1 + (vn[8] - vn[2]) * b2
    il = np.float32(ONE / math.sqrt(x * x + y * y + z * z))
    x, y, z = np.float32(x * il), np.float32(y * il), np.float32(z * il)
    if x * dx + y * dy + z * dz > ZERO:
        x, y, z = -x, -y, -z
    return x, y, z


@_jit(inline=True)
def tangent_frame(nx, ny, nz):
    """Tangents (s, t) of unit n, Duff et al. 2017 (tracer.coordinate_frames, Mitsuba's coordinate_system)."""
    sign = ONE if nz >= ZERO else -ONE
    a = np.float32(-ONE / (sign + nz))
    b = np.float32(nx * ny * a)
    return (
        np.float32(ONE + sign * nx * nx * a),
        np.float32(sign * b),
        np.float32(-sign * nx),
        b,
        np.float32(sign + ny * ny * a),
        np.float32(-ny),
    )


@_jit(inline=True)
def spawn_origin(ox, oy, oz, px, py, pz, gx, gy, gz, mm, wx, wy, wz):
    """A ray origin for direction w from hit p: ``o`` (p offset along the geometric normal
    g, which faces the incoming ray) where w leaves on g's side, else p offset the other
    way (Mitsuba's offset_p: a smooth-shaded direction can dip below the surface)."""
    if gx * wx + gy * wy + gz * wz >= ZERO:
        return ox, oy, oz
    return np.float32(px - gx * mm), np.float32(py - gy * mm), np.float32(pz - gz * mm)


# -- normal and bump maps (Mitsuba's normalmap / bumpmap) --------------------------------
@_jit(inline=True)
def perturbed_frame(k, b1, b2, dx, dy, dz, kind, tex, mirror_back, fr):
    """The shading frame a normal map (``kind`` 1) or bump map (2) gives at a hit of
    triangle ``k`` (barycentrics b1, b2) seen along d, as Mitsuba's plugins build it.

    Mitsuba's own frame first: n the interpolated vertex normal (or the face normal),
    s = dp/du made orthogonal to n, t = n x s.  ``tex``: the map's value at the hit (the
    raw RGB of a normal map; a bump map's (du, dv) height gradient times its scale).  The
    perturbed normal p and tangent are computed in that frame's coordinates
    (``normalmap.cpp`` / ``bumpmap.cpp`` ``frame()``, with their invalid-normal flip) and
    taken to the world.  ``mirror_back``: a two-sided BSDF seen from the back, which
    Mitsuba's ``twosided`` evaluates with the local z mirrored (its frame (s, t, -n)).

    ``fr``: :func:`frame_tables`.

    Returns (S (3), T (3), N (3), the base normal b (3, facing wi where mirrored), p_z).
    """
    if fr.smooth_tri[k] != 0:
        vn = fr.vnormal[k]
        nx = vn[0] + (vn[3] - vn[0]) * b1 + (vn[6] - vn[0]) * b2
        ny = vn[1] + (vn[4] - vn[1]) * b1 + (vn[7] - vn[1]) * b2
        nz = vn[2] + (vn[5] - vn[2]) * b1 + (vn[8] - vn[2]) * b2
        il = np.float32(ONE / math.sqrt(nx * nx + ny * ny + nz * nz))
        nx, ny, nz = np.float32(nx * il), np.float32(ny * il), np.float32(nz * il)
    else:
        nx, ny, nz = fr.normal[k, 0], fr.normal[k, 1], fr.normal[k, 2]
    ux, uy, uz = fr.dpdu[k, 0], fr.dpdu[k, 1], fr.dpdu[k, 2]
    c = nx * ux + ny * uy + nz * uz
    sx, sy, sz = ux - c * nx, uy - c * ny, uz - c * nz
    il = np.float32(ONE / math.sqrt(sx * sx + sy * sy + sz * sz))
    sx, sy, sz = sx * il, sy * il, sz * il
    tx, ty, tz = ny * sz - nz * sy, nz * sx - nx * sz, nx * sy - ny * sx
    wx = -(sx * dx + sy * dy + sz * dz)
    wy = -(tx * dx + ty * dy + tz * dz)
    wz = -(nx * dx + ny * dy + nz * dz)
    sg = ONE
    if mirror_back and wz < ZERO:
        sg = -ONE
        wz = -wz
    if kind == 1:
        qx, qy, qz = tex[0] * TWO - ONE, tex[1] * TWO - ONE, tex[2] * TWO - ONE
    else:
        vx, vy, vz = fr.dpdv[k, 0], fr.dpdv[k, 1], fr.dpdv[k, 2]
        cu = tex[0] - (nx * ux + ny * uy + nz * uz)
        cv = tex[1] - (nx * vx + ny * vy + nz * vz)
        ax, ay, az = nx * cu + ux, ny * cu + uy, nz * cu + uz
        bx, by, bz = nx * cv + vx, ny * cv + vy, nz * cv + vz
        mx, my, mz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
        il = np.float32(ONE / math.sqrt(mx * mx + my * my + mz * mz))
        mx, my, mz = mx * il, my * il, mz * il
        if fr.normal[k, 0] * mx + fr.normal[k, 1] * my + fr.normal[k, 2] * mz < ZERO:
            mx, my, mz = -mx, -my, -mz
        qx = sx * mx + sy * my + sz * mz
        qy = tx * mx + ty * my + tz * mz
        qz = nx * mx + ny * my + nz * mz
    if wz * (wx * qx + wy * qy + wz * qz) <= ZERO:
        qx, qy = -qx, -qy
    if kind == 1:
        il = np.float32(ONE / math.sqrt(qx * qx + qy * qy + qz * qz))
        qx, qy, qz = qx * il, qy * il, qz * il
        # s = normalize((1, 0, 0) - p p_x)
        ex, ey, ez = ONE - qx * qx, -qy * qx, -qz * qx
    else:
        # bumpmap.cpp: the world dp/du made orthogonal to the local p (as written there)
        c = qx * ux + qy * uy + qz * uz
        ex, ey, ez = ux - qx * c, uy - qy * c, uz - qz * c
    il = np.float32(ONE / math.sqrt(ex * ex + ey * ey + ez * ez))
    ex, ey, ez = ex * il, ey * il, ez * il
    fx, fy, fz = qy * ez - qz * ey, qz * ex - qx * ez, qx * ey - qy * ex
    bnx, bny, bnz = sg * nx, sg * ny, sg * nz
    return (
        sx * ex + tx * ey + bnx * ez,
        sy * ex + ty * ey + bny * ez,
        sz * ex + tz * ey + bnz * ez,
        sx * fx + tx * fy + bnx * fz,
        sy * fx + ty * fy + bny * fz,
        sz * fx + tz * fy + bnz * fz,
        sx * qx + tx * qy + bnx * qz,
        sy * qx + ty * qy + bny * qz,
        sz * qx + tz * qy + bnz * qz,
        bnx,
        bny,
        bnz,
        qz,
    )


@_jit(inline=True)
def perturbed_factor(bx, by, bz, px, py, pz, p_z, wx, wy, wz):
    """The factor Mitsuba's normal and bump maps apply for world direction w: 0 where w
    lies on different sides of the base normal b and the perturbed normal p, else
    Estevez et al.'s shadow-terminator term ``2 / (1 + sqrt(1 + a2 tan^2 theta_w))``,
    ``a2 = min(tan^2 theta_p / 8, 1)`` (``normalmap_helpers.h``; ``p_z`` is p's cosine
    to b)."""
    cb = bx * wx + by * wy + bz * wz
    if not (cb * (px * wx + py * wy + pz * wz) > ZERO):
        return ZERO
    a2 = min(np.float32(0.125) * (max(ONE - p_z * p_z, ZERO) / (p_z * p_z)), ONE)
    t2 = max(ONE - cb * cb, ZERO) / (cb * cb)
    return TWO / (ONE + np.float32(math.sqrt(ONE + a2 * t2)))


@_jit
def perturbed_frame_array(tri, b1, b2, d, kind, tex, mirror_back, st):
    """Kernel entry for tests: (N, 13) rows of :func:`perturbed_frame`."""
    n = len(tri)
    out = np.empty((n, 13), np.float32)
    fr = frame_tables(st)
    for i in range(n):
        r = perturbed_frame(tri[i], b1[i], b2[i], d[i, 0], d[i, 1], d[i, 2], kind[i], tex[i], mirror_back, fr)
        for c in range(13):
            out[i, c] = r[c]
    return out


@_jit
def perturbed_factor_array(fr, w):
    """Kernel entry for tests: :func:`perturbed_factor` of rows of :func:`perturbed_frame_array`."""
    n = len(w)
    out = np.empty(n, np.float32)
    for i in range(n):
        f = fr[i]
        out[i] = perturbed_factor(f[9], f[10], f[11], f[6], f[7], f[8], f[12], w[i, 0], w[i, 1], w[i, 2])
    return out


# -- the bounce -------------------------------------------------------------------------
def _hits_kernel(mask: bool, barycentrics: bool, smooth_lights=False):
    """:func:`hits` compiled with (``mask``) or without the bookkeeping of
    ``PathState.valid``, which only a scene with a mask needs (elsewhere every path stays
    valid), as :func:`_shade_kernel`; ``barycentrics``: the scene has textures or smooth
    meshes (``st.textured or st.smooth``), whose hits take the float64 ray-triangle test;
    ``smooth_lights``: some area emitter is a smooth mesh, which emits on the side of its
    interpolated normal (Mitsuba's area emitter: ``cos_theta(si.wi) > 0`` in the shading
    frame, and that cosine in the density)."""
    MASK = bool(mask)
    BARY = bool(barycentrics)
    SMOOTH_LIGHTS = bool(smooth_lights)

    @_jit
    def hits(n, prim, depth, ps, out, st):
        """Retire missed paths (adding the environment), compact the hits to the front, add emitted radiance.

        On return, for the first ``m`` (returned) lanes: ``O`` holds the hit point
        ``o + t d``, ``D`` the incoming direction, ``tri`` the triangle, ``cos_o = -n_g . d``
        (``prev_pdf`` is left stale: :func:`shade` overwrites it unread) and ``bu``, ``bv`` the
        barycentrics (``textured`` only).  Embree is asked for the triangle only (its
        cheapest query); the distance comes from that triangle's plane (``plane``: float64
        unit normal and offset), or with the barycentrics from a float64 Moeller-Trumbore
        test where textures need them.  Emission reached from a camera ray or through a
        delta BSDF counts fully; otherwise it is MIS-weighted against NEE.
        """
        O, D, beta, acc, prev_pdf, lane = ps.O, ps.D, ps.beta, ps.acc, ps.prev_pdf, ps.lane
        pixel, index, tri, cos_o, bu, bv = ps.pixel, ps.index, ps.tri, ps.cos_o, ps.bu, ps.bv
        eta, prev_delta = ps.eta, ps.prev_delta
        v0, e1, e2, plane, normal = st.v0_f64, st.e1, st.e2, st.plane, st.normal
        is_emitter, le, pdf_area = st.is_emitter, st.le, st.pdf_area
        env = st.env_kind
        envt = env_tables(st)  # not st: see env_tables
        n_em = np.float32(st.num_emitters)
        j = 0
        for i in range(n):
            t_id = prim[i]
            if t_id < 0:
                a0, a1, a2 = acc[i, 0], acc[i, 1], acc[i, 2]
                if env != 0:
                    dx, dy, dz = D[i, 0], D[i, 1], D[i, 2]
                    r0, r1, r2 = env_radiance(dx, dy, dz, envt)
                    w = ONE
                    if not (depth == 0 or prev_delta[i]):
                        w = mis_power(prev_pdf[i], env_pdf(dx, dy, dz, envt) / n_em)
                    a0 += beta[i, 0] * (w * r0)
                    a1 += beta[i, 1] * (w * r1)
                    a2 += beta[i, 2] * (w * r2)
                if MASK and not ps.valid[i]:
                    continue
                out[lane[i], 0] = a0
                out[lane[i], 1] = a1
                out[lane[i], 2] = a2
                continue
            ox, oy, oz = O[i, 0], O[i, 1], O[i, 2]
            dx, dy, dz = D[i, 0], D[i, 1], D[i, 2]
            if BARY:
                # Moeller-Trumbore in float64 (the ray is known to hit this triangle): the
                # distance and the barycentrics the texture lookup (or the shading normal) needs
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
                t = np.float32(
                    (plane[t_id, 3] - (plane[t_id, 0] * ox + plane[t_id, 1] * oy + plane[t_id, 2] * oz))
                    / (plane[t_id, 0] * dx + plane[t_id, 1] * dy + plane[t_id, 2] * dz)
                )
            # hit point from the ray (the offset of the next ray dwarfs its float32 error)
            O[j, 0] = dx * t + ox
            O[j, 1] = dy * t + oy
            O[j, 2] = dz * t + oz
            D[j, 0], D[j, 1], D[j, 2] = dx, dy, dz
            nx, ny, nz = normal[t_id, 0], normal[t_id, 1], normal[t_id, 2]
            co = -(nx * dx + ny * dy + nz * dz)
            b0, b1, b2 = beta[i, 0], beta[i, 1], beta[i, 2]
            a0, a1, a2 = acc[i, 0], acc[i, 1], acc[i, 2]
            pp = prev_pdf[i]
            # emitter hit: one-sided; MIS-weighted against NEE except on the camera ray
            ce = co
            if SMOOTH_LIGHTS and is_emitter[t_id] and st.smooth_tri[t_id] != 0:
                ux, uy, uz = interpolated_normal(st.vnormal[t_id], bu[j], bv[j])
                ce = -(ux * dx + uy * dy + uz * dz)
            if is_emitter[t_id] and ce > ZERO:
                if depth == 0 or prev_delta[i]:
                    a0 += b0 * le[t_id, 0]
                    a1 += b1 * le[t_id, 1]
                    a2 += b2 * le[t_id, 2]
                else:
                    pdf_em = pdf_area[t_id] * t * t / ce
                    w = pp * pp / (pp * pp + pdf_em * pdf_em)
                    a0 += b0 * (w * le[t_id, 0])
                    a1 += b1 * (w * le[t_id, 1])
                    a2 += b2 * (w * le[t_id, 2])
            beta[j, 0], beta[j, 1], beta[j, 2] = b0, b1, b2
            acc[j, 0], acc[j, 1], acc[j, 2] = a0, a1, a2
            lane[j] = lane[i]
            pixel[j] = pixel[i]
            index[j] = index[i]
            eta[j] = eta[i]
            if MASK:
                ps.valid[j] = 1 if is_emitter[t_id] else ps.valid[i]
            tri[j] = t_id
            cos_o[j] = co
            j += 1
        return j

    return hits


@functools.cache
def hits_kernel(mask: bool, barycentrics: bool, smooth_lights=False):
    """The compiled :func:`hits` variant (built once per process)."""
    return _hits_kernel(mask, barycentrics, smooth_lights)


def hits(n, prim, depth, ps, out, st):
    """:func:`_hits_kernel`'s ``hits`` for the scene of ``st`` (with or without masks)."""
    return hits_kernel(st.has_mask, st.textured or st.smooth, st.smooth_lights)(n, prim, depth, ps, out, st)


@_jit
def retire(n, ps, out, op):
    """Write the radiance of the first ``n`` paths to their output rows.

    These paths stop at their last vertex.  One that has only passed through masks so
    far counts where Mitsuba's vectorized ``path`` counts it: when the mask hit here
    would pick its surface (probability ``op``, the opacity at the hit, (n,)), taken
    here in expectation as the weight ``op``.
    """
    acc, lane, valid = ps.acc, ps.lane, ps.valid
    for i in range(n):
        if valid[i] or op.shape[0] == 0:
            out[lane[i], 0] = acc[i, 0]
            out[lane[i], 1] = acc[i, 1]
            out[lane[i], 2] = acc[i, 2]
        else:
            out[lane[i], 0] = acc[i, 0] * op[i]
            out[lane[i], 1] = acc[i, 1] * op[i]
            out[lane[i], 2] = acc[i, 2] * op[i]


def _shade_kernel(
    materials: int,
    mask: bool,
    smooth: bool,
    delta_lights: bool,
    one_sided: bool,
    perturbed=False,
    light_textures: bool = False,
    smooth_lights: bool = False,
    textured_alpha: bool = False,
    light_only: bool = False,
    light_weights: tuple = (1.0, 1.0),
):
    """The :func:`shade` kernel compiled for a kind of scene: the code of the materials
    whose bit ``1 << MAT_*`` is set in ``materials``, of masks (``mask``), of smooth
    shading (``smooth``), of light samples on point, spot or directional lights
    (``delta_lights``), of one-sided materials (``one_sided``), of normal and bump
    maps (``perturbed``), of projectors and textured spots (``light_textures``) and of
    smooth area emitters (``smooth_lights``) and of textured roughness (``textured_alpha``)
    is left out where it is not set.

    Each branch left out is one the scene's lanes never take, so every variant computes
    the same bits; the smaller loop is faster (Cornell box: see docs/PERFORMANCE.md).
    Numba freezes the flags (closure constants) and caches each variant on its own.

    ``light_weights`` (value, density) scale the area and environment light samples
    (Mitsuba's ``direct`` with ``n_e`` emitter and ``n_b`` BSDF samples: (1 / n_b,
    n_e / n_b), or with ``light_only`` (1 / n_e, unused)).  Its light sample's weight
    is the power heuristic of the densities times the sample counts over ``n_e``,
    mis(n_e p_l, n_b p_b) / n_e; the callers' mis(p, p_b) / p of the scaled density
    p = p_l n_e / n_b times the value scale 1 / n_b is that.  A delta light's sample
    keeps weight 1 whatever the counts, as Mitsuba 3.9's ``direct`` weights it (each of
    its ``n_e`` samples in full).  (1, 1), the default, leaves the code out.
    """
    THIN = bool(materials >> MAT_THIN_DIELECTRIC & 1)
    DIELECTRIC = bool(materials >> MAT_DIELECTRIC & 1)
    CONDUCTOR = bool(materials >> MAT_CONDUCTOR & 1)
    ROUGH_DIELECTRIC = bool(materials >> MAT_ROUGH_DIELECTRIC & 1)
    ROUGH_CONDUCTOR = bool(materials >> MAT_ROUGH_CONDUCTOR & 1)
    PLASTICS = bool(materials >> MAT_PLASTIC & 1 or materials >> MAT_ROUGH_PLASTIC & 1)
    BLEND = bool(materials >> MAT_BLEND & 1)
    MASK = bool(mask)
    SMOOTH = bool(smooth)
    DELTA = bool(delta_lights)
    ONE_SIDED = bool(one_sided)
    PERTURB = bool(perturbed)
    SMOOTH_LIGHTS = bool(smooth_lights)
    LTEX = bool(light_textures)
    TEX_ALPHA = bool(textured_alpha)
    LONLY = bool(light_only)  # Mitsuba's direct without BSDF samples: light samples weighted 1
    LWEIGHT = tuple(light_weights) != (1.0, 1.0)
    LW_VALUE, LW_PDF = (np.float32(w) for w in light_weights)

    @_jit
    def shade(m, ps, u, tex_albedo, st, sr, tex_opacity, tex_frame):
        """Scatter at the hit points: next-event estimation and BSDF sampling.

        For the first ``m`` lanes (as left by :func:`hits`): multiplies ``beta`` by the
        BSDF weight, writes the valid light samples of non-delta BSDFs as shadow rays
        (``sr``, compacted; their unoccluded contribution in ``sr.contrib``) and replaces
        ``O``, ``D``, ``prev_pdf``, ``prev_delta`` (and ``eta`` through glass) with the
        next ray.  ``u`` holds the bounce's samples, column = block offset
        (:func:`layout.bounce_offsets`).  ``tex_albedo`` (m, 3) overrides the
        per-triangle albedo when it has rows (textured scenes; a textured roughness's
        (alpha_u, alpha_v) in its columns 0-1), ``tex_opacity`` (m,) a mask's
        per-triangle opacity (textured masks), ``tex_frame`` (m, 3) the normal or bump
        map's value at the hit (:func:`perturbed_frame`).  Returns the number of shadow rays.
        """
        O, D, beta, prev_pdf, tri, cos_o = ps.O, ps.D, ps.beta, ps.prev_pdf, ps.tri, ps.cos_o
        normal, tan_s, tan_t, albedo = st.normal, st.tan_s, st.tan_t, st.albedo
        mat_type, mat_param = st.mat_type, st.mat_param
        # the inlined functions get these records, not st (see env_tables)
        lights, env, frames = light_tables(st), env_tables(st), frame_tables(st)
        s_org, s_dir, s_tfar, s_lane, s_contrib = sr.org, sr.dir, sr.tfar, sr.lane, sr.contrib
        textured = tex_albedo.shape[0] > 0
        s = 0
        for i in range(m):
            k = tri[i]
            mt = mat_type[k]
            if MASK:
                was_valid = ps.valid[i]
                ps.valid[i] = 1  # a scattering vertex (Mitsuba's valid_ray)
            px, py, pz = O[i, 0], O[i, 1], O[i, 2]
            nx, ny, nz = normal[k, 0], normal[k, 1], normal[k, 2]
            co = cos_o[i]
            if math.copysign(1.0, co) < 0:  # the normal facing the incoming ray
                nx, ny, nz = -nx, -ny, -nz
            mm = fmax(fmax(abs(px), abs(py)), abs(pz))
            mm = (mm + ONE) * RAY_EPS
            ox = nx * mm + px
            oy = ny * mm + py
            oz = nz * mm + pz
            dx, dy, dz = D[i, 0], D[i, 1], D[i, 2]
            ci = abs(co)  # cos(wi, n) on the incoming side
            # a smooth-shaded mesh: BSDFs evaluated and sampled in the frame of the
            # interpolated normal (turned to the incoming side; the dielectrics take its
            # unturned sign for inside and outside); ray origins leave on the side of their
            # direction
            smooth = SMOOTH and st.smooth_tri[k] != 0
            fx, fy, fz = nx, ny, nz  # the geometric normal facing the incoming ray
            ts0, ts1, ts2 = tan_s[k, 0], tan_s[k, 1], tan_s[k, 2]
            tt0, tt1, tt2 = tan_t[k, 0], tan_t[k, 1], tan_t[k, 2]
            as0, as1, as2 = st.sh_s[k, 0], st.sh_s[k, 1], st.sh_s[k, 2]
            at0, at1, at2 = st.sh_t[k, 0], st.sh_t[k, 1], st.sh_t[k, 2]
            if smooth:
                nx, ny, nz = shading_normal(st.vnormal[k], ps.bu[i], ps.bv[i], dx, dy, dz)
                ci = np.float32(-(nx * dx + ny * dy + nz * dz))
                ts0, ts1, ts2, tt0, tt1, tt2 = tangent_frame(nx, ny, nz)
                # Mitsuba's sh_frame.s: dp/du (along sh_s) made orthogonal to the shading normal
                c = np.float32(nx * as0 + ny * as1 + nz * as2)
                as0, as1, as2 = np.float32(as0 - c * nx), np.float32(as1 - c * ny), np.float32(as2 - c * nz)
                il = np.float32(ONE / math.sqrt(as0 * as0 + as1 * as1 + as2 * as2))
                as0, as1, as2 = np.float32(as0 * il), np.float32(as1 * il), np.float32(as2 * il)
                at0 = np.float32(ny * as2 - nz * as1)
                at1 = np.float32(nz * as0 - nx * as2)
                at2 = np.float32(nx * as1 - ny * as0)

            if ONE_SIDED and mat_param[k, P_ONE_SIDED] != ZERO:
                # a one-sided BSDF (Mitsuba's, not in twosided) hit from the back of its
                # shading normal (unturned: the interpolated one on a smooth mesh) is black:
                # no light sample, the path ends (finish retires a zero throughput)
                back = co <= ZERO
                if smooth:
                    vn, b1, b2 = st.vnormal[k], ps.bu[i], ps.bv[i]
                    back = (
                        (vn[0] + (vn[3] - vn[0]) * b1 + (vn[6] - vn[0]) * b2) * dx
                        + (vn[1] + (vn[4] - vn[1]) * b1 + (vn[7] - vn[1]) * b2) * dy
                        + (vn[2] + (vn[5] - vn[2]) * b1 + (vn[8] - vn[2]) * b2) * dz
                    ) >= ZERO
                if back:
                    if MASK:
                        # a mask around a one-sided base: its null choice still passes
                        # straight through (probability 1 - opacity); the base, black
                        # from the back, ends the path (Mitsuba's mask: opacity * base)
                        opac = tex_opacity[i] if tex_opacity.shape[0] > 0 else st.opacity[k]
                        if opac < ONE and u[i, L.BSDF_LOBE] >= opac:
                            O[i, 0], O[i, 1], O[i, 2] = px - nx * mm, py - ny * mm, pz - nz * mm
                            ps.prev_delta[i] = 1
                            prev_pdf[i] = ONE
                            ps.valid[i] = was_valid
                            continue
                    beta[i, 0], beta[i, 1], beta[i, 2] = ZERO, ZERO, ZERO
                    ps.prev_delta[i] = 1
                    prev_pdf[i] = ONE
                    continue

            spawn = smooth  # ray origins leave on the side of their direction
            pert = PERTURB and st.frame_kind[k] != 0
            pbx = pby = pbz = pqz = ZERO
            if pert:
                # a normal or bump map: the BSDF in the perturbed frame (perturbed_frame);
                # each direction also gets perturbed_factor (0 across the two normals)
                (ts0, ts1, ts2, tt0, tt1, tt2, nx, ny, nz, pbx, pby, pbz, pqz) = perturbed_frame(
                    k,
                    ps.bu[i],
                    ps.bv[i],
                    dx,
                    dy,
                    dz,
                    st.frame_kind[k],
                    tex_frame[i],
                    not (ONE_SIDED and mat_param[k, P_ONE_SIDED] != ZERO),
                    frames,
                )
                as0, as1, as2, at0, at1, at2 = ts0, ts1, ts2, tt0, tt1, tt2
                ci = np.float32(-(nx * dx + ny * dy + nz * dz))
                spawn = True
                if not ci > ZERO:  # wi below the perturbed normal: the BSDF gives nothing
                    beta[i, 0], beta[i, 1], beta[i, 2] = ZERO, ZERO, ZERO
                    ps.prev_delta[i] = 1
                    prev_pdf[i] = ONE
                    continue

            if THIN and mt == MAT_THIN_DIELECTRIC:
                # a thin slab: delta reflection (all internal bounces summed) or straight through
                ps.prev_delta[i] = 1
                prev_pdf[i] = ONE
                if u[i, L.BSDF_LOBE] <= thin_dielectric_reflectance(ci, mat_param[k, 0]):
                    D[i, 0], D[i, 1], D[i, 2] = dx + TWO * ci * nx, dy + TWO * ci * ny, dz + TWO * ci * nz
                    O[i, 0], O[i, 1], O[i, 2] = ox, oy, oz
                    for c in range(3):
                        beta[i, c] = beta[i, c] * mat_param[k, 5 + c]
                else:
                    O[i, 0], O[i, 1], O[i, 2] = px - fx * mm, py - fy * mm, pz - fz * mm
                    for c in range(3):
                        beta[i, c] = beta[i, c] * mat_param[k, 8 + c]
                if spawn:
                    O[i, 0], O[i, 1], O[i, 2] = spawn_origin(
                        ox, oy, oz, px, py, pz, fx, fy, fz, mm, D[i, 0], D[i, 1], D[i, 2]
                    )
                continue

            if (DIELECTRIC and mt == MAT_DIELECTRIC) or (CONDUCTOR and mt == MAT_CONDUCTOR):
                # delta BSDFs: no light sample (Mitsuba samples emitters only for smooth BSDFs)
                ps.prev_delta[i] = 1
                prev_pdf[i] = ONE
                rx, ry, rz = dx + TWO * ci * nx, dy + TWO * ci * ny, dz + TWO * ci * nz  # mirror
                if CONDUCTOR and mt == MAT_CONDUCTOR:
                    for c in range(3):
                        beta[i, c] = beta[i, c] * fresnel_conductor(ci, mat_param[k, c], mat_param[k, 3 + c])
                    D[i, 0], D[i, 1], D[i, 2] = rx, ry, rz
                    O[i, 0], O[i, 1], O[i, 2] = ox, oy, oz
                    if spawn:
                        O[i, 0], O[i, 1], O[i, 2] = spawn_origin(ox, oy, oz, px, py, pz, fx, fy, fz, mm, rx, ry, rz)
                    continue
                # dielectric: cos_i against the unflipped normal (outside = where it points;
                # the interpolated one on a smooth mesh)
                gx, gy, gz = normal[k, 0], normal[k, 1], normal[k, 2]
                cs = co
                if smooth:
                    gx, gy, gz = interpolated_normal(st.vnormal[k], ps.bu[i], ps.bv[i])
                    cs = np.float32(-(gx * dx + gy * dy + gz * dz))
                r, cos_t, eta_it, eta_ti = fresnel_dielectric(cs, mat_param[k, 0])
                if u[i, L.BSDF_LOBE] <= r:
                    D[i, 0], D[i, 1], D[i, 2] = rx, ry, rz
                    O[i, 0], O[i, 1], O[i, 2] = ox, oy, oz
                else:
                    # refract: wo = -eta_ti wi_tangent + cos_t n (unflipped n), wi = -d
                    tx = eta_ti * (dx + cs * gx) + cos_t * gx
                    ty = eta_ti * (dy + cs * gy) + cos_t * gy
                    tz = eta_ti * (dz + cs * gz) + cos_t * gz
                    D[i, 0], D[i, 1], D[i, 2] = tx, ty, tz
                    O[i, 0], O[i, 1], O[i, 2] = px - fx * mm, py - fy * mm, pz - fz * mm
                    f = eta_ti * eta_ti  # radiance is compressed into the denser medium
                    beta[i, 0], beta[i, 1], beta[i, 2] = beta[i, 0] * f, beta[i, 1] * f, beta[i, 2] * f
                    ps.eta[i] = ps.eta[i] * eta_it
                if spawn:
                    O[i, 0], O[i, 1], O[i, 2] = spawn_origin(
                        ox, oy, oz, px, py, pz, fx, fy, fz, mm, D[i, 0], D[i, 1], D[i, 2]
                    )
                continue

            ps.prev_delta[i] = 0
            if ROUGH_DIELECTRIC and mt == MAT_ROUGH_DIELECTRIC:
                # an interface whose outside is where the (unflipped) face normal points; the
                # light sample and the next ray leave on the side of their direction
                mp = mat_param[k]
                gx, gy, gz = normal[k, 0], normal[k, 1], normal[k, 2]
                wiz = co
                au, av = mp[1], mp[2]
                if TEX_ALPHA and mp[P_ROUGHDIELECTRIC_TEXTURED] != ZERO:
                    # Mitsuba's distribution built per hit from the textures' eval_1
                    au, av = fmax(tex_albedo[i, 0], ALPHA_MIN), fmax(tex_albedo[i, 1], ALPHA_MIN)
                if au == av:
                    sx_, sy_, sz_ = tan_s[k, 0], tan_s[k, 1], tan_s[k, 2]
                    tx_, ty_, tz_ = tan_t[k, 0], tan_t[k, 1], tan_t[k, 2]
                else:
                    sx_, sy_, sz_ = st.sh_s[k, 0], st.sh_s[k, 1], st.sh_s[k, 2]
                    tx_, ty_, tz_ = st.sh_t[k, 0], st.sh_t[k, 1], st.sh_t[k, 2]
                if smooth:
                    # the frame of the unturned interpolated normal (s along dp/du where anisotropic)
                    gx, gy, gz = interpolated_normal(st.vnormal[k], ps.bu[i], ps.bv[i])
                    wiz = np.float32(-(gx * dx + gy * dy + gz * dz))
                    if au == av:
                        sx_, sy_, sz_, tx_, ty_, tz_ = tangent_frame(gx, gy, gz)
                    else:
                        sx_, sy_, sz_ = as0, as1, as2
                        tx_ = np.float32(gy * as2 - gz * as1)
                        ty_ = np.float32(gz * as0 - gx * as2)
                        tz_ = np.float32(gx * as1 - gy * as0)
                wix = -(sx_ * dx + sy_ * dy + sz_ * dz)
                wiy = -(tx_ * dx + ty_ * dy + tz_ * dz)
                b0, b1, b2 = beta[i, 0], beta[i, 1], beta[i, 2]
                valid, wx, wy, wz, tfar, e0, e1, e2, pdf_em, delta = sample_emitter(
                    u[i, L.LIGHT_CHOICE],
                    u[i, L.LIGHT_POINT],
                    u[i, L.LIGHT_POINT + 1],
                    px,
                    py,
                    pz,
                    lights,
                    env,
                    DELTA,
                    LTEX,
                    SMOOTH_LIGHTS,
                    px,
                    py,
                    pz,
                    LONLY,
                    LWEIGHT,
                    LW_VALUE,
                    LW_PDF,
                )
                if valid:
                    wox = sx_ * wx + sy_ * wy + sz_ * wz
                    woy = tx_ * wx + ty_ * wy + tz_ * wz
                    woz = gx * wx + gy * wy + gz * wz
                    f0, f1, f2, pb = rough_dielectric_eval_alpha(wix, wiy, wiz, wox, woy, woz, mp, au, av)
                    if pb > ZERO:
                        g = ONE if delta else mis_power(pdf_em, pb) / pdf_em
                        side = mm if woz >= ZERO else -mm
                        s_org[s, 0], s_org[s, 1], s_org[s, 2] = gx * side + px, gy * side + py, gz * side + pz
                        if spawn:
                            s_org[s, 0], s_org[s, 1], s_org[s, 2] = spawn_origin(
                                ox, oy, oz, px, py, pz, fx, fy, fz, mm, wx, wy, wz
                            )
                        s_dir[s, 0], s_dir[s, 1], s_dir[s, 2] = wx, wy, wz
                        s_tfar[s] = tfar
                        s_lane[s] = i
                        s_contrib[s, 0] = b0 * (f0 * g * e0)
                        s_contrib[s, 1] = b1 * (f1 * g * e1)
                        s_contrib[s, 2] = b2 * (f2 * g * e2)
                        s += 1
                valid, wox, woy, woz, w0, w1, w2, pdf, eta_sel = rough_dielectric_sample_alpha(
                    wix, wiy, wiz, u[i, L.BSDF_LOBE], u[i, L.BSDF_DIR], u[i, L.BSDF_DIR + 1], mp, au, av
                )
                if valid:
                    beta[i, 0], beta[i, 1], beta[i, 2] = b0 * w0, b1 * w1, b2 * w2
                    prev_pdf[i] = pdf
                    ps.eta[i] = ps.eta[i] * eta_sel
                else:
                    beta[i, 0] = beta[i, 1] = beta[i, 2] = ZERO
                    prev_pdf[i] = ONE
                D[i, 0] = sx_ * wox + tx_ * woy + gx * woz
                D[i, 1] = sy_ * wox + ty_ * woy + gy * woz
                D[i, 2] = sz_ * wox + tz_ * woy + gz * woz
                side = mm if woz >= ZERO else -mm
                O[i, 0], O[i, 1], O[i, 2] = gx * side + px, gy * side + py, gz * side + pz
                if spawn:
                    O[i, 0], O[i, 1], O[i, 2] = spawn_origin(
                        ox, oy, oz, px, py, pz, fx, fy, fz, mm, D[i, 0], D[i, 1], D[i, 2]
                    )
                continue

            if ROUGH_CONDUCTOR and mt == MAT_ROUGH_CONDUCTOR:
                au, av = mat_param[k, 6], mat_param[k, 7]
                if TEX_ALPHA and mat_param[k, P_ROUGHCONDUCTOR_TEXTURED] != ZERO:
                    # Mitsuba's distribution built per hit from the textures' eval_1
                    au, av = fmax(tex_albedo[i, 0], ALPHA_MIN), fmax(tex_albedo[i, 1], ALPHA_MIN)
                dist = np.int64(mat_param[k, 8])
                vis = mat_param[k, 9] == ZERO
                if au == av:  # isotropic: any tangent frame
                    sx_, sy_, sz_ = ts0, ts1, ts2
                    tx_, ty_, tz_ = tt0, tt1, tt2
                else:  # anisotropic: Mitsuba's shading frame (s along dp/du)
                    sx_, sy_, sz_ = as0, as1, as2
                    tx_, ty_, tz_ = at0, at1, at2
                wix = -(sx_ * dx + sy_ * dy + sz_ * dz)
                wiy = -(tx_ * dx + ty_ * dy + tz_ * dz)
                wiz = ci
                b0, b1, b2 = beta[i, 0], beta[i, 1], beta[i, 2]
                valid, wx, wy, wz, tfar, e0, e1, e2, pdf_em, delta = sample_emitter(
                    u[i, L.LIGHT_CHOICE],
                    u[i, L.LIGHT_POINT],
                    u[i, L.LIGHT_POINT + 1],
                    ox,
                    oy,
                    oz,
                    lights,
                    env,
                    DELTA,
                    LTEX,
                    SMOOTH_LIGHTS,
                    px,
                    py,
                    pz,
                    LONLY,
                    LWEIGHT,
                    LW_VALUE,
                    LW_PDF,
                )
                if valid:
                    wox = sx_ * wx + sy_ * wy + sz_ * wz
                    woy = tx_ * wx + ty_ * wy + tz_ * wz
                    woz = nx * wx + ny * wy + nz * wz
                    fc, pb, cih = mf_eval(wix, wiy, wiz, wox, woy, woz, dist, au, av, vis)
                    if PERTURB and pert:
                        fc = fc * perturbed_factor(pbx, pby, pbz, nx, ny, nz, pqz, wx, wy, wz)
                    if fc > ZERO:
                        wmis = ONE if delta else mis_power(pdf_em, pb)
                        g = fc * wmis / (ONE if delta else pdf_em)
                        s_org[s, 0], s_org[s, 1], s_org[s, 2] = ox, oy, oz
                        if spawn:
                            s_org[s, 0], s_org[s, 1], s_org[s, 2] = spawn_origin(
                                ox, oy, oz, px, py, pz, fx, fy, fz, mm, wx, wy, wz
                            )
                        s_dir[s, 0], s_dir[s, 1], s_dir[s, 2] = wx, wy, wz
                        s_tfar[s] = tfar
                        s_lane[s] = i
                        s_contrib[s, 0] = b0 * (g * fresnel_conductor(cih, mat_param[k, 0], mat_param[k, 3]) * e0)
                        s_contrib[s, 1] = b1 * (g * fresnel_conductor(cih, mat_param[k, 1], mat_param[k, 4]) * e1)
                        s_contrib[s, 2] = b2 * (g * fresnel_conductor(cih, mat_param[k, 2], mat_param[k, 5]) * e2)
                        s += 1
                valid, wox, woy, woz, wgt, pdf, cih = mf_reflect(
                    wix, wiy, wiz, dist, au, av, vis, u[i, L.BSDF_DIR], u[i, L.BSDF_DIR + 1]
                )
                if PERTURB and pert and valid:
                    wgt = wgt * perturbed_factor(
                        pbx,
                        pby,
                        pbz,
                        nx,
                        ny,
                        nz,
                        pqz,
                        sx_ * wox + tx_ * woy + nx * woz,
                        sy_ * wox + ty_ * woy + ny * woz,
                        sz_ * wox + tz_ * woy + nz * woz,
                    )
                if valid:
                    for c in range(3):
                        beta[i, c] = beta[i, c] * (wgt * fresnel_conductor(cih, mat_param[k, c], mat_param[k, 3 + c]))
                    prev_pdf[i] = pdf
                else:
                    beta[i, 0] = beta[i, 1] = beta[i, 2] = ZERO
                    prev_pdf[i] = ONE
                D[i, 0] = sx_ * wox + tx_ * woy + nx * woz
                D[i, 1] = sy_ * wox + ty_ * woy + ny * woz
                D[i, 2] = sz_ * wox + tz_ * woy + nz * woz
                O[i, 0], O[i, 1], O[i, 2] = ox, oy, oz
                if spawn:
                    O[i, 0], O[i, 1], O[i, 2] = spawn_origin(
                        ox, oy, oz, px, py, pz, fx, fy, fz, mm, D[i, 0], D[i, 1], D[i, 2]
                    )
                continue

            if BLEND and mt == MAT_BLEND:
                # a blendbsdf (blend_eval / blend_sample): the light sample where a child
                # has a smooth lobe, then Mitsuba's choice of a child (BSDF_LOBE)
                mp = mat_param[k]
                row = np.int64(mp[0])
                wb = tex_albedo[i, 0] if (textured and mp[2] != ZERO) else mp[1]
                wb = min(max(wb, ZERO), ONE)  # Mitsuba's clip(eval_1, 0, 1)
                if mp[3] != ZERO:  # an anisotropic child: Mitsuba's shading frame (s along dp/du)
                    sx_, sy_, sz_, tx_, ty_, tz_ = as0, as1, as2, at0, at1, at2
                else:
                    sx_, sy_, sz_, tx_, ty_, tz_ = ts0, ts1, ts2, tt0, tt1, tt2
                wix = -(sx_ * dx + sy_ * dy + sz_ * dz)
                wiy = -(tx_ * dx + ty_ * dy + tz_ * dz)
                wiz = ci
                b0, b1, b2 = beta[i, 0], beta[i, 1], beta[i, 2]
                if mp[4] != ZERO:
                    valid, wx, wy, wz, tfar, e0, e1, e2, pdf_em, delta = sample_emitter(
                        u[i, L.LIGHT_CHOICE],
                        u[i, L.LIGHT_POINT],
                        u[i, L.LIGHT_POINT + 1],
                        ox,
                        oy,
                        oz,
                        lights,
                        env,
                        DELTA,
                        LTEX,
                        SMOOTH_LIGHTS,
                        px,
                        py,
                        pz,
                        LONLY,
                        LWEIGHT,
                        LW_VALUE,
                        LW_PDF,
                    )
                    if valid:
                        wox = sx_ * wx + sy_ * wy + sz_ * wz
                        woy = tx_ * wx + ty_ * wy + tz_ * wz
                        woz = nx * wx + ny * wy + nz * wz
                        f0, f1, f2, pb = blend_eval(st, row, wb, wix, wiy, wiz, wox, woy, woz)
                        if pb > ZERO:
                            g = ONE if delta else mis_power(pdf_em, pb) / pdf_em
                            s_org[s, 0], s_org[s, 1], s_org[s, 2] = ox, oy, oz
                            if spawn:
                                s_org[s, 0], s_org[s, 1], s_org[s, 2] = spawn_origin(
                                    ox, oy, oz, px, py, pz, fx, fy, fz, mm, wx, wy, wz
                                )
                            s_dir[s, 0], s_dir[s, 1], s_dir[s, 2] = wx, wy, wz
                            s_tfar[s] = tfar
                            s_lane[s] = i
                            s_contrib[s, 0] = b0 * (f0 * g * e0)
                            s_contrib[s, 1] = b1 * (f1 * g * e1)
                            s_contrib[s, 2] = b2 * (f2 * g * e2)
                            s += 1
                valid, wox, woy, woz, w0, w1, w2, pdf, delta = blend_sample(
                    st, row, wb, wix, wiy, wiz, u[i, L.BSDF_LOBE], u[i, L.BSDF_DIR], u[i, L.BSDF_DIR + 1]
                )
                if valid:
                    beta[i, 0], beta[i, 1], beta[i, 2] = b0 * w0, b1 * w1, b2 * w2
                    prev_pdf[i] = ONE if delta else pdf
                    ps.prev_delta[i] = 1 if delta else 0
                else:
                    beta[i, 0] = beta[i, 1] = beta[i, 2] = ZERO
                    prev_pdf[i] = ONE
                D[i, 0] = sx_ * wox + tx_ * woy + nx * woz
                D[i, 1] = sy_ * wox + ty_ * woy + ny * woz
                D[i, 2] = sz_ * wox + tz_ * woy + nz * woz
                O[i, 0], O[i, 1], O[i, 2] = ox, oy, oz
                if spawn:
                    O[i, 0], O[i, 1], O[i, 2] = spawn_origin(
                        ox, oy, oz, px, py, pz, fx, fy, fz, mm, D[i, 0], D[i, 1], D[i, 2]
                    )
                continue

            if textured:
                r0, r1, r2 = tex_albedo[i, 0], tex_albedo[i, 1], tex_albedo[i, 2]
            else:
                r0, r1, r2 = albedo[k, 0], albedo[k, 1], albedo[k, 2]
            if PLASTICS and (mt == MAT_PLASTIC or mt == MAT_ROUGH_PLASTIC):
                # plastics: the diffuse base's light sample, then Mitsuba's lobe choice (BSDF_LOBE)
                rough = mt == MAT_ROUGH_PLASTIC
                mp = mat_param[k]
                table = st.rough_table[np.int64(mp[11])]
                sx_, sy_, sz_ = ts0, ts1, ts2
                tx_, ty_, tz_ = tt0, tt1, tt2
                wix = -(sx_ * dx + sy_ * dy + sz_ * dz)
                wiy = -(tx_ * dx + ty_ * dy + tz_ * dz)
                wiz = ci
                b0, b1, b2 = beta[i, 0], beta[i, 1], beta[i, 2]
                valid, wx, wy, wz, tfar, e0, e1, e2, pdf_em, delta = sample_emitter(
                    u[i, L.LIGHT_CHOICE],
                    u[i, L.LIGHT_POINT],
                    u[i, L.LIGHT_POINT + 1],
                    ox,
                    oy,
                    oz,
                    lights,
                    env,
                    DELTA,
                    LTEX,
                    SMOOTH_LIGHTS,
                    px,
                    py,
                    pz,
                    LONLY,
                    LWEIGHT,
                    LW_VALUE,
                    LW_PDF,
                )
                if valid:
                    wox = sx_ * wx + sy_ * wy + sz_ * wz
                    woy = tx_ * wx + ty_ * wy + tz_ * wz
                    woz = nx * wx + ny * wy + nz * wz
                    f0, f1, f2, pb = plastic_eval(rough, wix, wiy, wiz, wox, woy, woz, mp, table, r0, r1, r2)
                    if PERTURB and pert:
                        fac = perturbed_factor(pbx, pby, pbz, nx, ny, nz, pqz, wx, wy, wz)
                        f0, f1, f2 = f0 * fac, f1 * fac, f2 * fac
                        if fac == ZERO:
                            pb = ZERO
                    if pb > ZERO:
                        g = ONE if delta else mis_power(pdf_em, pb) / pdf_em
                        s_org[s, 0], s_org[s, 1], s_org[s, 2] = ox, oy, oz
                        if spawn:
                            s_org[s, 0], s_org[s, 1], s_org[s, 2] = spawn_origin(
                                ox, oy, oz, px, py, pz, fx, fy, fz, mm, wx, wy, wz
                            )
                        s_dir[s, 0], s_dir[s, 1], s_dir[s, 2] = wx, wy, wz
                        s_tfar[s] = tfar
                        s_lane[s] = i
                        s_contrib[s, 0] = b0 * (f0 * g * e0)
                        s_contrib[s, 1] = b1 * (f1 * g * e1)
                        s_contrib[s, 2] = b2 * (f2 * g * e2)
                        s += 1
                valid, wox, woy, woz, w0, w1, w2, pdf, delta = plastic_sample(
                    rough,
                    wix,
                    wiy,
                    wiz,
                    u[i, L.BSDF_LOBE],
                    u[i, L.BSDF_DIR],
                    u[i, L.BSDF_DIR + 1],
                    mp,
                    table,
                    r0,
                    r1,
                    r2,
                )
                if PERTURB and pert and valid:
                    fac = perturbed_factor(
                        pbx,
                        pby,
                        pbz,
                        nx,
                        ny,
                        nz,
                        pqz,
                        sx_ * wox + tx_ * woy + nx * woz,
                        sy_ * wox + ty_ * woy + ny * woz,
                        sz_ * wox + tz_ * woy + nz * woz,
                    )
                    w0, w1, w2 = w0 * fac, w1 * fac, w2 * fac
                if valid:
                    beta[i, 0], beta[i, 1], beta[i, 2] = b0 * w0, b1 * w1, b2 * w2
                    prev_pdf[i] = ONE if delta else pdf
                    ps.prev_delta[i] = 1 if delta else 0
                else:
                    beta[i, 0] = beta[i, 1] = beta[i, 2] = ZERO
                    prev_pdf[i] = ONE
                D[i, 0] = sx_ * wox + tx_ * woy + nx * woz
                D[i, 1] = sy_ * wox + ty_ * woy + ny * woz
                D[i, 2] = sz_ * wox + tz_ * woy + nz * woz
                O[i, 0], O[i, 1], O[i, 2] = ox, oy, oz
                if spawn:
                    O[i, 0], O[i, 1], O[i, 2] = spawn_origin(
                        ox, oy, oz, px, py, pz, fx, fy, fz, mm, D[i, 0], D[i, 1], D[i, 2]
                    )
                continue
            # a mask (diffuse base): value and density times the opacity, which also picks
            # the base over passing straight through (BSDF_LOBE, as Mitsuba's mask)
            opac = ONE
            ob0 = ob1 = ob2 = ZERO
            if MASK:
                opac = tex_opacity[i] if tex_opacity.shape[0] > 0 else st.opacity[k]
                ob0, ob1, ob2 = beta[i, 0], beta[i, 1], beta[i, 2]
            # beta * albedo serves both the NEE contribution and the next throughput
            b0 = beta[i, 0] * r0
            b1 = beta[i, 1] * r1
            b2 = beta[i, 2] * r2
            beta[i, 0], beta[i, 1], beta[i, 2] = b0, b1, b2

            # next-event estimation
            valid, wx, wy, wz, tfar, e0, e1, e2, pdf_em, delta = sample_emitter(
                u[i, L.LIGHT_CHOICE],
                u[i, L.LIGHT_POINT],
                u[i, L.LIGHT_POINT + 1],
                ox,
                oy,
                oz,
                lights,
                env,
                DELTA,
                LTEX,
                SMOOTH_LIGHTS,
                px,
                py,
                pz,
                LONLY,
                LWEIGHT,
                LW_VALUE,
                LW_PDF,
            )
            cos_x = nx * wx + ny * wy + nz * wz
            if valid and cos_x > ZERO and opac > ZERO:
                pb = cos_x * INV_PI
                if opac < ONE:
                    pb = pb * opac
                if delta:
                    scale = pb
                else:
                    # f cos / pdf_em * w_mis, f = albedo / pi, power heuristic:
                    # (pb / pdf_em) pdf_em^2 / (pdf_em^2 + pb^2) = pb pdf_em / (pdf_em^2 + pb^2)
                    scale = pb * pdf_em / (pdf_em * pdf_em + pb * pb)
                if PERTURB and pert:
                    scale = scale * perturbed_factor(pbx, pby, pbz, nx, ny, nz, pqz, wx, wy, wz)
                s_org[s, 0], s_org[s, 1], s_org[s, 2] = ox, oy, oz
                if spawn:
                    s_org[s, 0], s_org[s, 1], s_org[s, 2] = spawn_origin(
                        ox, oy, oz, px, py, pz, fx, fy, fz, mm, wx, wy, wz
                    )
                s_dir[s, 0], s_dir[s, 1], s_dir[s, 2] = wx, wy, wz
                s_tfar[s] = tfar
                s_lane[s] = i
                s_contrib[s, 0] = b0 * (scale * e0)
                s_contrib[s, 1] = b1 * (scale * e1)
                s_contrib[s, 2] = b2 * (scale * e2)
                s += 1

            if opac < ONE and u[i, L.BSDF_LOBE] >= opac:
                # through the mask: straight on from the far side, throughput unchanged (a
                # delta event: emission reached next counts fully)
                beta[i, 0], beta[i, 1], beta[i, 2] = ob0, ob1, ob2
                O[i, 0], O[i, 1], O[i, 2] = px - nx * mm, py - ny * mm, pz - nz * mm
                ps.prev_delta[i] = 1
                prev_pdf[i] = ONE
                ps.valid[i] = was_valid  # a null event leaves valid_ray as it was
                continue
            # BSDF sampling: cosine-weighted in the frame of the (unflipped) face normal,
            # mirrored to the incoming side as Mitsuba's twosided BSDF does
            lx, ly, lz = cosine_hemisphere(u[i, L.BSDF_DIR], u[i, L.BSDF_DIR + 1])
            D[i, 0] = ts0 * lx + tt0 * ly + nx * lz
            D[i, 1] = ts1 * lx + tt1 * ly + ny * lz
            D[i, 2] = ts2 * lx + tt2 * ly + nz * lz
            O[i, 0], O[i, 1], O[i, 2] = ox, oy, oz
            if spawn:
                O[i, 0], O[i, 1], O[i, 2] = spawn_origin(
                    ox, oy, oz, px, py, pz, fx, fy, fz, mm, D[i, 0], D[i, 1], D[i, 2]
                )
            prev_pdf[i] = lz * INV_PI
            if opac < ONE:
                prev_pdf[i] = prev_pdf[i] * opac
            if PERTURB and pert:
                fac = perturbed_factor(pbx, pby, pbz, nx, ny, nz, pqz, D[i, 0], D[i, 1], D[i, 2])
                beta[i, 0], beta[i, 1], beta[i, 2] = beta[i, 0] * fac, beta[i, 1] * fac, beta[i, 2] * fac
        return s

    return shade


@functools.cache
def shade_kernel(
    materials: int,
    mask: bool,
    smooth: bool,
    delta_lights: bool,
    one_sided: bool,
    perturbed=False,
    light_textures: bool = False,
    smooth_lights: bool = False,
    textured_alpha: bool = False,
    light_only: bool = False,
    light_weights: tuple = (1.0, 1.0),
):
    """The compiled :func:`shade` variant for these scene features (built once per process)."""
    return _shade_kernel(
        materials,
        mask,
        smooth,
        delta_lights,
        one_sided,
        perturbed,
        light_textures,
        smooth_lights,
        textured_alpha,
        light_only,
        light_weights,
    )


_NO_FRAME = np.zeros((0, 3), np.float32)


def shade(m, ps, u, tex_albedo, st, sr, tex_opacity, tex_frame=None, light_only=False, light_weights=(1.0, 1.0)):
    """:func:`_shade_kernel`'s ``shade`` for the scene of ``st`` (its materials, masks,
    smooth meshes, kinds of lights, one-sided materials, normal or bump maps, light
    textures and textured roughness) and Mitsuba's ``direct`` (``light_only``,
    ``light_weights``)."""
    kernel = shade_kernel(
        st.materials,
        st.has_mask,
        st.smooth,
        st.point_table.shape[0] > 0,
        st.one_sided,
        st.perturbed,
        st.light_textures,
        st.smooth_lights,
        st.textured_alpha,
        light_only,
        tuple(light_weights),
    )
    return kernel(m, ps, u, tex_albedo, st, sr, tex_opacity, _NO_FRAME if tex_frame is None else tex_frame)


def _finish_kernel(mask: bool):
    """:func:`finish` compiled with (``mask``) or without the bookkeeping of
    ``PathState.valid`` (see :func:`_hits_kernel`)."""
    MASK = bool(mask)

    @_jit
    def finish(m, ns, occluded, sr, use_rr, u, ps, out):
        """Add unoccluded light samples, apply Russian roulette, retire ended paths, compact.

        Russian roulette survives with ``min(max(beta) eta^2, 0.95)`` (Mitsuba's ``path``).
        Returns the number of live paths (now the first lanes).
        """
        O, D, beta, acc, prev_pdf, lane = ps.O, ps.D, ps.beta, ps.acc, ps.prev_pdf, ps.lane
        pixel, index, eta, prev_delta = ps.pixel, ps.index, ps.eta, ps.prev_delta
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
                q = min(bmax * (eta[i] * eta[i]), RR_MAX)
                alive = alive and u[i, L.RUSSIAN_ROULETTE] < q
                b0 /= q
                b1 /= q
                b2 /= q
            if not alive:
                if not MASK or ps.valid[i]:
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
            eta[j] = eta[i]
            prev_delta[j] = prev_delta[i]
            if MASK:
                ps.valid[j] = ps.valid[i]
            j += 1
        return j

    return finish


@functools.cache
def finish_kernel(mask: bool):
    """The compiled :func:`finish` variant (built once per process)."""
    return _finish_kernel(mask)


def finish(m, ns, occluded, sr, use_rr, u, ps, out, mask=True):
    """:func:`_finish_kernel`'s ``finish``; ``mask`` False where the scene has no mask."""
    return finish_kernel(mask)(m, ns, occluded, sr, use_rr, u, ps, out)
