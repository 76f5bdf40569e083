"""Helpers shared by the tests that run ``samplerbench run`` in a child process and interrupt it."""

from __future__ import annotations

import json
import time
from pathlib import Path


def run_rows(out: Path) -> dict:
    """The run folder's row files (``rows/<job-id>.json``) by job id, as written."""
    d = Path(out) / "rows"
    return {p.stem: json.loads(p.read_text()) for p in d.glob("*.json")} if d.is_dir() else {}


def wait_for_rows(proc, out: Path, n: int, timeout: float = 120) -> None:
    """Wait until the run ``proc`` writing into ``out`` has ``n`` rows; fail if it exits or stalls."""
    t0 = time.monotonic()
    while len(run_rows(out)) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "run made no progress"
        time.sleep(0.05)
