"""Sobol' building blocks shared by ``sobol``, ``pmj02`` and ``zsobol`` (public, for samplers
written outside this package too).

All functions are array-generic over the :mod:`samplers.xp` shim (numpy or Dr.Jit uint32):

* :func:`direction_numbers` -- Joe & Kuo generator matrices (1024 dims, 32 bits);
* :func:`sobol_u32` -- the unscrambled 32-bit Sobol' integer of an index;
* :func:`laine_karras`, :func:`nested_uniform_scramble` -- Burley's hash-based Owen
  scrambling of a 32-bit binary fraction;
* :func:`lookup_reversed`, :func:`float_of_reversed`, :func:`scrambled_sobol_u32` --
  the same, computed in the bit-reversed domain (two bit reversals fewer per value).

References
----------
.. [1] I. M. Sobol', USSR Comput. Math. Math. Phys. 7(4) (1967) 86-112.
.. [2] S. Joe, F. Y. Kuo, SIAM J. Sci. Comput. 30 (2008) 2635-2654.
.. [3] B. Burley, "Practical Hash-based Owen Scrambling", JCGT 9(4) (2020) 1-20.
.. [4] S. Laine, T. Karras, "Stratified sampling for stochastic transparency", CGF 30(4) (2011).
"""

from __future__ import annotations

import numpy as np

from ._hash import reverse_bits32
from ._sobol_data import POLY, VINIT

#: Dimensions with direction numbers.
N_DIMS = len(POLY)


def direction_numbers(ndims: int = N_DIMS, bits: int = 32) -> np.ndarray:
    """Sobol' generator matrices as columns: ``V[j, k]`` is the direction integer of bit ``k``.

    Bratley–Fox recurrence on ``m_k``: for a primitive polynomial of degree ``s`` with
    inner coefficients ``a_1 .. a_(s-1)``,
    ``m_k = 2^s m_(k-s) xor m_(k-s) xor sum_i 2^i a_i m_(k-i)``, and ``V = m_k << (bits-1-k)``.
    """
    V = np.zeros((ndims, bits), dtype=np.uint64)
    for j in range(ndims):
        poly = POLY[j]
        s = poly.bit_length() - 1
        if s == 0:  # van der Corput
            m = [1] * bits
        else:
            m = list(VINIT[j][:s])
            for k in range(s, bits):
                v = (m[k - s] << s) ^ m[k - s]
                for i in range(1, s):
                    if (poly >> (s - i)) & 1:
                        v ^= m[k - i] << i
                m.append(v)
        for k in range(bits):
            V[j, k] = m[k] << (bits - 1 - k)
    return V.astype(np.uint32)


_BYTE_TABLE = None


def _rev32_np(x: np.ndarray) -> np.ndarray:
    return reverse_bits32(x.astype(np.uint32))


def byte_tables() -> np.ndarray:
    """Tables for the bit-reversed Sobol' integer of a bit-reversed index, by bytes.

    ``R[j*1024 + 256*b + v]`` is ``reverse32(sobol_j(reverse32(y)))`` restricted to byte
    ``b`` of ``y`` being ``v``.  The digital construction is linear over XOR, so XOR-ing the
    four byte lookups gives ``reverse32(sobol_j(reverse32(y)))`` exactly.  Working in the
    reversed domain saves two of the four bit reversals of Burley's scheme
    (``reverse(LK(reverse(.)))`` twice).
    """
    global _BYTE_TABLE
    if _BYTE_TABLE is None:
        V = direction_numbers()  # V[j, k]: column for index bit k
        Vr = _rev32_np(V)  # reversed output
        T = np.zeros((N_DIMS, 4, 256), dtype=np.uint32)
        vals = np.arange(256)
        for b in range(4):
            for bit in range(8):
                # bit (8b + bit) of y is index bit 31 - (8b + bit)
                on = ((vals >> bit) & 1).astype(bool)
                T[:, b, on] ^= Vr[:, 31 - (8 * b + bit)][:, None]
        _BYTE_TABLE = T.reshape(-1)
    return _BYTE_TABLE


def laine_karras(x, seed):
    """Burley's hash-based Laine–Karras permutation: bit ``k`` depends on bits below it only."""
    x = x + seed
    x = x ^ (x * 0x6C50B47C)
    x = x ^ (x * 0xB82F1E52)
    x = x ^ (x * 0xC7AFE638)
    x = x ^ (x * 0x8D22F6E6)
    return x


def nested_uniform_scramble(x, seed):
    """Owen-scrambling approximation of a 32-bit binary fraction (Burley 2020, sec. 3)."""
    return reverse_bits32(laine_karras(reverse_bits32(x), seed))


_T16: dict = {}


def _tables16(dim: int):
    """numpy-only 16-bit tables of one dimension (2 lookups instead of 4; same values)."""
    t = _T16.get(dim)
    if t is None:
        b = byte_tables()[dim * 1024 : (dim + 1) * 1024]
        v = np.arange(65536)
        lo = b[v & 0xFF] ^ b[256 + (v >> 8)]
        hi = b[512 + (v & 0xFF)] ^ b[768 + (v >> 8)]
        t = _T16[dim] = (lo, hi)
    return t


def lookup_reversed(xp, y, dim):
    """``reverse32(sobol_dim(reverse32(y)))`` for a bit-reversed index ``y`` (dim: int or array)."""
    T = byte_tables()
    if isinstance(dim, int) and xp.name == "numpy":
        lo, hi = _tables16(dim)
        # intp indices + mode="clip": numpy's take skips its index cast and bounds checks
        out = np.take(lo, (y & 0xFFFF).astype(np.intp), mode="clip")
        out ^= np.take(hi, (y >> 16).astype(np.intp), mode="clip")
        return out
    base = xp.asuint(dim) * 1024
    return (
        xp.gather(T, base + (y & 0xFF))
        ^ xp.gather(T, base + (256 + ((y >> 8) & 0xFF)))
        ^ xp.gather(T, base + (512 + ((y >> 16) & 0xFF)))
        ^ xp.gather(T, base + (768 + (y >> 24)))
    )


def sobol_u32(xp, i, dim):
    """Unscrambled Sobol' integer of index ``i`` in dimension ``dim`` (int or array < 1024)."""
    return reverse_bits32(lookup_reversed(xp, reverse_bits32(i), dim))


def _reversed_float_tables():
    v = np.arange(65536, dtype=np.uint32)
    r16 = reverse_bits32(v) >> 16
    lo = (r16.astype(np.float64) / 2**16).astype(np.float32)  # exact: 16 bits
    hi = ((r16 >> 8).astype(np.float64) / 2**24).astype(np.float32)  # exact: 8 bits
    return lo, hi


_RF_LO, _RF_HI = _reversed_float_tables()


def float_of_reversed(xp, w):
    """``to_float(reverse_bits32(w))``: numpy by two lookups, bit-identical.

    The low 16 bits of ``w`` give the top 16 output bits, bits 16..23 the next 8; both
    table entries are multiples of 2^-24 whose sum is < 1, so the float32 sum is exact.
    """
    if xp.name == "numpy":
        out = np.take(_RF_LO, (w & 0xFFFF).astype(np.intp), mode="clip")
        out += np.take(_RF_HI, (w >> 16).astype(np.intp), mode="clip")
        return out
    return xp.to_float(reverse_bits32(w))


def scrambled_sobol_u32(xp, index, dim, shuffle_seed, scramble_seed):
    """``nested_uniform_scramble(sobol(nested_uniform_scramble(index, s1), dim), s2)``.

    Same value as the composition written out, with the inner reversals cancelled.
    """
    y = laine_karras(reverse_bits32(index), shuffle_seed)  # = reverse(i')
    xr = lookup_reversed(xp, y, dim)  # = reverse(sobol(i'))
    return reverse_bits32(laine_karras(xr, scramble_seed))
