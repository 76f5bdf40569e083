"""Randomly shifted rank-1 lattice rules.

``x_{i,d} = frac(i * z_d / n + Delta_d)`` with ``n = spp`` points per pixel, generating
vector ``z`` found by a component-by-component (CBC) search, and a Cranley–Patterson shift
``Delta`` drawn per (seed, pixel, dim).  Arithmetic is exact: ``(i z_d mod n) * 2^32 // n``
in uint64, plus the uint32 shift (wrapping = mod 1).

Generating vector
-----------------
CBC (Sloan & Reztsov 2002) minimizing the weighted ``P_2`` criterion (the worst-case error
for the Korobov space with smoothness 2), product weights ``gamma_d = 0.8^d``:
``e(z) = sum_k prod_d (1 + gamma_d * 2 pi^2 B_2({k z_d / n}))``, ``B_2(x) = x^2 - x + 1/6``.
``z_0 = 1``; each later component is the best of the candidates ``c < n`` with
``gcd(c, n) = 1``.  To bound construction cost (O(candidates x n) per dimension, cached per
``n``), at most ``min(256, 4e6 / n)`` candidates (>= 8), drawn with a fixed seed, are tried:
for large ``spp`` the vector is good but not the CBC optimum.

Dimensions ``>= 32`` return independent uniform values.  Index ``>= spp``: block
``index // spp`` of the lattice gets its own random shift (a fresh randomized replicate).
``spp`` is required and limited to ``2^24``.

References
----------
.. [1] I. H. Sloan, S. Joe, "Lattice Methods for Multiple Integration", Oxford (1994).
.. [2] I. H. Sloan, A. V. Reztsov, "Component-by-component construction of good lattice
   rules", Math. Comp. 71 (2002) 263-273.
.. [3] R. Cranley, T. N. L. Patterson, SIAM J. Numer. Anal. 13(6) (1976) 904-914.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ._hash import hash4
from .base import Sampler, SamplerError, register
from .theory import rqmc_rates

LATTICE_DIMS = 32
_SHIFT_SALT = 0x3C6EF35F
_PAD_SALT = 0x7F4A7C15


@functools.lru_cache(maxsize=32)
def generating_vector(n: int, dims: int = LATTICE_DIMS) -> np.ndarray:
    """CBC generating vector for ``n`` points (see module docstring), uint32 (dims,)."""
    z = np.ones(dims, dtype=np.int64)
    if n <= 2:
        return z.astype(np.uint32)
    cands = np.array([c for c in range(1, n) if math.gcd(c, n) == 1], dtype=np.int64)
    limit = max(8, min(256, int(4e6 // n)))
    if cands.size > limit:
        rng = np.random.default_rng(20020101)
        cands = np.sort(rng.choice(cands, size=limit, replace=False))
    k = np.arange(n, dtype=np.int64)

    def omega(m):  # 2 pi^2 B_2({m / n})
        x = m / n
        return 2 * np.pi**2 * (x * x - x + 1.0 / 6.0)

    prod = 1.0 + 0.8**0 * omega(k % n)  # z_0 = 1
    for d in range(1, dims):
        g = 0.8**d
        best, best_e = 1, np.inf
        for c0 in range(0, cands.size, 16):
            c = cands[c0 : c0 + 16]
            e = ((1.0 + g * omega((k[None, :] * c[:, None]) % n)) * prod[None, :]).sum(axis=1)
            j = int(np.argmin(e))
            if e[j] < best_e:
                best, best_e = int(c[j]), float(e[j])
        z[d] = best
        prod = prod * (1.0 + g * omega((k * best) % n))
    return z.astype(np.uint32)


@register("lattice")
class LatticeSampler(Sampler):
    """Rank-1 lattice with a per-pixel random shift (module docstring).

    Parameters
    ----------
    seed : int
    spp : int
        Required: the lattice size ``n``.

    References
    ----------
    .. [1] I. H. Sloan, A. V. Reztsov, Math. Comp. 71 (2002) 263-273.
    .. [2] R. Cranley, T. N. L. Patterson, SIAM J. Numer. Anal. 13(6) (1976).
    """

    needs_spp = True
    max_dims = LATTICE_DIMS
    nested = False  # the lattice size n is spp
    randomized = True
    mse_rates = rqmc_rates(
        "randomly shifted rank-1 lattice, non-periodic integrands (Sloan & Joe 1994; L'Ecuyer & Lemieux 2000)"
    )

    def __init__(self, seed=0, spp=None, **params):
        super().__init__(seed=seed, spp=spp, **params)
        if self.spp > 2**24:
            raise SamplerError(f"sampler 'lattice': spp={self.spp} is too large", key="spp", allowed="1 .. 2^24")
        self.z = generating_vector(self.spp)

    def _sample(self, xp, pixel, index, dim):
        n = self.spp
        seed = xp.opaque(self.seed)
        block = xp.div(index, n)
        i = index - block * n
        d = xp.asuint(dim)
        shift = hash4(seed ^ _SHIFT_SALT, d, pixel, block)
        if isinstance(dim, int):
            if dim >= self.max_dims:
                return xp.to_float(hash4(seed ^ _PAD_SALT, d, pixel, index))
            z = int(self.z[dim])
            m = xp.mod(xp.to_u64(i) * z, n)
        else:
            z = xp.gather(self.z, xp.minimum(d, self.max_dims - 1))
            m = xp.mod(xp.to_u64(i) * xp.to_u64(z), n)
        u = xp.to_u32(xp.div(m << 32, n)) + shift
        if isinstance(dim, int):
            return xp.to_float(u)
        return xp.to_float(xp.where(d < self.max_dims, u, hash4(seed ^ _PAD_SALT, d, pixel, index)))
