"""Dask faults with real processes: a worker SIGKILLed mid-run, a scheduler that disappears.

A real ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1, each in its own
process group (killed with it, even when a test fails); ``samplerbench run`` is a
subprocess too.  The workload is tiny (8x8 pixels, 6 jobs); its sampler
(``tests/plugins/gated_sampler.py``) holds the jobs of seeds >= 2 until the test opens
a gate file, so the faults always hit a run that is still running, however fast the
machine, and the gated jobs are the ones a killed worker was running or had queued.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import run_rows, wait_for_rows

from harness.images import read_exr

ROOT = Path(__file__).resolve().parent.parent

# 1 scene x 1 sampler x 1 spp x 6 seeds = 6 render jobs (+2 reference batches); seeds 0
# and 1 finish at once, seeds 2..5 wait at the gate (jobs of equal cost are submitted in
# seed order, and each worker runs its tasks in that order)
CFG = """experiment: dask-faults
resolution: 8
cache: {cache}
scenes: [soft-shadow]
renderers: [embree]
samplers: ["gated_sampler:Gated"]
spp: [2]
seeds: 6
reference: {{spp: 16, batches: 2}}
"""
N_JOBS = 6
N_OPEN = 2
PLUGINS = ROOT / "tests" / "plugins"


def _env(gate: Path) -> dict:
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(PLUGINS)]), SB_TEST_GATE=str(gate))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """A scheduler and workers as process groups; :meth:`stop` kills whatever is left."""

    def __init__(self, tmp_path: Path):
        self.dask = shutil.which("dask", path=os.path.dirname(sys.executable)) or shutil.which("dask")
        if self.dask is None:
            pytest.skip("the dask command line is not installed")
        self.tmp = tmp_path
        self.gate = tmp_path / "gate-open"  # created by the test to let gated jobs finish
        self.env = _env(self.gate)
        self.logs = tmp_path / "dask-logs"
        self.logs.mkdir(exist_ok=True)
        self.procs: dict[str, subprocess.Popen] = {}

    def _spawn(self, name, args):
        self.procs[name] = subprocess.Popen(
            [self.dask, *args],
            cwd=ROOT,
            env=self.env,
            start_new_session=True,
            stdout=open(self.logs / f"{name}.log", "w"),
            stderr=subprocess.STDOUT,
        )

    def start(self, name: str = "s0", workers: int = 2) -> str:
        port = _free_port()
        addr = f"tcp://127.0.0.1:{port}"
        self._spawn(name, ["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"])
        for i in range(workers):
            self._spawn(
                f"{name}-w{i}",
                [
                    "worker",
                    addr,
                    "--nworkers",
                    "1",
                    "--nthreads",
                    "1",
                    "--no-dashboard",
                    "--memory-limit",
                    "0",
                    "--death-timeout",
                    "10",
                    "--local-directory",
                    str(self.tmp / f"{name}-w{i}"),
                ],
            )
        from distributed import Client

        t0 = time.monotonic()
        while True:
            try:
                with Client(addr, timeout=5) as c:
                    c.wait_for_workers(workers, timeout=60)
                    return addr
            except (OSError, TimeoutError):
                assert time.monotonic() - t0 < 60, (self.logs / f"{name}.log").read_text()
                time.sleep(0.5)

    def kill(self, name: str) -> None:
        """SIGKILL a process group (a worker's nanny and its worker process alike)."""
        try:
            os.killpg(self.procs[name].pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.procs[name].wait(timeout=20)

    def stop(self) -> None:
        for p in self.procs.values():
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        for p in self.procs.values():
            p.wait(timeout=20)


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(tmp_path)
    try:
        yield c
    finally:
        c.stop()


def _start_run(cfg, out, gate, *extra):
    env = _env(gate)
    return subprocess.Popen(
        [sys.executable, "-m", "harness.cli", "run", str(cfg), "--out", str(out), "--no-report", "--quiet", *extra],
        cwd=ROOT,
        env=env,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _finish(proc, timeout=300):
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        pytest.fail(f"run did not finish: {err[-3000:]}")
    return proc.returncode, out, err


def _run_and_kill(cluster, tmp_path, addr, kill):
    """Start a run on the scheduler ``addr``, kill the processes ``kill`` once the
    ungated rows exist (both workers then hold gated jobs), and let the run end, with
    the gate opened after the kill if the scheduler survives, else after the run ended
    (surviving workers then finish nothing more): (config, run folder, rc, stderr)."""
    cfg = tmp_path / "d.yaml"
    cfg.write_text(CFG.format(cache=tmp_path / "cache"))
    out = tmp_path / "dask"
    p = _start_run(cfg, out, cluster.gate, "--scheduler", addr)
    try:
        wait_for_rows(p, out, N_OPEN, timeout=180)
        for name in kill:
            cluster.kill(name)
        assert len(run_rows(out)) == N_OPEN  # the gated jobs were still running or queued
        if "s0" not in kill:
            cluster.gate.touch()  # a worker alone: its tasks finish on the other
        rc, _, err = _finish(p)
        cluster.gate.touch()  # (after a lost scheduler: for the rerun)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    return cfg, out, rc, err


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """The uninterrupted local run every faulted run must reproduce bit for bit."""
    d = tmp_path_factory.mktemp("local")
    cfg = d / "c.yaml"
    cfg.write_text(CFG.format(cache=d / "cache"))
    (d / "gate-open").touch()
    p = _start_run(cfg, d / "out", d / "gate-open", "--workers", "2")
    rc, _, err = _finish(p)
    assert rc == 0, err
    return d / "out"


def _assert_same(a: Path, b: Path):
    ra, rb = run_rows(a), run_rows(b)
    assert len(ra) == N_JOBS and ra.keys() == rb.keys()
    for k in ra:
        assert ra[k]["exr_sha256"] == rb[k]["exr_sha256"], k  # image bytes, metadata too
        assert np.array_equal(read_exr(a / ra[k]["exr"])[0], read_exr(b / rb[k]["exr"])[0]), k
        assert ra[k]["row"]["mse"] == rb[k]["row"]["mse"], k
    import pandas as pd

    for d in (a, b):  # one row per job in the assembled table: none lost, none twice
        df = pd.read_csv(d / "results.csv")
        assert len(df) == N_JOBS and df["job_id"].is_unique


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_worker_sigkilled_mid_run(cluster, local_run, tmp_path):
    addr = cluster.start()
    _, out, rc, err = _run_and_kill(cluster, tmp_path, addr, ["s0-w0"])  # rescheduled on s0-w1
    assert rc == 0, err
    _assert_same(local_run, out)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_scheduler_lost_mid_run_then_resume(cluster, local_run, tmp_path):
    addr = cluster.start("s0")
    # the whole cluster goes away
    cfg, out, rc, err = _run_and_kill(cluster, tmp_path, addr, ["s0", "s0-w0", "s0-w1"])
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "lost the Dask scheduler" in lines[0] and addr in lines[0], lines[0]
    assert "rerun" in lines[0]
    assert len(run_rows(out)) == N_OPEN
    # resume on a new scheduler
    addr2 = cluster.start("s1")
    rc, _, err = _finish(_start_run(cfg, out, cluster.gate, "--scheduler", addr2))
    assert rc == 0, err
    _assert_same(local_run, out)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_scheduler_lost_then_resume_locally(cluster, local_run, tmp_path):
    addr = cluster.start("s0")
    cfg, out, rc, err = _run_and_kill(cluster, tmp_path, addr, ["s0"])
    assert rc == 2 and "lost the Dask scheduler" in err, err
    assert len(run_rows(out)) == N_OPEN
    rc, _, err = _finish(_start_run(cfg, out, cluster.gate, "--workers", "2"))
    assert rc == 0, err
    _assert_same(local_run, out)
