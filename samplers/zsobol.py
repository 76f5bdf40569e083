"""ZSobol: one Owen-scrambled Sobol' sequence over the whole image in Morton order.

Ahmed & Wonka (2020) order the pixels along a Morton (Z) curve and give pixel ``p`` the
samples ``morton(p) * 2^l + index`` (``l = ceil(log2 spp)``) of a single (0,2)-sequence, with
the base-4 digits of that global index randomly permuted, each digit's permutation chosen
by a hash of the digits above it.  Neighbouring pixels then hold complementary parts of
one net, which pushes the error towards high screen-space frequencies (blue-noise error).

Per dimension pair ``j`` (dims ``2j, 2j+1``) the digit permutations are re-drawn (hash of
the higher digits, ``j`` and the seed), and the point is Sobol' coordinates 0 and 1 of the
permuted index, each Owen-scrambled (Burley 2020) with a per-pair seed.  If ``l`` is odd
the lowest digit is binary and is flipped by a hash bit.

Needs the image ``width`` (pixel id = ``y * width + x``) and ``height``.  The global index has
``2 * ceil(log2(max(width, height))) + l`` bits and must fit in 32; larger combinations
raise :class:`SamplerError`.  ``spp`` is required; a power of two is recommended.
Index ``>= 2^l`` continues with later ``2^nbits``-blocks of the sequence (bits above 32 are
dropped).  Pixel ids outside ``width x height`` wrap through the 16-bit Morton coordinates.

References
----------
.. [1] A. G. M. Ahmed, P. Wonka, "Screen-Space Blue-Noise Diffusion of Monte Carlo
   Sampling Error via Hierarchical Ordering of Pixels", ACM TOG 39(6) (SIGGRAPH Asia 2020).
.. [2] M. Pharr, W. Jakob, G. Humphreys, PBR 4th ed., sec. 8.7 (ZSobolSampler).
.. [3] B. Burley, "Practical Hash-based Owen Scrambling", JCGT 9(4) (2020).
"""

from __future__ import annotations

import itertools

import numpy as np

from ._hash import hash2, mix32, reverse_bits32
from .base import Sampler, SamplerError, check_int, register
from .sobol_core import float_of_reversed, laine_karras, lookup_reversed
from .theory import owen_net_rates

# the 24 permutations of {0, 1, 2, 3}, flattened: PERM4[4 * p + digit]
PERM4 = np.array(list(itertools.permutations(range(4))), dtype=np.uint32).reshape(-1)
_DIG_SALT = 0x55555555
_SCR_SALT = 0x2F6B8A1D


def morton2(x, y):
    """Interleave the low 16 bits of x (even bits) and y (odd bits), array-generic."""

    def spread(v):
        v = v & 0x0000FFFF
        v = (v | (v << 8)) & 0x00FF00FF
        v = (v | (v << 4)) & 0x0F0F0F0F
        v = (v | (v << 2)) & 0x33333333
        v = (v | (v << 1)) & 0x55555555
        return v

    return spread(x) | (spread(y) << 1)


@register("zsobol")
class ZSobolSampler(Sampler):
    """Morton-ordered global Sobol' with hashed base-4 digit permutations (module docstring).

    Parameters
    ----------
    seed : int
    spp : int
        Required.
    width, height : int
        Image size in pixels (``height`` defaults to ``width``).

    References
    ----------
    .. [1] A. G. M. Ahmed, P. Wonka, ACM TOG 39(6) (2020).
    .. [2] M. Pharr, W. Jakob, G. Humphreys, PBR 4th ed., sec. 8.7.
    """

    needs_spp = True
    param_names = ("width", "height")
    nested = False  # the global index is morton(pixel) * 2^ceil(log2 spp) + index
    randomized = True
    mse_rates = owen_net_rates(
        "Morton-ordered global Sobol' with hashed base-4 digit permutations (Ahmed & Wonka 2020)", dims=2
    )
    stratification = "net"  # each pixel's 2^l samples are one aligned block of the sequence

    def __init__(self, seed=0, spp=None, width=None, height=None, **params):
        super().__init__(seed=seed, spp=spp, **params)
        width = check_int(width, "sampler 'zsobol': width", 1, allow_none=True, key="width")
        height = check_int(height, "sampler 'zsobol': height", 1, allow_none=True, key="height")
        if width is None:
            raise SamplerError(
                "sampler 'zsobol' needs the image width", key="width", allowed="width=<pixels>, height=<pixels>"
            )
        height = width if height is None else height
        self.width, self.height = int(width), int(height)
        self.params = {"width": self.width, "height": self.height}
        self.log2spp = (self.spp - 1).bit_length()
        res_bits = (max(self.width, self.height) - 1).bit_length()
        self.nbits = 2 * res_bits + self.log2spp
        if self.nbits > 32:
            raise SamplerError(
                f"sampler 'zsobol': {self.width}x{self.height} at spp={self.spp} needs a {self.nbits}-bit index",
                key="spp",
                allowed="2*ceil(log2(max(width, height))) + ceil(log2 spp) <= 32",
            )
        self.n4 = self.nbits // 2  # base-4 digits (lowest digit binary if nbits odd)

    def permuted_index(self, xp, pixel, index, pair, seed):
        """The global sample index after the hashed digit permutations of pair ``pair``."""
        x = pixel - xp.div(pixel, self.width) * self.width
        y = xp.div(pixel, self.width)
        lo = index & ((1 << self.log2spp) - 1) if self.log2spp else xp.full_like(index, 0)
        block = index >> self.log2spp
        m = (morton2(x, y) << self.log2spp) | lo
        salt = mix32(seed ^ (pair * _DIG_SALT + 1))
        out = xp.full_like(index, 0)
        odd = self.nbits & 1
        for k in range(self.n4):  # fixed trip count: unrolls in Dr.Jit
            shift = 2 * k + odd
            digit = (m >> shift) & 3
            higher = m >> (shift + 2) if shift + 2 < 32 else xp.full_like(m, 0)
            p = xp.mulhi(mix32(higher ^ salt), 24)
            out = out | (xp.gather(PERM4, p * 4 + digit) << shift)
        if odd:
            flip = mix32((m >> 1) ^ salt ^ 0x9E3779B9) >> 31
            out = out | ((m & 1) ^ flip)
        if self.nbits < 32:
            # index >= 2^l: later blocks of the sequence (same digit permutations)
            out = out | (block << self.nbits)
        return out

    def _sample(self, xp, pixel, index, dim):
        seed = xp.opaque(self.seed)
        d = xp.asuint(dim)
        pair = d >> 1
        i = self.permuted_index(xp, pixel, index, pair, seed)
        scr = hash2(seed ^ _SCR_SALT, d)
        y = reverse_bits32(i)
        xr = lookup_reversed(xp, y, dim & 1 if isinstance(dim, int) else d & 1)
        return float_of_reversed(xp, laine_karras(xr, scr))
