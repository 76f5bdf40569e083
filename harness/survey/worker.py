"""Worker process of ``samplerbench scenes``: one scene, its row written as JSON.

``python -m harness.survey.worker JOB.json`` reads ``{"path", "settings", "image_dir",
"out"}`` and writes the row to ``out`` (atomically).  A scene's own problems are rows;
anything else (a bug) is an ``error`` row with the exception's last line, so the
parent never parses a traceback.  The parent kills the process at its timeout.
"""

from __future__ import annotations

import json
import sys


def main(job_file: str) -> int:
    from harness.llvm import ensure_llvm

    try:
        ensure_llvm()
    except Exception:  # noqa: BLE001, S110 - Mitsuba's renderer repeats the check; its refusal is the row
        pass
    from pathlib import Path

    from harness import store

    from .checks import Settings, one_line, survey_scene

    job = json.loads(Path(job_file).read_text())
    try:
        row = survey_scene(job["path"], Settings(**job["settings"]), Path(job["image_dir"]))
    except Exception as exc:  # noqa: BLE001 - a bug, not a scene's refusal: the row says which
        import traceback

        tb = traceback.extract_tb(exc.__traceback__)
        where = f" at {Path(tb[-1].filename).name}:{tb[-1].lineno}" if tb else ""
        row = {"status": "error", "reason": f"{type(exc).__name__}: {one_line(exc)}{where}", "plugin": ""}
    store.write_json_atomic(Path(job["out"]), row, fsync=False)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main(sys.argv[1]))
