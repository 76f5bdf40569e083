"""Convergence of pixel estimates on analytic 2-D integrands with known integrals.

Every pixel is an independent replicate (each sampler randomizes per pixel), so the MSE
at ``N`` samples is the mean squared error over 1024 pixels; the slope of log MSE against
log N over N = 4 .. 1024 (powers of two, which are also squares for 4, 16, 64, 256, 1024)
is compared with the published rates.  Seeds are fixed.

Tolerances: with 1024 replicates each MSE has a relative sd of about sqrt(2/1024) = 4.4%,
i.e. an sd of ~0.02 on the fitted slope over the 5.5-unit log range; the bounds below are
wider (0.15 - 0.3) to cover pre-asymptotic curvature (log factors of QMC rates, the
N^-1.5 edge term only dominating at larger N).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import samplers

NS = [4, 16, 64, 256, 1024]
P = 1024

# step: 0.8 x + 0.6 y > 0.7 inside the unit square; the complement is a trapezoid of area
# 0.125 * 1 + 0.5 * 0.75 * 1 = 0.5, so the integral is 0.5
INTEGRANDS = {
    "smooth": (lambda x, y: np.exp(x + y), (np.e - 1) ** 2),
    "disk": (lambda x, y: ((x - 0.5) ** 2 + (y - 0.5) ** 2 < 0.16).astype(float), np.pi * 0.16),
    "step": (lambda x, y: (0.8 * x + 0.6 * y > 0.7).astype(float), 0.5),
}


def slope(name, params, integrand, seed=7):
    f, exact = INTEGRANDS[integrand]
    mse = []
    for n in NS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s = samplers.create(name, seed=seed, spp=n, **params)
        px = np.repeat(np.arange(P, dtype=np.uint32), n)
        ix = np.tile(np.arange(n, dtype=np.uint32), P)
        uv = s.sample_2d(px, ix, 0).astype(np.float64)
        est = f(uv[:, 0], uv[:, 1]).reshape(P, n).mean(1)
        mse.append(np.mean((est - exact) ** 2))
    return np.polyfit(np.log(NS), np.log(mse), 1)[0]


@pytest.mark.parametrize("integrand", ["smooth", "disk", "step"])
def test_independent_rate_minus_one(integrand):
    # plain Monte Carlo: MSE = Var f / N for any square-integrable f
    assert -1.15 < slope("random", {}, integrand) < -0.85


def test_jittered_smooth_rate_minus_two():
    # Mitchell 1996: jittered sampling of a smooth integrand in 2-D, MSE ~ N^-2
    assert -2.2 < slope("stratified", {}, "smooth") < -1.8


@pytest.mark.parametrize("integrand", ["disk", "step"])
def test_jittered_discontinuous_rate_minus_one_and_half(integrand):
    # Mitchell 1996: only the ~sqrt(N) strata cut by an edge contribute, MSE ~ N^-1.5
    assert -1.75 < slope("stratified", {}, integrand) < -1.3


def test_owen_sobol_smooth_rate_steeper_than_minus_two_and_half():
    # Owen 1997: scrambled (0,m,2)-nets on smooth integrands, MSE ~ N^-3 (log N)
    assert slope("sobol", {}, "smooth") < -2.5


@pytest.mark.parametrize("integrand", ["disk", "step"])
def test_owen_sobol_discontinuous(integrand):
    # a scrambled net is at least as good as jittered on an edge: ~N^-1.5
    assert -1.75 < slope("sobol", {}, integrand) < -1.3


@pytest.mark.parametrize("randomization", ["owen", "permute"])
def test_scrambled_halton_smooth(randomization):
    # Halton's second coordinate is base 3, so at N = 2^k the point set is not a net in
    # one base and Owen's N^-3 does not apply; the scrambled Halton points still stratify
    # like jittered sampling (N^-2, measured -2.0 / -1.9 at these seeds)
    assert slope("halton", {"randomization": randomization}, "smooth") < -1.75


def test_rotated_halton_smooth():
    # Cranley-Patterson rotation of a low-discrepancy set: MSE <= D*^2 ~ (log N)^4 / N^2
    # (Koksma-Hlawka), so clearly steeper than Monte Carlo's -1 (measured -1.8)
    assert slope("halton", {"randomization": "rotation"}, "smooth") < -1.5


@pytest.mark.parametrize("name", ["fixed", "halton_fixed"])
def test_fixed_sequences_give_identical_error_in_every_pixel(name):
    # the lecture's fixed random sequence: one point set everywhere, so pixel errors are
    # perfectly correlated (structured error, not noise) and averaging pixels does not help
    f, exact = INTEGRANDS["disk"]
    n = 10
    s = samplers.create(name, seed=1, spp=n)
    px = np.repeat(np.arange(64, dtype=np.uint32), n)
    ix = np.tile(np.arange(n, dtype=np.uint32), 64)
    uv = s.sample_2d(px, ix, 0).astype(np.float64)
    err = f(uv[:, 0], uv[:, 1]).reshape(64, n).mean(1) - exact
    assert np.ptp(err) == 0.0 and err[0] != 0.0


@pytest.mark.parametrize("name,params", [("pmj02", {}), ("zsobol", {"width": 32, "height": 32})])
def test_other_owen_nets_smooth_rate(name, params):
    # both give each pixel an Owen-scrambled (0, m, 2)-net at N = 2^m: Owen 1997, ~N^-3
    assert slope(name, params, "smooth") < -2.5


def test_shifted_lattice_smooth_rate():
    # randomly shifted lattice on a smooth but non-periodic integrand: the boundary
    # discontinuity of the periodic extension limits the rate to about N^-2 (Sloan & Joe
    # 1994, ch. 4; measured -1.9)
    assert -2.3 < slope("lattice", {}, "smooth") < -1.6
