"""Shared pytest configuration.

Markers (see pyproject.toml): ``slow``, ``mitsuba``, ``browser``.
"""
import os

import numpy as np
import pytest

# ``import drjit`` loads libLLVM at import time; with DRJIT_LIBLLVM_PATH unset it would
# pick Debian's LLVM 15, which aborts the process.  Point it at a working library before
# any test module imports drjit (the user's own setting still wins).
try:
    from harness.llvm import ensure_llvm

    ensure_llvm()
except Exception:  # no usable LLVM: Mitsuba/Dr.Jit tests skip or fail with the hint
    pass

# Keep numeric libraries from oversubscribing CI's 2 cores when pytest-xdist is used.
os.environ.setdefault("OMP_NUM_THREADS", "1")


@pytest.fixture
def rng():
    """A fixed-seed generator: statistical tests are reproducible."""
    return np.random.default_rng(12345)
