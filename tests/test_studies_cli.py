"""The error-rate studies run from their package: ``python -m harness.studies.NAME --help``."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
STUDIES = ("convergence_sim", "check_power", "artifact_rates", "verdict_sim")


@pytest.mark.parametrize("name", STUDIES)
def test_study_runs_as_a_module(name):
    out = subprocess.run(
        [sys.executable, "-m", f"harness.studies.{name}", "--help"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert f"python -m harness.studies.{name}" in out.stdout
