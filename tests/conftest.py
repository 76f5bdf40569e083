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

#: scripts/test.sh (the README's test command, run by CI) sets SAMPLERBENCH_REQUIRE_BROWSER=1
#: as root or with Chromium on PATH: a browser test that would skip (no
#: Chromium, no Playwright) fails instead, so the viewer test cannot pass CI by not running.
REQUIRE_BROWSER = os.environ.get("SAMPLERBENCH_REQUIRE_BROWSER") == "1"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    if REQUIRE_BROWSER and rep.skipped and item.get_closest_marker("browser") is not None:
        rep.outcome = "failed"
        rep.longrepr = (f"browser test {item.nodeid} skipped ({rep.longrepr}) but "
                        "SAMPLERBENCH_REQUIRE_BROWSER=1: install chromium and the test extras (playwright)")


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
        from harness.renderers.mitsuba import bridge as mbridge, conversion as mconv, loading as mload  # noqa: I001

        m = mload.load_mitsuba(renderer.variant)
        base = mbridge.bridge_class(m)
        log = []

        class Logging(base):
            def next_1d(self, active=True):
                log.append(1)
                return base.next_1d(self, active)

            def next_2d(self, active=True):
                log.append(2)
                return m.Point2f(base.next_1d(self, active), base.next_1d(self, active))

        npix = scene.camera.width * scene.camera.height
        props = m.Properties(mbridge.BRIDGE_PLUGIN)
        for key, v in renderer.sampler_dict("random", {}, spp, 0, npix).items():
            if key != "type":
                props[key] = v
        sensor = m.load_dict(mconv.sensor_dict(m, scene.camera, Logging(props)))
        m.render(renderer.mitsuba_scene(scene), sensor=sensor,
                 integrator=m.load_dict(mconv.integrator_dict(scene.integrator)), spp=spp)
        return log

    return calls
