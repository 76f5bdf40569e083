"""Expected MSE convergence rates by integrand class, with their sources.

Each sampler declares ``mse_rates = {integrand class: Rate(steepest, slowest, citation)}``
(exponents ``s`` of ``MSE ~ N^s``; RMSE exponents are half) from the building blocks
below; :data:`samplers.base.INTEGRAND_CLASSES` defines the classes.  Rates of
low-discrepancy constructions hold up to ``log N`` factors, which make measured slopes
over a short spp range somewhat shallower than the exponent.

``rendering`` ranges span what a rendered pixel can show: the pixel dims carry
visibility edges, the path dims are many and their integrands discontinuous, so the
slowest end is the Monte Carlo rate for every randomized sampler and 0 (a bias that does
not shrink) for a deterministic one.

References
----------
.. [1] A. B. Owen, "Monte Carlo theory, methods and examples" (2013), ch. 2 (MC),
   sec. 10.4 (stratification), ch. 15-17 (QMC, RQMC).
.. [2] D. P. Mitchell, "Consequences of stratified sampling in graphics", SIGGRAPH 1996.
.. [3] A. B. Owen, "Scrambled net variance for integrals of smooth functions", Ann.
   Statist. 25(4) (1997) 1541-1562.
.. [4] Z. He, X. Wang, "On the convergence rate of randomized quasi-Monte Carlo for
   discontinuous functions", SIAM J. Numer. Anal. 53(5) (2015) 2488-2503.
.. [5] H. Niederreiter, "Random Number Generation and Quasi-Monte Carlo Methods", SIAM
   (1992): Koksma-Hlawka, isotropic discrepancy of low-discrepancy sets.
.. [6] P. L'Ecuyer, C. Lemieux, "Variance reduction via lattice rules", Management Sci.
   46(9) (2000) 1214-1235; "Recent advances in randomized quasi-Monte Carlo methods" (2002).
.. [7] A. B. Owen, "A randomized Halton algorithm in R", arXiv:1706.02808 (2017).
.. [8] J. Matoušek, "On the L2-discrepancy for anchored boxes", J. Complexity 14 (1998)
   527-556 (random digit scrambling).
"""

from __future__ import annotations

from .base import Rate

MC = "Monte Carlo: variance sigma^2 / N (Owen 2013, ch. 2)"
_FIXED = (
    "; one random sequence reused in every pixel is still an unbiased MC estimate per "
    "pixel, so the mean over seeds falls at the MC rate while pixel errors are correlated"
)
_JIT_SMOOTH = (
    "jittered (stratified) sampling in 2D: variance N^-2 for smooth integrands (Mitchell 1996; Owen 2013, sec. 10.4)"
)
_JIT_EDGE = "jittered sampling in 2D: variance N^-1.5 across a smooth edge (Mitchell 1996)"
_JIT_RENDER = (
    "jittered per dimension pair: N^-2 (smooth) to N^-1.5 (edges) in the pixel dims, towards the MC "
    "rate N^-1 as the path dims add up (Mitchell 1996; Owen 2013, sec. 10.4)"
)
_KH = (
    "Koksma-Hlawka: |error| <= V_HK(f) D*_N = O(N^-1 log^d N) for bounded Hardy-Krause variation, so "
    "squared error O(N^-2 log^2d N) (Niederreiter 1992)"
)
_ISO = (
    "a step across a curve has unbounded Hardy-Krause variation; the isotropic discrepancy bound gives "
    "squared error O(N^-1) in 2D, jittered-like sets reach N^-1.5 (Niederreiter 1992; Mitchell 1996)"
)
_RQMC = (
    "randomized QMC: the randomization keeps the estimate unbiased and its variance within the squared "
    "Koksma-Hlawka bound, O(N^-2 log^2d N) for bounded variation (L'Ecuyer & Lemieux 2002)"
)
_OWEN_SMOOTH = "Owen-scrambled (t,m,s)-nets: variance O(N^-3 log^(d-1) N) for smooth integrands at N = b^m (Owen 1997)"
_OWEN_EDGE = (
    "scrambled nets with a discontinuity: variance O(N^(-1-1/(2d-1))), N^-4/3 in 2D (He & Wang 2015); "
    "a (0,m,2)-net is stratified like jittered sampling, N^-1.5 on a smooth edge (Mitchell 1996)"
)
_DET_RENDER = (
    "deterministic: error at each N is a bias that seeds do not average; rendering integrands with "
    "visibility edges have unbounded variation, so no rate is guaranteed (Koksma-Hlawka, Niederreiter 1992)"
)

#: independent and fixed-sequence Monte Carlo
RANDOM_RATES = {c: Rate(-1.0, -1.0, MC) for c in ("smooth", "discontinuous", "rendering")}
FIXED_RATES = {c: Rate(-1.0, -1.0, MC + _FIXED) for c in ("smooth", "discontinuous", "rendering")}
#: jittered sampling per dimension pair
STRATIFIED_RATES = {
    "smooth": Rate(-2.0, -2.0, _JIT_SMOOTH, dims=2),
    "discontinuous": Rate(-1.5, -1.5, _JIT_EDGE, dims=2),
    "rendering": Rate(-2.0, -1.0, _JIT_RENDER),
}


def owen_net_rates(what: str, dims: int | None = None) -> dict:
    """Rates of an Owen-scrambled base-2 net construction; ``what`` names it and its source.

    ``dims``: the net spans groups of this many dimensions only, matched at random between
    groups (``pmj02`` and ``zsobol`` use pairs), so its smooth and discontinuous rates hold
    up to that dimension (:class:`samplers.base.Rate`).
    """
    return {
        "smooth": Rate(-3.0, -3.0, f"{_OWEN_SMOOTH}; {what}", dims=dims),
        "discontinuous": Rate(-1.5, -4.0 / 3.0, f"{_OWEN_EDGE}; {what}", dims=dims),
        "rendering": Rate(-3.0, -1.0, f"{_OWEN_SMOOTH}, MC rate in high dimension; {what}"),
    }


def rqmc_rates(what: str) -> dict:
    """Rates of a randomized low-discrepancy set that is not an Owen-scrambled net."""
    return {
        "smooth": Rate(-2.0, -2.0, f"{_RQMC}; {what}"),
        "discontinuous": Rate(-1.5, -1.0, f"{_ISO}; {what}"),
        "rendering": Rate(-2.0, -1.0, f"{_RQMC}, MC rate in high dimension; {what}"),
    }


def deterministic_rates(what: str) -> dict:
    """Squared-error rates of a deterministic low-discrepancy set (no seed averaging)."""
    return {
        "smooth": Rate(-2.0, -2.0, f"{_KH}; {what}"),
        "discontinuous": Rate(-1.5, -1.0, f"{_ISO}; {what}"),
        "rendering": Rate(-2.0, 0.0, f"{_DET_RENDER}; {what}"),
    }
