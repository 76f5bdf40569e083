"""Image error against a reference: MSE, relMSE, SSIM, FLIP, reference-noise correction.

All inputs are float (H, W, 3) linear RGB radiance.

Reference-noise correction.  For a render ``x`` and an independent reference
``r`` of the true image ``mu``,

    E[(x - r)^2] = (E[x] - mu)^2 + Var[x] + Var[r],

so the MSE a study measures against a finite-sample reference has a floor at the
reference's own variance, and a convergence curve flattens there even when the
render keeps converging.  :func:`mse_corrected` subtracts the reference's
per-pixel variance of the mean (estimated from independent batches, see
:class:`~harness.metrics.reference.Reference`), which makes it an unbiased
estimate of ``bias^2 + Var[x]``, the render's own error.  When the subtracted
part is more than :data:`REF_NOISE_MAX_SHARE` of the measured MSE, the corrected
value is the difference of two similar numbers and is flagged as untrustworthy
(``reference_noise_flag``): render the reference longer.

References
----------
.. [1] F. Rousselle, C. Knaus, M. Zwicker, "Adaptive sampling and reconstruction
   using greedy error minimization", ACM TOG 30(6) (SIGGRAPH Asia), 2011
   (relative MSE ``(x - r)^2 / (r^2 + eps)``).
.. [2] Z. Wang, A. C. Bovik, H. R. Sheikh, E. P. Simoncelli, "Image quality
   assessment: from error visibility to structural similarity", IEEE TIP 13(4),
   600-612, 2004 (SSIM; Gaussian window sigma 1.5, K1 0.01, K2 0.03).
.. [3] P. Andersson, J. Nilsson, T. Akenine-Moller, M. Oskarsson, K. Astrom,
   M. D. Fairchild, "FLIP: A difference evaluator for alternating images",
   Proc. ACM CGIT 3(2), 2020; P. Andersson et al., "Visualizing errors in rendered
   high dynamic range images", Eurographics short papers, 2021 (HDR-FLIP).
.. [4] A. Celarek, W. Jakob, M. Wimmer, J. Lehtinen, "Quantifying the error of
   light transport algorithms", CGF 38(4), 2019 (expected error from many
   independent short renders).
"""

from __future__ import annotations

import json

import numpy as np

#: relMSE's epsilon, pinned by the project: it caps the weight of a black
#: reference pixel at 1/eps = 100 so that dark regions cannot dominate.
RELMSE_EPS = 1e-2
#: Above this share of the measured MSE, the reference's own variance makes the
#: corrected MSE untrustworthy (flag).
REF_NOISE_MAX_SHARE = 0.25
#: Tiles per axis for the per-tile metric values that the convergence fit's
#: bootstrap resamples when a curve has one seed.
TILE_GRID = (8, 8)
#: SSIM settings of Wang et al. (2004) as exposed by scikit-image.
SSIM_SETTINGS = dict(gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=1.0, channel_axis=-1)
#: Largest reference value (after clamping at 0) for which FLIP is reported as NaN.
FLIP_MIN_REFERENCE = 1e-6
#: scikit-image's Gaussian window for sigma 1.5 is 11 pixels wide.
SSIM_MIN_SIDE = 11


def _pair(x, r):
    from ..images import Image
    from .reference import Reference

    x = np.asarray(x.pixels if isinstance(x, Image) else x, dtype=np.float64)
    r = np.asarray(r.mean if isinstance(r, Reference) else r, dtype=np.float64)
    if x.shape != r.shape:
        raise ValueError(f"image shape {x.shape} != reference shape {r.shape}")
    return x, r


def mse(x, r) -> float:
    """Mean squared error over pixels and channels."""
    x, r = _pair(x, r)
    return float(np.mean((x - r) ** 2))


def rmse(x, r) -> float:
    """Root mean squared error, ``sqrt(mse)``."""
    return float(np.sqrt(mse(x, r)))


def relmse(x, r, eps: float = RELMSE_EPS) -> float:
    """Relative MSE, ``mean((x - r)^2 / (r^2 + eps))`` per pixel and channel.

    References
    ----------
    .. [1] Rousselle, Knaus & Zwicker (2011), the relative MSE of their error
       estimate and evaluation.
    """
    x, r = _pair(x, r)
    return float(np.mean((x - r) ** 2 / (r**2 + eps)))


def relmse_columns(x, reference, eps: float = RELMSE_EPS) -> tuple[float, float]:
    """relMSE with the reference's noise handled: ``(relmse, relmse_corrected)``.

    With a reference that carries ``half_mean`` (the mean of its odd-numbered
    batches, ``B_o`` of ``B``), the numerator is measured against the *other* half,
    ``r_e = (B r - B_o r_o) / B_e``, and the denominator is ``r_o^2 + eps``: the two are
    independent, so a noisy reference pixel that happens to be low does not also
    shrink its own denominator.  ``relmse = mean((x - r_e)^2 / (r_o^2 + eps))``;
    ``relmse_corrected`` subtracts the numerator's reference variance,
    ``Var[r_e] = var_of_mean * B / B_e``, pixel by pixel.  Without halves (an exact or
    bare reference, or a cache entry written before halves were kept) both use the full
    mean and ``var_of_mean``.  The corrected value may be <= 0 for a render much better
    than its reference; the convergence fit models the measured value as
    ``A N^s + floor`` (floor = the difference of the two) instead of dropping it.

    References
    ----------
    .. [1] Rousselle, Knaus & Zwicker (2011) (relative MSE); Celarek et al. (2019)
       (subtracting the reference's variance).
    """
    measured, corrected = _relmse_fields(*_pair(x, reference), reference, eps)
    return float(np.mean(measured)), float(np.mean(corrected))


def _relmse_fields(x, r, reference, eps: float = RELMSE_EPS):
    """Per-pixel, per-channel terms of :func:`relmse_columns` (measured, corrected)."""
    from .reference import Reference

    if not isinstance(reference, Reference):
        v = (x - r) ** 2 / (r**2 + eps)
        return v, v
    var = reference.var_of_mean.astype(np.float64)
    if reference.half_mean is not None:
        B, Bo = reference.batches, reference.half_batches
        ro = reference.half_mean.astype(np.float64)
        num_ref = (B * r - Bo * ro) / (B - Bo)
        var_num = var * B / (B - Bo)
        den = ro**2 + eps
    else:
        num_ref, var_num, den = r, var, r**2 + eps
    d2 = (x - num_ref) ** 2
    return d2 / den, (d2 - var_num) / den


def mse_corrected(x, reference) -> tuple[float, float]:
    """MSE minus the reference's own variance, and that variance's share.

    Returns
    -------
    corrected : float
        ``mse(x, r) - mean(var_of_mean)``; unbiased for ``bias^2 + Var[x]`` and
        therefore may be slightly negative when the render is much better than
        the reference.
    share : float
        ``mean(var_of_mean) / mse``: the part of the measured error that is the
        reference's noise (``nan`` when the MSE is 0).
    """
    m = mse(x, reference)
    from .reference import Reference

    vr = float(np.mean(reference.var_of_mean, dtype=np.float64)) if isinstance(reference, Reference) else 0.0
    share = vr / m if m > 0 else (0.0 if vr == 0 else float("inf"))
    return m - vr, share


def display(rgb, exposure: float = 0.0) -> np.ndarray:
    """The fixed display transform for SSIM: 2**exposure, clamp to [0, 1], sRGB OETF."""
    from ._color import srgb_encode  # = harness.images.srgb_encode, without importing colour

    return srgb_encode(rgb, exposure)


def ssim(x, r, exposure: float = 0.0, full: bool = False):
    """SSIM of the display-referred sRGB images with Wang et al.'s settings.

    The fixed exposure must not depend on ``x`` (it is a property of the scene or
    study), so that every render of a curve is judged through the same display.
    """
    from skimage.metrics import structural_similarity

    x, r = _pair(x, r)
    if min(x.shape[:2]) < SSIM_MIN_SIDE:
        # the 11x11 Gaussian window does not fit: SSIM is undefined
        nan_map = np.full(x.shape, np.nan)
        return (float("nan"), nan_map) if full else float("nan")
    a, b = display(r, exposure), display(x, exposure)
    return structural_similarity(a, b, full=full, **SSIM_SETTINGS)


def flip(x, r, full: bool = False):
    """HDR-FLIP (mean over the image) from the ``flip-evaluator`` package.

    Negative radiance (which an unbiased estimator with signed weights can give)
    is clamped to 0 because HDR-FLIP's tone mapping needs non-negative input.
    Exposure range is FLIP's own automatic choice from the reference.
    """
    import flip_evaluator

    x, r = _pair(x, r)
    ref = np.ascontiguousarray(np.clip(r, 0, None), dtype=np.float32)
    test = np.ascontiguousarray(np.clip(x, 0, None), dtype=np.float32)
    if not float(ref.max(initial=0.0)) > FLIP_MIN_REFERENCE:
        # FLIP's automatic exposure range comes from the reference's luminance: for a
        # (clamped) black reference it is undefined and flip-evaluator ends the whole
        # process ("Start exposure must be smaller than stop exposure!", exit code 255;
        # measured: constant references <= 1e-7 exit, >= 3e-7 work).  E.g. an analytic
        # integrand with a negative integral.
        nan_map = np.full(x.shape[:2], np.nan)
        return (float("nan"), nan_map) if full else float("nan")
    with _one_openmp_thread():
        emap, mean, _params = flip_evaluator.evaluate(ref, test, "HDR", applyMagma=False)
    emap = np.asarray(emap, dtype=np.float64).reshape(x.shape[:2])
    return (float(mean), emap) if full else float(mean)


_OMP_CONTROLLER = []


def _one_openmp_thread():
    """Context: OpenMP limited to one thread for FLIP's call.

    FLIP's OpenMP team busy-waits when the cores are already taken by the runner's
    other jobs (measured 64x64: 0.25-0.4 s vs 0.02-0.03 s single-threaded on a loaded
    2-core machine; 32x32: 180 ms vs 10 ms); the runner parallelises across jobs
    instead.  The threadpoolctl controller is built once per process (after
    ``flip_evaluator`` loaded its OpenMP runtime): ``threadpool_limits`` rescans every
    loaded library on each call, ~0.8 ms of a ~20 ms metrics row at 32x32.
    """
    import contextlib

    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:
        return contextlib.nullcontext()
    if not _OMP_CONTROLLER:
        _OMP_CONTROLLER.append(ThreadpoolController())
    return _OMP_CONTROLLER[0].limit(limits=1, user_api="openmp")


def tile_slices(shape, grid=TILE_GRID):
    """Row/column slices of a near-even ``grid`` of tiles (np.array_split rule)."""
    H, W = shape[:2]
    gy, gx = (min(grid[0], H), min(grid[1], W))
    ys = np.array_split(np.arange(H), gy)
    xs = np.array_split(np.arange(W), gx)
    return [(slice(y[0], y[-1] + 1), slice(x[0], x[-1] + 1)) for y in ys for x in xs]


def _tile_means(a, tiles):
    return np.array([np.mean(a[ty, tx]) for ty, tx in tiles])


def _short(values):
    # 6 significant digits: far below any bootstrap spread (>= 1e-3 relative), and it
    # keeps the per-row JSON at ~2 KB
    return [float(f"{v:.6g}") for v in values]


def _prepare(image, reference):
    from ..images import Image
    from .reference import Reference

    if not isinstance(reference, Reference):
        ref_mean = np.asarray(reference, dtype=np.float32)
        reference = Reference(ref_mean, np.zeros_like(ref_mean), spp=0, batches=0)
    px = np.asarray(image.pixels if isinstance(image, Image) else image, dtype=np.float64)
    r = reference.mean.astype(np.float64)
    if px.shape != r.shape:
        raise ValueError(f"image shape {px.shape} != reference shape {r.shape}")
    bad = ~np.isfinite(px)
    nonfinite = int(np.count_nonzero(bad.any(axis=-1)))
    if nonfinite:
        # non-finite pixels are reported, and count as zero error rather than
        # turning every metric into NaN
        px = np.where(bad, r, px)
    return px, r, reference, nonfinite


def error_columns(image, reference) -> dict:
    """The squared-error columns of a row (cheap: no SSIM, FLIP or artifacts).

    Returns ``mse, rmse, mse_corrected, rmse_corrected, reference_noise_share,
    reference_noise_flag, relmse, relmse_corrected, nonfinite_pixels`` and ``tiles`` (JSON string:
    ``grid, npix`` and per-tile ``mse, mse_corrected, relmse``).
    """
    return _error_columns(*_prepare(image, reference))


def _error_columns(px, r, reference, nonfinite) -> dict:
    d2 = (px - r) ** 2
    var = reference.var_of_mean.astype(np.float64)
    m = float(d2.mean())
    mc, share = mse_corrected(px, reference)
    rel, rel_c = _relmse_fields(px, r, reference)
    tiles = tile_slices(px.shape)
    d2p = d2.mean(axis=-1)
    vp = var.mean(axis=-1)
    tile_mse = _tile_means(d2p, tiles)
    tile_info = {
        "grid": list(TILE_GRID),
        "npix": [int((ty.stop - ty.start) * (tx.stop - tx.start)) for ty, tx in tiles],
        "mse": _short(tile_mse),
        "mse_corrected": _short(tile_mse - _tile_means(vp, tiles)),
        "relmse": _short(_tile_means(rel.mean(axis=-1), tiles)),
    }
    return {
        "mse": m,
        "rmse": float(np.sqrt(m)),
        "mse_corrected": float(mc),
        "rmse_corrected": float(np.sqrt(mc)) if mc > 0 else float("nan"),
        "reference_noise_share": float(share),
        "reference_noise_flag": bool(share > REF_NOISE_MAX_SHARE),
        "relmse": float(rel.mean()),
        "relmse_corrected": float(rel_c.mean()),
        "nonfinite_pixels": nonfinite,
        "tiles": tile_info,
    }


def independent_sigma(reference):
    """Per-pixel s.d. of an independent-sampling luminance error, from the reference batches.

    The reference's ``var_of_mean`` is the variance of the batch mean of independent
    renders; up to the constant ``batches * spp``, which the artifact statistics do not
    depend on, it is the variance of one pixel of any independent render.  The
    luminance variance comes from ``lum_var_of_mean`` when the reference has it and
    otherwise as ``(sum_c w_c sd_c)^2`` (channels fully correlated: a render's RGB
    errors share the path).  ``None`` when the reference carries no variance
    (an analytic or bare-array reference): the artifact statistics then use the raw error.
    """
    lv = getattr(reference, "lum_var_of_mean", None)
    if lv is None:
        v = getattr(reference, "var_of_mean", None)
        if v is None:
            return None
        from ._color import CAT02_D65_D65, RGB_TO_XYZ

        weights = (CAT02_D65_D65 @ RGB_TO_XYZ)[1]  # linear RGB -> Y
        sd = np.sqrt(np.maximum(np.asarray(v, dtype=np.float64), 0.0)) @ weights
        lv = sd**2
    lv = np.asarray(lv, dtype=np.float64)
    return np.sqrt(lv) if np.any(lv > 0) else None


#: The row metrics a run may leave out at some spp levels (``metrics:`` in the config).
OPTIONAL_METRICS = ("ssim", "flip")


def compute_row(
    image,
    reference,
    seed: int = 0,
    exposure: float = 0.0,
    null: str | None = None,
    n_null: int | None = None,
    compute=OPTIONAL_METRICS,
    blur_sigma: float | None = None,
) -> dict:
    """All metric columns of one results row.

    Parameters
    ----------
    image : harness.images.Image or array (H, W, 3)
        The render; its ``nan_count`` and ``render_seconds`` are carried over and
        ``metadata['spp']`` gives the sample throughput.
    reference : Reference or array (H, W, 3)
        The reference; a bare array counts as noise-free.
    seed : int
        Seed of the artifact statistics' null resampling (fixed: reproducible flags).
    exposure : float
        Fixed exposure (stops) of the display transform used by SSIM.
    null, n_null
        Passed to :func:`harness.metrics.artifacts.artifact_stats`.
    compute : iterable of str
        Which of :data:`OPTIONAL_METRICS` to compute (default: both); a metric left out
        has NaN in its column and is named in ``metrics_skipped`` ("+"-joined, "" when
        none), so that a reader tells "not computed" from "undefined" (FLIP's NaN on a
        black reference, SSIM's on an image smaller than its window).
    blur_sigma : float, optional
        Gaussian sigma (pixels) of the "error you see" columns
        (:mod:`harness.metrics.perceptual`; default its ``DEFAULT_SIGMA``, 1).

    Returns
    -------
    dict
        ``mse, rmse, mse_corrected, rmse_corrected, reference_noise_share,
        reference_noise_flag, relmse, relmse_corrected, ssim, flip`` (image error;
        relMSE from :func:`relmse_columns`), ``metrics_skipped``;
        ``spectral_flatness, lowfreq_ratio, autocorr_lag1, moran_i, moran_z,
        moran_z_null, peak_score, artifact_flag, artifact_metrics`` and each
        statistic's ``<stat>_p`` (artifacts); ``nan_count, nonfinite_pixels,
        render_seconds, samples_per_second, width, height``; ``tiles`` (a JSON
        string with the per-tile ``npix, mse, mse_corrected, relmse`` on a
        :data:`TILE_GRID` grid, for the convergence bootstrap; SSIM and FLIP curves
        have no rate theory and are bootstrapped over seeds only).

    References
    ----------
    .. [1] see the module docstring.
    """
    from . import artifacts

    null = artifacts.DEFAULT_NULL if null is None else null
    px, r, reference, nonfinite = _prepare(image, reference)
    row = _error_columns(px, r, reference, nonfinite)
    tile_info = row.pop("tiles")
    compute = set(compute)
    unknown = compute - set(OPTIONAL_METRICS)
    if unknown:
        raise ValueError(f"unknown optional metric(s) {sorted(unknown)}; allowed: {', '.join(OPTIONAL_METRICS)}")
    row["ssim"] = float(ssim(px, r, exposure=exposure)) if "ssim" in compute else float("nan")
    row["flip"] = float(flip(px, r)) if "flip" in compute else float("nan")
    row["metrics_skipped"] = "+".join(m for m in OPTIONAL_METRICS if m not in compute)

    err = artifacts.error_image(px, r)
    from . import perceptual

    row.update(
        perceptual.blur_columns(
            px, r, reference.var_of_mean, err, perceptual.DEFAULT_SIGMA if blur_sigma is None else blur_sigma
        )
    )
    kw = {} if n_null is None else {"n_null": n_null}
    art = artifacts.artifact_stats(err, seed=seed, null=null, keep_null=False, sigma=independent_sigma(reference), **kw)
    for k in (
        "spectral_flatness",
        "lowfreq_ratio",
        "autocorr_lag1",
        "moran_i",
        "moran_z",
        "moran_z_null",
        "peak_score",
    ):
        row[k] = float(art[k])
    for k in artifacts.STATISTICS:
        row[f"{k}_p"] = art[f"{k}_p"]
    row["artifact_p"] = float(art["artifact_p"])
    row["artifact_flag"] = bool(art["artifact_flag"])
    row["artifact_kind"] = art["artifact_kind"]
    row["artifact_metrics"] = art["artifact_metrics"]
    meta = getattr(image, "metadata", {}) or {}
    secs = float(getattr(image, "render_seconds", 0.0) or 0.0)
    spp = meta.get("spp")
    H, W = px.shape[:2]
    row["nan_count"] = int(getattr(image, "nan_count", 0) or 0)
    row["render_seconds"] = secs
    row["samples_per_second"] = float(spp) * H * W / secs if (spp and secs > 0) else float("nan")
    row["width"], row["height"] = int(W), int(H)
    row["tiles"] = json.dumps(tile_info, separators=(",", ":"))
    return row


_METRIC_NAMES = {"ssim": "SSIM", "flip": "FLIP"}


def skipped_note(results) -> str | None:
    """One sentence per optional metric a run left out at some spp levels, or None.

    ``results`` is a results table (pandas DataFrame) with ``spp`` and
    ``metrics_skipped`` (rows measured before that column existed computed every
    metric).  E.g. "FLIP was computed at spp 256 only (not at 1, 4, 16, 64: the
    config's metrics.flip)".
    """
    if results is None or "metrics_skipped" not in getattr(results, "columns", ()) or "spp" not in results:
        return None
    skipped = results["metrics_skipped"].fillna("").astype(str).str.split("+")
    notes = []
    for m in OPTIONAL_METRICS:
        off = skipped.map(lambda parts, m=m: m in parts).to_numpy(dtype=bool)
        if not off.any():
            continue
        name = _METRIC_NAMES[m]
        not_at = sorted({int(x) for x in results["spp"][off]})
        at = sorted({int(x) for x in results["spp"][~off]})
        if not at:
            notes.append(f"{name} was not computed (the config's metrics.{m}: off).")
        else:
            notes.append(
                f"{name} was computed at spp {', '.join(map(str, at))} only (not at "
                f"{', '.join(map(str, not_at))}: the config's metrics.{m})."
            )
    return " ".join(notes) or None
