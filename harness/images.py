"""HDR images: the Image record, EXR I/O with metadata, sRGB previews.

Images are float32 arrays (H, W, 3), linear RGB radiance, box-filtered per pixel.
EXR files go through the ``OpenEXR`` package (v3 ``OpenEXR.File`` API); the
metadata dict is stored as one JSON string header attribute ``samplerbench``.
Display transforms use colour-science's sRGB encoding (IEC 61966-2-1).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness.atomic import atomic_path

META_KEY = "samplerbench"


@dataclass
class Image:
    """A rendered image plus what produced it.

    Attributes
    ----------
    pixels : float32 array (H, W, 3)
        Linear RGB radiance, mean over the pixel's samples (box filter).
    metadata : dict
        scene, renderer, sampler and parameters, spp, seed, versions...
    nan_count : int
        Number of samples whose radiance was NaN/Inf; they are excluded from the
        pixel mean (never silently averaged) and reported here.
    render_seconds : float
        Wall time of the render call.
    """

    pixels: np.ndarray
    metadata: dict = field(default_factory=dict)
    nan_count: int = 0
    render_seconds: float = 0.0

    @property
    def shape(self):
        return self.pixels.shape


def write_exr(path, pixels: np.ndarray, metadata: dict | None = None) -> Path:
    """Write float32 RGB (H, W, 3) to ``path`` atomically (temp file + rename)."""
    import OpenEXR

    path = Path(path)
    rgb = np.ascontiguousarray(np.asarray(pixels, dtype=np.float32))
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) image, got shape {rgb.shape}")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    if metadata:
        header[META_KEY] = json.dumps(metadata, sort_keys=True, default=str)
    channels = {"R": rgb[..., 0].copy(), "G": rgb[..., 1].copy(), "B": rgb[..., 2].copy()}
    with atomic_path(path) as tmp:
        with OpenEXR.File(header, channels) as f:
            f.write(tmp)
    return path


def read_exr(path) -> tuple[np.ndarray, dict]:
    """Read an RGB EXR written by :func:`write_exr` (or any RGB EXR).

    Returns
    -------
    pixels : float32 array (H, W, 3)
    metadata : dict (empty if the file has none)
    """
    import OpenEXR

    with OpenEXR.File(str(path), separate_channels=True) as f:
        meta = f.header().get(META_KEY)  # read inside: the header does not outlive the file
        ch = f.channels()
        rgb = np.stack([np.array(ch[c].pixels, dtype=np.float32) for c in ("R", "G", "B")], axis=-1)
    metadata = json.loads(meta) if isinstance(meta, str) and meta else {}
    return rgb, metadata


def srgb_encode(rgb: np.ndarray, exposure: float = 0.0) -> np.ndarray:
    """Display-referred sRGB in [0, 1]: scale by 2**exposure, clamp, sRGB OETF.

    This is the fixed display transform used for PNG previews and for SSIM/FLIP's
    LDR inputs.
    """
    import colour

    lin = np.clip(np.asarray(rgb, dtype=np.float64) * (2.0**exposure), 0.0, 1.0)
    return np.clip(colour.cctf_encoding(lin, function="sRGB"), 0.0, 1.0)


def write_png(path, rgb: np.ndarray, exposure: float = 0.0) -> Path:
    """Write an 8-bit sRGB PNG preview of a linear image (atomically)."""
    from PIL import Image as PILImage

    path = Path(path)
    img = (srgb_encode(rgb, exposure) * 255.0 + 0.5).astype(np.uint8)
    with atomic_path(path) as tmp:
        PILImage.fromarray(img).save(tmp, format="PNG")
    return path


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Relative luminance Y of linear sRGB/Rec.709 primaries (colour-science)."""
    import colour

    return colour.sRGB_to_XYZ(np.asarray(rgb, dtype=np.float64), apply_cctf_decoding=False)[..., 1]
