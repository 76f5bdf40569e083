"""The machine a run or a benchmark ran on: versions, CPU, git commit (``machine.json``)."""
from __future__ import annotations

import os
from pathlib import Path

from harness import store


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
            "platform": platform.platform(), "git": git}
