"""The artifact verdict split: structured (positive neighbour correlation) vs blue noise."""

from __future__ import annotations

import numpy as np
import pandas as pd

from harness.metrics import artifacts
from harness.stats.convergence import artifact_summary


def test_kind_follows_the_flagged_statistics_and_the_neighbour_anticorrelation():
    # arguments: flagged statistics, Moran's I lower-tail p, low-frequency ratio
    assert artifacts.artifact_kind([], 0.001) == "none"
    assert artifacts.artifact_kind(["spectral_flatness"], 0.5, 0.5) == "structured"
    assert artifacts.artifact_kind(["spectral_flatness"], 0.01, 0.8) == "blue noise"
    assert artifacts.artifact_kind(["spectral_flatness"], 0.01, 1.3) == "structured"
    # a periodic pattern (peak score) is structure whatever its neighbour correlation
    assert artifacts.artifact_kind(["spectral_flatness", "peak_score"], 0.001, 0.8) == "structured"
    assert artifacts.artifact_kind(["spectral_flatness"], float("nan"), 0.5) == "structured"


def test_blue_mask_is_blue_noise_and_blurred_noise_is_structured():
    # a void-and-cluster mask (centred) is the bluest field there is: the spectral
    # flatness flags it (its power sits at high frequencies), Moran's I is negative, so
    # the verdict is "blue noise" and the structure flag stays off; white noise blurred
    # by a Gaussian (sigma 1.5 px) is positively correlated: "structured"
    from scipy.ndimage import gaussian_filter

    from samplers import bluenoise

    m = bluenoise.masks(64).reshape(-1, 64, 64)[0].astype(np.float64)
    st = artifacts.artifact_stats(m - m.mean(), seed=1, keep_null=False)
    assert st["moran_i"] < -0.2  # measured -0.264
    assert st["artifact_kind"] == "blue noise" and not st["artifact_flag"] and st["blue_noise_flag"]
    red = gaussian_filter(np.random.default_rng(2).normal(size=(64, 64)), 1.5, mode="wrap")
    st = artifacts.artifact_stats(red, seed=1, keep_null=False)
    assert st["artifact_kind"] == "structured" and st["artifact_flag"] and not st["blue_noise_flag"]


def test_blue_noise_images_leave_the_curve_summary():
    # Benjamini-Hochberg over a curve's images counts structured images only
    sub = pd.DataFrame({"spp": [4, 4, 16, 16], "artifact_p": [0.001] * 4, "artifact_kind": ["blue noise"] * 4})
    assert artifact_summary(sub) == ([], 0.0)
    sub["artifact_kind"] = "structured"
    assert artifact_summary(sub) == ([4, 16], 1.0)
