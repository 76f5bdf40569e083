"""The two colour transforms the metrics need, without importing colour-science.

:func:`harness.images.luminance` and :func:`harness.images.srgb_encode` call
colour-science, whose ``import colour`` also imports ``colour.plotting`` and with it
matplotlib: ~1 s in every process that computes a metric, and in the run's main
process (reference batches are combined there) a second during which no worker got a
new job.  These are the same arithmetic on the same constants -- bit for bit, which
``tests/test_metrics.py`` checks against colour-science -- so metric values do not
change.

References
----------
.. [1] IEC 61966-2-1:1999, sRGB (transfer function, Rec. 709 primaries, D65).
.. [2] colour-science, ``colour.sRGB_to_XYZ`` / ``colour.cctf_encoding(..., "sRGB")``.
"""

from __future__ import annotations

import numpy as np

_f = float.fromhex
#: colour.RGB_COLOURSPACES["sRGB"].matrix_RGB_to_XYZ
RGB_TO_XYZ = np.array(
    [
        [_f("0x1.a64c2f837b4a2p-2"), _f("0x1.6e2eb1c432ca5p-2"), _f("0x1.71a9fbe76c8b4p-3")],
        [_f("0x1.b367a0f9096bcp-3"), _f("0x1.6e2eb1c432ca5p-1"), _f("0x1.27bb2fec56d5dp-4")],
        [_f("0x1.3c36113404ea5p-6"), _f("0x1.e83e425aee632p-4"), _f("0x1.e6a7ef9db22d1p-1")],
    ]
)
#: the CAT02 von Kries matrix sRGB_to_XYZ applies between the colourspace's D65 and its
#: default D65 illuminant: the identity up to rounding, which it keeps
CAT02_D65_D65 = np.array(
    [
        [_f("0x1.0000000000000p+0"), _f("-0x1.0dd094bc0dcfep-55"), _f("-0x1.78c6065482c3cp-56")],
        [_f("0x1.582086c931e20p-56"), _f("0x1.0000000000000p+0"), _f("-0x1.62efd39788700p-61")],
        [_f("-0x1.5ff938767bca7p-60"), _f("-0x1.91b594c4cc8b4p-61"), _f("0x1.0000000000000p+0")],
    ]
)


def luminance(rgb) -> np.ndarray:
    """Relative luminance Y of linear sRGB, as ``harness.images.luminance``."""
    rgb = np.asarray(rgb, dtype=np.float64)
    xyz = np.matmul(RGB_TO_XYZ, rgb[..., None]).squeeze(-1)
    xyz = np.matmul(CAT02_D65_D65, xyz[..., None]).squeeze(-1)
    return xyz[..., 1]


def srgb_encode(rgb, exposure: float = 0.0) -> np.ndarray:
    """Display-referred sRGB in [0, 1], as ``harness.images.srgb_encode``."""
    lin = np.clip(np.asarray(rgb, dtype=np.float64) * (2.0**exposure), 0.0, 1.0)
    v = np.where(lin <= 0.0031308, lin * 12.92, 1.055 * (np.sign(lin) * np.abs(lin) ** (1 / 2.4)) - 0.055)
    return np.clip(v, 0.0, 1.0)
