"""The error you see: the error image after a Gaussian low-pass, and its low-frequency share.

Blue-noise error distributions (Georgiev & Fajardo 2016; Heitz & Belcour 2019; Ahmed &
Wonka 2020) leave the MSE as it is but push the error's power to high frequencies, which
the eye's contrast sensitivity (and any denoiser) removes.  Two numbers say how much:

* ``blur_mse`` -- the MSE of ``G_sigma * (x - r)`` (per channel, a Gaussian of
  ``sigma`` pixels, reflecting at the borders), and ``blur_mse_corrected``, minus the
  reference's own noise as it passes the same filter, exactly as :func:`mse_corrected
  <harness.metrics.error.mse_corrected>` subtracts it from the MSE:
  ``E[(G(x - r))^2] = (G bias)^2 + Var[G x] + Var[G r]`` and, the reference's pixels being
  independent, ``Var[(G r)_p] = sum_q G_pq^2 var_of_mean_q``; the filter is applied as its
  exact matrix per axis (``B_y E B_x^T``), so the reflected border terms are counted right.
  The convergence fitter treats ``blur_mse`` with the floor ``blur_mse - blur_mse_corrected``
  like the MSE (curves ``blur_mse_corrected`` and ``blur_rmse_corrected``) and compares it
  with ``random``.
* ``lowfreq_error_share`` -- the share of the luminance error image's power (its
  periodogram, DC excluded) at radial frequencies below the blur's half-amplitude
  frequency ``f_c = sqrt(ln 2 / 2) / (pi sigma)`` cycles per pixel (0.187 at sigma 1), and
  ``lowfreq_error_share_white``, its expected value for an error with independent pixels
  (``random``'s): every frequency bin then has the same expected power, so the share is
  the fraction of bins below ``f_c``.  Below it: blue; above: structured or correlated.

Written here because the blurred-error metric with the reference-noise correction and the
exact border variance is not in scikit-image or colour (their filters blur, they do not
propagate a per-pixel variance).

References
----------
.. [1] I. Georgiev, M. Fajardo, "Blue-noise dithered sampling", SIGGRAPH 2016 Talks.
.. [2] E. Heitz, L. Belcour, V. Ostromoukhov, D. Coeurjolly, J.-C. Iehl, "A low-discrepancy
   sampler that distributes Monte Carlo errors as a blue noise in screen space", SIGGRAPH
   2019 Talks (the error's power spectrum as the criterion).
.. [3] A. G. M. Ahmed, P. Wonka, "Screen-space blue-noise diffusion of Monte Carlo sampling
   error via hierarchical ordering of pixels", ACM TOG 39(6), 2020 (perceptual error as a
   low-passed error).
.. [4] R. Ulichney, "Digital Halftoning", MIT Press (1987): low-frequency power as the
   visible part of a pattern.
"""

from __future__ import annotations

import math

import numpy as np

#: Default Gaussian sigma of the low-pass, in pixels (config ``metrics.blur_sigma``).
DEFAULT_SIGMA = 1.0
#: The kernel is truncated at this many sigmas (scipy.ndimage's default).
TRUNCATE = 4.0

_OPS: dict = {}


def cutoff_frequency(sigma: float) -> float:
    """The Gaussian's half-amplitude frequency, ``exp(-2 pi^2 sigma^2 f^2) = 1/2``."""
    return math.sqrt(math.log(2.0) / 2.0) / (math.pi * sigma)


def blur_operator(n: int, sigma: float) -> np.ndarray:
    """The ``n x n`` matrix of scipy's 1-D Gaussian filter (mode ``reflect``): row ``p``
    holds the weights output pixel ``p`` gives each input pixel (reflections summed)."""
    key = (int(n), float(sigma))
    op = _OPS.get(key)
    if op is None:
        from scipy.ndimage import gaussian_filter1d

        op = gaussian_filter1d(np.eye(n), sigma, axis=0, mode="reflect", truncate=TRUNCATE).T.copy()
        if len(_OPS) > 32:
            _OPS.clear()
        _OPS[key] = op
    return op


def check_sigma(sigma) -> float:
    """``float(sigma)`` if it is a finite number > 0, else ValueError (one line)."""
    try:
        s = float(sigma)
    except (TypeError, ValueError):
        raise ValueError(f"blur sigma must be a number of pixels > 0, got {sigma!r}") from None
    if not (math.isfinite(s) and s > 0):
        raise ValueError(f"blur sigma must be a number of pixels > 0, got {sigma!r}")
    return s


def blurred_error(px, r, sigma: float = DEFAULT_SIGMA) -> np.ndarray:
    """``G_sigma * (px - r)`` per channel, (H, W, C) float64."""
    sigma = check_sigma(sigma)
    e = np.asarray(px, np.float64) - np.asarray(r, np.float64)
    By, Bx = blur_operator(e.shape[0], sigma), blur_operator(e.shape[1], sigma)
    return np.einsum("ij,jkc,lk->ilc", By, e, Bx, optimize=True)


def low_frequency_share(err2d, cutoff: float) -> float:
    """Share of the (mean-free) 2-D error image's power below ``cutoff`` cycles/pixel."""
    v = np.asarray(err2d, np.float64)
    v = v - v.mean()
    p = np.abs(np.fft.fft2(v)) ** 2
    r = np.hypot(np.fft.fftfreq(v.shape[0])[:, None], np.fft.fftfreq(v.shape[1])[None, :])
    p[0, 0] = 0.0
    total = p.sum()
    return float(p[r < cutoff].sum() / total) if total > 0 else float("nan")


def white_share(shape, cutoff: float) -> float:
    """Expected :func:`low_frequency_share` of an error with independent pixels."""
    r = np.hypot(np.fft.fftfreq(shape[0])[:, None], np.fft.fftfreq(shape[1])[None, :])
    return float(((r < cutoff).sum() - 1) / (r.size - 1))


def blur_columns(px, r, var_of_mean, lum_err, sigma: float = DEFAULT_SIGMA) -> dict:
    """The row columns of this module for a render ``px``, reference mean ``r`` and its
    per-pixel ``var_of_mean`` (all (H, W, 3)), and the luminance error image ``lum_err``."""
    sigma = check_sigma(sigma)
    H, W = px.shape[:2]
    By, Bx = blur_operator(H, sigma), blur_operator(W, sigma)
    g = np.einsum("ij,jkc,lk->ilc", By, np.asarray(px, np.float64) - r, Bx, optimize=True)
    m = float(np.mean(g**2))
    v = np.asarray(var_of_mean, np.float64)
    vg = np.einsum("ij,jkc,lk->ilc", By**2, v, Bx**2, optimize=True)
    noise = float(np.mean(vg))
    mc = m - noise
    fc = cutoff_frequency(sigma)
    return {
        "blur_sigma": sigma,
        "blur_mse": m,
        "blur_mse_corrected": mc,
        "blur_rmse_corrected": float(np.sqrt(mc)) if mc > 0 else float("nan"),
        "blur_noise_share": noise / m if m > 0 else float("nan"),
        "lowfreq_error_share": low_frequency_share(lum_err, fc),
        "lowfreq_error_share_white": white_share(lum_err.shape, fc),
    }
