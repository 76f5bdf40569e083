"""Shared pytest configuration.

Markers (see pyproject.toml): ``slow``, ``mitsuba``, ``drjit``, ``browser``.

Skips that would hide a broken dependency fail under the test command
(``scripts/test.sh``), which sets the switches below:

* ``SAMPLERBENCH_REQUIRE_MITSUBA=1``: a ``mitsuba``- or ``drjit``-marked test that skips
  fails instead (Mitsuba, Dr.Jit and an LLVM library are dependencies: ``pip install -e .``
  installs them, so a skip means that discovery or loading broke);
* ``SAMPLERBENCH_REQUIRE_BROWSER=1`` (set as root or with Chromium on PATH): a
  ``browser``-marked test that skips fails instead.

A marked test that does not apply to the machine (a CUDA device present, no known-bad
system LLVM to provoke) skips with a reason starting with :data:`NOT_APPLICABLE`; such
skips stay skips.  The numpy = Dr.Jit checks of the sampler contract
(:data:`DRJIT_CHECKS`) get the ``drjit`` marker here.
"""

import os

import numpy as np
import pytest

from harness import RendererError

# ``import drjit`` loads libLLVM at import time; with DRJIT_LIBLLVM_PATH unset it would
# pick Debian's LLVM 15, which aborts the process.  Point it at a working library before
# any test module imports drjit (the user's own setting still wins).  A failure is kept:
# every mitsuba/drjit-marked test then skips with it as the reason (fails under the
# test command), instead of each test finding out on its own.
try:
    from harness.llvm import ensure_llvm

    ensure_llvm()
    LLVM_ERROR = None
except RendererError as exc:
    LLVM_ERROR = exc

REQUIRE_BROWSER = os.environ.get("SAMPLERBENCH_REQUIRE_BROWSER") == "1"
REQUIRE_MITSUBA = os.environ.get("SAMPLERBENCH_REQUIRE_MITSUBA") == "1"
#: prefix of the skip reason of a marked test that does not apply to this machine
NOT_APPLICABLE = "not applicable here:"
#: the sampler contract's (samplers/contract.py) checks that need Dr.Jit's LLVM backend
DRJIT_CHECKS = ("test_numpy_equals_drjit", "test_drjit_symbolic_loop")
_REQUIRED = {
    "browser": (REQUIRE_BROWSER, "SAMPLERBENCH_REQUIRE_BROWSER=1: install chromium and the test extras (playwright)"),
    "mitsuba": (
        REQUIRE_MITSUBA,
        "SAMPLERBENCH_REQUIRE_MITSUBA=1: Mitsuba 3 with a working LLVM library is a dependency (see harness/llvm.py)",
    ),
    "drjit": (
        REQUIRE_MITSUBA,
        "SAMPLERBENCH_REQUIRE_MITSUBA=1: Dr.Jit's LLVM backend is a dependency (see harness/llvm.py)",
    ),
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if getattr(item, "originalname", item.name) in DRJIT_CHECKS or item.name in DRJIT_CHECKS:
            item.add_marker(pytest.mark.drjit)


def pytest_runtest_setup(item):
    if LLVM_ERROR is not None and (item.get_closest_marker("mitsuba") or item.get_closest_marker("drjit")):
        pytest.skip(f"no usable LLVM library for Dr.Jit: {LLVM_ERROR}")


def _skip_reason(rep) -> str:
    lr = rep.longrepr
    return str(lr[2]) if isinstance(lr, tuple) and len(lr) == 3 else str(lr)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    if not rep.skipped or hasattr(rep, "wasxfail"):
        return
    reason = _skip_reason(rep)
    for marker, (required, why) in _REQUIRED.items():
        if required and item.get_closest_marker(marker) is not None and not reason.startswith(NOT_APPLICABLE):
            rep.outcome = "failed"
            rep.longrepr = f"{marker} test {item.nodeid} skipped ({reason}) but {why}"
            return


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
        m.render(
            renderer.mitsuba_scene(scene),
            sensor=sensor,
            integrator=m.load_dict(mconv.integrator_dict(scene.integrator)),
            spp=spp,
        )
        return log

    return calls
