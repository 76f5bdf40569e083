"""Affine transform helpers shared by the YAML loader and the Mitsuba XML reader."""

from __future__ import annotations

import numpy as np


def rotation(axis, angle_deg) -> np.ndarray:
    """4x4 right-handed rotation by ``angle_deg`` degrees about ``axis`` (Rodrigues' formula)."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    t = np.radians(angle_deg)
    c, s = np.cos(t), np.sin(t)
    x, y, z = a
    # Rodrigues' formula: right-handed rotation by angle t about axis a
    r = np.array(
        [
            [c + x * x * (1 - c), x * y * (1 - c) - z * s, x * z * (1 - c) + y * s],
            [y * x * (1 - c) + z * s, c + y * y * (1 - c), y * z * (1 - c) - x * s],
            [z * x * (1 - c) - y * s, z * y * (1 - c) + x * s, c + z * z * (1 - c)],
        ]
    )
    m = np.eye(4)
    m[:3, :3] = r
    return m
