"""Plain numpy versions of the tracer's kernels: the readable oracles the tests compare to.

Each function computes, on whole arrays, what one kernel of :mod:`.kernels` computes
per path, with the same float32 operations in the same order (see the tests in
``tests/test_tracer.py``).
"""

from __future__ import annotations

import numpy as np

from .tracer import camera_constants


def _select(m, a, b):
    """``where(m, a, b)`` for float32 arrays, ``m`` = -(condition) as uint32: exact, branch-free."""
    ab, bb = a.view(np.uint32), b.view(np.uint32)
    return (bb ^ ((ab ^ bb) & m)).view(np.float32)


def square_to_cosine_hemisphere(u0: np.ndarray, u1: np.ndarray):
    """Concentric disk map [Shirley & Chiu 1997] lifted to the hemisphere; local (x, y, z), pdf z/pi.

    Branch-free: the two wedges of the map are chosen by bit masks (exact); in-place
    arithmetic keeps the temporaries few.  Oracle of :func:`kernels.cosine_hemisphere`.
    """
    f32 = np.float32
    x = u0 * f32(2)
    x -= 1
    y = u1 * f32(2)
    y -= 1
    m = -((np.abs(x) > np.abs(y)).view(np.uint8).astype(np.uint32))  # |x| > |y| wedge
    r = _select(m, x, y)
    other = _select(m, y, x)
    t = other / (r + (r == 0))  # r = 0 only at the center: t = 0
    t *= f32(np.pi / 4)
    phi = _select(m, t, f32(np.pi / 2) - t)  # phi = pi/4 y/x, or pi/2 - pi/4 x/y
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


def camera_rays(camera, pixel, u0, u1):
    """Primary ray directions (3, N) of Mitsuba's ``perspective`` sensor at film ``pixel + u``.

    Film position (fx, fy) in [0,1)^2 maps to camera-space direction
    ``((1 - 2 fx) tan(fov_x/2), (1 - 2 fy) tan(fov_x/2) / aspect, 1)`` in the
    (left, up, forward) look-at frame.  Oracle of :func:`kernels.init_paths`.
    """
    f32 = np.float32
    c = camera_constants(camera)
    x = (pixel % np.uint32(camera.width)).astype(f32)
    y = (pixel // np.uint32(camera.width)).astype(f32)
    cx = c[0, 0] - (x + u0) * c[0, 1]
    cy = c[0, 2] - (y + u1) * c[0, 3]
    fr = c[1:, :3]
    d = fr[:, 0:1] * cx + fr[:, 1:2] * cy + fr[:, 2:3]
    d *= 1 / np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    return d


def choose_light_triangle(sd, uc: np.ndarray) -> np.ndarray:
    """Index into ``sd.light_tri`` for light-choice samples ``uc`` in [0, 1).

    The integer part of ``uc * num_emitters`` picks the emitter uniformly (Mitsuba's
    ``Scene::sample_emitter``), its fraction picks a triangle of that emitter in
    proportion to area (sample reuse), so the density over the emitter is 1 / A.
    Oracle of :func:`kernels.choose_light`.
    """
    n_em = sd.num_emitters
    if len(sd.light_tri) == 1:
        return np.zeros(len(uc), np.intp)
    x = uc.astype(np.float64) * n_em
    k = np.searchsorted(sd.light_cdf, x, side="right")
    if n_em > 1:
        e = np.minimum(x.astype(np.intp), n_em - 1)
        return np.clip(k, sd.light_start[e], sd.light_end[e] - 1)
    return np.minimum(k, len(sd.light_tri) - 1)
