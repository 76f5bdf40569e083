"""Compiled numpy paths of the samplers' values (numba, cached on disk).

``random``, ``fixed``, ``sobol`` and ``stratified`` compute each value by a chain of
uint32 operations (hashes, table lookups, permutations, a bit reversal, the float
conversion).  numpy makes one pass over the lanes per operation, each with its temporary
array (and ``stratified`` walks its out-of-range lanes in further passes); the loops here
make one pass per dimension (or dimension pair) with the same integer operations on the
same values, so every value is bit-identical to the samplers' array expressions, which
Dr.Jit (the Mitsuba bridge) still runs.  ``tests/test_samplers_pinned.py`` pins the values
and ``tests/test_samplers_compiled.py`` compares the two paths lane by lane.

Every intermediate is cast back to uint32: numba widens integer products to 64 bits, and
the casts let LLVM keep 32-bit lanes (``sobol``'s arithmetic loop vectorizes, AVX2
``vpmulld``).  Imported on the first numpy draw only, so ``import samplers`` stays
numpy-only.
"""

import numba
import numpy as np

U = np.uint32


@numba.njit(cache=True, inline="always")
def _mix32(x):
    x = U(x ^ (x >> U(16)))
    x = U(x * U(0x7FEB352D))
    x = U(x ^ (x >> U(15)))
    x = U(x * U(0x846CA68B))
    return U(x ^ (x >> U(16)))


@numba.njit(cache=True, inline="always")
def _laine_karras(x, seed):
    x = U(x + seed)
    x = U(x ^ U(x * U(0x6C50B47C)))
    x = U(x ^ U(x * U(0xB82F1E52)))
    x = U(x ^ U(x * U(0xC7AFE638)))
    return U(x ^ U(x * U(0x8D22F6E6)))


@numba.njit(cache=True, inline="always")
def _reverse(x):
    x = U(((x >> U(1)) & U(0x55555555)) | ((x & U(0x55555555)) << U(1)))
    x = U(((x >> U(2)) & U(0x33333333)) | ((x & U(0x33333333)) << U(2)))
    x = U(((x >> U(4)) & U(0x0F0F0F0F)) | ((x & U(0x0F0F0F0F)) << U(4)))
    x = U(((x >> U(8)) & U(0x00FF00FF)) | ((x & U(0x00FF00FF)) << U(8)))
    return U((x >> U(16)) | (x << U(16)))


@numba.njit(cache=True)
def shuffled_indices(h, pixel, index, shuf, y):
    """sobol, per lane: ``shuf = hash_combine(h, pixel)`` and ``y = laine_karras(reverse(index), shuf)``.

    ``h`` is ``hash_init(seed ^ salt)`` (uint32); ``pixel`` has one entry (every lane's)
    or one per lane.
    """
    hh = U(h)
    k = U(U(U(hh << U(6)) + (hh >> U(2))) + U(0x9E3779B9))
    if pixel.shape[0] == 1:
        s0 = _mix32(U(hh ^ U(pixel[0] + k)))
        for i in range(index.shape[0]):
            shuf[i] = s0
            y[i] = _laine_karras(_reverse(index[i]), s0)
    else:
        for i in range(index.shape[0]):
            s = _mix32(U(hh ^ U(pixel[i] + k)))
            shuf[i] = s
            y[i] = _laine_karras(_reverse(index[i]), s)


@numba.njit(cache=True)
def dimension_values(y, shuf, T, salt, scramble, out):
    """sobol, one dimension: ``to_float(reverse(laine_karras(R(y), mix32(shuf ^ salt))))``.

    ``R(y)`` is the XOR of the dimension's four byte tables ``T`` (1024 entries,
    :func:`samplers.sobol_core.byte_tables`): 4 KiB that stay in the L1 cache, where the
    numpy path's two 256 KiB tables (fewer array passes there) do not.
    """
    n = y.shape[0]
    xr = np.empty(n, np.uint32)
    for i in range(n):
        yi = y[i]
        xr[i] = (
            T[yi & U(255)]
            ^ T[U(256) + ((yi >> U(8)) & U(255))]
            ^ T[U(512) + ((yi >> U(16)) & U(255))]
            ^ T[U(768) + (yi >> U(24))]
        )
    sl = U(salt)
    scale = np.float32(1.0 / 16777216.0)
    if scramble:
        for i in range(n):
            out[i] = np.float32(_reverse(_laine_karras(xr[i], _mix32(U(shuf[i] ^ sl)))) >> U(8)) * scale
    else:
        for i in range(n):
            out[i] = np.float32(_reverse(xr[i]) >> U(8)) * scale


@numba.njit(cache=True, inline="always")
def _combine(h, v):
    """``samplers._hash.hash_combine``."""
    return _mix32(U(h ^ U(v + U(U(U(h << U(6)) + (h >> U(2))) + U(0x9E3779B9)))))


@numba.njit(cache=True, inline="always")
def _xs(i, w, s):
    return U(i ^ ((i & w) >> U(s)))


@numba.njit(cache=True, inline="always")
def _round(i, p, w):
    """One application of Kensler's hash on ``[0, w]`` (``samplers.stratified._kensler_round``).

    The xor-shift terms the numpy code skips where ``w < 2^s`` are 0 there, so they are
    applied unconditionally here (the same bits).
    """
    i = U(i ^ p)
    i = U(i * U(0xE170893D))
    i = U(i ^ (p >> U(16)))
    i = _xs(i, w, 4)
    i = U(i ^ (p >> U(8)))
    i = U(i * U(0x0929EB3F))
    i = U(i ^ (p >> U(23)))
    i = _xs(i, w, 1)
    i = U(i * U(U(1) | (p >> U(27))))
    i = U(i * U(0x6935FA69))
    i = _xs(i, w, 11)
    i = U(i * U(0x74DCB303))
    i = _xs(i, w, 2)
    i = U(i * U(0x9E501CC3))
    i = _xs(i, w, 2)
    i = U(i * U(0xC860A3DF))
    i = U(i & w)
    return U(i ^ (i >> U(5)))


@numba.njit(cache=True, inline="always")
def _mulhi(a, b):
    return U((np.uint64(a) * np.uint64(b)) >> np.uint64(32))


@numba.njit(cache=True)
def pair_values(h0, pair, pixel, index, n, table, shape, x0, xw, y0, yw, cols, out):
    """stratified: both coordinates of dimension pair ``pair`` for every lane.

    ``h0`` is ``hash_init(seed ^ salt)``; ``n`` the strata count (spp); ``table`` the
    ``n!`` permutations for ``n <= 4`` (else empty); ``shape`` = (nx, ny, rem, n_short,
    log2 nx or -1, log2 ny or -1); ``x0, xw, y0, yw`` the cells' fixed-point bounds;
    ``cols`` (2,): the columns of ``out`` (lanes, k) that get x and y (-1: not wanted).
    ``pixel`` has one entry (every lane's) or one per lane.
    """
    nx, ny, rem, n_short, kx, ky = shape[0], shape[1], shape[2], shape[3], shape[4], shape[5]
    un = U(n)
    pow2 = n & (n - 1) == 0
    lg = U(0)
    while (1 << lg) < n:
        lg += U(1)
    w = U((1 << lg) - 1)
    hp = _combine(U(h0), U(pair))
    one = pixel.shape[0] == 1
    scale = np.float32(1.0 / 16777216.0)
    nt = table.shape[0]
    for q in range(index.shape[0]):
        idx = U(index[q])
        if pow2:
            block, i = U(idx >> lg), U(idx & w)
        else:
            block = U(idx // un)
            i = U(idx - U(block * un))
        px = U(pixel[0] if one else pixel[q])
        key = _combine(hp, U(px + U(block * U(0x9E3779B9))))
        if n <= 4:
            row = _mulhi(key, U(nt // n))
            s = U(table[U(row * un) + i])
        else:
            p2 = U(U(key * U(0x9E3779B1)) + U(0x7F4A7C15))
            j = _round(_round(i, key, w), p2, w)
            while j >= un:
                j = _round(_round(j, key, w), p2, w)
            r = U(U(key * U(0x2C1B3C6D)) ^ (key >> U(16)))
            if pow2:
                s = U(U(j + (r >> U(32 - lg))) & w)
            else:
                t = U(j + _mulhi(r, un))
                s = min(t, U(t - un))
        if kx >= 0:
            cx, rr = U(s & U(nx - 1)), U(s >> U(kx))
        elif rem == 0:
            qq = U(s // U(nx))
            cx, rr = U(s - U(qq * U(nx))), qq
        else:
            longrow = U(0) if s < U(n_short) else U(1)
            s2 = U(s - U(longrow * U(n_short)))
            qq = U(s2 // U(nx)) if longrow == 0 else U(s2 // U(nx + 1))
            c = U(s2 - U(qq * U(nx + longrow)))
            cx, rr = U(c + U(longrow * U(nx))), U(qq + U(longrow * U(ny - rem)))
        hk = _combine(key, idx)
        if cols[0] >= 0:
            if kx >= 0:
                v = U(U(cx << U(32 - kx)) | (hk >> U(kx)))
            else:
                v = U(x0[cx] + _mulhi(hk, xw[cx]))
            out[q, cols[0]] = np.float32(v >> U(8)) * scale
        if cols[1] >= 0:
            jy = _mix32(U(hk ^ U(0x94D049BB)))
            if ky >= 0:
                v = U(U(rr << U(32 - ky)) | (jy >> U(ky)))
            else:
                v = U(y0[rr] + _mulhi(jy, yw[rr]))
            out[q, cols[1]] = np.float32(v >> U(8)) * scale


@numba.njit(cache=True)
def hashed_values(h0, pixel, index, dims, out):
    """``random`` / ``fixed``: ``out[:, j] = to_float(hash_combine(hash_combine(hash_combine(h0,
    pixel), index), dims[j]))`` per lane (``pixel`` one entry or one per lane; ``fixed``
    passes no pixel: an empty array)."""
    one = pixel.shape[0] == 1
    nopix = pixel.shape[0] == 0
    scale = np.float32(1.0 / 16777216.0)
    hh = U(h0)
    hp = _combine(hh, U(pixel[0])) if one else hh
    for q in range(index.shape[0]):
        if nopix:
            h = _combine(hh, U(index[q]))
        elif one:
            h = _combine(hp, U(index[q]))
        else:
            h = _combine(_combine(hh, U(pixel[q])), U(index[q]))
        for j in range(dims.shape[0]):
            out[q, j] = np.float32(_combine(h, U(dims[j])) >> U(8)) * scale
