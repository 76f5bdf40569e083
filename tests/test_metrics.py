"""Image error metrics and the reference-noise correction (harness.metrics)."""

import json

import numpy as np
import pytest

from harness.images import Image
from harness.metrics import (
    REF_NOISE_MAX_SHARE,
    RELMSE_EPS,
    ROW_COLUMNS,
    SSIM_SETTINGS,
    Reference,
    compute_row,
    error_columns,
    flip,
    mse,
    mse_corrected,
    relmse,
    rmse,
    ssim,
)


def test_mse_rmse_relmse_on_a_toy_array_by_hand():
    # one pixel pair, three channels; every number is worked out below
    x = np.array([[[1.0, 0.5, 0.0], [0.2, 0.2, 0.2]]])
    r = np.array([[[0.5, 0.5, 0.1], [0.0, 0.2, 0.4]]])
    d2 = [0.25, 0.0, 0.01, 0.04, 0.0, 0.04]
    assert mse(x, r) == pytest.approx(sum(d2) / 6)  # 0.34 / 6
    assert rmse(x, r) == pytest.approx(np.sqrt(0.34 / 6))
    # relMSE = mean(d2 / (r^2 + 0.01)):
    #   0.25/0.26, 0/0.26, 0.01/0.02, 0.04/0.01, 0/0.05, 0.04/0.17
    by_hand = (0.25 / 0.26 + 0.0 + 0.5 + 4.0 + 0.0 + 0.04 / 0.17) / 6
    assert RELMSE_EPS == 1e-2
    assert relmse(x, r) == pytest.approx(by_hand, rel=1e-12)


def _camera_pair():
    # scikit-image's own published check: data.camera() plus N(0, 20^2) noise drawn with
    # the legacy global RandomState(5), clipped and cast to uint8, exactly as in
    # skimage/metrics/tests/test_structural_similarity.py
    from skimage import data

    state = np.random.RandomState(5)
    cam = data.camera()
    noisy = np.clip(cam + 20.0 * state.randn(*cam.shape), 0, 255).astype(cam.dtype)
    return cam, noisy


def test_ssim_settings_reproduce_the_published_ipol_value():
    from skimage.metrics import structural_similarity

    cam, noisy = _camera_pair()
    wang = {k: SSIM_SETTINGS[k] for k in ("gaussian_weights", "sigma", "use_sample_covariance")}
    # 0.357959091663361: IPOL imdiff (Wang et al.'s Gaussian-window SSIM), quoted in
    # scikit-image's test-suite, which checks it to 3 decimals
    assert structural_similarity(cam, noisy, **wang) == pytest.approx(0.357959091663361, abs=1e-3)
    assert wang == {"gaussian_weights": True, "sigma": 1.5, "use_sample_covariance": False}


def test_ssim_of_identical_images_is_one_and_drops_with_noise(rng):
    img = rng.random((32, 32, 3)) * 0.8
    assert ssim(img, img) == 1.0
    noisy = img + 0.05 * rng.normal(size=img.shape)
    noisier = img + 0.2 * rng.normal(size=img.shape)
    assert 1.0 > ssim(noisy, img) > ssim(noisier, img)


def test_ssim_uses_the_fixed_display_transform(rng):
    # values above 1 after exposure clamp to white: two images that differ only above
    # the clamp are identical on the display and have SSIM 1
    a = rng.random((16, 16, 3))
    b = a.copy()
    a[a > 0.7] = 3.0
    b[b > 0.7] = 9.0
    assert ssim(a, b) == 1.0
    # while one stop less exposure puts 9.0 / 2 and 3.0 / 2 still above 1: still identical
    assert ssim(a, b, exposure=-1.0) == 1.0
    assert ssim(a, b, exposure=-3.0) < 1.0  # 3/8 vs 9/8: now visible


def test_flip_is_zero_for_identical_images_and_grows_with_error(rng):
    img = (rng.random((32, 32, 3)) * 2.0).astype(np.float32)  # HDR: values above 1
    assert flip(img, img) == pytest.approx(0.0, abs=1e-6)
    small = flip(img * 1.05, img)
    large = flip(img * 1.5, img)
    assert 0.0 < small < large <= 1.0


def test_reference_from_batches_estimates_variance_of_the_mean():
    # B iid N(mu, s^2) batches: Var[mean] = s^2 / B.  Averaged over 32*32*3 pixels the
    # ddof=1 estimator has relative s.e. sqrt(2/(B-1)/3072) ~ 0.7 % (tolerance 4 %).
    rng = np.random.default_rng(7)
    mu = rng.random((32, 32, 3))
    s, B = 0.3, 8
    ref = Reference.from_batches([mu + s * rng.normal(size=mu.shape) for _ in range(B)], spp=16)
    assert ref.batches == B and ref.spp == 16 and ref.total_spp == 128
    assert ref.var_of_mean.mean() == pytest.approx(s**2 / B, rel=0.04)
    # luminance variance: Y is a fixed linear form w.x of independent channels here,
    # so Var[Y mean] = s^2 |w|^2 / B
    w = np.array([0.2126, 0.7152, 0.0722])
    assert ref.lum_var_of_mean.mean() == pytest.approx(s**2 * (w**2).sum() / B, rel=0.08)


def test_reference_rejects_inconsistent_input():
    m = np.zeros((4, 4, 3), np.float32)
    with pytest.raises(ValueError, match="shape"):
        Reference(m, np.zeros((4, 4, 1)), spp=1, batches=2)
    with pytest.raises(ValueError, match="non-negative"):
        Reference(m, -np.ones_like(m), spp=1, batches=2)
    with pytest.raises(ValueError, match="finite"):
        Reference(m, np.full_like(m, np.nan), spp=1, batches=2)
    with pytest.raises(ValueError, match="at least 2"):
        Reference.from_batches([m])


def test_mse_corrected_is_unbiased_for_the_renders_own_error():
    # E[(x - r)^2] = Var x + Var r for unbiased x and r.  With Var x = 0.01 and the
    # reference's Var r = 0.09/4 = 0.0225, the raw MSE is ~0.0325 and the corrected
    # ~0.01.  One trial's corrected MSE has s.d. ~8.7e-4 (the raw MSE's own spread,
    # 0.0325 sqrt(2/3072), plus the variance estimate's); over 100 trials the mean
    # has s.e. 0.9 % (tolerance 4 %, > 4 s.e.).
    rng = np.random.default_rng(21)
    mu = rng.random((32, 32, 3))
    raw, corr, shares = [], [], []
    for _ in range(100):
        ref = Reference.from_batches([mu + 0.3 * rng.normal(size=mu.shape) for _ in range(4)])
        x = mu + 0.1 * rng.normal(size=mu.shape)
        c, share = mse_corrected(x, ref)
        raw.append(mse(x, ref))
        corr.append(c)
        shares.append(share)
    assert np.mean(raw) == pytest.approx(0.01 + 0.0225, rel=0.04)
    assert np.mean(corr) == pytest.approx(0.01, rel=0.04)
    assert np.mean(shares) == pytest.approx(0.0225 / 0.0325, rel=0.05)


def test_reference_noise_flag_marks_untrustworthy_corrections(rng):
    mu = rng.random((16, 16, 3))
    var = np.full(mu.shape, 0.01)
    ref = Reference(mu, var, spp=1, batches=4)
    # measured MSE 0.05 -> share 0.2: trusted; measured MSE 0.02 -> share 0.5: flagged
    signs = np.where(rng.random(mu.shape) < 0.5, -1.0, 1.0)
    ok = error_columns(mu + np.sqrt(0.05) * signs, ref)
    bad = error_columns(mu + np.sqrt(0.02) * signs, ref)
    assert REF_NOISE_MAX_SHARE == 0.25
    assert ok["reference_noise_share"] == pytest.approx(0.2) and not ok["reference_noise_flag"]
    assert bad["reference_noise_share"] == pytest.approx(0.5) and bad["reference_noise_flag"]
    assert bad["mse_corrected"] == pytest.approx(0.01)


def test_compute_row_has_every_column_and_consistent_tiles(rng):
    mu = (rng.random((32, 48, 3)) * 0.9).astype(np.float32)
    ref = Reference.from_batches([mu + 0.02 * rng.normal(size=mu.shape) for _ in range(4)], spp=64)
    px = (mu + 0.05 * rng.normal(size=mu.shape)).astype(np.float32)
    img = Image(px, {"spp": 16}, nan_count=3, render_seconds=0.25)
    row = compute_row(img, ref, seed=0)
    assert set(ROW_COLUMNS) <= set(row)
    assert row["nan_count"] == 3 and row["render_seconds"] == 0.25
    assert row["samples_per_second"] == pytest.approx(16 * 32 * 48 / 0.25)
    assert row["width"] == 48 and row["height"] == 32
    assert row["rmse"] == pytest.approx(np.sqrt(row["mse"]))
    assert row["mse"] == pytest.approx(mse(px, ref))
    assert row["ssim"] == pytest.approx(ssim(px, ref))
    assert isinstance(row["artifact_flag"], bool) and isinstance(row["reference_noise_flag"], bool)
    t = json.loads(row["tiles"])
    w = np.asarray(t["npix"], float)
    assert w.sum() == 32 * 48 and len(w) == 64
    # tiles partition the image: their weighted mean is the image value (6-digit JSON)
    for k in ("mse", "mse_corrected", "relmse"):
        assert np.dot(w, t[k]) / w.sum() == pytest.approx(row[k], rel=1e-5)
    assert len(row["tiles"]) < 2500


def test_compute_row_counts_nonfinite_pixels_and_stays_finite(rng):
    mu = rng.random((16, 16, 3)).astype(np.float32)
    px = mu.copy()
    px[2, 3, 1] = np.nan
    px[5, 5, :] = np.inf
    row = compute_row(px, mu, seed=0)
    assert row["nonfinite_pixels"] == 2
    assert row["mse"] == 0.0 and np.isfinite(row["ssim"])


def test_bare_array_reference_is_noise_free(rng):
    mu = rng.random((16, 16, 3))
    x = mu + 0.1
    c, share = mse_corrected(x, mu)
    assert c == pytest.approx(0.01) and share == 0.0


def test_ssim_is_undefined_below_its_window(rng):
    # Wang et al.'s Gaussian window (sigma 1.5) is 11 px wide in scikit-image
    x = rng.random((8, 8, 3))
    assert np.isnan(ssim(x, x))
    assert ssim(rng.random((11, 11, 3)), rng.random((11, 11, 3))) < 1


def test_shape_mismatch_is_an_error(rng):
    with pytest.raises(ValueError, match="shape"):
        mse(np.zeros((4, 4, 3)), np.zeros((4, 5, 3)))


def test_metrics_colour_transforms_are_colour_sciences_bit_for_bit():
    # harness.metrics._color replaces colour-science in the metrics (its import pulls in
    # matplotlib); metric values stay identical only if these are the same bits
    from harness import images
    from harness.metrics import _color

    rng = np.random.default_rng(11)
    arrays = [
        rng.normal(size=(32, 32, 3)),
        rng.uniform(-0.1, 2.0, (17, 5, 3)),
        rng.uniform(0, 1, (8, 64, 64, 3)) * rng.uniform(0, 5, (8, 64, 64, 1)),
        np.full((3, 3, 3), 0.0031308),
        rng.normal(size=(9, 9, 3)).astype(np.float32),
    ]
    for a in arrays:
        assert np.array_equal(_color.luminance(a), images.luminance(a))
        for exposure in (0.0, 1.5, -2.0):
            assert np.array_equal(_color.srgb_encode(a, exposure), images.srgb_encode(a, exposure))
