"""Texture lookup at ray hits, compiled with numba.

:func:`texture_albedo` evaluates the ``checkerboard`` and ``bitmap`` reflectances of
:mod:`harness.scenes.spec` at (triangle, barycentrics) hits in one loop over the
hits, compiled as the kernels of :mod:`.kernels` are (``nogil``, cached, no
fast-math).  Each lane repeats the arithmetic of the numpy definitions
(``Checkerboard.eval``, ``Bitmap.eval`` and the barycentric interpolation of the
texture coordinates) operation for operation and in the same precision (float32 for
the coordinates and the checkerboard, float64 for the bitmap's filter weights), so
the albedo is bit-identical to theirs: :func:`texture_albedo_numpy` keeps that
definition as the oracle the tests compare against.

:class:`TextureTables` packs a scene's textures into flat arrays the kernel reads:
one row of parameters per texture, and every bitmap's texels in one float32 array.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harness.scenes.spec import Bitmap, Checkerboard

from .kernels import _jit

f32 = np.float32

#: ``TextureTables.kind`` values
TEX_CHECKERBOARD = 0
TEX_BITMAP = 1

_ONE = f32(1.0)
_HALF = f32(0.5)


@dataclass(frozen=True)
class TextureTables:
    """A scene's textures, packed for :func:`texture_albedo_kernel`.

    ``kind`` (T,) int32 (``TEX_*``); ``p32`` (T, 11) float32: checkerboard
    color0 (3), color1 (3), uv_scale (2), uv_offset (2), whether the offset is
    applied (1); ``p64`` (T, 4) float64: bitmap uv_scale (2), uv_offset (2);
    ``texels``: every bitmap's (H, W, 3) float32 data, flattened one after the
    other; ``shape`` (T, 3) int64: start of the texture's texels, H, W.
    """

    kind: np.ndarray
    p32: np.ndarray
    p64: np.ndarray
    texels: np.ndarray
    shape: np.ndarray

    @classmethod
    def pack(cls, textures) -> TextureTables:
        n = len(textures)
        kind = np.zeros(n, np.int32)
        p32 = np.zeros((n, 11), f32)
        p64 = np.zeros((n, 4), np.float64)
        shape = np.zeros((n, 3), np.int64)
        chunks, start = [], 0
        for k, t in enumerate(textures):
            if isinstance(t, Checkerboard):
                kind[k] = TEX_CHECKERBOARD
                p32[k, 0:3] = np.asarray(t.color0, f32)
                p32[k, 3:6] = np.asarray(t.color1, f32)
                p32[k, 6:8] = np.asarray(t.uv_scale, f32)
                p32[k, 8:10] = np.asarray(t.uv_offset, f32)
                p32[k, 10] = 1.0 if any(t.uv_offset) else 0.0
            elif isinstance(t, Bitmap):
                data = np.asarray(t.data)
                if data.dtype != f32 or data.ndim != 3 or data.shape[2] != 3:
                    raise ValueError(
                        f"bitmap {t.filename}: expected (H, W, 3) float32 texels, got {data.dtype} {data.shape}"
                    )
                kind[k] = TEX_BITMAP
                p64[k, 0:2] = np.asarray(t.uv_scale, np.float64)
                p64[k, 2:4] = np.asarray(t.uv_offset, np.float64)
                shape[k] = (start, data.shape[0], data.shape[1])
                chunks.append(np.ascontiguousarray(data).ravel())
                start += data.size
            else:
                raise TypeError(f"not a texture: {type(t).__name__}")
        texels = np.concatenate(chunks) if chunks else np.zeros(0, f32)
        return cls(kind, p32, p64, texels, shape)


@_jit
def texture_albedo_kernel(tri, bu, bv, albedo, checker_id, uv, kind, p32, p64, texels, shape):
    """Albedo (N, 3) float32 at hits (triangle ``tri``, barycentrics ``bu``, ``bv``):
    the per-triangle ``albedo`` row, or where ``checker_id >= 0`` that texture
    evaluated at the interpolated texture coordinates ``uv[tri]``."""
    n = tri.shape[0]
    out = np.empty((n, 3), np.float32)
    for i in range(n):
        t = tri[i]
        k = checker_id[t]
        if k < 0:
            out[i, 0] = albedo[t, 0]
            out[i, 1] = albedo[t, 1]
            out[i, 2] = albedo[t, 2]
            continue
        a = bu[i]
        b = bv[i]
        w0 = (_ONE - a) - b
        u = uv[t, 0, 0] * w0 + uv[t, 1, 0] * a + uv[t, 2, 0] * b
        v = uv[t, 0, 1] * w0 + uv[t, 1, 1] * a + uv[t, 2, 1] * b
        if kind[k] == TEX_CHECKERBOARD:
            s = u * p32[k, 6]
            r = v * p32[k, 7]
            if p32[k, 10] != 0:
                s = s + p32[k, 8]
                r = r + p32[k, 9]
            same = ((s - np.floor(s)) > _HALF) == ((r - np.floor(r)) > _HALF)
            c = 0 if same else 3
            out[i, 0] = p32[k, c]
            out[i, 1] = p32[k, c + 1]
            out[i, 2] = p32[k, c + 2]
        else:
            base = shape[k, 0]
            h = shape[k, 1]
            w = shape[k, 2]
            x = (np.float64(u) * p64[k, 0] + p64[k, 2]) * np.float64(w) - 0.5
            y = (np.float64(v) * p64[k, 1] + p64[k, 3]) * np.float64(h) - 0.5
            x0 = np.floor(x)
            y0 = np.floor(y)
            fx = x - x0
            fy = y - y0
            xi = np.int64(x0) % w  # Python modulo: in [0, w) for negative x0 too
            yi = np.int64(y0) % h
            xj = xi + 1 if xi + 1 < w else 0  # (xi + 1) % w, one division fewer
            yj = yi + 1 if yi + 1 < h else 0
            r00 = base + (yi * w + xi) * 3
            r01 = base + (yi * w + xj) * 3
            r10 = base + (yj * w + xi) * 3
            r11 = base + (yj * w + xj) * 3
            gx = 1.0 - fx
            gy = 1.0 - fy
            for c in range(3):
                top = np.float64(texels[r00 + c]) * gx + np.float64(texels[r01 + c]) * fx
                bot = np.float64(texels[r10 + c]) * gx + np.float64(texels[r11 + c]) * fx
                out[i, c] = np.float32(top * gy + bot * fy)
    return out


def texture_albedo(sd, tri, bu, bv):
    """Albedo (N, 3) float32 at hits of the scene data ``sd`` (its ``albedo``,
    ``checker_id``, ``uv`` tables and ``checkers`` textures), by the compiled kernel."""
    tables = sd.__dict__.get("_texture_tables")
    if tables is None:
        tables = sd.__dict__["_texture_tables"] = TextureTables.pack(sd.checkers)
    return texture_albedo_kernel(
        np.ascontiguousarray(tri),
        np.ascontiguousarray(bu, f32),
        np.ascontiguousarray(bv, f32),
        sd.albedo,
        sd.checker_id,
        sd.uv,
        tables.kind,
        tables.p32,
        tables.p64,
        tables.texels,
        tables.shape,
    )


def texture_albedo_numpy(sd, tri, bu, bv):
    """The numpy definition :func:`texture_albedo_kernel` reproduces bit for bit: each
    texture's ``eval`` at the barycentric interpolation of the hit triangles' ``uv``."""
    albedo = np.take(sd.albedo, tri, axis=0)
    cid = np.take(sd.checker_id, tri)
    for k, chk in enumerate(sd.checkers):
        m = np.flatnonzero(cid == k)
        if len(m):
            uvt = sd.uv[tri[m]]
            a, b = bu[m][:, None], bv[m][:, None]
            uv = uvt[:, 0] * (1 - a - b) + uvt[:, 1] * a + uvt[:, 2] * b
            albedo[m] = chk.eval(uv)
    return albedo
