"""Data files of the report's image viewer (``report.js`` draws them).

The viewer shows a render at full resolution with exposure, signed error against the
reference, flipping and a split view, all computed in the page from the linear
radiance.  Browsers refuse to read the pixels of images loaded from ``file://``
(a canvas that draws one is "tainted"), so the linear data travel in small script
files instead: ``report/view-<scene>-<renderer>-<spp>.js``, one per (scene,
renderer, spp) group of the image grid, each calling ``SBV.add(key, group)`` with
every sampler's seed-0 render and the reference as base64 little-endian float32 RGB.
The page loads a group's file when one of its cells is first clicked (a ``<script>``
element, which ``file://`` allows), so the page itself stays small.

The sRGB preview PNGs (full resolution) and the EXRs stay linked from the viewer.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np

from harness.atomic import write_text


def encode(rgb: np.ndarray) -> str:
    """Base64 of ``rgb`` as little-endian float32, row-major (H, W, 3); non-finite -> 0."""
    a = np.nan_to_num(np.asarray(rgb, dtype="<f4"), nan=0.0, posinf=0.0, neginf=0.0)
    return base64.b64encode(np.ascontiguousarray(a).tobytes()).decode("ascii")


def colormap_lut(n: int = 256) -> list[list[int]]:
    """The error maps' colour scale (RdBu_r, :func:`harness.report.images.rdbu_r_lut`) as ``n`` RGB triples."""
    from .images import rdbu_r_lut

    return rdbu_r_lut(n).astype(int).tolist()


def write_group(
    path: Path, key: str, *, title: str, width: int, height: int, exposure: float, scale: float, items: list[dict]
) -> Path:
    """Write one group's data file.

    ``items``: ``name``, ``rgb`` (H, W, 3 linear), ``png`` and ``exr`` (relative URLs,
    or None), ``rmse`` (float or None); the item named ``reference`` (if any) is what
    error maps are computed against.
    """
    group = dict(
        title=title,
        w=int(width),
        h=int(height),
        exposure=float(exposure),
        scale=float(scale),
        items=[
            dict(name=it["name"], png=it.get("png"), exr=it.get("exr"), rmse=it.get("rmse"), data=encode(it["rgb"]))
            for it in items
        ],
    )
    write_text(path, f"SBV.add({json.dumps(key)}, {json.dumps(group, separators=(',', ':'))});\n", fsync=False)
    return path
