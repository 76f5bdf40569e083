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


@pytest.fixture
def mitsuba_sampler_calls():
    """``calls(renderer, scene, spp=2) -> [2, 1, ...]``: the sampler calls of one Mitsuba render.

    Renders ``scene`` with the bridge sampler (``random``) subclassed to log each
    ``next_1d`` (1) and ``next_2d`` (2) call, in the order Mitsuba's integrator makes
    them while tracing its kernels: the dimension layout both renderers must share.
    """

    def calls(renderer, scene, spp=2):
        from harness.renderers import mitsuba as mr

        m = mr.load_mitsuba(renderer.variant)
        base = mr.bridge_class(m)
        log = []

        class Logging(base):
            def next_1d(self, active=True):
                log.append(1)
                return base.next_1d(self, active)

            def next_2d(self, active=True):
                log.append(2)
                return m.Point2f(base.next_1d(self, active), base.next_1d(self, active))

        npix = scene.camera.width * scene.camera.height
        props = m.Properties(mr.BRIDGE_PLUGIN)
        for key, v in renderer.sampler_dict("random", {}, spp, 0, npix).items():
            if key != "type":
                props[key] = v
        sensor = m.load_dict(mr.sensor_dict(m, scene.camera, Logging(props)))
        m.render(renderer.mitsuba_scene(scene), sensor=sensor,
                 integrator=m.load_dict(mr.integrator_dict(scene.integrator)), spp=spp)
        return log

    return calls
