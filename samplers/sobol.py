"""Owen-scrambled Sobol' points with per-pixel index shuffling (Burley 2020).

Per pixel ``p`` and dimension ``d``::

    i' = nested_uniform_scramble(index, hash(seed, p))           # shuffle, same for all dims
    x  = nested_uniform_scramble(sobol_d(i'), hash(seed, p, d))  # Owen scramble per dim

``sobol_d`` is the 32-bit digital Sobol' sequence with Joe & Kuo's direction numbers.
``nested_uniform_scramble`` is Burley's hash-based approximation of Owen's nested
uniform scrambling (bit reversal around a Laine–Karras-style permutation).  For
``index < 2^m`` the shuffle keeps the high bits constant in a pixel and permutes the low
``m`` bits, so the ``2^m`` samples of a pixel are an aligned block of the Sobol' sequence,
i.e. a (t, m, s)-net, scrambled; dims 0 and 1 form a (0, m, 2)-net.  Counts that are not
powers of two are a random subset of a net: they lose the net property, hence the
warning.

Dimensions ``>= max_dims`` (1024) return independent uniform values.

References
----------
.. [1] I. M. Sobol', "On the distribution of points in a cube and the approximate
   evaluation of integrals", USSR Comput. Math. Math. Phys. 7(4) (1967) 86-112.
.. [2] S. Joe, F. Y. Kuo, "Constructing Sobol sequences with better two-dimensional
   projections", SIAM J. Sci. Comput. 30 (2008) 2635-2654.
.. [3] B. Burley, "Practical Hash-based Owen Scrambling", JCGT 9(4) (2020) 1-20.
.. [4] A. B. Owen, "Randomly permuted (t,m,s)-nets and (t,s)-sequences" (1995).
"""
from __future__ import annotations

import warnings

import numpy as np

from ._hash import hash2, hash4, mix32, reverse_bits32
from ._sobol_data import POLY, VINIT
from .base import Sampler, register

N_DIMS = len(POLY)
_PAD_SALT = 0xC2B2AE35
_SHUF_SALT = 0x27D4EB2F
_SCR_SALT = 0x165667B1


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
        V = direction_numbers()                     # V[j, k]: column for index bit k
        Vr = _rev32_np(V)                           # reversed output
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
        b = byte_tables()[dim * 1024:(dim + 1) * 1024]
        v = np.arange(65536)
        lo = b[v & 0xFF] ^ b[256 + (v >> 8)]
        hi = b[512 + (v & 0xFF)] ^ b[768 + (v >> 8)]
        t = _T16[dim] = (lo, hi)
    return t


def _lookup(xp, y, dim):
    T = byte_tables()
    if isinstance(dim, int) and xp.name == "numpy":
        lo, hi = _tables16(dim)
        # intp indices + mode="clip": numpy's take skips its index cast and bounds checks
        out = np.take(lo, (y & 0xFFFF).astype(np.intp), mode="clip")
        out ^= np.take(hi, (y >> 16).astype(np.intp), mode="clip")
        return out
    base = xp.asuint(dim) * 1024
    return (xp.gather(T, base + (y & 0xFF)) ^ xp.gather(T, base + (256 + ((y >> 8) & 0xFF)))
            ^ xp.gather(T, base + (512 + ((y >> 16) & 0xFF))) ^ xp.gather(T, base + (768 + (y >> 24))))


def sobol_u32(xp, i, dim):
    """Unscrambled Sobol' integer of index ``i`` in dimension ``dim`` (int or array < 1024)."""
    return reverse_bits32(_lookup(xp, reverse_bits32(i), dim))


def _reversed_float_tables():
    v = np.arange(65536, dtype=np.uint32)
    r16 = reverse_bits32(v) >> 16
    lo = (r16.astype(np.float64) / 2**16).astype(np.float32)          # exact: 16 bits
    hi = ((r16 >> 8).astype(np.float64) / 2**24).astype(np.float32)   # exact: 8 bits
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
    y = laine_karras(reverse_bits32(index), shuffle_seed)   # = reverse(i')
    xr = _lookup(xp, y, dim)                                  # = reverse(sobol(i'))
    return reverse_bits32(laine_karras(xr, scramble_seed))


@register("sobol")
class SobolSampler(Sampler):
    """Owen-scrambled, per-pixel shuffled Sobol' points (Burley 2020); see module docstring.

    Parameters
    ----------
    seed : int
    spp : int, optional
        Only checked: a warning is issued when it is not a power of two.

    References
    ----------
    .. [1] B. Burley, "Practical Hash-based Owen Scrambling", JCGT 9(4) (2020).
    .. [2] S. Joe, F. Y. Kuo, SIAM J. Sci. Comput. 30 (2008) 2635-2654.
    """

    max_dims = N_DIMS

    def __init__(self, seed=0, spp=None, **params):
        super().__init__(seed=seed, spp=spp, **params)
        if spp is not None and spp & (spp - 1):
            warnings.warn(f"sobol: spp={spp} is not a power of two; the samples of a pixel are "
                          "not a (t,m,s)-net and converge more slowly", stacklevel=3)

    def _sample(self, xp, pixel, index, dim):
        seed = xp.opaque(self.seed)
        # one per-pixel hash seeds the index shuffle; a cheap remix per dimension seeds the
        # dimension's scramble (both are per-pixel constants, so quality needs are modest)
        if isinstance(dim, int):
            return self._sample_dims(xp, pixel, index, [dim])[0]
        shuf = hash2(seed ^ _SHUF_SALT, pixel)
        d = xp.asuint(dim)
        dc = xp.minimum(d, self.max_dims - 1)
        x = scrambled_sobol_u32(xp, index, dc, shuf, mix32(shuf ^ ((d + 1) * _SCR_SALT)))
        pad = hash4(seed ^ _PAD_SALT, d, pixel, index)
        return xp.to_float(xp.where(d < self.max_dims, x, pad))

    def _sample_dims(self, xp, pixel, index, dims):
        # the index shuffle is shared by all dimensions of a pixel sample: compute it once
        seed = xp.opaque(self.seed)
        shuf = hash2(seed ^ _SHUF_SALT, pixel)
        y = laine_karras(reverse_bits32(index), shuf)             # = reverse(i')
        out = []
        for dim in dims:
            if dim >= self.max_dims:
                out.append(xp.to_float(hash4(seed ^ _PAD_SALT, xp.asuint(dim), pixel, index)))
                continue
            scr = mix32(shuf ^ ((dim + 1) * _SCR_SALT & 0xFFFFFFFF))
            out.append(float_of_reversed(xp, laine_karras(_lookup(xp, y, dim), scr)))
        return out
