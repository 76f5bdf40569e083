"""Known-answer tests of the structured-artifact statistics (harness.metrics.artifacts).

Every statistical test fixes its seeds; tolerances are stated with their origin.
"""

import numpy as np
import pytest
from scipy import ndimage, stats

from harness.metrics import artifacts as A


def _white(rng, shape):
    return rng.normal(size=shape)


def test_parseval_mean_periodogram_equals_mean_square(rng):
    # Parseval: sum |DFT e|^2 = N sum e^2, so with P = |DFT|^2 / N, mean(P) = mean(e^2).
    # Only float64 rounding separates the two sides (~1e-15 relative).
    for shape in [(64, 64), (48, 80), (33, 17)]:
        e = rng.normal(size=shape) + 0.3  # a DC offset too: it is part of both sides
        P = A.periodogram(e)
        assert P.shape == shape
        np.testing.assert_allclose(P.mean(), np.mean(e**2), rtol=1e-12)


def test_white_noise_has_flat_spectrum_within_one_over_sqrt_m(rng):
    # White noise of variance s2: each ring averages M independent ordinates that are
    # s2 * Exp(1), so ring mean / s2 has mean 1 and standard deviation 1/sqrt(M).
    e = _white(rng, (128, 128))
    s2 = e.var()
    f, p, M = A.radial_spectrum(e)
    assert f[0] == pytest.approx(1 / 128) and f[-1] == pytest.approx(0.5)
    dev = (p / s2 - 1.0) * np.sqrt(M)  # ~ N(0, 1) per ring
    # 64 rings: |dev| <= 4 for all is a 4-sigma band (P(any exceed) ~ 0.4 %)
    assert np.all(np.abs(dev) <= 4.0), dev.max()
    # their spread is 1 within the sampling error of a 64-value std (1/sqrt(128) ~ 0.09; 3 sigma)
    assert 0.73 <= dev.std() <= 1.27
    assert abs(dev.mean()) <= 3.0 / np.sqrt(dev.size)


def test_error_spectrum_is_radial_spectrum_without_counts(rng):
    e = _white(rng, (32, 32))
    f1, p1 = A.error_spectrum(e)
    f2, p2, _ = A.radial_spectrum(e)
    np.testing.assert_array_equal(f1, f2)
    np.testing.assert_array_equal(p1, p2)


@pytest.mark.parametrize("H,W,T", [(64, 64, 8), (48, 64, 16), (64, 64, 4)])
def test_tiled_pattern_has_power_only_at_multiples_of_w_over_t(rng, H, W, T):
    # A field periodic with period T in both axes has DFT support only on the lattice
    # k_x = m W/T, k_y = n H/T (exact up to float64 rounding, ~1e-28 of the peak power).
    tile = rng.normal(size=(T, T))
    e = np.tile(tile, (H // T, W // T))
    P = A.periodogram(e)
    ky, kx = np.nonzero(P > 1e-20 * P.max())
    assert np.all(kx % (W // T) == 0) and np.all(ky % (H // T) == 0)
    assert len(kx) > 1  # and the pattern has some harmonics
    # the peak score sees it through additive white noise of equal power
    s = A.artifact_stats(e / e.std() + rng.normal(size=(H, W)), seed=1)
    assert s["peak_score_flag"] and s["artifact_flag"]


def test_sinusoid_peak_is_at_its_frequency(rng):
    # a pure horizontal sinusoid of period 8 on 64 columns: the radial spectrum's maximum
    # is in ring 64/8 = 8, i.e. at 1/8 cycles/pixel.
    x = np.arange(64)
    e = np.sin(2 * np.pi * x / 8)[None, :] * np.ones((64, 1)) + 0.1 * rng.normal(size=(64, 64))
    f, p = A.error_spectrum(e)
    assert f[np.argmax(p)] == pytest.approx(1 / 8)


def test_lowfreq_ratio_closed_forms():
    # all power of a period-16 sinusoid sits at 1/16 < 1/8 cycles/pixel: the power share
    # below the cut-off is 1, so the ratio is 1 / (ordinate share); a period-4 sinusoid
    # (1/4 cycles/pixel) has none there: ratio 0.  Exact up to rounding.
    x = np.arange(64)
    lay = A._Layout(64, 64)
    low = np.cos(2 * np.pi * x / 16)[None, :] * np.ones((64, 1))
    high = np.cos(2 * np.pi * x / 4)[None, :] * np.ones((64, 1))
    assert A.artifact_stats(low, keep_null=False)["lowfreq_ratio"] == pytest.approx(1 / lay.low_share)
    assert A.artifact_stats(high, keep_null=False)["lowfreq_ratio"] == pytest.approx(0.0, abs=1e-9)
    # the ordinate share is the fraction of half-plane ordinates inside radius 1/8:
    # ~ (pi/8^2)/1 of the unit frequency square (area argument), within lattice error
    assert lay.low_share == pytest.approx(np.pi / 64, rel=0.15)


def test_moran_z_of_iid_noise_within_3_in_99_percent_of_trials():
    # Under the randomization null z is ~N(0, 1): P(|z| > 3) = 0.27 %.  In 300 trials more
    # than 3 exceedances (1 %) has probability ~1 % at that rate; fixed seed, deterministic.
    rng = np.random.default_rng(2024)
    zs = np.array([A.moran(rng.standard_t(5, size=(32, 32)))["z"] for _ in range(300)])
    assert np.mean(np.abs(zs) <= 3.0) >= 0.99
    assert abs(zs.mean()) < 4 / np.sqrt(300) and 0.85 < zs.std() < 1.15


def test_moran_moments_match_the_permutation_distribution():
    # Cliff & Ord's randomization mean and variance of I are the moments of I over all
    # permutations of the pixels; 4000 shuffles estimate them with relative s.e.
    # sqrt(2/4000) = 2.2 % on the variance (tolerance 10 %, ~4.5 s.e.).
    rng = np.random.default_rng(3)
    e = rng.exponential(size=(32, 32))  # skewed: the kurtosis term matters
    m = A.moran(e)
    null = A.artifact_stats(e, seed=4, null="shuffle", n_null=4000)["null_samples"]["moran_i"]
    assert m["expected"] == pytest.approx(-1 / (32 * 32 - 1))
    assert null.mean() == pytest.approx(m["expected"], abs=4 * np.sqrt(m["variance"] / 4000))
    assert null.var() == pytest.approx(m["variance"], rel=0.10)


def test_white_noise_statistics_sit_at_their_closed_forms(rng):
    e = _white(rng, (128, 128))
    s = A.artifact_stats(e, seed=0)
    # E[log Exp(1)] = -gamma, so the flatness of K ~ 8192 exponential ordinates is
    # exp(-gamma) = 0.5615 with s.d. ~ 0.5615 * (pi/sqrt 6)/sqrt(K) ~ 0.008 (tolerance 0.03)
    assert s["spectral_flatness"] == pytest.approx(np.exp(-np.euler_gamma), abs=0.03)
    # low-band power share / ordinate share = 1 with s.d. ~ 1/sqrt(n_low ~ 100) (tolerance 0.4)
    assert s["lowfreq_ratio"] == pytest.approx(1.0, abs=0.4)
    # lag-1 autocorrelation of white noise: s.d. 1/sqrt(N) = 0.008; max of two (tolerance 0.04)
    assert abs(s["autocorr_lag1"]) < 0.04
    assert not s["artifact_flag"] and s["artifact_metrics"] == ""


def test_smooth_error_is_flagged_by_correlation_and_low_frequency(rng):
    # Gaussian-blurred noise (sigma = 1.5 px): lag-1 correlation ~0.9, power at low
    # frequencies -- what a pixel-shared sequence produces.
    e = ndimage.gaussian_filter(_white(rng, (64, 64)), 1.5)
    s = A.artifact_stats(e, seed=0)
    for k in ("autocorr_lag1", "moran_i", "lowfreq_ratio", "spectral_flatness"):
        assert s[f"{k}_flag"], k
    assert s["autocorr_lag1"] > 0.8
    assert s["moran_z"] > 20 and s["moran_z_null"] > 20


def test_blue_noise_error_is_not_flagged_as_low_frequency(rng):
    # high-passed noise has little low-frequency power: desirable, not an artifact,
    # and lowfreq_ratio is a one-sided (high) test.
    w = _white(rng, (64, 64))
    e = w - ndimage.gaussian_filter(w, 2.0)
    s = A.artifact_stats(e, seed=0)
    assert s["lowfreq_ratio"] < 0.5
    assert not s["lowfreq_ratio_flag"] and not s["moran_i_flag"]


def _hetero(rng, H=32):
    # independent, zero-mean, skewed, with the variance map of a soft shadow: a
    # 4-sample Bernoulli visibility estimate, exact (zero error) in the umbra and the
    # lit region, noisy only in a slanted penumbra band 20 % of the image wide
    yy, xx = np.mgrid[0:H, 0:H] / H
    p = np.clip((xx - 0.25 - 0.3 * yy) / 0.2, 0, 1)
    return rng.binomial(4, p) / 4.0 - p


def _hetero_sigma(H=32):
    yy, xx = np.mgrid[0:H, 0:H] / H
    p = np.clip((xx - 0.25 - 0.3 * yy) / 0.2, 0, 1)
    return np.sqrt(p * (1 - p) / 4)


def test_studentized_shuffle_null_is_calibrated_under_heteroscedastic_skewed_noise():
    # Monte Carlo p-values of an exact test are uniform under H0; KS on 200 p-values
    # (resolution 1/200, which moves the KS distance by <= 0.005 << the 0.12 critical
    # value) must not reject at 0.1 %.  The field is studentized by its per-pixel s.d.;
    # the umbra and lit pixels (zero variance) keep their place under the shuffle.
    rng = np.random.default_rng(11)
    ps = {k: [] for k in A.STATISTICS}
    sig = _hetero_sigma()
    for t in range(200):
        s = A.artifact_stats(_hetero(rng), seed=t, n_null=199, keep_null=False, sequential=False, sigma=sig)
        for k in A.STATISTICS:
            ps[k].append(s[f"{k}_p"])
    for k, v in ps.items():
        assert stats.kstest(v, "uniform").pvalue > 1e-3, k


def test_raw_shuffle_is_too_narrow_and_signflip_wrong_under_skew():
    # Why the field is studentized: shuffling the raw error treats pixels as
    # exchangeable, and under the variance map above it shrinks the null of Moran's I
    # by E[s^4]/E[s^2]^2 ~ 1/(band share) ~ 5, so far more than 1 % of independent
    # fields reach p <= 0.01 (measured 21 %; asserted > 10 %).  Studentized, < 3 %
    # (binomial spread of 1 % in 200 trials: s.d. 0.7 %).
    rng = np.random.default_rng(12)
    raw, stu = [], []
    sig = _hetero_sigma()
    for t in range(200):
        e = _hetero(rng)
        raw.append(A.artifact_stats(e, seed=t, n_null=199, keep_null=False, sequential=False)["moran_i_p"])
        stu.append(A.artifact_stats(e, seed=t, n_null=199, keep_null=False, sequential=False, sigma=sig)["moran_i_p"])
    assert np.mean(np.array(raw) <= 0.01) > 0.10
    assert np.mean(np.array(stu) <= 0.01) < 0.03


def _bernoulli(rng, H=32):
    return (rng.random((H, H)) < 0.03) - 0.03


def test_signflip_null_over_flags_skewed_independent_fields():
    # independent Bernoulli(0.03) errors: two rare positive values side by side raise
    # the lag-1 statistics, and a sign flip makes half of such pairs negative, so its
    # null is too narrow (measured ~5 % flagged instead of <= 0.5 %); the shuffle keeps
    # every value and is exact for an iid field.  300 fields: > 2 % vs <= 1.5 %.
    rng = np.random.default_rng(21)
    fields = [_bernoulli(rng) for _ in range(300)]
    flip = np.mean(
        [A.artifact_stats(e, seed=t, null="signflip", keep_null=False)["artifact_flag"] for t, e in enumerate(fields)]
    )
    shuf = np.mean([A.artifact_stats(e, seed=t, keep_null=False)["artifact_flag"] for t, e in enumerate(fields)])
    assert flip > 0.02 and shuf <= 0.015, (flip, shuf)


def test_family_rate_is_bounded_and_reported():
    s = A.artifact_stats(np.random.default_rng(0).normal(size=(16, 16)), seed=0)
    assert s["n_null"] == 999 and s["null"] == "shuffle" and not s["studentized"]
    # Holm over five Monte Carlo p-values: a flag needs one statistic beyond all 999
    # resamples (p = 0.001, Holm-adjusted 0.005 = the image level)
    assert s["family_alpha"] == pytest.approx(0.005)
    assert s["artifact_p"] == pytest.approx(min(s[f"{k}_p_holm"] for k in A.STATISTICS))
    assert set(s["null_samples"]) == set(A.STATISTICS)
    assert all(v.shape == (999,) for v in s["null_samples"].values())


@pytest.mark.slow
def test_independent_fields_false_positive_rate_below_one_percent():
    # 1000 heteroscedastic independent fields (studentized) and 1000 Bernoulli(0.03)
    # fields at the default 999 resamples: the family rate is <= 0.5 % by Holm, so ~5
    # flags are expected at most; more than 10 (1 %) has probability ~1.4 % at 0.5 %
    # and would signal miscalibration (fixed seeds: the outcome is deterministic).
    rng = np.random.default_rng(99)
    sig = _hetero_sigma()
    flags = sum(
        A.artifact_stats(_hetero(rng), seed=t, keep_null=False, sigma=sig)["artifact_flag"] for t in range(1000)
    )
    assert flags <= 10
    flags = sum(A.artifact_stats(_bernoulli(rng), seed=t, keep_null=False)["artifact_flag"] for t in range(1000))
    assert flags <= 10


def test_sequential_test_gives_the_full_tests_flags(rng):
    # stopping once every statistic has met one resample at least as extreme cannot
    # change a flag (a flag needs all 999 below it): a property, checked on clean and
    # mildly structured fields near the threshold
    drawn = []
    for t in range(30):
        e = rng.normal(size=(32, 32))
        if t % 3 == 0:
            e = ndimage.gaussian_filter(e, 0.6)
        a = A.artifact_stats(e, seed=t, keep_null=False)
        b = A.artifact_stats(e, seed=t, keep_null=False, sequential=False)
        assert [a[f"{k}_flag"] for k in A.STATISTICS] == [b[f"{k}_flag"] for k in A.STATISTICS]
        assert b["n_null_drawn"] == 999
        drawn.append(a["n_null_drawn"])
    assert min(drawn) == A.FIRST_BATCH and max(drawn) == 999


def test_flags_are_reproducible_for_a_fixed_seed(rng):
    e = rng.normal(size=(32, 32))
    a = A.artifact_stats(e, seed=5, keep_null=False)
    b = A.artifact_stats(e, seed=5, keep_null=False)
    assert {k: a[k] for k in a if k != "spectrum"} == {k: b[k] for k in b if k != "spectrum"}


def test_rgb_error_is_reduced_to_luminance(rng):
    from harness.images import luminance

    r = rng.random((8, 8, 3))
    # Rec.709 luminance weights sum to 1: a grey offset of 0.5 has Y = 0.5
    np.testing.assert_allclose(A.error_image(r + 0.5, r), 0.5, atol=1e-4)
    e = rng.normal(size=(32, 32, 3))
    a = A.artifact_stats(e, seed=0, keep_null=False)
    b = A.artifact_stats(luminance(e), seed=0, keep_null=False)
    assert a["moran_i"] == pytest.approx(b["moran_i"])


def test_constant_error_has_no_structure():
    # a render equal to its reference: every statistic is undefined, nothing is flagged
    s = A.artifact_stats(np.full((16, 16), 0.25), seed=0, keep_null=False)
    assert not s["artifact_flag"]
    assert all(np.isnan(s[k]) and np.isnan(s[f"{k}_p"]) for k in A.STATISTICS)


def test_tiny_images_leave_undefined_statistics_unflagged(rng):
    # 8x8: no ordinate below 1/8 cycles/pixel besides DC, and no ring of >= 8
    # ordinates -- those statistics are NaN, never flagged; the rest still work
    s = A.artifact_stats(rng.normal(size=(8, 8)), seed=0, keep_null=False)
    assert np.isnan(s["lowfreq_ratio"]) and not s["lowfreq_ratio_flag"]
    assert np.isfinite(s["moran_i"]) and np.isfinite(s["spectral_flatness"])


def test_bad_input_is_rejected(rng):
    with pytest.raises(ValueError, match="too small"):
        A.artifact_stats(np.zeros((2, 8)))
    with pytest.raises(ValueError, match="error image"):
        A.artifact_stats(np.zeros((8, 8, 2)))
    with pytest.raises(ValueError, match="allowed"):
        A.artifact_stats(np.zeros((8, 8)), null="bootstrap")


def test_error_image_counts_a_nonfinite_channel_as_zero_error(rng):
    # the metrics' rule (error.py: a non-finite channel takes the reference's value), shared by
    # the artifact statistics and the report's error maps: the other channels still count
    from harness.images import luminance
    from harness.metrics import compute_row

    r = rng.random((8, 8, 3))
    x = r + 0.25
    x[2, 3, 1] = np.inf
    x[5, 5, 0] = np.nan
    d = np.full_like(r, 0.25)
    d[2, 3, 1] = d[5, 5, 0] = 0.0
    # (r + 0.25) - r is 0.25 up to one rounding: 1e-12 is far below any real difference
    np.testing.assert_allclose(A.error_image(x, r), luminance(d), rtol=1e-12)
    row = compute_row(x.astype(np.float32), r.astype(np.float32), n_null=99)
    assert row["nonfinite_pixels"] == 2


def test_holm_adjust_equals_statsmodels():
    """The hand-written Holm step-down (statsmodels' calls gc.collect() per call) gives
    statsmodels' adjusted p-values to the last bit on random, tied and clipped inputs."""
    from statsmodels.stats.multitest import multipletests

    from harness.stats.multitest import holm_adjust

    rng = np.random.default_rng(7)
    cases = [rng.uniform(size=k) for k in (1, 2, 5, 6, 30)]
    cases += [np.array([0.001, 0.001, 0.2, 0.2, 0.9]), np.array([0.3, 0.5, 0.9, 0.99]), rng.uniform(0, 1e-3, size=6)]
    for p in cases:
        rej, adj = multipletests(p, alpha=0.05, method="holm")[:2]
        np.testing.assert_array_equal(holm_adjust(p), adj)
        np.testing.assert_array_equal(holm_adjust(p) <= 0.05, rej)


def test_shuffle_null_permutes_active_pixels_only_and_is_seeded(rng):
    # each resample is a permutation of the active pixels' values (same multiset), the
    # inactive pixels keep their place, and resample r depends only on (seed, r): the
    # sequential test's first batch equals the first rows of a full draw
    e = rng.normal(size=(16, 16))
    active = rng.random((16, 16)) < 0.6
    full = np.concatenate(list(A._null_batches(e, 300, np.random.default_rng(3), "shuffle", active)))
    assert full.shape == (300, 16, 16)
    e32 = e.astype(np.float32)
    for b in full[:50]:
        np.testing.assert_array_equal(b[~active], e32[~active])
        np.testing.assert_array_equal(np.sort(b[active]), np.sort(e32[active]))
    first = next(A._null_batches(e, 999, np.random.default_rng(3), "shuffle", active))
    np.testing.assert_array_equal(first, full[: A.FIRST_BATCH])
    # positions are uniform: over 300 shuffles a value lands on each active pixel ~300/k
    # times; a chi-square over the active pixels of where pixel 0's value went
    src = np.flatnonzero(active.ravel())[0]
    hits = (full.reshape(300, -1)[:, active.ravel()] == e32.ravel()[src]).sum(axis=0)
    assert stats.chisquare(hits).pvalue > 1e-3
