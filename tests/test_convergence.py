"""Convergence fits (harness.stats.convergence) on synthetic curves with known slopes."""

import warnings

import numpy as np
import pandas as pd
import pytest

from harness import cli
from harness.metrics import Reference, error_columns
from harness.stats.convergence import (
    CURVE_COLUMNS,
    METRICS,
    MIN_SEEDS,
    VERDICTS,
    GLMFit,
    _shifted_log_link,
    artifact_summary,
    expected_range,
    fit_curves,
)

H = 32
_yy, _xx = np.mgrid[0:H, 0:H] / H
SIGMA = 0.05 + 0.4 * _xx * _yy  # heteroscedastic, as render noise is
MU = np.stack([0.2 + 0.6 * _xx, 0.5 + 0.0 * _xx, 0.8 - 0.5 * _yy], axis=-1)
SEEDS8 = tuple(range(8))


def _rows(
    rng,
    *,
    sampler="random",
    levels=(4, 8, 16, 32),
    seeds=SEEDS8,
    exponent=1.0,
    reference=None,
    bias=None,
    params="",
    same_image_for_all_seeds=False,
    scale=None,
):
    """Rows whose expected MSE is ~ spp^-exponent (noise s.d. SIGMA * spp^(-exponent/2)).

    ``scale`` (a function of spp) multiplies the noise s.d., for bent curves.
    """
    ref = reference if reference is not None else Reference(MU, np.zeros_like(MU), spp=0, batches=0)
    rows = []
    for s in seeds:
        for n in levels:
            g = np.random.default_rng([n, 7]) if same_image_for_all_seeds else rng
            k = 1.0 if scale is None else scale(n)
            x = MU + k * SIGMA[..., None] * n ** (-exponent / 2) * g.normal(size=MU.shape)
            if bias is not None:
                x = x + bias
            row = error_columns(x, ref)
            row.pop("tiles")
            rows.append(
                dict(
                    scene="synthetic",
                    renderer="numpy",
                    sampler=sampler,
                    sampler_params=params,
                    spp=n,
                    seed=s,
                    artifact_flag=False,
                    **row,
                )
            )
    return pd.DataFrame(rows)


def test_expected_ranges_and_their_units():
    # squared-error metrics get twice the RMSE exponent
    assert expected_range("random", None, "mse")[:2] == (-1.0, -1.0)
    assert expected_range("random", None, "rmse")[:2] == (-0.5, -0.5)
    assert expected_range("mitsuba:independent", None, "mse_corrected")[:2] == (-1.0, -1.0)
    assert expected_range("stratified", None, "rmse")[:2] == (-1.0, -0.5)
    # scrambled Halton is not a base-2 net: its steep end is variance ~N^-2 (Owen 2017)
    lo, hi, cite = expected_range("halton", {"randomization": "owen"}, "mse")
    assert (lo, hi) == (-2.0, -1.0) and "Owen 2017" in cite
    assert expected_range("halton", '{"randomization": "rotation"}', "rmse")[:2] == (-1.0, -0.5)
    # Braaten-Weller's permutations are fixed; the randomized ones are Matousek's
    assert "Matoušek 1998" in expected_range("halton", {"randomization": "permute"}, "mse")[2]
    lo, hi, cite = expected_range("halton_fixed", None, "rmse")
    assert (lo, hi) == (-1.0, 0.0) and "Koksma" in cite
    assert expected_range("halton", {"randomization": "none"}, "rmse")[:2] == (-1.0, 0.0)
    assert "Owen 1997" in expected_range("sobol", None, "mse")[2]
    assert np.isnan(expected_range("flip", None, "mse")[0])  # unknown sampler
    assert np.isnan(expected_range("random", None, "flip")[0])  # no theory for FLIP
    with pytest.raises(ValueError, match="allowed"):
        expected_range("random", None, "psnr")


@pytest.mark.parametrize("floor", [0.0, 0.002])
def test_glm_fit_equals_statsmodels(floor):
    # the hand-written IRLS + CR1 sandwich is statsmodels' GLM(Gamma, log link of mu - floor)
    # with cov_type="cluster": same estimates, standard errors and t(G-1) intervals
    import statsmodels.api as sm

    rng = np.random.default_rng(3)
    lv = np.log([4.0, 8, 16, 32, 64])
    x = np.tile(lv - lv.mean(), 8)
    groups = np.repeat(np.arange(8), 5)
    y = (0.01 * np.exp(-x) + floor) * rng.gamma(2, 0.5, size=x.size)
    X = np.column_stack([np.ones_like(x), x, x**2])
    mine = GLMFit(y, X, groups, floor)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = sm.GLM(y, X, family=sm.families.Gamma(link=_shifted_log_link(floor))).fit(
            cov_type="cluster", cov_kwds={"groups": groups}, use_t=True, start_params=mine.params
        )
    np.testing.assert_allclose(mine.params, ref.params, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(np.sqrt(np.diag(mine.cov)), ref.bse, rtol=1e-6)
    est, lo, hi, _ = mine.ci([0, 1, 0])
    np.testing.assert_allclose([lo, hi], ref.conf_int()[1], rtol=1e-6)
    assert mine.df == 7 == ref.df_resid_inference


def test_known_slope_is_recovered_with_its_interval(rng):
    df = _rows(rng, levels=(4, 8, 16, 32, 64))
    out = fit_curves(df, metrics=("mse", "rmse"))
    assert list(out.columns) == list(CURVE_COLUMNS)
    mse_row = out[out.metric == "mse"].iloc[0]
    rmse_row = out[out.metric == "rmse"].iloc[0]
    assert mse_row.slope_lo <= -1.0 <= mse_row.slope_hi
    assert rmse_row.slope_lo <= -0.5 <= rmse_row.slope_hi
    assert rmse_row.slope == pytest.approx(mse_row.slope / 2)  # rmse = sqrt(E mse)
    assert mse_row.verdict == "as expected" and mse_row.r2 > 0.99
    assert mse_row.n_levels == 5 and mse_row.n_seeds == 8
    assert "cluster-robust by seed" in mse_row.ci_method
    assert mse_row.vs_random == "n/a"  # random itself


def test_too_few_seeds_and_fit_range(rng):
    # 3 seeds: the point slope, no interval, verdict "too few seeds"
    r = fit_curves(_rows(rng, seeds=(0, 1, 2)), metrics=("mse",)).iloc[0]
    assert r.verdict == "too few seeds" and np.isnan(r.slope_lo) and np.isfinite(r.slope)
    assert f">= {MIN_SEEDS}" in r.note
    # the default fit range starts at spp 4: levels 1 and 2 are rendered but not fitted
    df = _rows(rng, levels=(1, 2, 4, 8, 16))
    r = fit_curves(df, metrics=("mse",)).iloc[0]
    assert (r.spp_min, r.fit_spp_min, r.n_levels) == (1, 4, 3)
    r = fit_curves(df, metrics=("mse",), fit_range=(1, 4)).iloc[0]
    assert (r.fit_spp_min, r.fit_spp_max, r.n_levels) == (1, 4, 3)
    # fewer than 3 levels in the range: insufficient data
    r = fit_curves(df, metrics=("mse",), fit_range=(8, None)).iloc[0]
    assert r.verdict == "insufficient data" and "2 spp level(s)" in r.note


def test_faster_and_slower_than_expected(rng):
    fast = fit_curves(_rows(rng, exponent=2.0), metrics=("mse",)).iloc[0]
    assert fast.verdict == "faster than expected" and fast.slope_hi < -1.0
    slow = fit_curves(_rows(rng, sampler="sobol", exponent=0.5), metrics=("mse",)).iloc[0]
    assert (slow.expected_lo, slow.expected_hi) == (-3.0, -1.0)
    assert slow.verdict == "slower than expected"


def test_a_bent_curve_is_inconclusive_not_slower(rng):
    # Expected MSE falls as spp^-1 up to 16 spp and as spp^-2 above: no single rate
    # describes it, and the curvature term says so (p < 0.01) before any verdict
    bend = lambda n: 1.0 if n <= 16 else 16.0 / n**0.5 / 4.0  # noqa: E731
    r = fit_curves(_rows(rng, levels=(4, 8, 16, 32, 64, 128), scale=bend), metrics=("mse",)).iloc[0]
    assert r.verdict == "inconclusive (curved)" and r.curvature_p < 0.01 and r.curvature < 0
    assert "curvature" in r.note
    # a straight curve: the curvature term is not significant
    r = fit_curves(_rows(rng, levels=(4, 8, 16, 32, 64, 128)), metrics=("mse",)).iloc[0]
    assert r.curvature_p > 0.01 and r.verdict == "as expected"


def test_deterministic_sampler_gets_error_and_bias_floor_test(rng):
    df = _rows(rng, sampler="halton_fixed", same_image_for_all_seeds=True)
    r = fit_curves(df, metrics=("rmse",)).iloc[0]
    assert np.isnan(r.slope_lo) and np.isnan(r.slope_hi) and np.isfinite(r.slope)
    assert (r.expected_lo, r.expected_hi) == (-1.0, 0.0)
    assert r.verdict == "deterministic" and r.ci_method.startswith("none") and r.vs_random == "n/a"
    assert r.top_error > 0
    # a fixed bias of 0.05 (bias^2 = 2.5e-3) under noise 0.04/spp: the error stops
    # falling above ~64 spp -> the upper half of the fit levels is flat: bias floor
    bias = 0.05 * np.sign(np.sin(7 * _xx + 3 * _yy))[..., None]
    df = _rows(
        rng, sampler="halton_fixed", levels=(4, 16, 64, 256, 1024, 4096), bias=bias, same_image_for_all_seeds=True
    )
    r = fit_curves(df, metrics=("mse",)).iloc[0]
    assert r.bias_floor and r.verdict == "bias floor" and r.slope_top > -0.25


def test_reference_noise_floor_is_modelled():
    # reference: 8 batches of s.d. 0.04 -> Var[ref] = 2e-4 per value; the renders' own
    # error 0.04/spp falls below it at 256 spp, so the raw MSE flattens while the
    # model A N^s + floor (floor = the reference's variance of the mean) keeps -1
    rng = np.random.default_rng(5)
    ref = Reference.from_batches([MU + 0.04 * rng.normal(size=MU.shape) for _ in range(8)])
    sig = np.full((H, H), 0.2)
    rows = []
    for s in SEEDS8:
        for n in (4, 16, 64, 256):
            x = MU + sig[..., None] / np.sqrt(n) * rng.normal(size=MU.shape)
            row = error_columns(x, ref)
            row.pop("tiles")
            rows.append(dict(scene="s", renderer="r", sampler="random", spp=n, seed=s, **row))
    out = fit_curves(pd.DataFrame(rows), metrics=("mse", "mse_corrected")).set_index("metric")
    raw, corr = out.loc["mse"], out.loc["mse_corrected"]
    assert raw.slope_hi < -0.5 and raw.slope_lo > -0.95 and raw.verdict != "as expected"
    # the reference's one realization is shared by every seed, so its estimation error
    # (the floor is known to ~2 %, 1/sqrt(7 * 3072) relative) is a bias the seed
    # interval cannot contain: within 0.03 of -1, not necessarily inside the interval
    assert corr.slope == pytest.approx(-1.0, abs=0.03)
    assert "256" in corr.reference_noise_levels and "reference noise" in corr.note


def test_non_positive_corrected_levels_are_modelled_not_dropped():
    # measured MSE = floor + 0.01/N (per-seed Gamma noise, 14 % s.d.); the floor's
    # estimate is 1.2e-5 too high, more than the render's own 1e-5 at 1024 spp, so
    # that level's corrected mean is negative.  It stays in the fit, modelled as
    # A N^s + floor (dropping it would select the levels on their outcome).
    rng = np.random.default_rng(2)
    levels = np.array([4, 16, 64, 256, 1024])
    floor, est = 1e-4, 1.12e-4
    rows = [
        dict(
            scene="s",
            renderer="r",
            sampler="random",
            spp=n,
            seed=s,
            mse=floor + 0.01 / n * rng.gamma(50, 1 / 50),
            mse_corrected=0.0,
        )
        for s in SEEDS8
        for n in levels
    ]
    df = pd.DataFrame(rows)
    df["mse_corrected"] = df["mse"] - est
    assert df.loc[df.spp == 1024, "mse_corrected"].mean() < 0
    r = fit_curves(df, metrics=("mse_corrected",)).iloc[0]
    assert r.n_levels == 5 and np.isfinite(r.slope_lo) and r.slope < -1.0
    assert "1024 have a non-positive mean" in r.note and "A N^s + floor" in r.note


def _studies(rng, exponent, sampler="stratified", seeds=SEEDS8):
    a = _rows(rng, sampler=sampler, exponent=exponent, seeds=seeds)
    b = _rows(rng, seeds=seeds)
    return fit_curves(pd.concat([a, b]), metrics=("mse", "rmse")).set_index(["sampler", "metric"])


def test_comparison_with_random(rng):
    # variance N^-1.5 against N^-1: at 32 spp the ratio is 32^-0.5 / (4.. mean) < 1
    out = _studies(rng, 1.5)
    s = out.loc[("stratified", "mse")]
    assert s.vs_random == "better" and s.ratio_hi < 1 and s.diff_hi < 0
    assert s.ratio_lo <= 32**-0.5 <= s.ratio_hi and s.diff_lo <= -0.5 <= s.diff_hi
    # RMSE: the root of the ratio, half the slope difference
    q = out.loc[("stratified", "rmse")]
    assert q.mse_ratio_vs_random == pytest.approx(s.mse_ratio_vs_random**0.5)
    assert q.slope_diff_vs_random == pytest.approx(s.slope_diff_vs_random / 2)
    # the same distribution as random: no better (ratio 1 and difference 0 inside)
    same = _studies(rng, 1.0).loc[("stratified", "mse")]
    assert same.vs_random == "no better" and same.ratio_lo <= 1 <= same.ratio_hi
    assert out.loc[("random", "mse"), "vs_random"] == "n/a"
    # slower than random: worse
    assert _studies(rng, 0.5).loc[("stratified", "mse"), "vs_random"] == "worse"
    # too few seeds: no comparison
    few = _studies(rng, 1.5, seeds=(0, 1, 2)).loc[("stratified", "mse")]
    assert few.vs_random == "n/a" and np.isnan(few.ratio_lo)


def test_artifact_flags_are_bh_corrected_across_a_curves_images():
    # 40 images: one with p = 0.002 among clean ones is not a discovery at FDR 5 %
    # (0.002 > 0.05 / 40); a level whose images all have p = 0.005 is (0.005 <= 0.05 * 8 / 40)
    p = np.full(40, 0.6)
    p[3] = 0.002
    sub = pd.DataFrame({"spp": np.repeat([4, 8, 16, 32, 64], 8), "artifact_p": p})
    assert artifact_summary(sub) == ([], 0.0)
    p[:8] = 0.005
    levels, share = artifact_summary(sub.assign(artifact_p=p))
    assert levels == [4] and share == pytest.approx(8 / 40)
    # rows without p-values fall back to their own flag
    levels, share = artifact_summary(pd.DataFrame({"spp": [4, 4, 8], "artifact_flag": ["True", "False", "no"]}))
    assert levels == [4] and share == pytest.approx(1 / 3)


def test_results_csv_round_trip_gives_the_same_curves(rng, tmp_path):
    # report and check refit from results.csv: strings and NaN params
    df = _rows(rng)
    df.loc[df.spp == 4, "artifact_flag"] = True
    df.to_csv(tmp_path / "results.csv", index=False)
    back = pd.read_csv(tmp_path / "results.csv")
    back["artifact_flag"] = back["artifact_flag"].astype(str)  # worst case: text flags
    a = fit_curves(df, metrics=("mse",))
    b = fit_curves(back, metrics=("mse",))
    for k in ("slope", "slope_lo", "slope_hi", "r2", "curvature_p"):
        assert a[k].iloc[0] == pytest.approx(b[k].iloc[0], rel=1e-6)
    assert b.artifact_levels.iloc[0] == "4" and b.verdict.iloc[0] == a.verdict.iloc[0]


def test_duplicate_renders_count_once(rng):
    df = _rows(rng)
    doubled = pd.concat([df, df[df.spp == 8]])
    a = fit_curves(df, metrics=("mse",)).iloc[0]
    b = fit_curves(doubled, metrics=("mse",)).iloc[0]
    assert a.slope == b.slope and a.slope_lo == b.slope_lo and b.n_seeds == 8


def test_metric_without_theory_and_reproducibility(rng):
    df = _rows(rng)
    df["flip"] = 0.3 / np.sqrt(df["spp"]) * rng.gamma(20, 1 / 20, size=len(df))
    a = fit_curves(df, metrics=("mse", "flip"))
    b = fit_curves(df, metrics=("mse", "flip"))
    pd.testing.assert_frame_equal(a, b)
    f = a.set_index("metric").loc["flip"]
    assert f.verdict == "no expectation" and f.slope == pytest.approx(-0.5, abs=0.05)
    assert set(a.verdict) <= set(VERDICTS)


def test_bad_requests():
    with pytest.raises(ValueError, match="allowed"):
        fit_curves(pd.DataFrame({"scene": [], "renderer": [], "sampler": [], "spp": [], "seed": []}), metrics=("psnr",))
    with pytest.raises(ValueError, match="lacks column"):
        fit_curves(pd.DataFrame({"scene": ["a"]}))
    assert set(METRICS) >= {"mse", "mse_corrected", "rmse", "relmse"}


_CONFIG = """\
experiment: fitcheck
resolution: 8
scenes: [cornell-box]
renderers: [embree]
samplers: [random]
spp: [2, 4, 8, 16]
seeds: {seeds}
reference: {{spp: 64, batches: 4, seed: 1000}}
{fit}
"""


@pytest.mark.parametrize(
    "seeds,fit,message",
    [
        (8, "fit: {spp_min: 8}", "the fit range holds 2 spp level(s) of sampler 'random'"),
        (3, "fit: {spp_min: 2}", "3 seeds are too few for the fits' intervals"),
        (8, "fit: {spp_min: 8, spp_max: 4}", "spp_max (4) is below spp_min (8)"),
    ],
)
def test_bad_fit_requests_are_one_line_errors(tmp_path, capsys, seeds, fit, message):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(_CONFIG.format(seeds=seeds, fit=fit))
    rc = cli.main(["run", str(cfg), "--out", str(tmp_path / "run"), "--no-report"])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and message in err, err
    assert str(cfg) in err and not (tmp_path / "run").exists()


def test_curves_are_keyed_by_label(rng):
    # two configurations of one sampler (the config's labels) are two curves
    a = _rows(rng, sampler="halton", params='{"randomization": "owen"}')
    a["label"] = "halton-owen"
    b = _rows(rng, sampler="halton", params='{"randomization": "none"}', same_image_for_all_seeds=True)
    b["label"] = "halton-none"
    out = fit_curves(pd.concat([a, b]), metrics=("mse",)).set_index("label")
    assert out.loc["halton-owen", "expected_lo"] == -2.0  # scrambled Halton: N^-2 (Owen 2017)
    assert out.loc["halton-none", "expected_hi"] == 0.0
    assert out.loc["halton-none", "verdict"] == "deterministic"  # declared not randomized


def test_rate_verdicts_are_holm_corrected_over_the_runs_curves(rng):
    # p of the distance from the range: < 0.05 exactly when the 95 % interval misses it
    from scipy import stats

    from harness.stats.convergence import _holm_rate_verdicts, rate_p

    q = stats.t.ppf(0.975, 7)
    res = dict(slope=-0.97, _se=0.03 / q * 1.01, _df=7)  # interval just touches -1: p just above 0.05
    assert 0.05 < rate_p(res, -1.0, -1.0) < 0.06
    assert rate_p(dict(res, slope=-1.0), -1.0, -1.0) == 1.0 and np.isnan(rate_p(dict(slope=-1.0), -1, -1))

    def row(p, verdict, metric="mse"):
        return dict(metric=metric, rate_p=p, rate_p_holm=np.nan, verdict=verdict, note="")

    # ci.yaml's checker-plane random (p = 0.043) among 11 curves: not a run-level miss
    out = [row(0.043, "slower than expected")] + [row(1.0, "as expected") for _ in range(10)]
    _holm_rate_verdicts(out)
    assert out[0]["verdict"] == "as expected" and "Holm over the run's 11 mse curves" in out[0]["note"]
    assert out[0]["rate_p_holm"] == pytest.approx(0.473)
    # alone, the same curve keeps the per-curve rule; a clear miss survives the family
    one = [row(0.043, "slower than expected")]
    _holm_rate_verdicts(one)
    assert one[0]["verdict"] == "slower than expected"
    big = [row(1e-6, "faster than expected")] + [row(0.5, "as expected") for _ in range(20)]
    _holm_rate_verdicts(big)
    assert big[0]["verdict"] == "faster than expected"
    # families are per metric: another metric's curves do not dilute this one
    mixed = [row(0.01, "slower than expected", "mse")] + [row(1.0, "as expected", "relmse") for _ in range(9)]
    _holm_rate_verdicts(mixed)
    assert mixed[0]["verdict"] == "slower than expected"
    # through fit_curves: a curve steeper than its theory is still called so
    fast = fit_curves(_rows(rng, exponent=2.0), metrics=("mse",)).iloc[0]
    assert fast.verdict == "faster than expected" and fast.rate_p < 0.05 and fast.rate_p_holm == fast.rate_p
