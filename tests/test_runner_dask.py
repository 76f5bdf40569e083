"""The Dask executor: a real `dask scheduler` and two `dask worker` processes on 127.0.0.1."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main
from harness.images import read_exr

ROOT = Path(__file__).resolve().parent.parent

CFG = """experiment: dask-tiny
resolution: 16
cache: {cache}
scenes: [soft-shadow, checker-plane]
renderers: [embree]
samplers: [random, stratified, {{name: halton, params: {{randomization: owen}}}}]
spp: [1, 4, 16]
seeds: 2
reference: {{spp: 64, batches: 4}}
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def cluster(tmp_path):
    dask = shutil.which("dask", path=os.path.dirname(sys.executable)) or shutil.which("dask")
    if dask is None:
        pytest.skip("the dask command line is not installed")
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    logs = tmp_path / "dask-logs"
    logs.mkdir()
    procs = [
        subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            cwd=ROOT,
            env=env,
            start_new_session=True,
            stdout=open(logs / "scheduler.log", "w"),
            stderr=subprocess.STDOUT,
        )
    ]
    try:
        for i in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        dask,
                        "worker",
                        addr,
                        "--nworkers",
                        "1",
                        "--nthreads",
                        "1",
                        "--no-dashboard",
                        "--memory-limit",
                        "0",
                        "--local-directory",
                        str(tmp_path / f"w{i}"),
                    ],
                    cwd=ROOT,
                    env=env,
                    start_new_session=True,
                    stdout=open(logs / f"worker{i}.log", "w"),
                    stderr=subprocess.STDOUT,
                )
            )
        from distributed import Client

        t0 = time.monotonic()
        while True:
            try:
                with Client(addr, timeout=5) as c:
                    c.wait_for_workers(2, timeout=60)
                    break
            except (OSError, TimeoutError):
                assert time.monotonic() - t0 < 60, (logs / "scheduler.log").read_text()
                time.sleep(0.5)
        yield addr
    finally:
        for p in reversed(procs):
            try:
                os.killpg(p.pid, 15)
            except ProcessLookupError:
                pass
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, 9)


def _rows(out):
    return {p.stem: json.loads(p.read_text()) for p in (out / "rows").glob("*.json")}


@pytest.mark.slow
def test_dask_run_is_bit_identical_to_local(cluster, tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(CFG.format(cache=tmp_path / "cache-local"))
    assert main(["run", str(cfg), "--out", str(tmp_path / "local"), "--no-report", "--quiet", "--workers", "1"]) == 0
    # separate cache: the references are rendered by the Dask workers too
    cfg2 = tmp_path / "d.yaml"
    cfg2.write_text(CFG.format(cache=tmp_path / "cache-dask"))
    assert (
        main(["run", str(cfg2), "--out", str(tmp_path / "dask"), "--no-report", "--quiet", "--scheduler", cluster]) == 0
    )
    local, dist = _rows(tmp_path / "local"), _rows(tmp_path / "dask")
    assert len(local) == 2 * 3 * 3 * 2 and local.keys() == dist.keys()
    for k in local:
        a, _ = read_exr(tmp_path / "local" / local[k]["exr"])
        b, _ = read_exr(tmp_path / "dask" / dist[k]["exr"])
        assert np.array_equal(a, b), k  # bit-identical pixels
        assert local[k]["exr_sha256"] == dist[k]["exr_sha256"]  # and bytes (metadata too)
        assert local[k]["row"]["mse"] == dist[k]["row"]["mse"]
    for scene in ("soft-shadow", "checker-plane"):
        ra, _ = read_exr(tmp_path / "local" / "references" / scene / "embree.exr")
        rb, _ = read_exr(tmp_path / "dask" / "references" / scene / "embree.exr")
        assert np.array_equal(ra, rb)


def test_unreachable_scheduler_is_a_one_line_error(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(CFG.format(cache=tmp_path / "cache"))
    rc = main(["run", str(cfg), "--out", str(tmp_path / "r"), "--scheduler", f"tcp://127.0.0.1:{_free_port()}"])
    err = capsys.readouterr().err
    assert rc == 2 and "cannot reach the Dask scheduler" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()
