"""Coverage of the convergence fits' intervals on simulated render-like studies.

The full table (300 studies per kind) is ``python -m harness.studies.convergence_sim`` and is
quoted in docs/METHODS.md; this test runs 100 studies per kind of 8 seeds (the default
minimum); the fixed-sequence kind gets no interval, and its test shows why.  A 95 % interval covering in truth 95 % lands in [0.88, 0.99] in 100 studies
with probability > 99 % (Binomial(100, 0.95)); an interval that covered only 85 % (or
100 %) would fail it with probability ~0.99 (or 1).
"""

import numpy as np
import pytest

from harness.studies import convergence_sim as cs


@pytest.mark.slow
@pytest.mark.parametrize("kind", cs.KINDS[:3])
def test_slope_interval_coverage(kind, monkeypatch):
    monkeypatch.setattr(cs, "TRUTH_SEEDS", 1000)
    r = cs.coverage(kind, trials=100, n_seeds=8, seed=1)
    assert 0.88 <= r["coverage"] <= 0.99, r
    assert np.isfinite(r["true_slope"]) and r["mean_width"] < 0.6


@pytest.mark.slow
def test_shared_sequence_gets_no_interval_because_it_would_under_cover(monkeypatch):
    """``fixed`` (one sequence in every pixel) gets no interval.  Why, measured: the
    interval it would get (rows labelled ``random``) covers 0.69 in 300 studies
    (docs/METHODS.md); in 100 studies a 95 % interval lands below 0.88 with probability
    < 0.01 (Binomial(100, 0.95)), so this fails if the withheld interval ever covers."""
    from harness.stats.convergence import fit_curves

    monkeypatch.setattr(cs, "TRUTH_SEEDS", 1000)
    r = cs.coverage("fixed-sequence", trials=100, n_seeds=8, seed=1, as_sampler="random")
    assert r["coverage"] < 0.88, r
    y = cs.level_mse("fixed-sequence", 8, np.random.default_rng(2))
    row = fit_curves(cs._table("fixed-sequence", y), metrics=("mse",)).iloc[0]
    assert row.verdict == "no interval (shared sequence)" and np.isnan(row.slope_lo) and np.isfinite(row.slope)
    assert row.vs_random == "n/a" and row.ci_method.startswith("none")


def test_simulated_points_have_their_structure():
    rng = np.random.default_rng(0)
    # stratified / scrambled net: every 1D projection of every power-of-two prefix of
    # N points has one point per interval [k/N, (k+1)/N)
    for kind in ("stratified", "scrambled-net"):
        u = cs.points(kind, 2, rng)
        for n in (4, 16, 64):
            cells = np.floor(u[:, :, :n, :] * n).astype(int)
            assert (np.sort(cells, axis=2) == np.arange(n)[None, None, :, None]).all(), (kind, n)
    # the scrambled net is a (0, m, 2)-net in dims 0-1: 16 points, one per 4x4 box
    u = cs.points("scrambled-net", 1, rng)[0, 0, :16, :2]
    boxes = np.floor(u[:, 0] * 4).astype(int) * 4 + np.floor(u[:, 1] * 4).astype(int)
    assert sorted(boxes) == list(range(16))
    # fixed-sequence: the same points in every pixel; the integrals are exact
    u = cs.points("fixed-sequence", 1, rng)
    assert (u[0, 0] == u[0, -1]).all()
    f = cs.integrand(rng.random((1, 64, 200_000, 4)))
    np.testing.assert_allclose(f.mean(axis=-1)[0], cs.integrals(), rtol=0.02)
