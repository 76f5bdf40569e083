"""Convergence fits (harness.convergence) on synthetic curves with known slopes."""
import json

import numpy as np
import pandas as pd
import pytest

from harness.convergence import CURVE_COLUMNS, METRICS, _verdict, expected_range, fit_curves
from harness.metrics import Reference, error_columns

H = 32
_yy, _xx = np.mgrid[0:H, 0:H] / H
SIGMA = 0.05 + 0.4 * _xx * _yy          # heteroscedastic, as render noise is
MU = np.stack([0.2 + 0.6 * _xx, 0.5 + 0.0 * _xx, 0.8 - 0.5 * _yy], axis=-1)


def _rows(rng, *, sampler="random", levels=(4, 8, 16, 32), seeds=(0, 1, 2), exponent=1.0,
          reference=None, bias=None, params="", same_image_for_all_seeds=False):
    """Rows whose expected MSE is ~ spp^-exponent (noise s.d. SIGMA * spp^(-exponent/2))."""
    ref = reference if reference is not None else Reference(MU, np.zeros_like(MU), spp=0, batches=0)
    rows = []
    for s in seeds:
        for n in levels:
            g = np.random.default_rng([0 if same_image_for_all_seeds else s, n, 7]) \
                if same_image_for_all_seeds else rng
            x = MU + SIGMA[..., None] * n ** (-exponent / 2) * g.normal(size=MU.shape)
            if bias is not None:
                x = x + bias
            row = error_columns(x, ref)
            row["tiles"] = json.dumps(row["tiles"])
            rows.append(dict(scene="synthetic", renderer="numpy", sampler=sampler, sampler_params=params,
                             spp=n, seed=s, artifact_flag=False, **row))
    return pd.DataFrame(rows)


def test_expected_ranges_and_their_units():
    # squared-error metrics get twice the RMSE exponent
    assert expected_range("random", None, "mse")[:2] == (-1.0, -1.0)
    assert expected_range("random", None, "rmse")[:2] == (-0.5, -0.5)
    assert expected_range("mitsuba:independent", None, "mse_corrected")[:2] == (-1.0, -1.0)
    assert expected_range("stratified", None, "rmse")[:2] == (-1.0, -0.5)
    assert expected_range("halton", {"randomization": "owen"}, "mse")[:2] == (-2.0, -1.0)  # Owen 2017: not N^-3
    assert expected_range("halton", '{"randomization": "rotation"}', "rmse")[:2] == (-1.0, -0.5)
    lo, hi, cite = expected_range("halton_fixed", None, "rmse")
    assert (lo, hi) == (-1.0, 0.0) and "Koksma" in cite
    assert expected_range("halton", {"randomization": "none"}, "rmse")[:2] == (-1.0, 0.0)
    assert "Owen 1997" in expected_range("sobol", None, "mse")[2]
    assert np.isnan(expected_range("flip", None, "mse")[0])          # unknown sampler
    assert np.isnan(expected_range("random", None, "flip")[0])       # no theory for FLIP
    with pytest.raises(ValueError, match="allowed"):
        expected_range("random", None, "psnr")


def test_known_slope_is_recovered_with_its_interval(rng):
    df = _rows(rng, levels=(4, 8, 16, 32, 64))
    out = fit_curves(df, metrics=("mse", "rmse"))
    assert list(out.columns) == list(CURVE_COLUMNS)
    mse_row = out[out.metric == "mse"].iloc[0]
    rmse_row = out[out.metric == "rmse"].iloc[0]
    assert mse_row.slope_lo <= -1.0 <= mse_row.slope_hi
    assert rmse_row.slope_lo <= -0.5 <= rmse_row.slope_hi
    assert rmse_row.slope == pytest.approx(mse_row.slope / 2)      # rmse = sqrt(mean mse)
    assert mse_row.verdict == "as expected" and mse_row.r2 > 0.99
    assert mse_row.n_levels == 5 and mse_row.n_seeds == 3
    assert mse_row.ci_method == "bootstrap seeds x tiles"


@pytest.mark.parametrize("seeds,trials,min_cover", [((0, 1, 2), 100, 88), ((0,), 60, 48)])
def test_interval_coverage_on_synthetic_curves(seeds, trials, min_cover):
    # independent synthetic studies with true MSE slope -1 (4 levels).  A 95 % interval
    # covers in ~95 % of them; Binomial(100, .95) < 88 has probability 0.2 %.  One seed
    # leans on the 64-tile bootstrap alone, which under-covers a little (measured 91 %),
    # so its bound is 48 of 60 (Binomial(60, .91) < 48: 0.6 %).
    rng = np.random.default_rng(100 + len(seeds))
    cover = 0
    for _ in range(trials):
        r = fit_curves(_rows(rng, seeds=seeds), metrics=("mse",), n_boot=400).iloc[0]
        cover += r.slope_lo <= -1.0 <= r.slope_hi
    assert cover >= min_cover


def test_reference_noise_correction_recovers_the_slope_where_raw_mse_flattens():
    # reference: 8 batches of s.d. 0.04 -> Var[ref] = 2e-4 per value; renders' own
    # variance 0.04/spp falls below it at 256 spp, so the raw MSE flattens
    # (slope ~ -0.8) while the corrected MSE keeps the true -1.
    rng = np.random.default_rng(5)
    ref = Reference.from_batches([MU + 0.04 * rng.normal(size=MU.shape) for _ in range(8)])
    sig = np.full((H, H), 0.2)
    rows = []
    for s in (0, 1, 2):
        for n in (4, 16, 64, 256):
            x = MU + sig[..., None] / np.sqrt(n) * rng.normal(size=MU.shape)
            row = error_columns(x, ref)
            row["tiles"] = json.dumps(row["tiles"])
            rows.append(dict(scene="s", renderer="r", sampler="random", spp=n, seed=s, **row))
    out = fit_curves(pd.DataFrame(rows), metrics=("mse", "mse_corrected")).set_index("metric")
    raw, corr = out.loc["mse"], out.loc["mse_corrected"]
    assert raw.slope_lo > -0.9 and raw.verdict in ("slower than expected", "bias floor")
    assert corr.slope_lo <= -1.0 <= corr.slope_hi and corr.verdict == "as expected"
    assert "256" in corr.reference_noise_levels and "reference noise" in corr.note


def test_faster_and_slower_than_expected(rng):
    fast = fit_curves(_rows(rng, exponent=2.0), metrics=("mse",)).iloc[0]
    assert fast.verdict == "faster than expected" and fast.slope_hi < -1.0
    slow = fit_curves(_rows(rng, sampler="sobol", exponent=0.5), metrics=("mse",)).iloc[0]
    assert (slow.expected_lo, slow.expected_hi) == (-3.0, -1.0)
    assert slow.verdict == "slower than expected"


def test_bias_floor(rng):
    # a fixed bias of 0.05 (bias^2 = 2.5e-3) under noise 0.04/spp: the error stops
    # falling once 0.04/spp << 2.5e-3, i.e. above ~64 spp
    bias = 0.05 * np.sign(np.sin(7 * _xx + 3 * _yy))[..., None]
    df = _rows(rng, levels=(4, 16, 64, 256, 1024, 4096), bias=bias)
    r = fit_curves(df, metrics=("mse",)).iloc[0]
    assert r.bias_floor and r.verdict == "bias floor"
    assert r.slope_top > -0.2


def test_seed_independent_sampler_gets_a_tile_interval(rng):
    df = _rows(rng, sampler="halton_fixed", same_image_for_all_seeds=True)
    r = fit_curves(df, metrics=("rmse",)).iloc[0]
    assert np.isfinite(r.slope_lo) and r.slope_lo < r.slope < r.slope_hi
    assert (r.expected_lo, r.expected_hi) == (-1.0, 0.0)
    assert "tiles only" in r.note


def test_curves_are_keyed_by_label(rng):
    # two configurations of one sampler (the config's labels) are two curves
    a = _rows(rng, sampler="halton", params='{"randomization": "owen"}')
    a["label"] = "halton-owen"
    b = _rows(rng, sampler="halton", params='{"randomization": "none"}', same_image_for_all_seeds=True)
    b["label"] = "halton-none"
    out = fit_curves(pd.concat([a, b]), metrics=("mse",)).set_index("label")
    assert out.loc["halton-owen", "expected_lo"] == -2.0   # scrambled Halton: N^-2 (Owen 2017)
    assert out.loc["halton-none", "expected_hi"] == 0.0
    assert "tiles only" in out.loc["halton-none", "note"]


def test_artifact_flag_and_insufficient_data(rng):
    df = _rows(rng)
    df.loc[df.spp == 4, "artifact_flag"] = True
    r = fit_curves(df, metrics=("mse",)).iloc[0]
    assert r.artifact_flag and r.artifact_levels == "4"
    one = fit_curves(df[df.spp == 8], metrics=("mse",)).iloc[0]
    assert one.verdict == "insufficient data"


def test_results_csv_round_trip_gives_the_same_curves(rng, tmp_path):
    # report and check refit from results.csv: strings, NaN params and JSON tiles
    df = _rows(rng)
    df.loc[df.spp == 4, "artifact_flag"] = True
    df.to_csv(tmp_path / "results.csv", index=False)
    back = pd.read_csv(tmp_path / "results.csv")
    back["artifact_flag"] = back["artifact_flag"].astype(str)       # worst case: text flags
    a = fit_curves(df, metrics=("mse",))
    b = fit_curves(back, metrics=("mse",))
    for k in ("slope", "slope_lo", "slope_hi", "r2"):
        assert a[k].iloc[0] == pytest.approx(b[k].iloc[0], rel=1e-6)
    assert b.artifact_levels.iloc[0] == "4" and b.verdict.iloc[0] == a.verdict.iloc[0]


def test_duplicate_renders_count_once(rng):
    df = _rows(rng)
    doubled = pd.concat([df, df[df.spp == 8]])
    a = fit_curves(df, metrics=("mse",)).iloc[0]
    b = fit_curves(doubled, metrics=("mse",)).iloc[0]
    assert a.slope == b.slope and a.slope_lo == b.slope_lo and b.n_seeds == 3


def test_metric_without_theory_and_reproducibility(rng):
    df = _rows(rng)
    df["flip"] = 0.3 / np.sqrt(df["spp"])
    a = fit_curves(df, metrics=("mse", "flip"))
    b = fit_curves(df, metrics=("mse", "flip"))
    pd.testing.assert_frame_equal(a, b)
    f = a.set_index("metric").loc["flip"]
    assert f.verdict == "no expectation" and f.slope == pytest.approx(-0.5)


def test_bad_requests():
    with pytest.raises(ValueError, match="allowed"):
        fit_curves(pd.DataFrame({"scene": [], "renderer": [], "sampler": [], "spp": [], "seed": []}),
                   metrics=("psnr",))
    with pytest.raises(ValueError, match="lacks column"):
        fit_curves(pd.DataFrame({"scene": ["a"]}))
    assert set(METRICS) >= {"mse", "mse_corrected", "rmse", "relmse"}


def test_pre_asymptotic_curve_is_not_called_slower(rng):
    # Expected MSE ~ f(spp) / spp with a deficit f < 1 at the lowest levels: how a heavy-tailed
    # error looks at a few spp (the few rare large errors mostly not drawn yet).  Over all
    # levels the slope is flatter than -1 with an interval that misses it; over the upper
    # half (spp >= 8, f = 1) it is -1.  That is "pre-asymptotic", with a note saying so.
    deficit = {1: 0.3, 2: 0.5, 4: 0.8}
    rows = []
    ref = Reference(MU, np.zeros_like(MU), spp=0, batches=0)
    for s in (0, 1, 2):
        for n in (1, 2, 4, 8, 16, 32, 64):
            x = MU + SIGMA[..., None] * np.sqrt(deficit.get(n, 1.0) / n) * rng.normal(size=MU.shape)
            row = error_columns(x, ref)
            row["tiles"] = json.dumps(row["tiles"])
            rows.append(dict(scene="s", renderer="r", sampler="random", sampler_params="", spp=n, seed=s,
                             artifact_flag=False, **row))
    r = fit_curves(pd.DataFrame(rows), metrics=("mse",)).iloc[0]
    assert r.slope_hi < -1.0 + 0.5 and r.slope_lo > -1.0        # the full fit misses -1 ...
    assert r.slope_top_lo <= -1.0 <= r.slope_top_hi              # ... the upper half covers it
    assert r.verdict == "pre-asymptotic" and "spp >= 8" in r.note
    # a curve that bends *away* from the range over the upper half stays "slower than expected"
    res = dict(n_levels=7, slope=-0.8, slope_lo=-0.85, slope_hi=-0.75, slope_top=-0.6,
               slope_top_lo=-1.2, slope_top_hi=-0.1, bias_floor=False)
    assert _verdict(res, -1.0, -1.0) == "slower than expected"
    assert _verdict(dict(res, slope_top=-0.95), -1.0, -1.0) == "pre-asymptotic"
    assert _verdict(dict(res, slope_top=-0.95, slope_top_lo=-0.9), -1.0, -1.0) == "slower than expected"
