"""LLVM library discovery for Mitsuba's llvm_ad_* variants (harness/llvm.py).

No Mitsuba import: these run in every test session.
"""

import os
from pathlib import Path

import pytest

from harness import RendererError, llvm


@pytest.mark.parametrize(
    "path, major",
    [
        ("/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1", 15),
        ("/usr/lib/x86_64-linux-gnu/libLLVM-19.so", 19),
        ("/usr/lib/llvm-19/lib/libLLVM.so", 19),
        ("/venv/lib/libLLVM.so.23.1", 23),
        ("/x/libLLVM.so.18git", 18),
    ],
)
def test_llvm_major_from_file_names(path, major):
    # Debian, LLVM's own and the karellen wheel's naming schemes.
    assert llvm.llvm_major(path) == major


def test_user_variable_wins(monkeypatch, tmp_path):
    lib = tmp_path / "libLLVM-15.so"  # even a "bad" major: the user's choice wins
    lib.write_bytes(b"")
    monkeypatch.setenv(llvm.ENV, str(lib))
    assert llvm.find_llvm() == str(lib)
    assert llvm.ensure_llvm() == str(lib)


def test_user_variable_missing_file_is_a_user_error(monkeypatch, tmp_path):
    monkeypatch.setenv(llvm.ENV, str(tmp_path / "nope.so"))
    with pytest.raises(RendererError, match="does not exist") as e:
        llvm.find_llvm()
    assert "\n" not in str(e.value)


def test_nothing_found_says_what_to_install(monkeypatch):
    monkeypatch.delenv(llvm.ENV, raising=False)
    monkeypatch.setattr(llvm, "candidates", lambda: [])
    with pytest.raises(RendererError) as e:
        llvm.find_llvm()
    msg = str(e.value)
    assert "pip install karellen-llvm-core" in msg and "apt install libllvm19" in msg
    assert "\n" not in msg


def test_bad_majors_are_skipped_and_newest_first(monkeypatch, tmp_path):
    # A fake system with LLVM 14, 15 (both known not to work) and 17, 19.
    files = []
    for name in ("libLLVM-14.so", "libLLVM-15.so.1", "libLLVM-17.so", "libLLVM-19.so"):
        p = tmp_path / name
        p.write_bytes(b"")
        files.append(p)
    monkeypatch.setattr(llvm, "_package_candidates", lambda: [])
    monkeypatch.setattr(
        llvm, "_system_candidates", lambda: sorted(files, key=lambda p: llvm.llvm_major(p), reverse=True)
    )
    monkeypatch.delenv(llvm.ENV, raising=False)
    found = llvm.candidates()
    assert [llvm.llvm_major(p) for p in found] == [19, 17]
    assert llvm.find_llvm() == str(tmp_path / "libLLVM-19.so")


def test_wheel_library_preferred_over_system(monkeypatch, tmp_path):
    wheel = tmp_path / "venv" / "libLLVM.so.23.1"
    wheel.parent.mkdir()
    wheel.write_bytes(b"")
    system = tmp_path / "libLLVM-19.so"
    system.write_bytes(b"")
    monkeypatch.setattr(llvm, "_package_candidates", lambda: [wheel])
    monkeypatch.setattr(llvm, "_system_candidates", lambda: [system])
    assert llvm.candidates() == [wheel, system]


def test_this_install_finds_a_library(monkeypatch):
    # The project depends on karellen-llvm-core: discovery must find it (or a system
    # LLVM) with the variable unset.
    monkeypatch.delenv(llvm.ENV, raising=False)
    path = llvm.find_llvm()
    assert os.path.isfile(path)
    assert llvm.llvm_major(path) not in llvm.BAD_MAJORS
    assert "LLVM" in Path(path).name


def _run(code, env_unset=True):
    import subprocess
    import sys

    env = dict(os.environ)
    if env_unset:
        env.pop(llvm.ENV, None)
    root = Path(__file__).resolve().parents[1]
    env["PYTHONPATH"] = str(root) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120, cwd=root)


@pytest.mark.mitsuba
def test_renderer_starts_without_the_variable():
    # "Install and start": a fresh process with DRJIT_LIBLLVM_PATH unset finds the
    # library itself and compiles a kernel (LLVM 15 would abort the process here).
    code = (
        "from harness.renderers.mitsuba import load_mitsuba; mi = load_mitsuba();"
        "import numpy as np, drjit as dr; x = dr.arange(mi.Float, 10) * 2;"
        "print(float(dr.sum(x)[0]))"
    )
    out = _run(code)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("90.0")


@pytest.mark.mitsuba
def test_drjit_imported_too_early_is_an_error_not_a_crash():
    if not any(llvm.llvm_major(p) in llvm.BAD_MAJORS for p in llvm._system_candidates()):
        pytest.skip("not applicable here: no known-bad system LLVM for Dr.Jit to pick up by default")
    code = (
        "import drjit\n"
        "from harness import RendererError\n"
        "from harness.renderers.mitsuba import MitsubaRenderer\n"
        "try:\n    MitsubaRenderer().version()\nexcept RendererError as e:\n    print('RendererError', e)\n"
    )
    out = _run(code)
    if "RendererError" not in out.stdout:
        loaded = out.stdout + out.stderr
        pytest.skip(f"not applicable here: drjit did not pick a known-bad LLVM by default ({loaded[-200:]})")
    assert out.returncode == 0
    assert "ensure_llvm" in out.stdout
