"""A disk that fills up mid-run, and a per-file size limit (RLIMIT_FSIZE), with real processes.

The small disk is a tmpfs of 8 MiB mounted for the test (root only; skipped where
mounting is not allowed), nearly filled by a ballast file.  ``samplerbench run`` must
stop with one clear line, leave no temp file and no row or image that does not
verify, and after the ballast is deleted a rerun must finish with exactly the rows of
an uninterrupted run.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

import samplers
from harness import store

ROOT = Path(__file__).resolve().parent.parent

# 1 scene x 3 samplers x 3 spp x 4 seeds = 36 render jobs at 16x16 (+4 reference batches)
CFG = """experiment: disk-full
resolution: 16
cache: {cache}
scenes: [soft-shadow]
renderers: [embree]
samplers: [random, stratified, {{name: halton, params: {{randomization: owen}}}}]
spp: [4, 16, 64]
seeds: 4
reference: {{spp: 256, batches: 4}}
executor: {{kind: local, workers: 2}}
"""
N_JOBS = 36


def _run(cfg, out, *extra, preexec=None, timeout=600):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.run(
        [sys.executable, "-m", "harness.cli", "run", str(cfg), "--out", str(out), "--no-report", "--quiet", *extra],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=preexec,
    )
    return p.returncode, p.stdout, p.stderr


def _rows(out: Path) -> dict:
    d = out / "rows"
    return {p.stem: json.loads(p.read_text()) for p in d.glob("*.json")} if d.is_dir() else {}


def _check_nothing_partial(out: Path, cache: Path):
    assert not [p for r in (out, cache) if r.exists() for p in r.rglob(f"*{store.TMP_SUFFIX}")]
    for jid, row in _rows(out).items():  # every row on disk is whole and its image verifies
        assert store.sha256_file(out / row["exr"]) == row["exr_sha256"], jid
    for exr in (out / "renders").rglob("*.exr") if (out / "renders").exists() else []:
        assert store.verify(exr) is not None, exr  # no image without a verifying sidecar


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    d = tmp_path_factory.mktemp("full-disk-ref")
    cfg = d / "c.yaml"
    cfg.write_text(CFG.format(cache=d / "cache"))
    rc, _, err = _run(cfg, d / "out")
    assert rc == 0, err
    return _rows(d / "out")


def _same_rows(a: dict, b: dict):
    assert len(a) == N_JOBS and a.keys() == b.keys()
    for k in a:
        assert a[k]["exr_sha256"] == b[k]["exr_sha256"], k
        ra = {c: v for c, v in a[k]["row"].items() if c not in ("render_seconds", "samples_per_second")}
        rb = {c: v for c, v in b[k]["row"].items() if c not in ("render_seconds", "samples_per_second")}
        assert ra == rb, k


@pytest.fixture
def small_fs(tmp_path):
    """An 8 MiB tmpfs at tmp_path/fs (unmounted afterwards, even on failure)."""
    mnt = tmp_path / "fs"
    mnt.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a small tmpfs needs root")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_disk_full_mid_run_then_resume(small_fs, uninterrupted):
    cfg = small_fs / "c.yaml"
    cfg.write_text(CFG.format(cache=small_fs / "cache"))
    out, cache = small_fs / "out", small_fs / "cache"
    ballast = small_fs / "ballast"
    # leave room for the references and a few jobs (each job: EXR + sidecar + row, one
    # 4 KiB tmpfs page or more each), not for all 36
    free = shutil.disk_usage(small_fs).free
    with open(ballast, "wb") as f:
        f.write(b"\0" * (free - 240 * 1024))
    rc, _, err = _run(cfg, out)
    # the estimate sees the run will not fit: refused before anything is written
    assert rc == 2 and "of disk" in err and "--force" in err, err
    assert not out.exists()
    rc, _, err = _run(cfg, out, "--force")
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "disk full while writing" in lines[0] and "rerun to resume" in lines[0], lines[0]
    done = _rows(out)
    assert len(done) < N_JOBS
    _check_nothing_partial(out, cache)
    ballast.unlink()  # space is freed
    rc, _, err = _run(cfg, out)
    assert rc == 0, err
    _check_nothing_partial(out, cache)
    _same_rows(uninterrupted, _rows(out))
    # What finished before was not redone.  A progressive (nested) sampler renders all
    # levels of one (scene, renderer, sampler, seed) in one job, and a group that the
    # disk cut short reruns as a whole, so its finished levels may be redone;
    # per-level jobs and whole groups must be left untouched.
    groups = Counter(_group(jid) for jid in done)
    after = _rows(out)
    kept = 0
    for jid, row in done.items():
        label = _group(jid)[2]
        if samplers.facts(*SAMPLERS[label]).nested and groups[_group(jid)] < N_LEVELS:
            continue
        assert after[jid]["attempt"] == row["attempt"], jid
        kept += 1
    assert kept > 0  # the check above was not vacuous


# the config's sampler labels and levels, for the grouping of progressive jobs
SAMPLERS = {
    "random": ("random", {}),
    "stratified": ("stratified", {}),
    "halton-owen": ("halton", {"randomization": "owen"}),
}
N_LEVELS = 3


def _group(jid: str) -> tuple:
    """``scene--renderer--label--sppN-seedS`` -> (scene, renderer, label, seed)."""
    scene, renderer, label, rest = jid.split("--")
    return scene, renderer, label, rest.split("-")[-1]


def _fsize_limit(nbytes):
    def preexec():
        # writes past the limit fail with EFBIG instead of killing the process (SIGXFSZ);
        # the ignored signal and the limit are inherited by the worker processes
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))

    return preexec


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_file_size_limit_then_resume(tmp_path, uninterrupted):
    """RLIMIT_FSIZE (works without root): a file over 2 kB cannot be written."""
    cfg = tmp_path / "c.yaml"
    cfg.write_text(CFG.format(cache=tmp_path / "cache"))
    out = tmp_path / "out"
    rc, _, err = _run(cfg, out, preexec=_fsize_limit(2048))
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1, err
    assert "disk full while writing" in lines[0] and "File too large" in lines[0], lines[0]
    _check_nothing_partial(out, tmp_path / "cache")
    rc, _, err = _run(cfg, out)
    assert rc == 0, err
    _same_rows(uninterrupted, _rows(out))
