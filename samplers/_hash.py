"""Counter-based integer hashing, array-generic (numpy uint32 / Dr.Jit UInt32).

References
----------
.. [1] C. Wellons, "Prospecting for Hash Functions" (2018), the ``lowbias32``
   mixer with bias 0.17.  https://nullprogram.com/blog/2018/07/31/
.. [2] M. Jarzynski, M. Olano, "Hash Functions for GPU Rendering", JCGT 9(3), 2020:
   counter-based hashing of (pixel, sample, dimension) for rendering.
"""

from __future__ import annotations


def mix32(x):
    """Wellons' ``lowbias32`` bijective mixer on uint32 arrays."""
    x = x ^ (x >> 16)
    x = x * 0x7FEB352D
    x = x ^ (x >> 15)
    x = x * 0x846CA68B
    x = x ^ (x >> 16)
    return x


def hash_combine(h, v):
    """Fold value ``v`` into hash state ``h`` (both uint32); order matters."""
    # the h-only terms are summed first (same value mod 2^32): when h is a broadcast
    # scalar and v a lane array, that saves two full-array passes
    return mix32(h ^ (v + ((h << 6) + (h >> 2) + 0x9E3779B9)))


def hash_init(a):
    """Hash state of the first operand; fold further operands in with ``hash_combine``."""
    return mix32(a + 0x3C6EF372)


def hash4(a, b, c, d):
    """Hash of four uint32 operands (arrays or scalars of the same namespace).

    Put broadcast (shape-1) operands first: combining them costs nothing per lane.
    """
    return hash_combine(hash_combine(hash_combine(hash_init(a), b), c), d)


def hash3(a, b, c):
    return hash_combine(hash_combine(hash_init(a), b), c)


def hash2(a, b):
    return hash_combine(hash_init(a), b)


_REV16 = None


def _rev16_table():
    global _REV16
    if _REV16 is None:
        import numpy as np

        v = np.arange(65536, dtype=np.uint32)
        _REV16 = _reverse_swaps(v) >> 16
    return _REV16


def reverse_bits32(x):
    """Bit reversal of uint32 values (array-generic).

    numpy: two lookups in a 16-bit reversal table (about 6 array passes instead of 22);
    Dr.Jit: five swap steps.  Same values.
    """
    if type(x).__module__ == "numpy" and getattr(x, "ndim", 0) == 1:
        import numpy as np

        t = _rev16_table()
        if x.size > 64 and x.max() < 65536:
            # small indices (a pixel's samples): the low half alone gives the result
            out = np.take(t, x.astype(np.intp), mode="clip")
            out <<= 16
            return out
        lo = np.take(t, (x & 0xFFFF).astype(np.intp), mode="clip")
        hi = np.take(t, (x >> 16).astype(np.intp), mode="clip")
        lo <<= 16
        lo |= hi
        return lo
    return _reverse_swaps(x)


def _reverse_swaps(x):
    """Bit reversal by five swap steps."""
    x = ((x >> 1) & 0x55555555) | ((x & 0x55555555) << 1)
    x = ((x >> 2) & 0x33333333) | ((x & 0x33333333) << 2)
    x = ((x >> 4) & 0x0F0F0F0F) | ((x & 0x0F0F0F0F) << 4)
    x = ((x >> 8) & 0x00FF00FF) | ((x & 0x00FF00FF) << 8)
    return (x >> 16) | (x << 16)
