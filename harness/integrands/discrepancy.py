"""Star discrepancy of one pixel's point set, for the Koksma–Hlawka table.

Two quantities, both of the half-open anchored boxes ``[0, a)``:

* :func:`star_discrepancy_2d` -- the exact ``D*_N`` in 1 or 2 dimensions, computed by
  :func:`samplers.analysis.star_discrepancy` (its O(N)-memory sweep), with this table's
  size limit.
* :func:`star_discrepancy_bounds` -- a lower and an upper bound in any dimension from a
  uniform grid with ``m`` cells per axis (a delta-cover, Thiémard 2001): every anchored
  box ``[0, x)`` lies between the grid boxes ``[0, y)`` and ``[0, z)`` of the cell that
  holds ``x`` (``y`` its lower corner, ``z`` its upper one), so its local discrepancy
  lies in ``[vol(y) - A(z)/N ... A(z)/N - vol(y)]`` widened by ``vol(z) - vol(y)``.
  The maximum over the cells of ``max(A(z)/N - vol(y), vol(z) - A(y)/N)`` is therefore
  an upper bound of ``D*``, and the maximum of ``|A(c)/N - vol(c)|`` over the grid
  corners ``c`` a lower bound (those are boxes too).  The gap is at most
  ``1 - (1 - 1/m)^d`` (0.228 for ``d = 4, m = 16``): in high dimension the bound is
  valid but loose, and says so in the table's ``discrepancy_method`` column.  The grid
  is capped at :data:`GRID_MAX_CELLS` because the bound is computed for every render
  (``configs/integrands.yaml``: ~1700 4D point sets); a finer grid would only halve the
  gap (``m = 32``: 0.119) at 16 times the cost, and stay far above the D* of any
  QMC set (~(log N)^d / N).

References
----------
.. [1] H. Niederreiter, *Random Number Generation and Quasi-Monte Carlo Methods*, SIAM
   1992, ch. 2 (star discrepancy, the grid of point coordinates).
.. [2] E. Thiémard, "An algorithm to compute bounds for the star discrepancy",
   J. Complexity 17(4), 850-880, 2001 (delta-covers: bracketing boxes of a grid).
.. [3] D. P. Dobkin, D. Eppstein, D. P. Mitchell, "Computing the discrepancy with
   applications to supersampling patterns", ACM TOG 15(4), 1996.
"""

from __future__ import annotations

import numpy as np

from samplers.analysis import _points  # the (N, d) in [0, 1) check both modules share

#: Largest N for the exact 2D value (the project's limit; the sweep is O(N^2)).
EXACT_MAX_N = 4096
#: Cells of the delta-cover grid are capped at this many (4D: 16^4; 2D: 256^2).
GRID_MAX_CELLS = 1 << 16


def star_discrepancy_2d(points, max_n: int = EXACT_MAX_N) -> float:
    """Exact ``D*_N`` of an (N, 1) or (N, 2) point set in ``[0, 1)``.

    :func:`samplers.analysis.star_discrepancy`, with the errors this table reports: the
    supremum over anchored boxes, attained on the grid of point coordinates and 1
    (excess on closed boxes, deficit on open ones).

    Raises
    ------
    ValueError
        More than two dimensions, or more than ``max_n`` points.
    """
    x = _points(points)
    n, d = x.shape
    if d > 2:
        raise ValueError(f"the exact star discrepancy is computed in 1 or 2 dimensions, got {d}")
    if n > max_n:
        raise ValueError(f"exact star discrepancy: N = {n} > max_n = {max_n}")
    from samplers.analysis import star_discrepancy

    return float(star_discrepancy(x, max_n=max_n))


def grid_size(d: int, max_cells: int = GRID_MAX_CELLS) -> int:
    """Cells per axis of the delta-cover: the largest power of two with ``m^d <= max_cells``.

    A power of two keeps ``floor(x * m)`` exact for the dyadic coordinates of the
    base-2 samplers, so no point changes cell by rounding.
    """
    m = 2
    while (2 * m) ** d <= max_cells:
        m *= 2
    return m


def cover_gap(d: int, m: int) -> float:
    """Largest ``vol(z) - vol(y)`` of a grid cell: ``1 - (1 - 1/m)^d`` (the cell at the far corner)."""
    return 1.0 - (1.0 - 1.0 / m) ** d


def star_discrepancy_bounds(points, m: int | None = None) -> tuple[float, float, int]:
    """Lower and upper bounds of ``D*_N`` in any dimension from an ``m^d`` grid.

    Returns
    -------
    lower, upper : float
        ``lower <= D* <= upper`` (see the module docstring for why).
    m : int
        Cells per axis used (:func:`grid_size` unless given).
    """
    x = _points(points)
    n, d = x.shape
    m = grid_size(d) if m is None else int(m)
    if m < 1 or m**d > 4 * GRID_MAX_CELLS:
        raise ValueError(f"grid {m}^{d} is too large")
    cell = np.minimum((x * m).astype(np.int64), m - 1)
    flat = np.ravel_multi_index(tuple(cell.T), (m,) * d)
    # A[k] = points in the anchored box [0, k/m) for corner k in 0..m per axis
    A = np.zeros((m + 1,) * d, dtype=np.int64)
    inner = np.bincount(flat, minlength=m**d).reshape((m,) * d)
    for ax in range(d):
        inner = np.cumsum(inner, axis=ax)
    A[(slice(1, None),) * d] = inner
    g = np.arange(m + 1, dtype=np.float64) / m
    vol = g
    for _ in range(d - 1):
        vol = np.multiply.outer(vol, g)
    local = A / n - vol
    lower = float(np.max(np.abs(local)))
    lo_c, hi_c = (slice(0, m),) * d, (slice(1, m + 1),) * d
    upper = float(max(np.max(A[hi_c] / n - vol[lo_c]), np.max(vol[hi_c] - A[lo_c] / n)))
    return lower, min(upper, 1.0), m


def describe_bound(d: int, m: int) -> str:
    """The ``discrepancy_method`` text of a delta-cover bound."""
    return f"upper bound (delta-cover {m}^{d} grid, Thiémard 2001; within {cover_gap(d, m):.3g} of the lower bound)"
