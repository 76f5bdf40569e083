"""The statistic of Mitsuba 3's own render tests, against its committed references.

Mitsuba's regression suite (``src/render/tests/test_renders.py`` in mitsuba3) renders
each scene of ``tests/scenes/`` and compares it with a committed reference
``refs/<name>_ref_rgb.exr`` and that reference's per-sample variance
``refs/<name>_ref_rgb_var.exr`` (the ``moment`` integrator's second moment minus the
squared mean, at 32,000 spp).  Its test, re-expressed here:

* the render gets a budget of 2,000,000 samples: ``spp = 2e6 // (width * height)``,
  seed 0, at the reference's resolution;
* image, reference and variance are converted from linear sRGB to CIE XYZ (the
  variance image by the same linear map, as Mitsuba's bitmap conversion does);
* per pixel and channel ``z = |render - reference| * sqrt(spp / max(var, 1e-4))``
  (the reference's own noise is neglected; the floor keeps pixels without variance
  from failing on float rounding), with two-sided p-value ``erfc(z / sqrt 2)``;
* a p-value passes above the Šidák level ``1 - (1 - 0.01) ** (1 / pixels)``;
* the scene passes when the passing values, divided by 3 (channels), are at least
  99.75 % of the pixel count.

The file name's last ``_``-separated word is the integrator
(``test_arealight_path.xml`` -> ``refs/test_arealight_ref_rgb.exr``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: samples per render, shared by the pixels (Mitsuba's ``sample_budget``)
SAMPLE_BUDGET = 2_000_000
SIGNIFICANCE = 0.01
#: share of pixels (channel-averaged) whose p-values must pass
PASS_SHARE = 0.9975
VARIANCE_FLOOR = 1e-4
#: linear sRGB (Rec. 709 primaries, D65) -> CIE XYZ, the matrix of Mitsuba's
#: ``srgb_to_xyz`` (checked against ``mitsuba.Bitmap.convert`` in the tests)
SRGB_TO_XYZ = np.array([[0.412453, 0.357580, 0.180423], [0.212671, 0.715160, 0.072169], [0.019334, 0.119193, 0.950227]])


def reference_files(scene_path) -> tuple[Path, Path] | None:
    """``(reference, variance)`` EXRs Mitsuba's tests would compare ``scene_path`` with, or None."""
    p = Path(scene_path)
    stem = p.stem.rsplit("_", 1)[0] if "_" in p.stem else p.stem
    ref = p.parent / "refs" / f"{stem}_ref_rgb.exr"
    var = p.parent / "refs" / f"{stem}_ref_rgb_var.exr"
    return (ref, var) if ref.is_file() and var.is_file() else None


def spp_for(width: int, height: int) -> int:
    """The render's samples per pixel: the budget shared by the pixels (at least 1)."""
    return max(1, SAMPLE_BUDGET // (int(width) * int(height)))


def to_xyz(rgb) -> np.ndarray:
    return np.asarray(rgb, np.float64) @ SRGB_TO_XYZ.T


def render_test(image, spp: int, reference, variance) -> dict:
    """Mitsuba's render-test verdict for ``image`` (linear RGB, ``spp`` samples per pixel).

    Returns a dict: ``passed``, ``share`` (passing pixel-channels over all of them),
    ``min_p``, ``alpha`` (the Šidák level) and ``spp``.
    """
    from scipy.special import erfc

    img, ref, var = to_xyz(image), to_xyz(reference), to_xyz(variance)
    if img.shape != ref.shape:
        raise ValueError(f"render {img.shape[:2]} and reference {ref.shape[:2]} differ in size")
    z = np.abs(img - ref) * np.sqrt(spp / np.maximum(var, VARIANCE_FLOOR))
    p = erfc(z / np.sqrt(2.0))
    p = np.where(np.isfinite(p), p, 0.0)  # a NaN pixel fails
    pixels = img.shape[0] * img.shape[1]
    alpha = -np.expm1(np.log1p(-SIGNIFICANCE) / pixels)
    good = int(np.count_nonzero(p > alpha))
    return {
        "passed": bool(good / 3 >= PASS_SHARE * pixels),
        "share": good / p.size,
        "min_p": float(p.min()),
        "alpha": float(alpha),
        "spp": int(spp),
    }
