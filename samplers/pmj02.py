"""Progressive multi-jittered (0,2) sequences, generated stochastically and counter-based.

Each dimension pair ``(2j, 2j+1)`` in each pixel gets its own randomized base-2
(0,2)-sequence: the first two Sobol' coordinates (van der Corput and its (0,2) partner)
with Owen scrambling, at an index shuffled per (seed, pixel, pair)::

    i' = nested_uniform_scramble(index, hash(seed, pixel, j))
    (x, y) = (owen(sobol_0(i'), h_x), owen(sobol_1(i'), h_y))

Like Christensen et al.'s pmj02 sequences, every prefix of ``2^m`` samples is a
(0, m, 2)-net (one point in every elementary interval of area ``2^-m``), so the sequence
stays stratified as samples are added; Helmer, Christensen & Kensler (2021) generate such
(0,2)-sequences stochastically, and Owen-scrambled (0,2) Sobol' points are one.  What
is *not* reproduced is the blue-noise optimisation of pmj02bn (a best-candidate search
over a precomputed table, which is not counter-based).

Pairs are decorrelated by their independent shuffles and scrambles (as pbrt-v4's
``PMJ02BNSampler`` does with per-dimension index permutations), so the sampler is unbounded
in dimension.  Non-power-of-two ``spp`` is allowed but loses the net property (warning).

References
----------
.. [1] P. Christensen, A. Kensler, C. Kilpatrick, "Progressive Multi-Jittered Sample
   Sequences", Computer Graphics Forum 37(4) (EGSR 2018) 21-33.
.. [2] A. Helmer, P. Christensen, A. Kensler, "Stochastic Generation of (t, s) Sample
   Sequences", EGSR 2021 (Digital Library only).
.. [3] B. Burley, "Practical Hash-based Owen Scrambling", JCGT 9(4) (2020).
"""

from __future__ import annotations

import warnings

from ._hash import hash3, mix32, reverse_bits32
from .base import Sampler, register
from .bluenoise import DitherMixin
from .sobol_core import float_of_reversed, laine_karras, lookup_reversed
from .theory import owen_net_rates

_SHUF_SALT = 0x61C88647
_SCR_SALT = 0x5851F42D


@register("pmj02")
class PMJ02Sampler(DitherMixin, Sampler):
    """Stochastic progressive multi-jittered (0,2) sequences per dimension pair (module docstring).

    Parameters
    ----------
    seed : int
    spp : int, optional
        Only checked: a warning is issued when it is not a power of two.
    dither : {"none", "blue_noise"}, optional
        Blue-noise dithered sampling (:mod:`samplers.bluenoise`).

    References
    ----------
    .. [1] P. Christensen, A. Kensler, C. Kilpatrick, CGF 37(4) (2018).
    .. [2] A. Helmer, P. Christensen, A. Kensler, EGSR 2021.
    """

    nested = True  # a sequence: values do not depend on spp
    randomized = True
    mse_rates = owen_net_rates(
        "progressive multi-jittered (0,2) per dimension pair (Christensen et al. 2018; Helmer et al. 2021)", dims=2
    )
    stratification = "net"
    param_names = ("dither", "dither_size")

    def __init__(self, seed=0, spp=None, **params):
        super().__init__(seed=seed, spp=spp, **params)
        if spp is not None and spp & (spp - 1):
            warnings.warn(
                f"pmj02: spp={spp} is not a power of two; the samples of a pixel are not a (0,m,2)-net", stacklevel=3
            )

    def _sample(self, xp, pixel, index, dim):
        seed = xp.opaque(self.seed)
        d = xp.asuint(dim)
        key = hash3(seed ^ _SHUF_SALT, d >> 1, pixel)
        y = laine_karras(reverse_bits32(index), key)  # reverse(i')
        scr = mix32(key ^ ((d & 1) + 1) * _SCR_SALT)
        if isinstance(dim, int):
            xr = lookup_reversed(xp, y, dim & 1)  # reverse(sobol_{0|1}(i'))
        else:
            xr = lookup_reversed(xp, y, d & 1)
        return float_of_reversed(xp, laine_karras(xr, scr))
