"""Generated assets of the built-in scenes (``harness/scenes/builtin/assets``).

The files are small, procedural and deterministic, so the repository ships them and
this module recreates them bit for bit (``python -m harness.scenes.assets``; a test
checks the shipped files against it):

``wood.png``
    64 x 64 8-bit sRGB texture for ``dof``: a two-tone checker (8 x 8 squares) with
    concentric "growth rings", i.e. edges at every scale a lens blur can reveal.
``sky.exr``
    128 x 64 linear RGB lat-long environment for ``env-glossy``: a blue gradient
    sky, a grey ground below the horizon and a small bright sun (about 2 degrees,
    radiance 2000) at elevation 35 degrees, so importance sampling matters.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ASSET_DIR = Path(__file__).parent / "builtin" / "assets"


def wood_texture(n: int = 64) -> np.ndarray:
    """(n, n, 3) uint8 sRGB texels of ``wood.png``."""
    y, x = np.mgrid[0:n, 0:n] + 0.5
    check = ((x // (n / 8)).astype(int) + (y // (n / 8)).astype(int)) % 2
    r = np.hypot(x - n * 0.3, y - n * 0.6)
    rings = 0.5 + 0.5 * np.sin(r * 1.3)
    light = np.array([0.85, 0.62, 0.38])
    dark = np.array([0.35, 0.18, 0.08])
    base = np.where(check[..., None] == 1, light, dark * 1.2)
    rgb = base * (0.65 + 0.35 * rings[..., None])
    return np.clip(np.round(rgb * 255), 0, 255).astype(np.uint8)


def sky_map(width: int = 128, height: int = 64) -> np.ndarray:
    """(height, width, 3) float32 linear radiance of ``sky.exr`` (Mitsuba's lat-long: row 0 is up)."""
    t = (np.arange(height) + 0.5) / height * np.pi  # polar angle from +y
    u = (np.arange(width) + 0.5) / width * 2 * np.pi
    T, U = np.meshgrid(t, u, indexing="ij")
    elev = np.pi / 2 - T
    sky = np.stack([0.25 + 0.35 * np.cos(elev), 0.45 + 0.35 * np.cos(elev), 0.9 + 0.1 * np.cos(elev)], -1)
    ground = np.broadcast_to(np.array([0.18, 0.16, 0.14]), sky.shape)
    img = np.where((elev > 0)[..., None], sky, ground)
    # the sun: direction at elevation 35 degrees, azimuth u = 0.3 * 2 pi
    d = np.stack([np.sin(T) * np.sin(U), np.cos(T), -np.sin(T) * np.cos(U)], -1)
    se, su = np.radians(35.0), 0.3 * 2 * np.pi
    s = np.array([np.cos(se) * np.sin(su), np.sin(se), -np.cos(se) * np.cos(su)])
    img = img + (d @ s > np.cos(np.radians(2.0)))[..., None] * 2000.0
    return img.astype(np.float32)


def write_assets(folder: Path = ASSET_DIR) -> list[Path]:
    """(Re)write the asset files; returns their paths."""
    from PIL import Image as PILImage

    from harness.images import write_exr

    folder.mkdir(parents=True, exist_ok=True)
    PILImage.fromarray(wood_texture()).save(folder / "wood.png")
    write_exr(folder / "sky.exr", sky_map())
    return [folder / "wood.png", folder / "sky.exr"]


if __name__ == "__main__":  # pragma: no cover
    for p in write_assets():
        print(p)
