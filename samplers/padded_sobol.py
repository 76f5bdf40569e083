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

The permutation is cycle-walking over a keyed bijection of ``ceil(log2 spp)`` bits (the
principle of Kensler 2013's ``permute``; the rounds here are this module's own): for
``spp = 2^m`` one pass, otherwise repeated while the value is ``>= spp`` (a
``drjit.while_loop`` on Dr.Jit; the same per-lane iteration on numpy, so the same bits).
The Owen scrambling is Burley's hash-based one (pbrt-v4's ``FastOwen``, its default).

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

import numpy as np

from ._hash import hash3, mix32, reverse_bits32
from .base import Sampler, register
from .bluenoise import DitherMixin
from .sobol_core import float_of_reversed, laine_karras, lookup_reversed
from .theory import owen_net_rates

_KEY_SALT = 0x7F4A7C15
_SCR_SALT = 0x4CF5AD43
_ROUND_SALT = (0x85EBCA77, 0xC2B2AE3D, 0x27D4EB2F)
_ODD = (0x9E3779B1, 0x2C1B3C6D, 0x297A2D39)


def _bits_round(i, key, w: int, bits: int):
    """One keyed bijection of ``[0, 2^bits)`` (``w = 2^bits - 1``): ``i`` already ``< 2^bits``.

    Each step is invertible modulo ``2^bits``: xor with a key, multiplication by an odd
    constant (both only carry upward), and an xor-shift to the right within the mask (which
    carries high bits down); three rounds with distinct keys and shifts.
    """
    s1 = max(1, (bits + 1) // 2)
    s2 = max(1, bits // 3)
    for r in range(3):
        kr = mix32(key ^ _ROUND_SALT[r])
        i = ((i ^ kr) * _ODD[r]) & w
        i = i ^ (i >> (s1 if r != 1 else s2))
    return i


def permute_index(xp, i, n: int, key):
    """A keyed uniform-looking permutation of ``[0, n)`` applied to ``i < n`` (cycle-walking)."""
    if n == 1:
        return xp.full_like(i, 0) if xp.is_array(i) else 0
    bits = (n - 1).bit_length()
    w = (1 << bits) - 1
    i = _bits_round(i, key, w, bits)
    if n == w + 1:
        return i
    if xp.name == "drjit":
        dr = xp.dr
        (i,) = dr.while_loop(state=(i,), cond=lambda i: i >= n,
                             body=lambda i: (_bits_round(i, key, w, bits),),
                             labels=("i",), label="padded_sobol_permute")
        return i
    # numpy: the lanes still outside [0, n) walk on; each lane's sequence is the same as
    # in the Dr.Jit loop
    key = np.broadcast_to(key, i.shape)
    bad = np.flatnonzero(i >= n)
    while bad.size:
        j = _bits_round(i[bad], key[bad], w, bits)
        i[bad] = j
        bad = bad[j >= n]
    return i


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
    nested = False         # the index is permuted over [0, spp): prefixes depend on spp
    randomized = True
    mse_rates = owen_net_rates("padded Sobol': Owen-scrambled Sobol' dims 0-1 per dimension pair at a "
                               "per-pixel permuted index (pbrt-v4 PaddedSobolSampler)", dims=2)
    param_names = ("dither", "dither_size")
    stratification = "net"      # each pair of a pixel's 2^m samples is a (0, m, 2)-net

    def __init__(self, seed=0, spp=None, **params):
        super().__init__(seed=seed, spp=spp, **params)
        if self.spp & (self.spp - 1):
            warnings.warn(f"padded_sobol: spp={self.spp} is not a power of two; the samples of a pixel "
                          "are not a (0,m,2)-net", stacklevel=3)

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
        i = block + permute_index(xp, within, n, key)
        scr = mix32(key ^ ((d & 1) + 1) * _SCR_SALT)
        xr = lookup_reversed(xp, reverse_bits32(i), dim & 1 if isinstance(dim, int) else d & 1)
        return float_of_reversed(xp, laine_karras(xr, scr))
