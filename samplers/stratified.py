"""Jittered (stratified) sampling for any sample count, one stratification per dimension pair.

Dimensions are used in pairs ``(2j, 2j+1)``.  In every pair and pixel the unit square is
cut into exactly ``spp`` strata of equal area ``1/spp``, and sample ``index`` gets the
stratum ``perm(index)``, where ``perm`` is a random permutation of ``[0, spp)`` drawn per
(seed, pixel, pair).  A uniform jitter (hash of seed, pixel, index, dim) places the point
inside its stratum.  Because each pair has its own permutation, the strata chosen in one
pair are independent of those in another pair (Cook 1986's "decorrelating" of dimension
pairs), while within each pair every stratum holds exactly one sample.

Strata for any ``spp`` (not only squares)
-----------------------------------------
Let ``nx = floor(sqrt(spp))``, ``ny = spp // nx`` and ``rem = spp - nx*ny`` (``0 <= rem < nx
<= ny``).  The square is cut into ``ny`` horizontal rows: the first ``ny - rem`` rows hold
``nx`` cells each, the last ``rem`` rows hold ``nx + 1`` cells each, and a row with ``k``
cells has height ``k/spp`` so that every cell has area exactly ``1/spp``.  For square
``spp`` this is the usual ``nx x nx`` grid; e.g. ``spp = 10`` gives rows of 3, 3 and 4
cells with heights 0.3, 0.3, 0.4.  Equal-area strata with one sample each keep the
estimator unbiased and its variance no larger than independent sampling.

Index ``>= spp``: the sequence continues in blocks of ``spp`` samples; block
``index // spp`` uses its own permutation, so each block is again one sample per stratum.

The per-pixel permutation is a swap-or-not shuffle (Hoang, Morris & Rogaway 2012), a
bijection of ``[0, n)`` for any ``n`` built from a fixed number of data-independent
rounds, so it runs unchanged inside Dr.Jit kernels.  Arithmetic is exact integer
arithmetic (uint64 for the final scaling), so numpy and Dr.Jit agree bit for bit.

References
----------
.. [1] R. L. Cook, "Stochastic sampling in computer graphics", ACM TOG 5(1) (1986) 51-72.
.. [2] D. P. Mitchell, "Consequences of stratified sampling in graphics", SIGGRAPH 1996.
.. [3] V. T. Hoang, B. Morris, P. Rogaway, "An enciphering scheme based on a card
   shuffle", CRYPTO 2012, LNCS 7417, 1-13.
"""
from __future__ import annotations

import math

from ._hash import hash3, hash4, hash_combine, mix32
from .base import Sampler, register

_PERM_SALT = 0x2545F491
_JIT_SALT = 0x94D049BB
SWAP_ROUNDS = 12  # statistical decorrelation, not cryptography: 12 rounds mix small n well


def swap_or_not(xp, i, n: int, key, rounds: int = SWAP_ROUNDS):
    """Keyed permutation of ``[0, n)`` (swap-or-not shuffle), array-generic.

    Each round pairs ``i`` with ``K_r - i (mod n)`` and swaps the pair when a keyed hash of
    the larger element is odd; every round is an involution, so the result is a bijection.
    """
    for r in range(rounds):
        kr = mix32(key ^ ((r + 1) * 0x85EBCA6B & 0xFFFFFFFF))
        K = xp.mulhi(kr, n)                        # round constant in [0, n)
        t = K + n - i                              # in (0, 2n)
        t = xp.where(t >= n, t - n, t)
        hi = xp.maximum(i, t)
        flip = (mix32(hi ^ kr) >> 31) == 1
        i = xp.where(flip, t, i)
    return i


@register("stratified")
class StratifiedSampler(Sampler):
    """Jittered sampling with ``spp`` equal-area strata per dimension pair (module docstring).

    Parameters
    ----------
    seed : int
        Seed of permutations and jitter.
    spp : int
        Required: the number of strata.

    References
    ----------
    .. [1] R. L. Cook, ACM TOG 5(1) (1986) 51-72.
    .. [2] D. P. Mitchell, "Consequences of stratified sampling in graphics", SIGGRAPH 1996.
    .. [3] V. T. Hoang, B. Morris, P. Rogaway, CRYPTO 2012.
    """

    needs_spp = True

    def __init__(self, seed=0, spp=None, **params):
        super().__init__(seed=seed, spp=spp, **params)
        n = self.spp
        self.nx = math.isqrt(n)
        self.ny = n // self.nx
        self.rem = n - self.nx * self.ny
        self.n_short = (self.ny - self.rem) * self.nx  # strata in rows of nx cells

    def grid(self):
        """Row cell counts, bottom to top (documentation and tests)."""
        return [self.nx] * (self.ny - self.rem) + [self.nx + 1] * self.rem

    def _sample(self, xp, pixel, index, dim):
        n = self.spp
        seed = xp.opaque(self.seed)
        scalar = isinstance(dim, int)
        d = xp.asuint(dim)
        pair = d >> 1
        block = xp.div(index, n)
        i = index - block * n
        key = hash_combine(hash3(seed ^ _PERM_SALT, pixel, pair), block)
        s = swap_or_not(xp, i, n, key)
        short = s < self.n_short
        s2 = xp.where(short, s, s - self.n_short)
        k = xp.where(short, xp.full_like(s, self.nx), xp.full_like(s, self.nx + 1))
        c = s2 - xp.div(s2, k) * k                   # column inside the row
        before = s - c                                # strata in the rows below
        jit = hash4(seed ^ _JIT_SALT, pixel, index, d)
        k64 = xp.to_u64(k)
        if not scalar or dim % 2 == 0:
            ux = xp.to_u32(xp.div((xp.to_u64(c) << 32) + xp.to_u64(jit), k64))
        if not scalar or dim % 2 == 1:
            uy = xp.to_u32(xp.div((xp.to_u64(before) << 32) + k64 * xp.to_u64(jit), n))
        if scalar:
            return xp.to_float(ux if dim % 2 == 0 else uy)
        return xp.to_float(xp.where((d & 1) == 0, ux, uy))
