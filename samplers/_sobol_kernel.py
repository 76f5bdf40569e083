"""The compiled numpy path of ``sobol``'s values (numba, cached on disk).

:class:`samplers.sobol.SobolSampler` computes, per lane, a chain of uint32 operations
(index shuffle, table lookups, a Laine-Karras permutation, a bit reversal, the float
conversion).  numpy makes one pass over the lanes per operation, each with its temporary
array; these loops make two passes per dimension (the table lookups, then the
arithmetic, which the compiler vectorizes: 32-bit multiplies), with the same operations
on the same values, so every value is bit-identical to the numpy expression in
:mod:`samplers.sobol_core` (``tests/test_samplers_pinned.py`` pins them and
``tests/test_samplers_sobol_kernel.py`` compares the two paths lane by lane).

Every intermediate is cast back to uint32 (numba widens integer products to 64 bits;
the casts let LLVM keep 32-bit lanes).  Imported on the first numpy draw only, so
``import samplers`` stays numpy-only (the Mitsuba bridge draws through Dr.Jit).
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
    """Per lane: ``shuf = hash_combine(h, pixel)`` and ``y = laine_karras(reverse(index), shuf)``.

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
    """One dimension: ``to_float(reverse(laine_karras(R(y), mix32(shuf ^ salt))))``.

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
