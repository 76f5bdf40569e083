"""Mitsuba XML constructs one small file each (``tests/data/xml/constructs``), read as Mitsuba reads them.

Where a value or default is Mitsuba's, the test loads the same plugin in Mitsuba's
``scalar_rgb`` variant (the oracle) and compares.
"""
from __future__ import annotations

import contextlib
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from harness.scenes import load_scene

DATA = Path(__file__).parent / "data" / "xml" / "constructs"


@contextlib.contextmanager
def scalar_rgb():
    """Mitsuba in its scalar_rgb variant (the previous variant restored after)."""
    import mitsuba as mi

    prev = mi.variant()
    mi.set_variant("scalar_rgb")
    try:
        yield mi
    finally:
        if prev is not None:
            mi.set_variant(prev)


def _load(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_scene(path, **kw)


def test_obj_shape_loads_with_its_triangles():
    sc = _load(DATA / "obj-default-fov.xml")
    (tetra,) = sc.shapes
    assert len(tetra.faces) == 4 and len(tetra.vertices) >= 4     # tests/data/tetra.obj: 4 faces


@pytest.mark.parametrize("size", [(16, 12), (12, 16), (10, 10)])
def test_sensor_without_fov_takes_mitsubas_50mm_focal_length(size):
    # Mitsuba measures the default 50 mm focal length along the 36 x 24 mm film's
    # diagonal: 34.02 degrees across a square film.  The loaded Mitsuba sensor's x_fov
    # is the oracle; float32 inside Mitsuba -> 1e-4 degrees
    sc = _load(DATA / "obj-default-fov.xml", resolution=size)
    with scalar_rgb() as mi:
        sensor = mi.load_dict({"type": "perspective",
                               "film": {"type": "hdrfilm", "width": size[0], "height": size[1]}})
        x_fov = mi.traverse(sensor)["x_fov"]
    assert sc.camera.x_fov() == pytest.approx(float(x_fov), abs=1e-4)
    if size[0] == size[1]:
        assert sc.camera.x_fov() == pytest.approx(34.02, abs=5e-3)       # the figure Mitsuba documents
