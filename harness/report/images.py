"""PNG previews for the report: tonemapped renders, zoomed crops, false-colour error maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from harness.metrics import artifacts
from harness.metrics._color import luminance, srgb_encode  # colour-science's arithmetic, without its 1 s import


def auto_exposure(reference: np.ndarray) -> float:
    """Exposure (stops) mapping the 97th luminance percentile of ``reference`` to 0.8.

    One exposure per scene so that every preview of that scene is comparable; clamped to
    +-8 stops so a black or blown-out reference cannot produce absurd previews.
    """
    y = luminance(reference)
    y = y[np.isfinite(y)]
    p = float(np.percentile(y, 97)) if y.size else 0.0
    if p <= 0:
        return 0.0
    return float(np.clip(np.log2(0.8 / p), -8.0, 8.0))


def crop_window(reference: np.ndarray, frac: float = 0.25) -> tuple[int, int, int]:
    """``(y, x, size)`` of the square window with the most luminance-gradient energy.

    Edges and shadow boundaries are where samplers differ most visibly, so the zoomed
    crop is put where the displayed reference has the most structure -- avoiding
    windows with pixels the preview clips to white (emitters), whose outline would
    otherwise win while showing no noise at all.
    """
    from scipy import ndimage

    h, w = reference.shape[:2]
    # a quarter of the image, but at least 16 px (half of a 32 px CI render) to show noise
    size = min(max(16, int(round(min(h, w) * frac))), h, w)
    y = np.nan_to_num(luminance(reference), nan=0.0, posinf=0.0, neginf=0.0) * 2.0 ** auto_exposure(reference)
    clipped = (y >= 1.0).astype(np.float64)
    gy, gx = np.gradient(np.clip(y, 0, 1))
    energy = ndimage.uniform_filter(gy * gy + gx * gx, size=size, mode="constant")
    n_clipped = ndimage.uniform_filter(clipped, size=size, mode="constant")
    half = size // 2
    sl = (slice(half, h - size + half + 1), slice(half, w - size + half + 1))
    valid, bad = energy[sl], n_clipped[sl] > 1e-9
    if valid.size == 0:
        return 0, 0, size
    if not bad.all():
        valid = np.where(bad, -np.inf, valid)
    iy, ix = np.unravel_index(int(np.argmax(valid)), valid.shape)
    return int(iy), int(ix), size


def _save_rgb8(path: Path, rgb8: np.ndarray) -> Path:
    from PIL import Image as PILImage

    path.parent.mkdir(parents=True, exist_ok=True)
    PILImage.fromarray(rgb8).save(path, format="PNG", optimize=False)
    return path


def preview(path: Path, rgb: np.ndarray, exposure: float, upscale: int = 1) -> Path:
    """sRGB PNG of a linear image; ``upscale`` repeats pixels (nearest) for crops."""
    img = (srgb_encode(np.nan_to_num(rgb, nan=0.0, posinf=0.0), exposure) * 255.0 + 0.5).astype(np.uint8)
    if upscale > 1:
        img = np.repeat(np.repeat(img, upscale, axis=0), upscale, axis=1)
    return _save_rgb8(path, img)


def signed_error(rgb: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Luminance of ``rgb - reference`` (signed, so bias and structure show): the metrics'
    own error image."""
    return artifacts.error_image(rgb, reference)


#: ColorBrewer's 11-class RdBu (Brewer, colorbrewer2.org), red to blue, as 8-bit sRGB: the
#: colours matplotlib's "RdBu" interpolates between; reversed (RdBu_r) blue is negative.
RDBU_11 = (
    (103, 0, 31),
    (178, 24, 43),
    (214, 96, 77),
    (244, 165, 130),
    (253, 219, 199),
    (247, 247, 247),
    (209, 229, 240),
    (146, 197, 222),
    (67, 147, 195),
    (33, 102, 172),
    (5, 48, 97),
)


def rdbu_r_lut(n: int = 256) -> np.ndarray:
    """The error maps' colour scale (RdBu_r: blue negative, white zero, red positive) as ``n`` RGB
    bytes, interpolated linearly between the ColorBrewer colours as matplotlib does (within one
    level of its table; matplotlib is not imported: ~0.5 s of a report build)."""
    anchors = np.asarray(RDBU_11[::-1], dtype=np.float64)
    x = np.linspace(0.0, 1.0, len(anchors))
    t = np.linspace(0.0, 1.0, n)
    lut = np.stack([np.interp(t, x, anchors[:, c]) for c in range(3)], axis=1)
    return np.clip(np.round(lut), 0, 255).astype(np.uint8)


def error_map(path: Path, err: np.ndarray, scale: float) -> Path:
    """False-colour PNG of a signed error: blue negative, white zero, red positive at ``scale``."""
    lut = rdbu_r_lut()
    t = 0.5 + 0.5 * np.clip(np.nan_to_num(err / max(scale, 1e-30)), -1.0, 1.0)
    return _save_rgb8(path, np.ascontiguousarray(lut[np.round(t * 255).astype(np.intp)]))


def colorbar_png(path: Path, width: int = 160, height: int = 10) -> Path:
    """The error maps' colour scale as a small horizontal strip."""
    lut = rdbu_r_lut()
    idx = np.round(np.linspace(0, 255, width)).astype(np.intp)
    return _save_rgb8(path, np.ascontiguousarray(np.repeat(lut[idx][None], height, axis=0)))
