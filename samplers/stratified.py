"""Jittered (stratified) sampling for any sample count, one stratification per dimension pair.

Dimensions are used in pairs ``(2j, 2j+1)``.  In every pair and pixel the unit square is
cut into exactly ``spp`` strata of equal area ``1/spp``, and sample ``index`` gets the
stratum ``perm(index)``, where ``perm`` is a random permutation of ``[0, spp)`` drawn per
(seed, pixel, pair).  A uniform jitter (hash of seed, pixel, index, dim) places the point
inside its stratum (fixed-point cell bounds on the 2^32 grid, so the value never
leaves the cell).  Because each pair has its own permutation, the strata chosen in one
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

import numpy as np

from ._hash import hash3, hash_combine, mix32
from .base import Sampler, register
from .theory import STRATIFIED_RATES

_PERM_SALT = 0x2545F491
_JIT_SALT = 0x94D049BB
# statistical decorrelation, not cryptography: with 12 rounds the joint law of two lanes'
# strata is uniform over distinct pairs to chi-square precision at 10^6 pixels (n = 3..100)
SWAP_ROUNDS = 12


def swap_or_not(xp, i, n: int, key, rounds: int = SWAP_ROUNDS):
    """Keyed permutation of ``[0, n)`` (swap-or-not shuffle), array-generic and branch-free.

    Each round pairs ``i`` with ``K_r - i (mod n)`` and swaps the pair when a keyed hash of
    the larger element is odd; every round is an involution, so the result is a bijection.
    """
    k1 = mix32(key)
    drjit = xp.name == "drjit"
    for r in range(rounds):
        kr = (k1 ^ _ROUND_KEYS[r]) * 0x9E3779B1
        kr = kr ^ (kr >> 16)                       # round key: distinct high bits per round
        K = xp.mulhi(kr, n)                        # round constant in [0, n)
        d = K - i                                  # K - i mod 2^32 (wraps when i > K)
        t = xp.minimum(d + n, d)                   # (K - i) mod n: d + n in (0, 2n) where d wrapped
        hi = xp.maximum(i, t)
        # the swap bit is the top bit of mix32(hi ^ kr); mix32's last step x ^ (x >> 16)
        # leaves the top bit as it is, so it is skipped (same bit, two operations fewer)
        h = _mix32_top(hi ^ kr)
        if drjit:
            i = xp.where(h >= 0x80000000, t, i)    # a select: 2 traced operations instead of 5
        else:
            swap = 0 - (h >> 31)                   # all ones where the pair is swapped
            i = i ^ ((i ^ t) & swap)               # numpy: cheaper than a compare and select
    return i


def _mix32_top(x):
    """:func:`mix32` without its final ``x ^ (x >> 16)``: the same top bit."""
    x = x ^ (x >> 16)
    x = x * 0x7FEB352D
    x = x ^ (x >> 15)
    return x * 0x846CA68B


# odd-multiplier-friendly round constants (fractional bits of sqrt of small primes)
_ROUND_KEYS = [0x6A09E667, 0xBB67AE85, 0x3C6EF372, 0xA54FF53A, 0x510E527F, 0x9B05688C,
               0x1F83D9AB, 0x5BE0CD19, 0xCBBB9D5D, 0x629A292A, 0x9159015A, 0x152FECD8,
               0x67332667, 0x8EB44A87, 0xDB0C2E0D, 0x47B5481D]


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
    nested = False         # the strata (and their permutation) are those of spp
    randomized = True
    mse_rates = STRATIFIED_RATES
    stratification = "jittered"

    def __init__(self, seed=0, spp=None, **params):
        super().__init__(seed=seed, spp=spp, **params)
        n = self.spp
        self.nx = math.isqrt(n)
        self.ny = n // self.nx
        self.rem = n - self.nx * self.ny
        self.n_short = (self.ny - self.rem) * self.nx  # strata in rows of nx cells
        # Fixed-point cell bounds on the 2^32 grid: u in [lo, lo + w) <=> lo/2^32 in the
        # cell.  Columns of short rows (k = nx) then long rows (k = nx + 1); rows bottom-up.
        cols = [(c, self.nx) for c in range(self.nx)] + [(c, self.nx + 1) for c in range(self.nx + 1)]
        self._x0, self._xw = self._bounds([(c, c + 1, k) for c, k in cols])
        rows, before = [], 0
        for k in self.grid():
            rows.append((before, before + k, n))
            before += k
        self._y0, self._yw = self._bounds(rows)

    @staticmethod
    def _bounds(cells):
        lo = [-((-a << 32) // m) for a, _, m in cells]            # ceil(a 2^32 / m)
        hi = [-((-b << 32) // m) for _, b, m in cells]
        w = [min(h - l_, 2**32 - 1) for l_, h in zip(lo, hi)]     # width; 2^32 clamps by 1
        return np.array(lo, dtype=np.uint32), np.array(w, dtype=np.uint32)

    def grid(self):
        """Row cell counts, bottom to top (documentation and tests)."""
        return [self.nx] * (self.ny - self.rem) + [self.nx + 1] * self.rem

    def _sample(self, xp, pixel, index, dim):
        n = self.spp
        seed = xp.opaque(self.seed)
        scalar = isinstance(dim, int)
        d = xp.asuint(dim)
        block = xp.div(index, n)
        i = index - block * n
        key = hash3(seed ^ _PERM_SALT, pixel, (d >> 1) + block * 0x9E3779B9)
        s = swap_or_not(xp, i, n, key)
        short = s < self.n_short
        longrow = xp.from_bool(short) ^ 1
        s2 = s - longrow * self.n_short
        # quotient by the per-lane k in {nx, nx+1}: two constant divisions and a select
        # (constant divisors are fast on both backends; the quotient is the same integer)
        q = xp.where(short, xp.div(s2, self.nx), xp.div(s2, self.nx + 1))
        c = s2 - q * (self.nx + longrow)              # column inside the row
        # jitter: hash of (pixel-pair key, index, coordinate); uniform in the cell
        jit = mix32(hash_combine(key, index) ^ (((d & 1) + 1) * _JIT_SALT))
        if not scalar or dim % 2 == 0:
            cx = c + longrow * self.nx
            ux = xp.gather(self._x0, cx) + xp.mulhi(jit, xp.gather(self._xw, cx))
        if not scalar or dim % 2 == 1:
            r = q + longrow * (self.ny - self.rem)
            uy = xp.gather(self._y0, r) + xp.mulhi(jit, xp.gather(self._yw, r))
        if scalar:
            return xp.to_float(ux if dim % 2 == 0 else uy)
        return xp.to_float(xp.where((d & 1) == 0, ux, uy))
