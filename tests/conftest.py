"""Shared pytest configuration.

Markers (see pyproject.toml): ``slow``, ``mitsuba``, ``browser``.
"""
import os

import numpy as np
import pytest

# Keep numeric libraries from oversubscribing CI's 2 cores when pytest-xdist is used.
os.environ.setdefault("OMP_NUM_THREADS", "1")


@pytest.fixture
def rng():
    """A fixed-seed generator: statistical tests are reproducible."""
    return np.random.default_rng(12345)
