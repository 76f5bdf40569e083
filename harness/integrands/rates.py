"""Rate verdicts on integrands with known answers: the declared rate, the accepted range, the verdict.

The report's "Integrands with known answers" section (:mod:`harness.report.integrands`)
judges each fitted MSE slope interval (``convergence.csv``) against the rate the sampler
declares for the integrand's class (:func:`samplers.facts`), widened by what finite N
allows (:func:`acceptance_range`).  The verdict's error rates on correct samplers and its
power are measured by :mod:`harness.studies.verdict_sim` (docs/METHODS.md, section 6).

References
----------
.. [1] A. B. Owen, "Scrambled net variance for integrals of smooth functions", Annals of
   Statistics 25(4), 1997 (``Var = O(N^-3 log^(d-1) N)``).
.. [2] D. P. Mitchell, "Consequences of stratified sampling in graphics", SIGGRAPH 1996.
.. [3] H. Niederreiter, *Random Number Generation and Quasi-Monte Carlo Methods*, SIAM 1992
   (Koksma-Hlawka; Halton's discrepancy ``O((log N)^d / N)``).
"""

from __future__ import annotations

import math

#: Slack on each side of a theory range for the verdict: the rates are asymptotic and the
#: fits span short N ranges, where log factors and the first levels bend the slope.  With it
#: the verdict made 0 false verdicts in 1100 simulated seed sets of correct samplers (16 seeds,
#: N = 4..1024; slope sd 0.014-0.023 per set; docs/METHODS.md section 6).
RATE_TOLERANCE = 0.15
#: Owen (1997): variance N^-3 log^(d-1) N.  The target "<= -2.5 at powers of two" is the
#: slow end in 2D; in d dimensions the log factor flattens a fit over [N1, N2] by
#: (d-1) (ln ln N2 - ln ln N1) / (ln N2 - ln N1) (0.26 per dimension over 4..4096).
OWEN_SLOW_END = -2.5


def owen_slow_end(dims: int, n1: float, n2: float) -> float:
    """Slowest accepted MSE slope of an Owen-scrambled net on a smooth integrand."""
    return max(OWEN_SLOW_END, -3.0 + (dims - 1) * log_flattening(n1, n2))


def log_flattening(n1: float, n2: float) -> float:
    """``(ln ln N2 - ln ln N1) / (ln N2 - ln N1)``: the slope a factor ``log N`` adds to a log-log fit."""
    if not (n1 > 1 and n2 > n1):
        return 0.0
    return (math.log(math.log(n2)) - math.log(math.log(n1))) / (math.log(n2) - math.log(n1))


def acceptance_range(
    declared, dims: int, n1: float = 4, n2: float = 4096, deterministic: bool = False
) -> tuple[float, float]:
    """The slope range the verdict accepts: the declared MSE range, made finite-N honest.

    * a declared N^-3 (Owen-scrambled nets, smooth) accepts down to :func:`owen_slow_end`
      (no further tolerance: that end is already the finite-N allowance);
    * a deterministic set on a smooth integrand (declared -2: Koksma–Hlawka with
      |error| = O((log N)^d / N)) down to ``-2 + 2 d`` :func:`log_flattening` -- the
      squared bound's slope over the fitted range (-0.97 in 2D over 4..4096: a weak check,
      as the theory is);
    * above the dimension a range is declared for (``declared.dims``: ``stratified``,
      ``pmj02`` and ``zsobol`` stratify dimension pairs matched at random), from the
      declared steep end to the Monte Carlo rate -1, which the cross-pair terms have;
    * otherwise :data:`RATE_TOLERANCE` on both sides.
    """
    lo, hi = declared.steepest - RATE_TOLERANCE, declared.slowest + RATE_TOLERANCE
    if declared.slowest <= -3.0:
        hi = owen_slow_end(dims, n1, n2)
    if deterministic and declared.slowest == -2.0:
        hi = max(hi, -2.0 + 2 * dims * log_flattening(n1, n2))
    if declared.dims is not None and dims > declared.dims:
        hi = -1.0 + RATE_TOLERANCE
    return lo, hi


def declared_rate(sampler: str, params: dict, kind: str):
    """``(Rate, deterministic)`` a shared sampler declares for an integrand class, or ``(None, False)``."""
    import samplers

    if kind not in ("smooth", "discontinuous"):
        return None, False
    try:
        sf = samplers.facts(str(sampler), params)
    except Exception:  # noqa: BLE001 - a sampler without facts: no declared range
        return None, False
    return sf.mse_rate(kind), not sf.randomized


def rate_verdict(
    declared, dims: int, slope_lo: float, slope_hi: float, n1: float = 4, n2: float = 4096, deterministic: bool = False
) -> tuple:
    """The section's verdict on one fitted slope interval: ``(verdict, css class, accepted range)``.

    ``as expected`` when the interval ``[slope_lo, slope_hi]`` overlaps
    :func:`acceptance_range`, ``faster`` / ``slower than expected`` when it lies below /
    above it, ``no expectation`` without a declared rate or an interval.  Its error rates
    on known answers are measured by :mod:`harness.studies.verdict_sim`
    (docs/METHODS.md, "Rate verdicts on known answers").
    """
    if declared is None or not (math.isfinite(slope_lo) and math.isfinite(slope_hi)):
        return "no expectation", "none", (math.nan, math.nan)
    a_lo, a_hi = acceptance_range(declared, dims, n1, n2, deterministic)
    if slope_hi < a_lo:
        return "faster than expected", "fast", (a_lo, a_hi)
    if slope_lo > a_hi:
        return "slower than expected", "bad", (a_lo, a_hi)
    return "as expected", "good", (a_lo, a_hi)
