"""Independent uniform samples and the fixed random sequence."""

from __future__ import annotations

from ._hash import hash3, hash4, hash_combine, hash_init
from .base import Sampler, register
from .theory import FIXED_RATES, RANDOM_RATES
from .xp import NUMPY


@register("random")
class RandomSampler(Sampler):
    """Independent uniform values from a counter-based hash of (seed, pixel, index, dim).

    Every dimension is unbounded (``max_dims = None``).  Values are the top 24 bits
    of the hash, so they are exact float32 numbers in [0, 1).

    References
    ----------
    .. [1] M. Jarzynski, M. Olano, "Hash Functions for GPU Rendering", JCGT 9(3), 2020.
    """

    nested = True  # no dependence on spp
    randomized = True
    mse_rates = RANDOM_RATES

    def _sample(self, xp, pixel, index, dim):
        if isinstance(dim, int) and xp.name == "numpy":
            return _hashed(hash_init(xp.opaque(self.seed)), pixel, index, [dim])[0]
        seed = xp.opaque(self.seed)
        d = xp.asuint(dim)
        return xp.to_float(hash4(seed, pixel, index, d))

    def _fill_dims(self, pixel, index, dims, out):
        _hashed(hash_init(NUMPY.opaque(self.seed)), pixel, index, dims, out)

    def _sample_dims(self, xp, pixel, index, dims):
        if xp.name == "numpy":
            return _hashed(hash_init(xp.opaque(self.seed)), pixel, index, dims)
        # hash4(seed, pixel, index, d) folds d in last: the (seed, pixel, index) state is
        # shared by every dimension (same bits as _sample per dim, ~40 % fewer passes)
        h = hash_combine(hash_combine(hash_init(xp.opaque(self.seed)), pixel), index)
        return [xp.to_float(hash_combine(h, xp.asuint(d))) for d in dims]


@register("fixed")
class FixedSampler(Sampler):
    """One random sequence of sample vectors, reused unchanged in every pixel.

    Sample ``index`` in dimension ``dim`` has the same value in every pixel: the
    lecture's "fixed random sequence".  Each pixel integrates with the same point
    set, so pixel errors are correlated across the image (structured error) instead
    of being independent noise.  Unbounded in dimension.
    """

    nested = True
    randomized = True  # the sequence changes with the seed
    mse_rates = FIXED_RATES
    #: every pixel draws the same sequence: a seed's image error is one replicate of a
    #: single pixel's, so few seeds cannot give a slope interval (harness.stats.convergence)
    shares_sequence = True

    def _sample(self, xp, pixel, index, dim):
        if isinstance(dim, int) and xp.name == "numpy":
            return _hashed(hash_init(xp.opaque(self.seed) ^ 0x5F3759DF), None, index, [dim])[0]
        seed = xp.opaque(self.seed)
        d = xp.asuint(dim)
        return xp.to_float(hash3(seed ^ 0x5F3759DF, index, d))

    def _fill_dims(self, pixel, index, dims, out):
        _hashed(hash_init(NUMPY.opaque(self.seed) ^ 0x5F3759DF), None, index, dims, out)

    def _sample_dims(self, xp, pixel, index, dims):
        if xp.name == "numpy":
            return _hashed(hash_init(xp.opaque(self.seed) ^ 0x5F3759DF), None, index, dims)
        h = hash_combine(hash_init(xp.opaque(self.seed) ^ 0x5F3759DF), index)
        return [xp.to_float(hash_combine(h, xp.asuint(d))) for d in dims]


def _hashed(h0, pixel, index, dims, out=None):
    """numpy lanes: ``to_float(hash_combine(h, d))`` for each of ``dims`` in one compiled
    pass (``samplers._compiled.hashed_values``), bit-identical to the array
    expression; ``pixel`` None: ``fixed``'s hash of the index alone; ``out`` (lanes,
    len(dims)) float32: written in place."""
    import numpy as np

    from ._compiled import hashed_values

    if out is None:
        out = np.empty((index.shape[0], len(dims)), np.float32)
    px = np.zeros(0, np.uint32) if pixel is None else pixel
    hashed_values(int(h0[0]), px, index, np.asarray(dims, np.uint32), out)
    return [out[:, j] for j in range(len(dims))]
