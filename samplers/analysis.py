"""Uniformity measures of point sets: discrepancies, periodogram, elementary intervals.

Points are ``(N, d)`` arrays in ``[0, 1)`` (a 1-D array is read as ``d = 1``).  These back
the lecture's "discrepancy as a measure of uniformity" view in the report and the
``samplerbench points`` command.

References
----------
.. [1] T. T. Warnock, "Computational investigations of low-discrepancy point sets", in
   Applications of Number Theory to Numerical Analysis, Academic Press (1972) 319-343.
.. [2] H. Niederreiter, "Random Number Generation and Quasi-Monte Carlo Methods", SIAM
   (1992), ch. 2-4 (star discrepancy, (t,m,s)-nets, elementary intervals).
.. [3] D. P. Dobkin, D. Eppstein, D. P. Mitchell, "Computing the discrepancy with
   applications to supersampling patterns", ACM TOG 15(4) (1996) 354-376.
.. [4] R. A. Ulichney, "Digital Halftoning", MIT Press (1987): radially averaged power
   spectrum of point distributions.
"""

from __future__ import annotations

import numpy as np

__all__ = ["l2_star_discrepancy", "star_discrepancy", "periodogram", "periodogram_2d", "elementary_intervals"]


def _points(points, max_dim=None) -> np.ndarray:
    x = np.asarray(points, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] == 0:
        raise ValueError(f"points must be a non-empty (N, d) array, got shape {np.shape(points)}")
    if not np.all((x >= 0) & (x < 1)):
        raise ValueError("points must lie in [0, 1)")
    if max_dim is not None and x.shape[1] > max_dim:
        raise ValueError(f"expected at most {max_dim} dimensions, got {x.shape[1]}")
    return x


def l2_star_discrepancy(points) -> float:
    """L2-star discrepancy by Warnock's formula (any dimension, O(N^2 d)).

    ``T^2 = 3^-d - 2^(1-d)/N sum_i prod_k (1 - x_ik^2)
    + 1/N^2 sum_ij prod_k (1 - max(x_ik, x_jk))``; returns ``T``.  Computed by
    :func:`scipy.stats.qmc.discrepancy` (``method="L2-star"``), which implements this
    formula.

    Examples
    --------
    One point at the centre of the square: Warnock's formula gives
    1/9 - 2 (3/4)^2 / 4 + 1/4 = 23/288:

    >>> from samplers.analysis import l2_star_discrepancy
    >>> round(l2_star_discrepancy([[0.5, 0.5]]) ** 2 * 288, 9)
    23.0

    References
    ----------
    .. [1] T. T. Warnock (1972), see module references.
    """
    from scipy.stats import qmc

    x = _points(points)
    return float(qmc.discrepancy(x, method="L2-star"))


def _sweep_kernel():
    """The 2-D sweep, compiled on first use (numba: it is a sequential loop over ranks)."""
    import numba

    @numba.njit(cache=True)
    def sweep(rx, ry, gx, gy, inv_n):  # pragma: no cover - compiled
        # points sorted by x-rank; h[j] = processed points with y-rank j, summed on the
        # fly.  With the points of x-rank < i processed, one pass over j checks the closed
        # boxes [0, gx[i-1]] x [0, gy[j]] (count c_j = h[0] + ... + h[j]) and the open
        # boxes [0, gx[i]) x [0, gy[j]) (count c_(j-1)).
        h = np.zeros(gy.size, dtype=np.int64)
        best = 0.0
        p = 0
        npts = rx.size
        for i in range(gx.size + 1):
            a_closed = gx[i - 1] if i > 0 else 0.0
            a_open = gx[i] if i < gx.size else 0.0
            prev = 0
            c = 0
            for j in range(gy.size):
                b = gy[j]
                c += h[j]
                d = c * inv_n - a_closed * b
                if d > best:
                    best = d
                d = a_open * b - prev * inv_n
                if d > best:
                    best = d
                prev = c
            while p < npts and rx[p] == i:
                h[ry[p]] += 1
                p += 1
        return best

    return sweep


_SWEEP: list = []


def star_discrepancy(points, max_n: int = 4096) -> float:
    """Exact star discrepancy ``D*_N`` in 1 or 2 dimensions.

    ``D* = sup_box |#(points in [0,a) x [0,b)) / N - ab|``.  The supremum is attained on
    the grid of point coordinates (and 1): the excess ``count/N - ab`` with closed boxes
    ``[0, a] x [0, b]`` and the deficit ``ab - count/N`` with open boxes, both at grid
    corners (Niederreiter 1992, eq. 2.3 for d = 1; Dobkin, Eppstein & Mitchell 1996 for
    d = 2).  In 2-D a sweep over the x-ranks keeps one running column of counts: O(N^2)
    time and O(N) memory (the Koksma-Hlawka table computes ~1600 of these per 2-D
    integrand run).  The sweep is hand-written in numba because no library offers the
    exact 2-D star discrepancy.

    Examples
    --------
    One point at the centre: the box [0, 0.5] x [0, 0.5] holds it but has area 1/4, so
    D* = 1 - 1/4:

    >>> from samplers.analysis import star_discrepancy
    >>> star_discrepancy([[0.5, 0.5]])
    0.75

    References
    ----------
    .. [1] H. Niederreiter (1992), Theorem 2.6.
    .. [2] D. P. Dobkin, D. Eppstein, D. P. Mitchell, ACM TOG 15(4) (1996).
    """
    x = _points(points, max_dim=2)
    n, d = x.shape
    if n > max_n:
        raise ValueError(f"star_discrepancy is exact and O(N^2): N = {n} > max_n = {max_n}")
    grids = [np.unique(np.append(x[:, k], 1.0)) for k in range(d)]
    ranks = [np.searchsorted(g, x[:, k]) for k, g in enumerate(grids)]
    if d == 1:
        g = grids[0]
        closed = np.cumsum(np.bincount(ranks[0], minlength=g.size))
        open_ = np.concatenate([[0], closed[:-1]])
        return float(max(np.max(closed / n - g), np.max(g - open_ / n)))
    if not _SWEEP:
        _SWEEP.append(_sweep_kernel())
    order = np.argsort(ranks[0], kind="stable")
    return float(
        _SWEEP[0](ranks[0][order].astype(np.int64), ranks[1][order].astype(np.int64), grids[0], grids[1], 1.0 / n)
    )


def periodogram_2d(points, max_freq: int = 32) -> np.ndarray:
    """Power spectrum ``|sum_j exp(-2 pi i f . x_j)|^2 / N`` for integer ``f`` in ``[-K, K]^2``.

    Returns a ``(2K+1, 2K+1)`` array indexed ``[fx + K, fy + K]``.  Independent uniform
    points have expected power 1 at every ``f != 0``; blue-noise and stratified sets have
    less power at low frequencies.  Separable: two ``N x (2K+1)`` exponential tables and
    one matrix product.

    Examples
    --------
    A single point has power 1 at every frequency:

    >>> from samplers.analysis import periodogram_2d
    >>> periodogram_2d([[0.3, 0.7]], max_freq=1).round(12).tolist()
    [[1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [1.0, 1.0, 1.0]]

    References
    ----------
    .. [1] R. A. Ulichney, "Digital Halftoning" (1987).
    """
    x = _points(points, max_dim=2)
    if x.shape[1] != 2:
        raise ValueError("periodogram needs a 2-D point set (N, 2)")
    if not isinstance(max_freq, (int, np.integer)) or max_freq < 1:
        raise ValueError(f"max_freq must be a positive integer, got {max_freq!r}")
    f = np.arange(-max_freq, max_freq + 1)
    ex = np.exp(-2j * np.pi * x[:, 0:1] * f[None, :])
    ey = np.exp(-2j * np.pi * x[:, 1:2] * f[None, :])
    s = ex.T @ ey
    return (np.abs(s) ** 2) / x.shape[0]


def periodogram(points, max_freq: int = 32):
    """Radially averaged power spectrum of a 2-D point set.

    Parameters
    ----------
    points : (N, 2) array in [0, 1)
    max_freq : int
        Largest integer frequency per axis.

    Returns
    -------
    radius : (R,) float array
        Bin centres ``1, 2, ..., max_freq`` (rings ``r - 0.5 <= |f| < r + 0.5``; DC excluded).
    power : (R,) float array
        Mean power in each ring (1 for independent uniform points, in expectation).

    Examples
    --------
    >>> from samplers.analysis import periodogram
    >>> radius, power = periodogram([[0.3, 0.7]], max_freq=2)
    >>> radius.tolist(), power.round(12).tolist()
    ([1.0, 2.0], [1.0, 1.0])

    References
    ----------
    .. [1] R. A. Ulichney, "Digital Halftoning" (1987).
    """
    P = periodogram_2d(points, max_freq)
    f = np.arange(-max_freq, max_freq + 1)
    r = np.hypot(f[:, None], f[None, :])
    ring = np.rint(r).astype(int)
    radius = np.arange(1, max_freq + 1)
    sums = np.bincount(ring.ravel(), weights=P.ravel(), minlength=max_freq + 2)
    counts = np.bincount(ring.ravel(), minlength=max_freq + 2)
    return radius.astype(float), sums[1 : max_freq + 1] / counts[1 : max_freq + 1]


def elementary_intervals(points, m: int) -> np.ndarray:
    """Check a base-2 (0, m, 2)-net: counts in every elementary interval of volume 2^-m.

    For every split ``m = kx + ky`` the square is cut into ``2^kx x 2^ky`` boxes
    ``[i/2^kx, (i+1)/2^kx) x [j/2^ky, (j+1)/2^ky)``; in a (0, m, 2)-net of ``N = 2^m`` points
    each holds exactly one point (in general ``N / 2^m``).

    Returns
    -------
    (m+1,) int array
        ``dev[kx]``: the largest ``|count - N/2^m|`` over the boxes of split ``kx``.  The
        points (first two columns) form a (0, m, 2)-net iff all entries are 0.

    Examples
    --------
    The first 16 points of scrambled Sobol' dimensions 0-1 form a (0, 4, 2)-net;
    independent points do not:

    >>> import numpy as np, samplers
    >>> from samplers.analysis import elementary_intervals
    >>> pixel, index = np.zeros(16, np.uint32), np.arange(16, dtype=np.uint32)
    >>> sobol = samplers.create("sobol", seed=3, spp=16).sample_dims(pixel, index, [0, 1])
    >>> elementary_intervals(sobol, 4).tolist()
    [0, 0, 0, 0, 0]
    >>> bool(elementary_intervals(samplers.create("random", seed=3).sample_dims(pixel, index, [0, 1]), 4).any())
    True

    References
    ----------
    .. [1] H. Niederreiter (1992), Definition 4.1 (elementary intervals, (t,m,s)-nets).
    """
    x = _points(points)
    if x.shape[1] < 2:
        raise ValueError("elementary_intervals needs points with at least 2 dimensions")
    if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 0 or m > 24:
        raise ValueError(f"m must be an integer in [0, 24], got {m!r}")
    n = x.shape[0]
    expect = n / 2**m
    dev = np.zeros(m + 1, dtype=np.int64)
    for kx in range(m + 1):
        ky = m - kx
        ix = np.floor(x[:, 0] * 2**kx).astype(np.int64)
        iy = np.floor(x[:, 1] * 2**ky).astype(np.int64)
        counts = np.bincount(ix * 2**ky + iy, minlength=2**m)
        dev[kx] = int(np.ceil(np.max(np.abs(counts - expect))))
    return dev
