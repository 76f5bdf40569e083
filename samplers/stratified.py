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

The per-pixel permutation is Kensler's hash-based permutation (cycle-walked; two hash
applications and a third key word for the final rotation: :func:`kensler_permute`), which
runs unchanged inside Dr.Jit kernels (a symbolic ``while_loop`` walks non-power-of-two
sizes).  Arithmetic is exact integer arithmetic, so numpy and Dr.Jit agree bit for bit.

References
----------
.. [1] R. L. Cook, "Stochastic sampling in computer graphics", ACM TOG 5(1) (1986) 51-72.
.. [2] D. P. Mitchell, "Consequences of stratified sampling in graphics", SIGGRAPH 1996.
.. [3] A. Kensler, "Correlated Multi-Jittered Sampling", Pixar Technical Memo 13-01, 2013.
"""

from __future__ import annotations

import math

import numpy as np

from ._hash import hash_combine, hash_init, mix32
from .base import Sampler, register
from .theory import STRATIFIED_RATES

_PERM_SALT = 0x2545F491
_JIT_SALT = 0x94D049BB


def _kensler_round_numpy(i, p, w: int):
    """:func:`_kensler_round` on numpy arrays in place (the same operations and bits,
    without a temporary array per operation)."""
    u32 = np.uint32
    i = i ^ p
    t = np.empty_like(i)
    for step in (
        "*E170893D",
        "^p16",
        "^w4",
        "^p8",
        "*0929EB3F",
        "^p23",
        "^w1",
        "*p27",
        "*6935FA69",
        "^w11",
        "*74DCB303",
        "^w2",
        "*9E501CC3",
        "^w2",
        "*C860A3DF",
    ):
        op, arg = step[0], step[1:]
        if op == "*" and arg == "p27":
            np.right_shift(p, u32(27), out=t)
            np.bitwise_or(t, u32(1), out=t)
            np.multiply(i, t, out=i)
        elif op == "*":
            np.multiply(i, u32(int(arg, 16)), out=i)
        elif arg[0] == "p":
            np.right_shift(p, u32(int(arg[1:])), out=t)
            np.bitwise_xor(i, t, out=i)
        elif w >> int(arg[1:]):  # (i & w) >> s is 0 where w < 2^s: nothing to xor
            np.bitwise_and(i, u32(w), out=t)
            np.right_shift(t, u32(int(arg[1:])), out=t)
            np.bitwise_xor(i, t, out=i)
    np.bitwise_and(i, u32(w), out=i)
    if w >> 5:
        np.right_shift(i, u32(5), out=t)
        np.bitwise_xor(i, t, out=i)
    return i


def _kensler_round(i, p, w: int):
    """One application of Kensler's hash ``h_p`` on ``[0, w]`` (``w + 1`` a power of two).

    A bijection of ``[0, 2^k)`` for every key ``p``: each step is an xor with a key word, an
    odd multiplication or an xor-shift of the masked value, each invertible modulo ``2^k``
    (Kensler 2013, Listing 3; the constants are his).
    """

    def xs(i, s):  # i ^ ((i & w) >> s); the term is 0 where w < 2^s (same bits, fewer ops)
        return i ^ ((i & w) >> s) if w >> s else i

    i = i ^ p
    i = i * 0xE170893D
    i = i ^ (p >> 16)
    i = xs(i, 4)
    i = i ^ (p >> 8)
    i = i * 0x0929EB3F
    i = i ^ (p >> 23)
    i = xs(i, 1)
    i = i * (1 | (p >> 27))
    i = i * 0x6935FA69
    i = xs(i, 11)
    i = i * 0x74DCB303
    i = xs(i, 2)
    i = i * 0x9E501CC3
    i = xs(i, 2)
    i = i * 0xC860A3DF
    i = i & w
    return i ^ (i >> 5) if w >> 5 else i


#: Below this size every permutation is tabulated and one is drawn exactly uniformly:
#: on 2 bits Kensler's xor-shifts vanish and his hash reaches only a few of the 24
#: permutations of 4 (the joint law of two strata is then far from uniform).
TABLE_MAX = 4
_TABLES: dict = {}


def _perm_table(n: int):
    """All ``n!`` permutations of ``[0, n)``, row-major (uint32), built once per ``n``."""
    if n not in _TABLES:
        import itertools

        _TABLES[n] = np.array(list(itertools.permutations(range(n))), dtype=np.uint32).reshape(-1)
    return _TABLES[n]


def kensler_permute(xp, i, n: int, p):
    """Keyed permutation of ``[0, n)`` after Kensler's hash-based permutation, array-generic.

    Kensler's hash ``h_p`` permutes ``[0, 2^k)`` (``2^k`` the next power of two >= ``n``);
    cycle-walking (apply it again while the value is ``>= n``) restricts it to ``[0, n)``,
    and a keyed rotation ``(i + r) mod n`` finishes it (Kensler's Listing 3; Mitsuba's and
    pbrt-v4's stratified samplers).  Two changes, both measured (``docs/METHODS.md``): the
    walked function is two applications of the hash with two words of the key, and the
    rotation ``r`` is a third word, not ``p`` itself.  With one application and ``r = p``
    (the listing) the stratum of an index is not uniform (chi-square p = 1e-102 over 10^6
    keys at n = 10) and the pairing of two dimension pairs' strata is far from uniform
    (chi-square / dof 10 at n = 16, 2.3 at n = 32); with two and a third word both are
    uniform to chi-square precision at 10^5-10^6 keys for n = 5..100.  ``n <= TABLE_MAX``
    draws one of the ``n!`` permutations from a table instead.  For a power-of-two ``n``
    there is no walking; otherwise numpy walks only the lanes still out of range and Dr.Jit
    runs a symbolic ``while_loop`` (fewer than two steps on average); the integer steps are
    the same, so both give the same bits.

    References
    ----------
    .. [1] A. Kensler, "Correlated Multi-Jittered Sampling", Pixar Technical Memo 13-01, 2013.
    """
    if n <= TABLE_MAX:
        table = _perm_table(n)
        row = xp.mulhi(p, len(table) // n)  # uniform in [0, n!) up to 2^-32
        return xp.gather(table, row * n + i)
    w = (1 << (n - 1).bit_length()) - 1
    p2 = p * 0x9E3779B1 + 0x7F4A7C15

    rnd = _kensler_round if xp.name == "drjit" else _kensler_round_numpy

    def h(j, p, p2):
        return rnd(rnd(j, p, w), p2, w)

    j = h(i, p, p2)
    if w + 1 != n:
        if xp.name == "drjit":
            j, _, _ = xp.dr.while_loop(
                (j, p, p2),
                lambda j, p, p2: j >= n,
                lambda j, p, p2: (h(j, p, p2), p, p2),
                labels=("j", "p", "p2"),
                label="stratified_permute",
            )
        else:
            p_lanes, p2_lanes = np.broadcast_to(p, j.shape), np.broadcast_to(p2, j.shape)
            out = np.flatnonzero(j >= n)
            while out.size:
                k = h(j[out], p_lanes[out], p2_lanes[out])
                j[out] = k
                out = out[k >= n]
    r = (p * 0x2C1B3C6D) ^ (p >> 16)  # rotation by a third key word in [0, n)
    if w + 1 == n:
        # mulhi(r, 2^k) = r >> (32 - k) and (j + r') mod 2^k = (j + r') & w: the same integers
        return (j + (r >> (32 - n.bit_length() + 1))) & w
    t = j + xp.mulhi(r, n)
    return xp.minimum(t, t - n)  # t mod n (t - n wraps where t < n)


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
    .. [3] A. Kensler, Pixar Technical Memo 13-01, 2013.
    """

    needs_spp = True
    nested = False  # the strata (and their permutation) are those of spp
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
        # (log2 nx, log2 ny) when the grid is nx x ny with both powers of two >= 2 (spp 4,
        # 8, 16, 64, 256, 1024, ...): cells and their bounds are shifts
        pow2 = lambda v: v >= 2 and v & (v - 1) == 0
        self._shift = (
            (self.nx.bit_length() - 1, self.ny.bit_length() - 1)
            if self.rem == 0 and pow2(self.nx) and pow2(self.ny)
            else None
        )
        self._compiled = None  # the compiled path's constants, built on first use

    @staticmethod
    def _bounds(cells):
        lo = [-((-a << 32) // m) for a, _, m in cells]  # ceil(a 2^32 / m)
        hi = [-((-b << 32) // m) for _, b, m in cells]
        w = [min(h - l_, 2**32 - 1) for l_, h in zip(lo, hi)]  # width; 2^32 clamps by 1
        return np.array(lo, dtype=np.uint32), np.array(w, dtype=np.uint32)

    def grid(self):
        """Row cell counts, bottom to top (documentation and tests)."""
        return [self.nx] * (self.ny - self.rem) + [self.nx + 1] * self.rem

    def _cells(self, xp, pixel, index, pair):
        """Per (pixel, index, dimension pair): ``(hash of key and index, column cell, row)``.

        ``pair`` is ``dim >> 1`` (int or per-lane array).  Both coordinates of a pair share
        it: :meth:`_sample_dims` computes it once per pair (Dr.Jit's value numbering merges
        the two traced copies of :meth:`_sample` itself).
        """
        n = self.spp
        seed = xp.opaque(self.seed)
        if n & (n - 1) == 0:  # a power of two: the same quotient and remainder by shifts
            block, i = index >> (n.bit_length() - 1), index & (n - 1)
        else:
            block = xp.div(index, n)
            i = index - block * n
        # the pair folds into the per-lane-free part of the hash when it is an int
        key = hash_combine(hash_combine(hash_init(seed ^ _PERM_SALT), pair), pixel + block * 0x9E3779B9)
        s = kensler_permute(xp, i, n, key)
        if self._shift is not None:
            cx, r = s & (self.nx - 1), s >> self._shift[0]
        elif self.rem == 0:
            # nx x ny grid (square spp and e.g. 12 = 3 x 4): every row holds nx cells
            q = xp.div(s, self.nx)
            cx, r = s - q * self.nx, q
        else:
            short = s < self.n_short
            longrow = xp.from_bool(short) ^ 1
            s2 = s - longrow * self.n_short
            # quotient by the per-lane k in {nx, nx+1}: two constant divisions and a select
            # (constant divisors are fast on both backends; the quotient is the same integer)
            q = xp.where(short, xp.div(s2, self.nx), xp.div(s2, self.nx + 1))
            c = s2 - q * (self.nx + longrow)  # column inside the row
            cx, r = c + longrow * self.nx, q + longrow * (self.ny - self.rem)
        return hash_combine(key, index), cx, r

    def _coord(self, xp, hk, cell, axis):
        """Fixed-point coordinate ``axis`` (0: x, 1: y) jittered inside its cell."""
        # jitter: the hash of (pixel-pair key, index) for x, one more mix of it for y;
        # uniform in the cell
        jit = hk if axis == 0 else mix32(hk ^ _JIT_SALT)
        if self._shift is not None:
            # power-of-two cells: ceil(c 2^32 / 2^k) = c << (32 - k) and the width 2^(32 - k)
            # scales by a shift, the same integers as the tables give
            k = self._shift[axis]
            return (cell << (32 - k)) | (jit >> k)
        lo, width = (self._x0, self._xw) if axis == 0 else (self._y0, self._yw)
        return xp.gather(lo, cell) + xp.mulhi(jit, xp.gather(width, cell))

    def _sample(self, xp, pixel, index, dim):
        if isinstance(dim, int) and xp.name == "numpy":
            return self._sample_dims_compiled(pixel, index, [dim])[0]
        if isinstance(dim, int):
            hk, cx, r = self._cells(xp, pixel, index, dim >> 1)
            return xp.to_float(self._coord(xp, hk, cx, 0) if dim % 2 == 0 else self._coord(xp, hk, r, 1))
        d = xp.asuint(dim)
        hk, cx, r = self._cells(xp, pixel, index, d >> 1)
        # the per-lane coordinate: a select of the two axes' values
        return xp.to_float(xp.where((d & 1) == 0, self._coord(xp, hk, cx, 0), self._coord(xp, hk, r, 1)))

    def _sample_dims(self, xp, pixel, index, dims):
        if xp.name == "numpy":
            return self._sample_dims_compiled(pixel, index, dims)
        cells = {}
        out = []
        for dim in dims:
            pair = dim >> 1
            if pair not in cells:
                cells[pair] = self._cells(xp, pixel, index, pair)
            hk, cx, r = cells[pair]
            out.append(xp.to_float(self._coord(xp, hk, cx, 0) if dim % 2 == 0 else self._coord(xp, hk, r, 1)))
        return out

    def _sample_dims_compiled(self, pixel, index, dims):
        """numpy lanes: the same values as the expression above, one compiled pass per pair."""
        out = np.empty((index.shape[0], len(dims)), np.float32)
        self._fill_dims(pixel, index, dims, out)
        return [out[:, j] for j in range(len(dims))]

    def _fill_dims(self, pixel, index, dims, out):
        from ._compiled import pair_values
        from .xp import NUMPY

        if self._compiled is None:
            n = self.spp
            table = _perm_table(n) if n <= TABLE_MAX else np.zeros(0, np.uint32)
            kx, ky = self._shift if self._shift is not None else (-1, -1)
            shape = np.array([self.nx, self.ny, self.rem, self.n_short, kx, ky], np.int64)
            h0 = int(hash_init(NUMPY.opaque(self.seed) ^ _PERM_SALT)[0])
            self._compiled = (h0, table, shape)
        h0, table, shape = self._compiled
        pairs: dict[int, list] = {}
        again = []  # a dimension listed twice: a copy of its first column
        for j, dim in enumerate(dims):
            cols = pairs.setdefault(dim >> 1, [-1, -1])
            if cols[dim & 1] >= 0:
                again.append((j, cols[dim & 1]))
            else:
                cols[dim & 1] = j
        for pair, cols in pairs.items():
            pair_values(
                h0,
                pair,
                pixel,
                index,
                self.spp,
                table,
                shape,
                self._x0,
                self._xw,
                self._y0,
                self._yw,
                np.array(cols, np.int64),
                out,
            )
        for j, k in again:
            out[:, j] = out[:, k]
