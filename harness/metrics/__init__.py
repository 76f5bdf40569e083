"""Metrics: image error with reference-noise correction, structured-artifact statistics.

>>> from harness.metrics import Reference, compute_row
>>> ref = Reference.from_batches(batch_images)          # doctest: +SKIP
>>> row = compute_row(image, ref, seed=0)                # doctest: +SKIP

``compute_row`` returns the metric columns of one results row (see
:func:`harness.metrics.error.compute_row`); the runner adds scene, renderer,
sampler, sampler_params, spp and seed.  Convergence fits over rows live in
:mod:`harness.stats.convergence`.
"""

from . import artifacts
from .error import (
    REF_NOISE_MAX_SHARE,
    RELMSE_EPS,
    SSIM_SETTINGS,
    TILE_GRID,
    compute_row,
    error_columns,
    flip,
    mse,
    mse_corrected,
    relmse,
    relmse_columns,
    rmse,
    ssim,
)
from .reference import Reference

#: Metric columns of a results row that :func:`compute_row` fills.
ROW_COLUMNS = (
    "mse",
    "rmse",
    "mse_corrected",
    "rmse_corrected",
    "reference_noise_share",
    "reference_noise_flag",
    "relmse",
    "relmse_corrected",
    "ssim",
    "flip",
    "spectral_flatness",
    "lowfreq_ratio",
    "autocorr_lag1",
    "moran_i",
    "moran_z",
    "moran_z_null",
    "peak_score",
    "artifact_flag",
    "artifact_metrics",
    "nan_count",
    "nonfinite_pixels",
    "render_seconds",
    "samples_per_second",
    "width",
    "height",
    "tiles",
    "spectral_flatness_p",
    "lowfreq_ratio_p",
    "autocorr_lag1_p",
    "moran_i_p",
    "peak_score_p",
    "blur_sigma",
    "blur_mse",
    "blur_mse_corrected",
    "blur_rmse_corrected",
    "blur_noise_share",
    "lowfreq_error_share",
    "lowfreq_error_share_white",
    "artifact_kind",
)

__all__ = [
    "Reference",
    "compute_row",
    "error_columns",
    "artifacts",
    "mse",
    "rmse",
    "relmse",
    "relmse_columns",
    "mse_corrected",
    "ssim",
    "flip",
    "RELMSE_EPS",
    "REF_NOISE_MAX_SHARE",
    "SSIM_SETTINGS",
    "TILE_GRID",
    "ROW_COLUMNS",
]
