"""Multiple-testing corrections used on hot paths (every metrics row, every check).

References
----------
.. [1] S. Holm, "A simple sequentially rejective multiple test procedure",
   Scand. J. Statist. 6, 65-70, 1979.
"""

from __future__ import annotations

import numpy as np


def holm_adjust(p) -> np.ndarray:
    """Holm's step-down adjusted p-values, in the input order.

    Equal to ``statsmodels.stats.multitest.multipletests(p, method="holm")[1]`` (tested).
    Written out because statsmodels' Holm branch calls ``gc.collect()`` on every call:
    in a worker whose heap holds numba's and Dr.Jit's objects that full collection took
    tens of milliseconds, against microseconds for the arithmetic, once per metrics row
    (96 % of the artifact-rate study's time), and once per check.

    A hypothesis is rejected at family-wise level ``alpha`` exactly when its adjusted
    p-value is ``<= alpha`` (the step-down rule).
    """
    p = np.asarray(p, dtype=float)
    m = p.size
    order = np.argsort(p, kind="mergesort")
    adjusted = np.minimum(1.0, np.maximum.accumulate(p[order] * (m - np.arange(m))))
    out = np.empty(m)
    out[order] = adjusted
    return out
