"""A Cranley-Patterson-rotated rank-1 lattice: the worked example of docs/SAMPLERS.md."""

import math

import numpy as np

import samplers


class CPLattice(samplers.Sampler):
    """x_{i,d} = frac(i z_d / n + shift_{pixel,d}), Korobov vector z_d = a^d mod n, n = spp.

    References: N. M. Korobov (1959); R. Cranley, T. N. L. Patterson, SIAM J. Numer. Anal.
    13(6) (1976); P. L'Ecuyer, C. Lemieux, Management Sci. 46(9) (2000).
    """

    needs_spp = True  # the lattice has exactly spp points
    max_dims = 64  # dims past it: independent uniform padding
    param_names = ("a",)  # the Korobov generator (default ~ n / golden ratio)
    nested = False  # a lattice of n points is not a prefix of one of N
    randomized = True  # one random rotation per (seed, pixel, dim)
    mse_rates = {"smooth": samplers.Rate(-2.0, -2.0, "shifted lattice rule, O(N^-2 log^2d N), L'Ecuyer & Lemieux 2000")}

    def __init__(self, seed=0, spp=None, a=None, **params):
        super().__init__(seed=seed, spp=spp, **params)
        n = self.spp
        a = samplers.check_int(a, "cp-lattice: a", 1, key="a") if a is not None else max(1, round(n / 1.618034))
        while math.gcd(a, n) != 1:  # z_d coprime to n: every 1-D projection has all n strata
            a += 1
        self.params = {"a": a}
        self.z = np.array([pow(a, d, n) for d in range(self.max_dims)], dtype=np.uint32)

    def _sample(self, xp, pixel, index, dim):
        n, d = self.spp, xp.asuint(dim)
        seed = xp.opaque(self.seed)
        z = xp.gather(self.z, xp.minimum(d, self.max_dims - 1))
        m = xp.mod(xp.to_u64(xp.mod(index, n)) * xp.to_u64(z), n)  # i z_d mod n, exact
        u = xp.to_u32(xp.div(m << 32, n))  # floor(2^32 m / n)
        u = u + samplers.hash4(seed, pixel, d, xp.div(index, n))  # rotation, mod 1 by wrap
        pad = samplers.hash4(seed ^ 0x9E3779B9, pixel, d, index)
        return xp.to_float(xp.where(d < self.max_dims, u, pad))
