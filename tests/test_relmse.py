"""relMSE with the reference's noise handled.

Provenance: synthetic pixels with known means and variances, so the noise-free relMSE
``mean(sigma_x^2 / (mu^2 + eps))`` is known in closed form; the convergence fit of a
curve whose corrected levels reach <= 0 is checked against the slope it was made with.
"""

import numpy as np
import pandas as pd

from harness.metrics import RELMSE_EPS, Reference, relmse_columns
from harness.stats.convergence import fit_curves


def _field(rng, H=64, W=64):
    mu = rng.uniform(0.5, 1.5, size=(H, W, 1)) * np.ones((1, 1, 3))
    return mu, 0.1 * mu


def test_corrected_relmse_is_unbiased_for_the_noise_free_value():
    """Reference: 8 batches with per-batch s.d. 0.1 (Var of the mean 1.25e-3, ~10 % of
    the render's variance).  Over 20 replicates (4096 pixels x 3 channels each) the
    corrected relMSE is within 3 % of the closed form (its sampling s.e. is ~0.5 %; the
    denominator r_o^2 from 4 batches adds a second-order bias of ~3 Var[r_o] / mu^2 < 1 %),
    while the uncorrected one is >= 5 % above it (the reference's variance, ~10 %)."""
    rng = np.random.default_rng(0)
    mu, sx = _field(rng)
    truth = float(np.mean(sx**2 / (mu**2 + RELMSE_EPS)))
    meas, corr = [], []
    for _ in range(20):
        ref = Reference.from_batches([mu + 0.1 * rng.standard_normal(mu.shape) for _ in range(8)], spp=1)
        assert ref.half_batches == 4 and ref.half_mean is not None
        m, c = relmse_columns(mu + sx * rng.standard_normal(mu.shape), ref)
        meas.append(m)
        corr.append(c)
    assert abs(np.mean(corr) / truth - 1) < 0.03, (np.mean(corr), truth)
    assert np.mean(meas) / truth > 1.05


def test_denominator_comes_from_the_other_half():
    """A render equal to the even batches' mean has zero numerator: the numerator is
    measured against the even half, the denominator is the odd half's."""
    rng = np.random.default_rng(1)
    mu, _ = _field(rng, 8, 8)
    batches = [mu + 0.1 * rng.standard_normal(mu.shape) for _ in range(6)]
    ref = Reference.from_batches(batches, spp=1)
    even = np.mean(batches[0::2], axis=0)
    m, c = relmse_columns(even, ref)
    assert m < 1e-10
    np.testing.assert_allclose(ref.half_mean, np.mean(batches[1::2], axis=0), rtol=1e-6)
    # without halves (an exact reference): the plain formula
    exact = Reference(mean=mu, var_of_mean=np.zeros_like(mu), spp=0, batches=0)
    x = mu + 0.05
    m, c = relmse_columns(x, exact)
    assert m == c and np.isclose(m, np.mean(0.05**2 / (mu**2 + RELMSE_EPS)))


def test_non_positive_corrected_levels_are_modelled_not_dropped():
    """relMSE = 0.5 / N x Gamma(20)/20 per seed + reference noise (floor 0.004, per-row
    s.d. 0.0015; the top level's term is 0.002): at the top level some seeds' corrected
    values are <= 0.  The fit keeps
    them (A N^s + floor) and its interval holds the true slope -1."""
    rng = np.random.default_rng(3)
    rows = []
    floor = 0.004
    for seed in range(8):
        for n in (4, 8, 16, 32, 64, 128, 256):
            term = 0.5 / n * rng.gamma(20, 1 / 20)
            noise = rng.normal(0, 0.0015)  # the reference-noise part of the measured value
            meas = term + floor + noise
            rows.append(
                dict(
                    scene="s",
                    renderer="r",
                    sampler="random",
                    spp=n,
                    seed=seed,
                    relmse=meas,
                    relmse_corrected=meas - floor,
                )
            )
    tab = pd.DataFrame(rows)
    assert (tab.loc[tab.spp == 256, "relmse_corrected"] <= 0).any()
    r = fit_curves(tab, metrics=("relmse",)).iloc[0]
    assert r.n_levels == 7 and r.slope_lo <= -1.0 <= r.slope_hi, r
