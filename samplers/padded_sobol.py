"""Padded Sobol' points: every dimension pair is its own Owen-scrambled (0,2)-set.

The construction of pbrt-v4's ``PaddedSobolSampler`` (Pharr, Jakob & Humphreys, PBR 4th
ed., sec. 8.7.4): dimensions are taken in pairs ``(2k, 2k+1)``; each pair, in each pixel,
draws the first two Sobol' dimensions (van der Corput and its (0,2) partner) at a sample
index permuted per (seed, pixel, pair), and Owen-scrambles each coordinate::

    key     = hash(seed, pixel, k)
    i'      = block * spp + permute(index mod spp, spp, key)     block = index // spp
    (x, y)  = (owen(sobol_0(i'), h_x(key)), owen(sobol_1(i'), h_y(key)))

At ``spp = 2^m`` the pixel's samples of every pair are then one Owen-scrambled
(0, m, 2)-net (the permutation only reorders the net), whereas the global ``sobol``
sampler's higher pairs are projections of one high-dimensional net with ``t > 0``.
The price: pairs are matched to each other at random, so integrands that couple more
than two dimensions converge like stratified ones across pairs.

Differences from ``pmj02`` (which also stratifies pairs with Owen-scrambled Sobol' dims
0-1): ``pmj02`` shuffles the index by a nested (Owen) scramble, so every power-of-two
prefix is a net and the sampler is nested; ``padded_sobol`` uses a uniform random
permutation of ``[0, spp)`` as pbrt does, so only the whole pixel set is a net and its
values depend on ``spp`` (``nested = False``).

The permutation is the stratified sampler's Kensler-style keyed permutation of
``[0, spp)`` (:func:`samplers.stratified.kensler_permute`: cycle-walking over a hash of
``ceil(log2 spp)`` bits, a table of all permutations for ``spp <= 4``; pbrt-v4 uses
Kensler's ``PermutationElement`` here), whose pairing of two pairs' orders was measured
uniform; a 3-round xor/multiply/xor-shift bijection tried first correlated the pairs
(the contract's correlation check failed at 1 of 30 seeds; |z| of the worst of 15 pairs
averaged 3.2 instead of ~2.1).  The Owen scrambling is Burley's hash-based one
(pbrt-v4's ``FastOwen``, its default).

References
----------
.. [1] M. Pharr, W. Jakob, G. Humphreys, "Physically Based Rendering", 4th ed. (2023),
   sec. 8.7.4 (PaddedSobolSampler) and 8.6.3 (permutations).
.. [2] A. Kensler, "Correlated Multi-Jittered Sampling", Pixar Tech. Memo 13-01 (2013).
.. [3] B. Burley, "Practical Hash-based Owen Scrambling", JCGT 9(4) (2020).
.. [4] A. B. Owen, "Randomly permuted (t,m,s)-nets and (t,s)-sequences" (1995).
"""

from __future__ import annotations

import warnings

from ._hash import hash3, mix32, reverse_bits32
from .base import Sampler, register
from .bluenoise import DitherMixin
from .sobol_core import float_of_reversed, laine_karras, lookup_reversed
from .stratified import kensler_permute
from .theory import owen_net_rates

_KEY_SALT = 0x7F4A7C15
_SCR_SALT = 0x4CF5AD43


@register("padded_sobol")
class PaddedSobolSampler(DitherMixin, Sampler):
    """pbrt-v4's padded Sobol' sampler: an Owen-scrambled (0,2)-net per dimension pair
    (module docstring).

    Parameters
    ----------
    seed : int
    spp : int
        Samples per pixel (required: the index permutation is of ``[0, spp)``); a warning
        is issued when it is not a power of two (the set is then not a net).

    References
    ----------
    .. [1] M. Pharr, W. Jakob, G. Humphreys, PBR 4th ed., sec. 8.7.4.
    .. [2] B. Burley, JCGT 9(4) (2020).
    """

    needs_spp = True
    nested = False  # the index is permuted over [0, spp): prefixes depend on spp
    randomized = True
    mse_rates = owen_net_rates(
        "padded Sobol': Owen-scrambled Sobol' dims 0-1 per dimension pair at a "
        "per-pixel permuted index (pbrt-v4 PaddedSobolSampler)",
        dims=2,
    )
    param_names = ("dither", "dither_size")
    stratification = "net"  # each pair of a pixel's 2^m samples is a (0, m, 2)-net

    def __init__(self, seed=0, spp=None, **params):
        super().__init__(seed=seed, spp=spp, **params)
        if self.spp & (self.spp - 1):
            warnings.warn(
                f"padded_sobol: spp={self.spp} is not a power of two; the samples of a pixel are not a (0,m,2)-net",
                stacklevel=3,
            )

    def _sample(self, xp, pixel, index, dim):
        seed = xp.opaque(self.seed)
        d = xp.asuint(dim)
        key = hash3(seed ^ _KEY_SALT, d >> 1, pixel)
        n = self.spp
        if n & (n - 1) == 0:
            block = index >> (n.bit_length() - 1) << (n.bit_length() - 1)
            within = index & (n - 1)
        else:
            block = xp.div(index, n) * n
            within = index - block
        i = block + kensler_permute(xp, within, n, key)
        scr = mix32(key ^ ((d & 1) + 1) * _SCR_SALT)
        xr = lookup_reversed(xp, reverse_bits32(i), dim & 1 if isinstance(dim, int) else d & 1)
        return float_of_reversed(xp, laine_karras(xr, scr))
