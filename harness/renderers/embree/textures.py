"""Texture lookup at ray hits, compiled with numba.

:func:`texture_albedo` evaluates the ``checkerboard``, ``bitmap`` and ``mesh_attribute``
textures of :mod:`harness.scenes.spec` at (triangle, barycentrics) hits in one loop
over the hits, compiled as the kernels of :mod:`.kernels` are (``nogil``, cached, no
fast-math).  A triangle's material reads one *slot*: an RGB texture (a diffuse albedo,
a plastic's ``diffuse_reflectance``: columns 0-2 of the result) or a pair of scalars
(a rough material's ``alpha_u``, ``alpha_v``: columns 0-1, each a texture's Mitsuba
``eval_1`` or a constant) or a blend of two diffuse reflectances (a ``blendbsdf``'s
``(1 - w) r_0 + w r_1``, ``w`` its weight's ``eval_1`` clipped to [0, 1]: columns 0-2).  Each lane repeats the arithmetic of the numpy definitions
(``Checkerboard.eval``, ``Bitmap.eval`` and the barycentric interpolation of the
texture coordinates) operation for operation and in the same precision (float32 for
the coordinates and the checkerboard, float64 for the bitmap's bilinear weights,
float32 for its nearest-texel coordinates), so the albedo is bit-identical to theirs:
:func:`texture_albedo_numpy` keeps that definition as the oracle the tests compare
against.  A bitmap is read by :func:`.kernels.bitmap_texel`, which the light textures
of the shading kernels use too.

:class:`TextureTables` packs a scene's textures into flat arrays the kernel reads:
one row of parameters per texture, and every bitmap's texels in one float32 array.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harness.scenes.spec import Bitmap, Checkerboard, MeshAttribute, _color_mean

from .constants import FILTER_BILINEAR, FILTER_NEAREST, WRAP_CLAMP, WRAP_MIRROR, WRAP_REPEAT
from .kernels import _jit, bitmap_texel

f32 = np.float32

#: ``TextureTables.kind`` values
TEX_CHECKERBOARD = 0
TEX_BITMAP = 1
TEX_VERTEX_ATTRIBUTE = 2
TEX_FACE_ATTRIBUTE = 3
#: ``TextureTables.slot_kind`` values
SLOT_RGB = 0
SLOT_PAIR = 1
SLOT_BLEND = 2
#: columns of ``TextureTables.slot_tex`` and ``slot_const``
SLOT_TEXTURES = 3
SLOT_CONSTANTS = 7

#: spec.Bitmap's wrap_mode and filter_type as the kernels' codes
_WRAP = {"repeat": WRAP_REPEAT, "mirror": WRAP_MIRROR, "clamp": WRAP_CLAMP}
_FILTER = {"bilinear": FILTER_BILINEAR, "nearest": FILTER_NEAREST}

_ONE = f32(1.0)
_ZERO = f32(0.0)
_HALF = f32(0.5)
#: Mitsuba's luminance weights (``core/spectrum.h``)
_LUM_R, _LUM_G, _LUM_B = f32(0.212671), f32(0.715160), f32(0.072169)


@dataclass(frozen=True)
class TextureTables:
    """A scene's textures, packed for :func:`texture_albedo_kernel`.

    ``kind`` (T,) int32 (``TEX_*``); ``p32`` (T, 13) float32: checkerboard
    color0 (3), color1 (3), uv_scale (2), uv_offset (2), whether the offset is
    applied (1), the two colours' scalar values (2: Mitsuba's ``eval_1``); a mesh
    attribute's scale (0); ``p64`` (T, 4) float64: bitmap uv_scale (2), uv_offset (2);
    ``texels``: every bitmap's (H, W, 3) float32 data, flattened one after the
    other; ``shape`` (T, 5) int64: start of the texture's texels, H, W, wrap mode
    (``WRAP_*``), filter (``FILTER_*``).
    ``slot_kind`` (S,) int32 (``SLOT_*``), ``slot_tex`` (S, 3) int32 (texture ids, -1:
    the constant), ``slot_const`` (S, 7) float32: what a triangle's ``checker_id``
    selects (:meth:`pack` without slots: slot k is texture k, RGB).  A pair reads
    columns 0-1 of both; a blend ``slot_tex`` (weight, reflectance 0, reflectance 1) and
    ``slot_const`` (weight, RGB 0, RGB 1).
    """

    kind: np.ndarray
    p32: np.ndarray
    p64: np.ndarray
    texels: np.ndarray
    shape: np.ndarray
    slot_kind: np.ndarray | None = None
    slot_tex: np.ndarray | None = None
    slot_const: np.ndarray | None = None

    @classmethod
    def pack(cls, textures, slots=None) -> TextureTables:
        """``slots``: (kind, texture ids, constants) per slot (a pair: (tex a, tex b),
        (const a, const b); a blend as :attr:`slot_tex` / :attr:`slot_const` describe),
        or None (one RGB slot per texture)."""
        n = len(textures)
        kind = np.zeros(n, np.int32)
        p32 = np.zeros((n, 13), f32)
        p64 = np.zeros((n, 4), np.float64)
        shape = np.zeros((n, 5), np.int64)
        chunks, start = [], 0
        for k, t in enumerate(textures):
            if isinstance(t, Checkerboard):
                kind[k] = TEX_CHECKERBOARD
                p32[k, 0:3] = np.asarray(t.color0, f32)
                p32[k, 3:6] = np.asarray(t.color1, f32)
                p32[k, 6:8] = np.asarray(t.uv_scale, f32)
                p32[k, 8:10] = np.asarray(t.uv_offset, f32)
                p32[k, 10] = 1.0 if any(t.uv_offset) else 0.0
                p32[k, 11] = _color_mean(t.color0)
                p32[k, 12] = _color_mean(t.color1)
            elif isinstance(t, MeshAttribute):
                kind[k] = TEX_FACE_ATTRIBUTE if t.name.startswith("face_") else TEX_VERTEX_ATTRIBUTE
                p32[k, 0] = t.scale
            elif isinstance(t, Bitmap):
                data = np.asarray(t.data)
                if data.dtype != f32 or data.ndim != 3 or data.shape[2] != 3:
                    raise ValueError(
                        f"bitmap {t.filename}: expected (H, W, 3) float32 texels, got {data.dtype} {data.shape}"
                    )
                kind[k] = TEX_BITMAP
                p64[k, 0:2] = np.asarray(t.uv_scale, np.float64)
                p64[k, 2:4] = np.asarray(t.uv_offset, np.float64)
                shape[k] = (start, data.shape[0], data.shape[1], _WRAP[t.wrap_mode], _FILTER[t.filter_type])
                chunks.append(np.ascontiguousarray(data).ravel())
                start += data.size
            else:
                raise TypeError(f"not a texture: {type(t).__name__}")
        texels = np.concatenate(chunks) if chunks else np.zeros(0, f32)
        if slots is None:
            slots = [(SLOT_RGB, (k, -1), (0.0, 0.0)) for k in range(n)]
        slot_kind = np.asarray([s[0] for s in slots], np.int32).reshape(-1)
        slot_tex = np.full((len(slots), SLOT_TEXTURES), -1, np.int32)
        slot_const = np.zeros((len(slots), SLOT_CONSTANTS), f32)
        for j, s in enumerate(slots):
            slot_tex[j, : len(s[1])] = s[1]
            slot_const[j, : len(s[2])] = s[2]
        return cls(kind, p32, p64, texels, shape, slot_kind, slot_tex, slot_const)


@_jit(inline=True)
def _texture_rgb(k, t, a, b, u, v, kind, p32, p64, texels, shape, attr):
    """RGB of texture ``k`` at uv (u, v) / barycentrics (a, b) of triangle ``t``."""
    if kind[k] == TEX_CHECKERBOARD:
        s = u * p32[k, 6]
        r = v * p32[k, 7]
        if p32[k, 10] != 0:
            s = s + p32[k, 8]
            r = r + p32[k, 9]
        same = ((s - np.floor(s)) > _HALF) == ((r - np.floor(r)) > _HALF)
        c = 0 if same else 3
        return p32[k, c], p32[k, c + 1], p32[k, c + 2]
    if kind[k] == TEX_FACE_ATTRIBUTE:
        sc = p32[k, 0]
        return attr[t, 0] * sc, attr[t, 1] * sc, attr[t, 2] * sc
    if kind[k] == TEX_VERTEX_ATTRIBUTE:
        # Mitsuba's interpolate_attribute: v0 b0 + (v1 b1 + v2 b2), b0 = 1 - b1 - b2
        sc = p32[k, 0]
        w0 = (_ONE - a) - b
        r0 = (attr[t, 0] * w0 + (attr[t, 3] * a + attr[t, 6] * b)) * sc
        r1 = (attr[t, 1] * w0 + (attr[t, 4] * a + attr[t, 7] * b)) * sc
        r2 = (attr[t, 2] * w0 + (attr[t, 5] * a + attr[t, 8] * b)) * sc
        return r0, r1, r2
    return bitmap_texel(k, u, v, p64, shape, texels)


@_jit(inline=True)
def _texture_1(k, t, a, b, u, v, kind, p32, p64, texels, shape, attr):
    """Mitsuba's ``eval_1`` of texture ``k``: a checkerboard's colour value (its
    ``mean()``), a bitmap's luminance, a one-channel mesh attribute's value.

    Mitsuba 3.9's checkerboard ``eval_1`` picks ``color0`` where the two half-cell
    tests *differ*, the opposite of its ``eval`` (``color0`` where they agree); the
    tracer reads each as Mitsuba does (tests/test_textured.py compares both)."""
    if kind[k] == TEX_CHECKERBOARD:
        s = u * p32[k, 6]
        r = v * p32[k, 7]
        if p32[k, 10] != 0:
            s = s + p32[k, 8]
            r = r + p32[k, 9]
        same = ((s - np.floor(s)) > _HALF) == ((r - np.floor(r)) > _HALF)
        return p32[k, 12] if same else p32[k, 11]
    c0, c1, c2 = _texture_rgb(k, t, a, b, u, v, kind, p32, p64, texels, shape, attr)
    if kind[k] == TEX_BITMAP:
        return c0 * _LUM_R + c1 * _LUM_G + c2 * _LUM_B
    return c0


@_jit
def texture_albedo_kernel(
    tri, bu, bv, albedo, checker_id, uv, kind, p32, p64, texels, shape, slot_kind, slot_tex, slot_const, attr
):
    """Albedo (N, 3) float32 at hits (triangle ``tri``, barycentrics ``bu``, ``bv``):
    the per-triangle ``albedo`` row, or where ``checker_id >= 0`` that slot evaluated
    at the interpolated texture coordinates ``uv[tri]`` (an RGB texture, or a pair of
    scalars in columns 0-1, column 2 zero).  ``attr`` (F, 9): each triangle's corner
    values of the mesh attribute its material reads."""
    n = tri.shape[0]
    out = np.empty((n, 3), np.float32)
    for i in range(n):
        t = tri[i]
        s = checker_id[t]
        if s < 0:
            out[i, 0] = albedo[t, 0]
            out[i, 1] = albedo[t, 1]
            out[i, 2] = albedo[t, 2]
            continue
        a = bu[i]
        b = bv[i]
        w0 = (_ONE - a) - b
        u = uv[t, 0, 0] * w0 + uv[t, 1, 0] * a + uv[t, 2, 0] * b
        v = uv[t, 0, 1] * w0 + uv[t, 1, 1] * a + uv[t, 2, 1] * b
        if slot_kind[s] == SLOT_RGB:
            c0, c1, c2 = _texture_rgb(slot_tex[s, 0], t, a, b, u, v, kind, p32, p64, texels, shape, attr)
            out[i, 0] = c0
            out[i, 1] = c1
            out[i, 2] = c2
            continue
        if slot_kind[s] == SLOT_BLEND:
            # blendbsdf.cpp: w = clip(eval_1, 0, 1); r_0 (1 - w) + r_1 w
            k = slot_tex[s, 0]
            w = slot_const[s, 0] if k < 0 else _texture_1(k, t, a, b, u, v, kind, p32, p64, texels, shape, attr)
            w = min(max(w, _ZERO), _ONE)
            k = slot_tex[s, 1]
            if k < 0:
                c0, c1, c2 = slot_const[s, 1], slot_const[s, 2], slot_const[s, 3]
            else:
                c0, c1, c2 = _texture_rgb(k, t, a, b, u, v, kind, p32, p64, texels, shape, attr)
            k = slot_tex[s, 2]
            if k < 0:
                d0, d1, d2 = slot_const[s, 4], slot_const[s, 5], slot_const[s, 6]
            else:
                d0, d1, d2 = _texture_rgb(k, t, a, b, u, v, kind, p32, p64, texels, shape, attr)
            iw = _ONE - w
            out[i, 0] = c0 * iw + d0 * w
            out[i, 1] = c1 * iw + d1 * w
            out[i, 2] = c2 * iw + d2 * w
            continue
        for j in range(2):
            k = slot_tex[s, j]
            if k < 0:
                out[i, j] = slot_const[s, j]
            else:
                out[i, j] = _texture_1(k, t, a, b, u, v, kind, p32, p64, texels, shape, attr)
        out[i, 2] = 0
    return out


def texture_albedo(sd, tri, bu, bv):
    """Albedo (N, 3) float32 at hits of the scene data ``sd`` (its ``albedo``,
    ``checker_id``, ``uv`` tables and ``checkers`` textures), by the compiled kernel."""
    tables = sd.__dict__.get("_texture_tables")
    if tables is None:
        tables = sd.__dict__["_texture_tables"] = TextureTables.pack(sd.checkers, getattr(sd, "tex_slots", None))
    attr = getattr(sd, "attr", None)
    if attr is None:
        attr = np.zeros((1, 9), f32)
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
        tables.slot_kind,
        tables.slot_tex,
        tables.slot_const,
        attr,
    )


def texture_albedo_numpy(sd, tri, bu, bv):
    """The numpy definition :func:`texture_albedo_kernel` reproduces bit for bit: each
    texture's ``eval`` at the barycentric interpolation of the hit triangles' ``uv``."""
    albedo = np.take(sd.albedo, tri, axis=0)
    cid = np.take(sd.checker_id, tri)
    slots = getattr(sd, "tex_slots", None) or [(SLOT_RGB, (k, -1), (0.0, 0.0)) for k in range(len(sd.checkers))]
    for k, slot in enumerate(slots):
        assert slot[0] == SLOT_RGB, "the numpy definition covers RGB textures"
        chk = sd.checkers[slot[1][0]]
        m = np.flatnonzero(cid == k)
        if len(m):
            uvt = sd.uv[tri[m]]
            a, b = bu[m][:, None], bv[m][:, None]
            uv = uvt[:, 0] * (1 - a - b) + uvt[:, 1] * a + uvt[:, 2] * b
            albedo[m] = chk.eval(uv)
    return albedo
