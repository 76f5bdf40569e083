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

``scramble=False`` drops the per-dimension scramble and keeps the index shuffle: a
pixel's ``2^m`` samples are then an aligned block of the *unscrambled* sequence, i.e. a
digitally shifted net (the shift is the block's high bits), which is unbiased but
loses the ``N^-3`` variance of Owen-scrambled nets on smooth integrands.  It exists to
show (and to test that the CI check detects) what Owen scrambling buys.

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

from ._hash import hash2, hash4, hash_init, mix32, reverse_bits32
from .base import Sampler, SamplerError, SamplerFacts, register
from .bluenoise import DitherMixin
from .sobol_core import (  # noqa: F401
    N_DIMS,
    byte_tables,
    direction_numbers,
    float_of_reversed,
    laine_karras,
    lookup_reversed,
    nested_uniform_scramble,
    scrambled_sobol_u32,
    sobol_u32,
)
from .theory import owen_net_rates, rqmc_rates

_PAD_SALT = 0xC2B2AE35
_SHUF_SALT = 0x27D4EB2F
_SCR_SALT = 0x165667B1


@register("sobol")
class SobolSampler(DitherMixin, Sampler):
    """Owen-scrambled, per-pixel shuffled Sobol' points (Burley 2020); see module docstring.

    Parameters
    ----------
    seed : int
    spp : int, optional
        Only checked: a warning is issued when it is not a power of two.
    scramble : bool, optional
        Owen-scramble each dimension (default ``True``).  ``False`` keeps the per-pixel
        index shuffle only (digitally shifted Sobol' nets); see module docstring.

    dither : {"none", "blue_noise"}, optional
        Blue-noise dithered sampling (:mod:`samplers.bluenoise`): every pixel draws pixel
        0's points shifted by a blue-noise mask offset; needs ``width`` (and ``height``,
        injected by the renderers) and takes ``dither_size`` (mask side, power of two).

    References
    ----------
    .. [1] B. Burley, "Practical Hash-based Owen Scrambling", JCGT 9(4) (2020).
    .. [2] S. Joe, F. Y. Kuo, SIAM J. Sci. Comput. 30 (2008) 2635-2654.
    """

    max_dims = N_DIMS
    nested = True  # spp is only checked (warning); values do not depend on it
    randomized = True
    mse_rates = owen_net_rates("hash-based Owen scrambling of Sobol' points (Burley 2020)")
    stratification = "net01"  # dims 0-1 are a (0,2)-sequence; later pairs have t > 0
    param_names = ("scramble", "dither", "dither_size")

    @classmethod
    def facts_for(cls, params):
        if cls._scramble(params) or cls._dither_of(params) != "none":
            return super().facts_for(params)
        return SamplerFacts(
            nested=True,
            randomized=True,
            mse_rates=dict(
                rqmc_rates(
                    "digitally shifted Sobol' nets (per-pixel index shuffle, no Owen scrambling): "
                    "the N^-3 of scrambled nets needs the scramble (Owen 1997)"
                )
            ),
        )

    @staticmethod
    def _scramble(params) -> bool:
        s = params.get("scramble", True)
        if not isinstance(s, bool):
            raise SamplerError(
                f"sampler 'sobol': scramble must be true or false, got {s!r}", key="scramble", allowed="true, false"
            )
        return s

    def __init__(self, seed=0, spp=None, **params):
        self.scramble = self._scramble(params)
        if "scramble" in params and params["scramble"]:
            params = {k: v for k, v in params.items() if k != "scramble"}  # default: same identity as before
        super().__init__(seed=seed, spp=spp, **params)
        if not self.scramble and self.dither == "none":
            self.mse_rates = self.facts_for(self.params).mse_rates
        if spp is not None and spp & (spp - 1):
            warnings.warn(
                f"sobol: spp={spp} is not a power of two; the samples of a pixel are "
                "not a (t,m,s)-net and converge more slowly",
                stacklevel=3,
            )

    def _sample(self, xp, pixel, index, dim):
        seed = xp.opaque(self.seed)
        # one per-pixel hash seeds the index shuffle; a cheap remix per dimension seeds the
        # dimension's scramble (both are per-pixel constants, so quality needs are modest)
        if isinstance(dim, int):
            return self._sample_dims(xp, pixel, index, [dim])[0]
        shuf = hash2(seed ^ _SHUF_SALT, pixel)
        d = xp.asuint(dim)
        dc = xp.minimum(d, self.max_dims - 1)
        if self.scramble:
            x = scrambled_sobol_u32(xp, index, dc, shuf, mix32(shuf ^ ((d + 1) * _SCR_SALT)))
        else:
            x = reverse_bits32(lookup_reversed(xp, laine_karras(reverse_bits32(index), shuf), dc))
        pad = hash4(seed ^ _PAD_SALT, d, pixel, index)
        return xp.to_float(xp.where(d < self.max_dims, x, pad))

    def _sample_dims(self, xp, pixel, index, dims):
        if xp.name == "numpy":
            return self._sample_dims_compiled(pixel, index, dims)
        # the index shuffle is shared by all dimensions of a pixel sample: compute it once
        seed = xp.opaque(self.seed)
        shuf = hash2(seed ^ _SHUF_SALT, pixel)
        y = laine_karras(reverse_bits32(index), shuf)  # = reverse(i')
        out = []
        for dim in dims:
            if dim >= self.max_dims:
                out.append(xp.to_float(hash4(seed ^ _PAD_SALT, xp.asuint(dim), pixel, index)))
                continue
            xr = lookup_reversed(xp, y, dim)  # = reverse(sobol(i'))
            if self.scramble:
                xr = laine_karras(xr, mix32(shuf ^ ((dim + 1) * _SCR_SALT & 0xFFFFFFFF)))
            out.append(float_of_reversed(xp, xr))
        return out

    def _sample_dims_compiled(self, pixel, index, dims):
        """numpy lanes: the same values as the expression above, one compiled pass per dimension."""
        import numpy as np

        from ._compiled import dimension_values, shuffled_indices
        from .xp import NUMPY

        n = index.shape[0]
        h = hash_init(NUMPY.opaque(self.seed) ^ _SHUF_SALT)
        shuf = np.empty(n, np.uint32)
        y = np.empty(n, np.uint32)
        shuffled_indices(int(h[0]), pixel, index, shuf, y)
        out = []
        for dim in dims:
            if dim >= self.max_dims:
                seed = NUMPY.opaque(self.seed)
                out.append(NUMPY.to_float(hash4(seed ^ _PAD_SALT, NUMPY.asuint(dim), pixel, index)))
                continue
            v = np.empty(n, np.float32)
            T = byte_tables()[dim * 1024 : (dim + 1) * 1024]
            dimension_values(y, shuf, T, (dim + 1) * _SCR_SALT & 0xFFFFFFFF, self.scramble, v)
            out.append(v)
        return out
