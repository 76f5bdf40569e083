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
    for pkg in (
        "samplerbench",
        "numpy",
        "scipy",
        "embreex",
        "mitsuba",
        "drjit",
        "pandas",
        "pydantic",
        "OpenEXR",
        "scikit-image",
        "flip-evaluator",
        "dask",
        "distributed",
    ):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    cpu = cpu_summary()
    repo = Path(__file__).resolve().parent.parent
    git = {"commit": None, "dirty": None}
    try:
        git["commit"] = (
            subprocess.run(
                ["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True, timeout=5
            ).stdout.strip()
            or None
        )
        st = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=repo,
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout
        git["dirty"] = bool(st.strip())
    except (OSError, subprocess.SubprocessError):
        pass
    return {
        "version": store.VERSION,
        "versions": versions,
        **cpu,
        "platform": platform.platform(),
        "git": git,
        "load_average": load_average(),
        "busy_cores": busy_cores(),
    }


def load_average() -> list[float] | None:
    """The 1-, 5- and 15-minute load averages (``os.getloadavg``), or ``None`` where there are none.

    Recorded for the record only: a decaying average stays high for a minute after a heavy
    job has ended (CI's test suite right before its experiment), so it cannot tell whether
    anything competes now.  :func:`busy_cores` does.
    """
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


#: seconds over which :func:`busy_cores` samples the machine's CPU use
BUSY_SAMPLE_SECONDS = 0.25


def busy_cores(interval: float = BUSY_SAMPLE_SECONDS) -> float | None:
    """Cores in use by other processes now: system-wide CPU use over ``interval`` seconds.

    Taken when a run starts, before any of its workers do (this process sleeps while it
    samples), so what it counts is other processes' work.  Render seconds (and so
    equal-time speed-ups and samples per second) are only comparable between samplers
    when nothing else competes for the cores while they are measured.
    """
    try:
        import psutil

        return round(psutil.cpu_percent(interval=interval) / 100.0 * (os.cpu_count() or 1), 2)
    except Exception:  # noqa: BLE001 - no /proc/stat (or no psutil): unknown, not busy
        return None


def busy_warning(machine: dict) -> str | None:
    """A sentence saying the machine was busy when the run started, or ``None``.

    Busy means other processes used more than half the cores (``busy_cores``) just before
    the run's own workers started.  A ``machine.json`` without ``busy_cores`` (written
    before it was recorded) gives ``None``.
    """
    busy, cores = machine.get("busy_cores"), machine.get("cores")
    if busy is None or not cores or busy <= 0.5 * cores:
        return None
    return (
        f"the machine was busy when this run started ({busy:.1f} of {cores} cores in use by other processes): "
        "render seconds, samples per second and equal-time speed-ups include their "
        "contention; compare error-per-sample figures, or rerun on a quiet machine"
    )
