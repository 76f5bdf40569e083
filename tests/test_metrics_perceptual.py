"""The "error you see" metric (harness.metrics.perceptual): blurred error with the
reference-noise correction, the low-frequency share and its white-noise expectation."""

from __future__ import annotations

import numpy as np
import pytest

from harness.metrics import Reference, compute_row, perceptual as pc


def test_blur_operator_is_scipys_filter():
    # the exact matrix of scipy.ndimage.gaussian_filter (reflect): applying it equals the filter
    from scipy.ndimage import gaussian_filter

    rng = np.random.default_rng(0)
    e = rng.normal(size=(20, 13, 3))
    want = gaussian_filter(e, sigma=(1.3, 1.3, 0), mode="reflect", truncate=pc.TRUNCATE)
    assert np.allclose(pc.blurred_error(e, np.zeros_like(e), 1.3), want, atol=1e-12)


def test_corrected_blur_mse_is_unbiased_for_the_render_error():
    # render x = mu + white noise (sd 0.3), reference r = mu + independent noise whose
    # var_of_mean (0.2^2) is known: E[blur_mse_corrected] = E[(G(x - mu))^2], in closed form
    # sd^2 * mean_p sum_q B_pq^2 (separable: the product of the two axes' means).  300
    # replicates of 24 x 16: the mean is within 4 standard errors of it
    rng = np.random.default_rng(1)
    H, W, sx, sr = 24, 16, 0.3, 0.2
    mu = rng.random((H, W, 3))
    By, Bx = pc.blur_operator(H, 1.0), pc.blur_operator(W, 1.0)
    exact = sx**2 * (By**2).sum(1).mean() * (Bx**2).sum(1).mean()
    var = np.full((H, W, 3), sr**2)
    vals, raw = [], []
    for _ in range(300):
        x = mu + rng.normal(0, sx, mu.shape)
        r = mu + rng.normal(0, sr, mu.shape)
        c = pc.blur_columns(x, r, var, (x - r)[..., 0], 1.0)
        vals.append(c["blur_mse_corrected"])
        raw.append(c["blur_mse"])
    se = np.std(vals) / np.sqrt(len(vals))
    assert abs(np.mean(vals) - exact) < 4 * se, (np.mean(vals), exact, se)
    assert np.mean(raw) - exact > 10 * se  # uncorrected: the reference's noise on top


def test_blue_error_is_smaller_after_the_blur_with_the_same_mse():
    # the point of the metric: a blue-noise error image (a void-and-cluster mask, centred)
    # and white noise of the same MSE; blurred, the blue one keeps far less (measured ratio
    # 0.03 at sigma 1 for a 64^2 mask; bound 0.2) and its low-frequency share is far below
    # white's expected value (which white noise meets within 0.02)
    from samplers import bluenoise

    m = bluenoise.masks(64).reshape(-1, 64, 64)[0].astype(np.float64)
    blue = (m - m.mean()) / m.std()
    rng = np.random.default_rng(2)
    white = rng.normal(size=(64, 64))
    z = np.zeros((64, 64, 3))
    cb = pc.blur_columns(np.repeat(blue[..., None], 3, -1), z, z, blue, 1.0)
    cw = pc.blur_columns(np.repeat(white[..., None], 3, -1), z, z, white, 1.0)
    assert cb["blur_mse"] / cw["blur_mse"] < 0.2
    assert cb["lowfreq_error_share"] < 0.3 * cb["lowfreq_error_share_white"]
    assert abs(cw["lowfreq_error_share"] - cw["lowfreq_error_share_white"]) < 0.02


def test_white_share_is_the_bin_fraction():
    # f_c = sqrt(ln 2 / 2) / (pi sigma) = 0.1874 cycles/pixel at sigma 1: for a large image
    # the share of bins inside that radius tends to pi f_c^2 = 0.1103
    assert abs(pc.cutoff_frequency(1.0) - 0.18739) < 1e-4
    assert abs(pc.white_share((256, 256), pc.cutoff_frequency(1.0)) - np.pi * 0.18739**2) < 2e-3


def test_compute_row_has_the_columns_and_sigma():
    rng = np.random.default_rng(3)
    ref = Reference(np.full((16, 16, 3), 0.5, np.float32), np.full((16, 16, 3), 1e-4, np.float32), spp=64, batches=4)
    img = (0.5 + rng.normal(0, 0.1, (16, 16, 3))).astype(np.float32)
    row = compute_row(img, ref, compute=(), blur_sigma=2.0)
    assert row["blur_sigma"] == 2.0 and row["blur_mse"] < row["mse"]
    assert row["blur_mse_corrected"] < row["blur_mse"]
    assert compute_row(img, ref, compute=())["blur_sigma"] == pc.DEFAULT_SIGMA


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), "wide"])
def test_sigma_must_be_positive(bad):
    with pytest.raises(ValueError, match="> 0"):
        pc.check_sigma(bad)
