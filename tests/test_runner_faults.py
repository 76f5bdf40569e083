"""Faults that really happen: SIGKILL mid-run, Ctrl-C, a second concurrent run.

Each test starts ``samplerbench run`` as a separate process group (like a shell job),
waits until some jobs have finished, then kills or interrupts the whole group.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from helpers import run_rows, wait_for_rows

from harness import store

ROOT = Path(__file__).resolve().parent.parent

# 2 scenes x 3 samplers x 4 spp x 4 seeds = 96 jobs: long enough to be interrupted
CFG = """experiment: faults
resolution: {res}
cache: {cache}
scenes: [soft-shadow, checker-plane]
renderers: [embree]
samplers: [random, stratified, {{name: halton, params: {{randomization: owen}}}}]
spp: [4, 16, 64, 256]
seeds: {seeds}
reference: {{spp: 256, batches: 4}}
executor: {{kind: local, workers: 2}}
"""
N_JOBS = 96


def _start(cfg, out, *extra):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        [sys.executable, "-m", "harness.cli", "run", str(cfg), "--out", str(out), "--no-report", *extra],
        cwd=ROOT,
        env=env,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _tmp_files(*roots):
    return [p for r in roots if Path(r).exists() for p in Path(r).rglob(f"*{store.TMP_SUFFIX}")]


@pytest.fixture
def cfg(tmp_path):
    p = tmp_path / "faults.yaml"
    p.write_text(CFG.format(cache=tmp_path / "cache", seeds=4, res=16))
    return p


@pytest.mark.slow
def test_sigkill_then_resume(cfg, tmp_path):
    out = tmp_path / "run"
    proc = _start(cfg, out)
    try:
        wait_for_rows(proc, out, 12, timeout=120)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the parent and its pool workers
        proc.wait()
        proc.communicate()
    survived = {k: v for k, v in run_rows(out).items() if store.sha256_file(out / v["exr"]) == v["exr_sha256"]}
    assert 12 <= len(survived) < N_JOBS
    r = subprocess.run(
        [sys.executable, "-m", "harness.cli", "run", str(cfg), "--out", str(out), "--no-report", "--quiet"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
    )
    assert r.returncode == 0, r.stderr
    after = run_rows(out)
    assert len(after) == N_JOBS
    df = pd.read_csv(out / "results.csv")
    assert len(df) == N_JOBS and df["job_id"].is_unique  # every job exactly once

    # random is nested: its 4 levels per (scene, seed) are one progressive job, which
    # reruns whole when it had not finished all of them
    def group(k):
        return k.rsplit("--spp", 1)[0] + k.rsplit("-", 1)[1] if "--random--" in k else k

    size = {}
    for k in after:
        size[group(k)] = size.get(group(k), 0) + 1
    whole = {g for g in size if sum(group(k) == g for k in survived) == size[g]}
    kept = {k: v for k, v in survived.items() if group(k) in whole}
    # nothing that had finished was recomputed: same attempt id, same image
    for k, v in kept.items():
        assert after[k]["attempt"] == v["attempt"], k
    assert f"{N_JOBS - len(kept)} rendered, {len(kept)} cached" in r.stdout
    assert not _tmp_files(out, tmp_path / "cache")  # killed writers' temp files removed
    for v in after.values():
        assert store.verify(out / v["exr"])["sha256"] == v["exr_sha256"]


# tests/plugins/gated_sampler.py holds seeds >= 2 at a gate: the test decides which jobs
# finish and which are still running when it interrupts
GATED_CFG = """experiment: gated
resolution: 8
cache: {cache}
scenes: [soft-shadow]
renderers: [embree]
samplers: ["gated_sampler:Gated"]
spp: [2]
seeds: 4
reference: {{spp: 16, batches: 2}}
executor: {{kind: local, workers: 2}}
"""
# seeds 0 and 1 finish, seeds 2 and 3 wait at the gate: jobs of equal cost start in seed
# order, so inline the third job blocks, and with 2 workers both are held by gated jobs
N_GATED_OPEN = 2


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGINT])


@pytest.fixture
def gated(tmp_path, monkeypatch):
    """The config of a run whose seeds >= 2 wait at a gate that never opens."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT), str(ROOT / "tests" / "plugins")]))
    monkeypatch.setenv("SB_TEST_GATE", str(tmp_path / "gate-open"))
    cfg = tmp_path / "gated.yaml"
    cfg.write_text(GATED_CFG.format(cache=tmp_path / "cache"))
    return cfg


@pytest.mark.slow
@pytest.mark.timeout(300)
@pytest.mark.parametrize("workers", [1, 2], ids=["inline", "pool"])
def test_ctrl_c_stops_cleanly_and_lock_refuses_second_run(gated, tmp_path, workers):
    """Ctrl-C while jobs are running: exit 130 at once, the finished rows kept and nothing
    else; no temp file, no unverified image; no fits or report are assembled (a user who
    interrupts wants the prompt back: a rerun resumes, ``samplerbench report`` assembles)."""
    cfg = gated
    out = tmp_path / "run"
    env = dict(os.environ)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "harness.cli",
            "run",
            str(cfg),
            "--out",
            str(out),
            "--no-report",
            "--workers",
            str(workers),
        ],
        cwd=ROOT,
        env=env,
        start_new_session=True,
        # the run starts with a terminal's signal state: SIGINT at its default and not
        # blocked (an ignored or blocked SIGINT in this test process, left by whatever ran
        # before it, would be inherited and the run would never see the Ctrl-C)
        preexec_fn=_default_sigint,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    here = (signal.getsignal(signal.SIGINT), sorted(signal.pthread_sigmask(signal.SIG_BLOCK, [])))
    try:
        wait_for_rows(proc, out, N_GATED_OPEN, timeout=120)
        # a second run into the same folder while the first is alive: refused by the lock
        second = subprocess.run(
            [sys.executable, "-m", "harness.cli", "run", str(cfg), "--out", str(out), "--no-report"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            env=env,
        )
        assert second.returncode == 2, second.stderr
        assert "another samplerbench run is writing into this run folder" in second.stderr
        assert f"pid {proc.pid}" in second.stderr and "Traceback" not in second.stderr
        assert proc.poll() is None  # still running: its gated jobs cannot finish
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C sends
        try:
            _, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            pytest.fail(
                f"the run did not stop within 60 s of SIGINT (this process's SIGINT handler, blocked signals: {here})"
            )
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "rerun to resume" in err and "Traceback" not in err, err
    assert not _tmp_files(out, tmp_path / "cache")  # no partial files anywhere
    for exr in (out / "renders").rglob("*.exr"):
        assert store.verify(exr) is not None, exr  # every image present is whole
    rows = run_rows(out)
    assert sorted(rows) == [f"soft-shadow--embree--gated_sampler-Gated--spp2-seed{s}" for s in range(2)]
    for v in rows.values():
        assert store.sha256_file(out / v["exr"]) == v["exr_sha256"]
    assert not (out / "results.csv").exists() and not (out / "convergence.csv").exists()
    # the workers are gone and the lock is free again
    store.RunLock(out).acquire().release()
