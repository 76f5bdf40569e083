"""The machine a run or a benchmark ran on: versions, CPU, git commit (``machine.json``)."""
from __future__ import annotations

import os
from pathlib import Path

from harness import store


def cpu_summary() -> dict:
    """CPU model, widest SIMD extension and core count: what benchmark ratios depend on.

    ``vector`` is ``"AVX-512"`` (``avx512f`` in the CPU flags), ``"AVX2"``, ``"AVX"``,
    ``"SSE4.2"`` or ``"unknown"`` (no ``/proc/cpuinfo``).  Dr.Jit's LLVM backend and
    Embree pick their packet width from it, so a ratio of the tracer to Mitsuba measured
    on an AVX2 machine does not carry over to an AVX-512 one (and back).
    """
    import platform

    model, flags = None, set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            key = key.strip()
            if key == "model name" and model is None:
                model = value.strip()
            elif key == "flags" and not flags:
                flags = set(value.split())
    except OSError:
        pass
    model = model or platform.processor() or ""
    vector = "unknown"
    for flag, name in (("avx512f", "AVX-512"), ("avx2", "AVX2"), ("avx", "AVX"), ("sse4_2", "SSE4.2")):
        if flag in flags:
            vector = name
            break
    return {"cpu": model, "vector": vector, "cores": os.cpu_count()}


def machine_info() -> dict:
    """Versions, CPU and git commit for ``machine.json``."""
    import platform
    import subprocess
    from importlib import metadata

    versions = {"python": platform.python_version()}
    for pkg in ("samplerbench", "numpy", "scipy", "embreex", "mitsuba", "drjit", "pandas", "pydantic",
                "OpenEXR", "scikit-image", "flip-evaluator", "dask", "distributed"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    repo = Path(__file__).resolve().parent.parent
    git = {"commit": None, "dirty": None}
    try:
        git["commit"] = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True,
                                       timeout=5).stdout.strip() or None
        st = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=repo,
                            capture_output=True, text=True, timeout=5).stdout
        git["dirty"] = bool(st.strip())
    except (OSError, subprocess.SubprocessError):
        pass
    return {"version": store.VERSION, "versions": versions, "cpu": cpu, "cores": os.cpu_count(),
            "vector": cpu_summary()["vector"], "platform": platform.platform(), "git": git}
