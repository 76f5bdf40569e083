"""Progressive multi-jittered (0,2) sequences with blue-noise point selection (pmj02bn).

Generation (Christensen, Kensler & Kilpatrick 2018, sec. 4-6), done here, in numpy, from
a fixed seed per set: start from one uniform point; double the sequence alternately by

* the *even* step (``N = 4^k -> 2N``): sample ``N + s`` goes into the sub-quadrant of the
  ``2^k x 2^k`` grid cell of sample ``s`` diagonally opposite to ``s``'s;
* the *odd* step (``N = 2 4^k -> 2N``): the two empty sub-quadrants of the cell of sample
  ``s < N/2`` receive samples ``N + s`` and ``N + N/2 + s``;

and inside the sub-quadrant only positions whose elementary intervals of every shape
``2^-a x 2^-b`` (``a + b = log2 2N``) are still empty are valid, so every prefix of
``2^m`` samples is a (0, m, 2)-net.  The blue-noise variant picks, among candidates
drawn uniformly in the valid strata (``candidates`` per new sample, and both sub-quadrant
assignments in the odd step), the one farthest from all earlier samples (toroidal
distance): Mitchell's best-candidate rule restricted to the valid strata.  Measured: at
every new sample exactly one fine cell (``2^-M x 2^-M``) of the sub-quadrant is valid, so
the choice is the position inside it and, in the odd step, the sub-quadrant; these set
the strata of later samples.

Tables: :data:`N_SETS` sets of :data:`SET_SIZE` points each (``floor(v 2^32)`` uint32),
generated on first use and cached in ``$SAMPLERBENCH_CACHE/samplers/`` (default
``./cache``, the configs' default ``cache:`` folder) as ``pmj02bn-v1-*.npy`` with a sha256
of its inputs in the name; the generator is deterministic (numpy PCG64 streams seeded by
set number; the greedy loop compiled by numba, whose compiled code is cached too).
Cost: one pass over the samples, each testing the fine cells of its sub-quadrant against
the ``log2 N + 1`` interval shapes and ``candidates`` nearest-sample searches in a bucket
grid, so ``O(N (sqrt N log N + candidates))`` per set; the file is 0.5 MB.

Per (seed, pixel) the pixel's dimension pairs ``0 .. N_SETS-1`` read distinct sets (so
two pairs of one pixel never repeat one set's points), and each pair one of the 32 maps of
the unit torus that keep both the dyadic elementary intervals and toroidal distances (swap
x/y; per axis identity, ``x + 1/2``, ``1 - x`` or ``1/2 - x`` mod 1, i.e. xor with 0, 2^31,
2^32-1, 2^31-1), so a pixel's samples keep the nets and the blue noise; the bits below the
table's finest stratum (2^-12) are xor-ed with a per-sample hash, so each sample is
uniform inside its finest stratum.  The randomization is a finite family (512 point sets
per pair), not an Owen scrambling: the estimator's mean over seeds is the average over
512 x spp table points, a bias far below the error of one spp-sample estimate (documented
rather than zero).  Indices past the table draw other sets per block of ``SET_SIZE``
samples.  Each pair also permutes the sample order inside every octave
``[2^k, 2^(k+1))`` of the index (:func:`_octave_permute`): power-of-two prefixes keep
their point sets, and pairs stop sharing the construction's order (whose low bits
correlate between any two sets: the first bit of x follows the index's parity in every
(0,2)-sequence in base 2).  Pairs ``>= N_SETS`` (dims 32 and up) are pmj02's stochastic (0,2)-sequences
(Owen-scrambled Sobol' dims 0-1 at a nested-scrambled index): the same progressive nets
without blue-noise optimisation, as pbrt-v4's sampler switches to permuted indices past
its five tables.

References
----------
.. [1] P. Christensen, A. Kensler, C. Kilpatrick, "Progressive Multi-Jittered Sample
   Sequences", Computer Graphics Forum 37(4) (EGSR 2018) 21-33.
.. [2] D. P. Mitchell, "Spectrally optimal sampling for distribution ray tracing",
   SIGGRAPH 1991 (best-candidate sampling).
.. [3] M. Pharr, W. Jakob, G. Humphreys, PBR 4th ed., sec. 8.5 (PMJ02BNSampler).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np

from ._hash import hash3, mix32, reverse_bits32
from .base import Rate, Sampler, register
from .bluenoise import DitherMixin
from .sobol_core import float_of_reversed, laine_karras, lookup_reversed

#: log4 of the points per set, the points per set and the number of sets
SET_LOG4 = 6
SET_SIZE = 4**SET_LOG4
N_SETS = 16
#: best-candidate candidates per new sample (both sub-quadrants together in the odd step)
CANDIDATES = 32
_GEN_VERSION = 1
_GEN_SEED = 0x504D4A42  # "PMJB"
_SEL_SALT = 0x3C6EF372
_LOW_SALT = 0xA54FF53A
_BEYOND_SALT = 0x1B873593
_SCR_SALT = 0x5851F42D
_LOW_MASK = (1 << (32 - 2 * SET_LOG4)) - 1  # bits below the 2^-12 strata


def generate_set(
    log4: int, rng: np.random.Generator, candidates: int = CANDIDATES, blue_noise: bool = True
) -> np.ndarray:
    """One pmj02(bn) sequence of ``4^log4`` points, float64 ``(N, 2)`` in [0, 1).

    ``blue_noise=False`` picks a uniform random valid position (plain pmj02).  The random
    numbers are drawn here (numpy), the loop runs compiled (numba: it is a sequential
    greedy construction, one sample after the other, that no array library expresses).
    Raises RuntimeError if a sample has no valid position (never seen in generation).
    """
    total = 4**log4
    k = max(1, int(candidates)) if blue_noise else 1
    jitter = rng.random((total, k, 2))
    first = rng.random(2)
    pick = rng.random(total)
    from ._pmj02bn_kernel import run as kernel

    pts = np.zeros((total, 2))
    pts[0] = first
    status = kernel(pts, jitter, pick, log4, k, bool(blue_noise))
    if status >= 0:
        raise RuntimeError(f"pmj02bn generation: no valid position for sample {status}")
    return pts


def _cache_dir() -> Path:
    return Path(os.environ.get("SAMPLERBENCH_CACHE") or "cache") / "samplers"


def table_key(n_sets: int = N_SETS, log4: int = SET_LOG4, candidates: int = CANDIDATES) -> str:
    """Name of the cached table: the generator's inputs (version, sizes, numpy version)."""
    text = (
        f"pmj02bn v{_GEN_VERSION} sets={n_sets} log4={log4} cand={candidates} seed={_GEN_SEED} numpy={np.__version__}"
    )
    return f"pmj02bn-v{_GEN_VERSION}-{hashlib.sha256(text.encode()).hexdigest()[:16]}"


_TABLES: dict = {}


def tables(n_sets: int = N_SETS, log4: int = SET_LOG4, candidates: int = CANDIDATES) -> np.ndarray:
    """The ``(n_sets * 4^log4 * 2,)`` uint32 table: set ``s``, point ``i``, axis ``c`` at
    ``(s * 4^log4 + i) * 2 + c``; generated once, cached in memory and on disk."""
    key = table_key(n_sets, log4, candidates)
    hit = _TABLES.get(key)
    if hit is not None:
        return hit
    path = _cache_dir() / f"{key}.npy"
    size = n_sets * 4**log4 * 2
    arr = None
    if path.is_file():
        try:
            arr = np.load(path, allow_pickle=False)
            if arr.dtype != np.uint32 or arr.shape != (size,):
                arr = None
        except (OSError, ValueError):
            arr = None
    if arr is None:
        sets = [generate_set(log4, np.random.default_rng([_GEN_SEED, s]), candidates) for s in range(n_sets)]
        arr = np.floor(np.concatenate(sets).reshape(-1) * 2.0**32).astype(np.uint32)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
            with os.fdopen(fd, "wb") as f:
                np.save(f, arr)
            os.replace(tmp, path)
        except OSError:
            pass  # a read-only cache: keep the table in memory only
    _TABLES[key] = arr
    return arr


_RATES = {
    "smooth": Rate(
        -3.0,
        -2.0,
        "(0,2)-sequence point sets per dimension pair: Christensen et al. 2018 measured "
        "MSE ~N^-3 for pmj02(bn) on smooth 2D integrands; the randomization here is a finite family "
        "of net-preserving maps, not an Owen scrambling, so only the Koksma-Hlawka N^-2 log^2 N is "
        "guaranteed (Niederreiter 1992)",
        dims=2,
    ),
    "discontinuous": Rate(
        -1.5,
        -1.0,
        "pmj02(bn) on a disk: MSE ~N^-1.5 measured by Christensen et al. 2018; "
        "jittered-like sets reach N^-1.5 on a smooth edge (Mitchell 1996)",
        dims=2,
    ),
    "rendering": Rate(
        -3.0,
        -1.0,
        "(0,2)-sequences per dimension pair: N^-3 (smooth) to the MC rate N^-1 as the "
        "path dims add up (Christensen et al. 2018)",
    ),
}


_ROUND_SALT = (0x85EBCA77, 0xC2B2AE3D, 0x27D4EB2F)
_ODD = (0x9E3779B1, 0x2C1B3C6D, 0x297A2D39)


def _octave_permute(xp, r, key):
    """A keyed permutation of ``[0, SET_SIZE)`` that maps every octave ``[2^k, 2^(k+1))``
    onto itself, so every power-of-two prefix keeps its set of table points (its net and
    its spectrum) while pairs stop sharing the sequence order (the order's low bits follow
    the construction, e.g. the first bit of x flips with the index's parity in every set).

    Per lane: ``k = floor(log2 r)``, and the ``k`` bits below the leading one go through
    three rounds of xor with a key, multiplication by an odd constant and a right
    xor-shift, all invertible modulo ``2^k`` (shift amounts per lane).
    """
    one = xp.full_like(r, 1)
    k = xp.full_like(r, 0)
    for t in range(1, 2 * SET_LOG4):
        k = k + xp.from_bool(r >= (1 << t))
    w = (one << k) - 1
    low = r & w
    base = r - low
    s1 = xp.maximum((k + 1) >> 1, one)
    s2 = xp.maximum(xp.div(k, 3), one)
    for j in range(3):
        kr = mix32(key ^ _ROUND_SALT[j])
        low = ((low ^ kr) * _ODD[j]) & w
        low = low ^ (low >> (s2 if j == 1 else s1))
    return base + low


@register("pmj02bn")
class PMJ02BNSampler(DitherMixin, Sampler):
    """Progressive multi-jittered (0,2) sequences with blue-noise selection (module docstring).

    Parameters
    ----------
    seed : int
    spp : int, optional
        Only checked: a warning is issued when it is not a power of two.
    """

    nested = True  # prefixes of one table sequence: values do not depend on spp
    randomized = True
    mse_rates = _RATES
    stratification = "net"
    param_names = ("dither", "dither_size")

    def __init__(self, seed=0, spp=None, **params):
        super().__init__(seed=seed, spp=spp, **params)
        if spp is not None and spp & (spp - 1):
            import warnings

            warnings.warn(
                f"pmj02bn: spp={spp} is not a power of two; the samples of a pixel are not a (0,m,2)-net", stacklevel=3
            )
        self.table = tables()

    def _sample(self, xp, pixel, index, dim):
        seed = xp.opaque(self.seed)
        d = xp.asuint(dim)
        pair = d >> 1
        if isinstance(dim, int):
            if dim >> 1 >= N_SETS:
                return self._beyond(xp, seed, pixel, index, d, dim & 1)
            return self._table(xp, seed, pixel, index, d, pair)
        return xp.where(
            pair < N_SETS, self._table(xp, seed, pixel, index, d, pair), self._beyond(xp, seed, pixel, index, d, d & 1)
        )

    def _table(self, xp, seed, pixel, index, d, pair):
        block = index >> (2 * SET_LOG4)
        # the pixel's pairs 0 .. N_SETS-1 read distinct sets (independently generated, so
        # uncorrelated); the map of the torus is drawn per pair
        hp = mix32(hash3(seed ^ _SEL_SALT, pixel, block))
        s = (xp.mulhi(hp, N_SETS) + pair) & (N_SETS - 1)
        h = mix32(hp ^ (pair * 0x9E3779B9 + 0x7F4A7C15))
        swap = h & 1
        c = (d & 1) ^ swap  # axis read from the table
        bits = (h >> (1 + 2 * (d & 1))) & 3  # this axis' map: 2 bits
        mask = ((bits >> 1) << 31) ^ ((bits & 1) * 0x7FFFFFFF)
        i = _octave_permute(xp, index & (SET_SIZE - 1), h)
        u = xp.gather(self.table, (s * SET_SIZE + i) * 2 + c)
        low = mix32(h ^ (index * 0x85EBCA77) ^ ((d & 1) + 1) * _LOW_SALT) & _LOW_MASK
        return xp.to_float(u ^ mask ^ low)

    def _beyond(self, xp, seed, pixel, index, d, axis):
        # pairs past the tables: pmj02's stochastic (0,2)-sequence (Owen-scrambled Sobol'
        # dims 0-1 at a nested-scrambled index), the same progressive nets without the
        # blue-noise optimisation
        key = hash3(seed ^ _BEYOND_SALT, d >> 1, pixel)
        y = laine_karras(reverse_bits32(index), key)
        xr = lookup_reversed(xp, y, axis)
        return float_of_reversed(xp, laine_karras(xr, mix32(key ^ ((d & 1) + 1) * _SCR_SALT)))
