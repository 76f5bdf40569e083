"""The built-in integrands on ``[0, 1]^d``: closed-form integrals and Hardy–Krause variations.

Variation is Hardy–Krause's, anchored at 1 (the one the Koksma–Hlawka inequality
pairs with the star discrepancy of boxes anchored at 0):

    V_HK(f) = sum over non-empty u of V_Vitali(f restricted to the face x_j = 1, j not in u),

and for a smooth ``f`` the Vitali variation of a face is ``∫ |∂^u f| dx_u`` (Owen 2005,
sec. 5).  For a product ``f(x) = prod_j g_j(x_j)`` it factorizes:
``V_HK = prod_j (V(g_j) + |g_j(1)|) - prod_j |g_j(1)|`` (Owen 2005, sec. 7), with
``V(g)`` the total variation of the 1D factor.

The indicators of a disk and of a tilted half-plane have infinite variation: a boundary
that is not parallel to the axes crosses ~m cells of an m x m grid, each adding 1 to the
grid's sum of |alternating differences|, which grows without bound (Owen 2005, sec. 8).

References
----------
.. [1] A. B. Owen, "Multidimensional variation for quasi-Monte Carlo", in *Contemporary
   Multivariate Analysis and Design of Experiments*, World Scientific, 2005, 49-74.
.. [2] A. Genz, "Testing multidimensional integration routines", in *Tools, Methods and
   Languages for Scientific and Engineering Computation*, North-Holland, 1984, 81-94
   (the oscillatory family ``cos(2 pi u_1 + a . x)``).
.. [3] H. Niederreiter, *Random Number Generation and Quasi-Monte Carlo Methods*, SIAM,
   1992, Theorem 2.11 (Koksma–Hlawka).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

#: Terms of the Fourier series of |cos| in :func:`mean_abs_cos` (tail < 2e-9, see there).
ABS_COS_TERMS = 20_000


# --------------------------------------------------------------------------- gaussian-2d
GAUSS_CENTER = (0.4, 0.6)
GAUSS_SIGMA = 0.2


def _gauss_1d(x, c, s):
    return np.exp(-((x - c) ** 2) / (2.0 * s * s))


def gaussian_2d(x: np.ndarray) -> np.ndarray:
    """``exp(-|x - c|^2 / (2 sigma^2))`` with ``c = (0.4, 0.6)``, ``sigma = 0.2``."""
    return _gauss_1d(x[:, 0], GAUSS_CENTER[0], GAUSS_SIGMA) * _gauss_1d(x[:, 1], GAUSS_CENTER[1], GAUSS_SIGMA)


def _gauss_factor(c, s):
    """(integral over [0,1], total variation on [0,1], value at 1) of one Gaussian factor."""
    from scipy.special import ndtr

    integral = s * math.sqrt(2 * math.pi) * float(ndtr((1 - c) / s) - ndtr(-c / s))
    g0, g1 = math.exp(-c * c / (2 * s * s)), math.exp(-((1 - c) ** 2) / (2 * s * s))
    var = (1 - g0) + (1 - g1)  # rises to 1 at c, falls after
    return integral, var, g1


def gaussian_2d_facts() -> tuple[float, float]:
    fs = [_gauss_factor(c, GAUSS_SIGMA) for c in GAUSS_CENTER]
    return math.prod(f[0] for f in fs), product_variation([(f[1], f[2]) for f in fs])


def product_variation(factors) -> float:
    """``prod (V_j + |g_j(1)|) - prod |g_j(1)|`` for factors given as ``(V_j, g_j(1))``."""
    return math.prod(v + abs(g1) for v, g1 in factors) - math.prod(abs(g1) for _, g1 in factors)


# --------------------------------------------------------------------------- product-4d
PRODUCT_A = (1.0, 0.75, 0.5, 0.25)


def product_4d(x: np.ndarray) -> np.ndarray:
    """``prod_k (1 + a_k sin(pi x_k))`` with ``a = (1, 0.75, 0.5, 0.25)``."""
    out = np.ones(x.shape[0])
    for k, a in enumerate(PRODUCT_A):
        out *= 1.0 + a * np.sin(np.pi * x[:, k])
    return out


def product_4d_facts() -> tuple[float, float]:
    # factor: integral 1 + 2a/pi; rises from 1 to 1+a and falls back: V = 2a; g(1) = 1
    integral = math.prod(1 + 2 * a / math.pi for a in PRODUCT_A)
    return integral, product_variation([(2 * a, 1.0) for a in PRODUCT_A])


# --------------------------------------------------------------------------- disk-2d
DISK_CENTER = (0.45, 0.55)
DISK_RADIUS = 0.35


def disk_2d(x: np.ndarray) -> np.ndarray:
    """Indicator of the disk of radius 0.35 about (0.45, 0.55) (inside the square)."""
    return (((x[:, 0] - DISK_CENTER[0]) ** 2 + (x[:, 1] - DISK_CENTER[1]) ** 2) < DISK_RADIUS**2).astype(np.float64)


# --------------------------------------------------------------------------- halfplane-2d
HALFPLANE_OFFSET = 0.2
HALFPLANE_SLOPE = math.tan(math.radians(30.0))


def halfplane_2d(x: np.ndarray) -> np.ndarray:
    """Indicator of ``x1 < 0.2 + tan(30 deg) x0`` (the edge crosses the square from left to right)."""
    return (x[:, 1] < HALFPLANE_OFFSET + HALFPLANE_SLOPE * x[:, 0]).astype(np.float64)


# --------------------------------------------------------------------------- genz oscillatory
GENZ_U = 0.3
GENZ_A = (2.0, 1.5, 1.0, 0.5)


def genz_oscillatory_4d(x: np.ndarray) -> np.ndarray:
    """Genz's oscillatory ``cos(2 pi u + a . x)`` with ``u = 0.3``, ``a = (2, 1.5, 1, 0.5)``."""
    return np.cos(2 * np.pi * GENZ_U + x[:, :4] @ np.asarray(GENZ_A))


def _char_uniform(t: np.ndarray) -> np.ndarray:
    """``E exp(i t X)`` for X ~ U(0, 1): ``(exp(i t) - 1) / (i t)`` (1 at t = 0)."""
    t = np.asarray(t, dtype=np.float64)
    out = np.ones(t.shape, dtype=np.complex128)
    nz = t != 0
    out[nz] = (np.exp(1j * t[nz]) - 1) / (1j * t[nz])
    return out


def mean_abs_cos(theta0: float, a) -> float:
    """``E |cos(theta0 + sum_k a_k X_k)|`` for independent ``X_k ~ U(0, 1)``.

    From the Fourier series ``|cos t| = 2/pi + 4/pi sum_m (-1)^(m+1) cos(2 m t) / (4 m^2 - 1)``
    and the characteristic function of the uniform law; with at least one ``a_k`` the
    terms fall like ``1 / (m^3 a_min)``, so truncating at :data:`ABS_COS_TERMS` leaves
    less than ``1 / (2 pi M^2 a_min)``: 1.6e-9 for ``a_min = 0.5`` (the built-in).
    """
    m = np.arange(1, ABS_COS_TERMS + 1, dtype=np.float64)
    phi = np.exp(2j * m * theta0)
    for ak in a:
        phi = phi * _char_uniform(2 * m * ak)
    terms = (-1.0) ** (m + 1) / (4 * m * m - 1) * phi.real
    return float(2 / math.pi + 4 / math.pi * terms[::-1].sum())


def genz_oscillatory_facts(u: float = GENZ_U, a=GENZ_A) -> tuple[float, float]:
    """Integral and V_HK (anchored at 1) of ``cos(2 pi u + a . x)``.

    ``∂^v f = prod_(k in v) a_k cos(theta + |v| pi / 2)``; on the face ``x_j = 1``
    (``j`` not in ``v``) its mean absolute value is :func:`mean_abs_cos`.
    """
    c = 2 * math.pi * u
    integral = float((np.exp(1j * c) * np.prod(_char_uniform(np.asarray(a)))).real)
    d = len(a)
    total = 0.0
    for r in range(1, d + 1):
        for v in itertools.combinations(range(d), r):
            rest = sum(a[j] for j in range(d) if j not in v)
            total += math.prod(a[k] for k in v) * mean_abs_cos(c + r * math.pi / 2 + rest, [a[k] for k in v])
    return integral, total


# --------------------------------------------------------------------------- table
#: name -> (function, dims, kind, description, facts(), integral note, variation note)
BUILTINS = {
    "gaussian-2d": (
        gaussian_2d,
        2,
        "smooth",
        "Gaussian bump exp(-|x-c|^2/(2 sigma^2)), c = (0.4, 0.6), sigma = 0.2",
        gaussian_2d_facts,
        "closed form: product of sigma sqrt(2 pi) (Phi((1-c)/sigma) - Phi(-c/sigma))",
        "closed form: product rule (Owen 2005) with V(g) = (1 - g(0)) + (1 - g(1))",
    ),
    "product-4d": (
        product_4d,
        4,
        "smooth",
        "prod_k (1 + a_k sin(pi x_k)), a = (1, 0.75, 0.5, 0.25)",
        product_4d_facts,
        "closed form: prod_k (1 + 2 a_k / pi)",
        "closed form: prod_k (1 + 2 a_k) - 1 (product rule, V(g_k) = 2 a_k, g_k(1) = 1)",
    ),
    "disk-2d": (
        disk_2d,
        2,
        "discontinuous",
        "indicator of the disk of radius 0.35 about (0.45, 0.55)",
        lambda: (math.pi * DISK_RADIUS**2, math.inf),
        "closed form: pi r^2 (the disk lies inside the square)",
        "infinite: curved boundary not parallel to the axes (Owen 2005, sec. 8)",
    ),
    "halfplane-2d": (
        halfplane_2d,
        2,
        "discontinuous",
        "indicator of x1 < 0.2 + tan(30 deg) x0",
        lambda: (HALFPLANE_OFFSET + HALFPLANE_SLOPE / 2, math.inf),
        "closed form: 0.2 + tan(30 deg) / 2 (the edge stays inside the square)",
        "infinite: straight boundary not parallel to the axes (Owen 2005, sec. 8)",
    ),
    "genz-oscillatory-4d": (
        genz_oscillatory_4d,
        4,
        "smooth",
        "Genz oscillatory cos(2 pi u + a . x), u = 0.3, a = (2, 1.5, 1, 0.5)",
        genz_oscillatory_facts,
        "closed form: Re[exp(2 pi i u) prod_k (exp(i a_k) - 1) / (i a_k)]",
        "series: sum over faces of prod a_k E|cos(.)| by the Fourier series of |cos| "
        "(truncation error < 1e-7 in total)",
    ),
}
