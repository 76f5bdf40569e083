"""Per-lane division by invariant integers (samplers.xp.udiv_magic) is exact.

Provenance: the round-up method of Granlund & Montgomery (1994) is exact for every uint32
numerator; these tests check the implementation against numpy's integer division (exact
equality, no tolerance) on every base of the Halton table and on the edge cases where an
off-by-one in ``m`` or ``l`` would show: multiples of ``b`` and their neighbours, the top
of the range (2^32 - 1) and ``b = 2`` (shift ``l - 1 = 0``).  A one-off run with 4M random
numerators per base (1005 divisors, 0 mismatches) is reported in samplers/NOTES.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from samplers.halton import PRIMES
from samplers.xp import NUMPY, magic_divisor, udiv_magic

U32 = np.uint32


def _numerators(b, rng, n_random):
    k = np.arange(0, 2**32 // b + 1, max(1, (2**32 // b) // 512), dtype=np.int64) * b
    top = (2**32 - 1) // b * b
    edge = np.concatenate(
        [k - 1, k, k + 1, [0, 1, 2, b - 1, b, b + 1, top - 1, top, top + 1, 2**31 - 1, 2**31, 2**32 - 2, 2**32 - 1]]
    )
    edge = edge[(edge >= 0) & (edge < 2**32)]
    return np.concatenate([edge, rng.integers(0, 2**32, n_random, dtype=np.int64)]).astype(U32)


def test_magic_division_exact_for_every_halton_base():
    rng = np.random.default_rng(11)
    divisors = [int(b) for b in PRIMES] + [4, 2**16 + 1, 2**31 - 1, 2**31, 2**31 + 11, 2**32 - 1]
    for b in divisors:
        m, ell = magic_divisor(b)
        assert 0 < m < 2**32 and 1 <= ell <= 32
        q = _numerators(b, rng, 4000)
        np.testing.assert_array_equal(udiv_magic(NUMPY, q, U32(m), U32(ell)), q // U32(b), err_msg=f"b={b}")


def test_magic_division_per_lane_tables():
    # the way halton uses it: one divisor per lane, m and l gathered from tables
    rng = np.random.default_rng(12)
    m_tab = np.array([magic_divisor(int(b))[0] for b in PRIMES], U32)
    l_tab = np.array([magic_divisor(int(b))[1] for b in PRIMES], U32)
    d = rng.integers(0, len(PRIMES), 200_000)
    q = rng.integers(0, 2**32, d.size, dtype=np.int64).astype(U32)
    q[:1000] = U32(2**32 - 1)
    np.testing.assert_array_equal(udiv_magic(NUMPY, q, m_tab[d], l_tab[d]), q // PRIMES[d])


def test_magic_divisor_range_checked():
    for bad in (0, 1, 2**32):
        with pytest.raises(ValueError):
            magic_divisor(bad)


def test_shim_division_takes_constant_divisors_only():
    # per-lane divisors must go through udiv_magic (Dr.Jit scalarises vector udiv and
    # drjit 1.5 raises SIGFPE on padded lanes); both shims refuse them the same way
    a = np.arange(10, dtype=U32)
    np.testing.assert_array_equal(NUMPY.div(a, 3), a // 3)
    np.testing.assert_array_equal(NUMPY.mod(a, 3), a % 3)
    with pytest.raises(TypeError):
        NUMPY.div(a, np.full(10, 3, U32))
    with pytest.raises(TypeError):
        NUMPY.mod(a, 0)
