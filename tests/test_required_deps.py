"""Mitsuba, Dr.Jit and the LLVM library are dependencies: the test command cannot pass without them.

``scripts/test.sh`` sets ``SAMPLERBENCH_REQUIRE_MITSUBA=1``, under which a ``mitsuba``- or
``drjit``-marked test that skips fails (``tests/conftest.py``).  The last test breaks LLVM
discovery on purpose (``DRJIT_LIBLLVM_PATH`` naming a missing library) in a child pytest
and checks that the marked tests fail there, and only skip without the switch.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.mitsuba
def test_mitsuba_loads_in_its_default_variant():
    from harness.renderers.mitsuba import DEFAULT_VARIANT, load_mitsuba

    assert load_mitsuba().variant() == DEFAULT_VARIANT


@pytest.mark.drjit
def test_drjit_llvm_backend_computes():
    from samplers.contract import drjit_llvm

    llvm = drjit_llvm()
    assert llvm is not None, "drjit.llvm cannot load"
    assert llvm.UInt32(7).numpy().tolist() == [7]


def _child_pytest(env_extra: dict) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("SAMPLERBENCH_REQUIRE")}
    env.update(env_extra, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    me = Path(__file__).relative_to(ROOT).as_posix()
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-rs",
            "-p",
            "no:cacheprovider",
            f"{me}::test_mitsuba_loads_in_its_default_variant",
            f"{me}::test_drjit_llvm_backend_computes",
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_broken_llvm_discovery_fails_the_test_command_instead_of_skipping(tmp_path):
    missing = str(tmp_path / "no-such-libLLVM.so")
    # without the switch (a plain `pytest`): both skip, and -rs prints why
    r = _child_pytest({"DRJIT_LIBLLVM_PATH": missing})
    assert r.returncode == 0 and "2 skipped" in r.stdout, r.stdout + r.stderr
    assert "no usable LLVM library" in r.stdout and missing in r.stdout
    # under the test command's switch: both fail, naming the switch and the cause
    r = _child_pytest({"DRJIT_LIBLLVM_PATH": missing, "SAMPLERBENCH_REQUIRE_MITSUBA": "1"})
    assert r.returncode == 1, r.stdout + r.stderr
    assert "2 errors" in r.stdout or "2 failed" in r.stdout, r.stdout
    assert "SAMPLERBENCH_REQUIRE_MITSUBA=1" in r.stdout and missing in r.stdout
    # and the test command sets the switch and prints skip reasons
    test_sh = (ROOT / "scripts" / "test.sh").read_text()
    assert "export SAMPLERBENCH_REQUIRE_MITSUBA=" in test_sh and " -rs " in test_sh
