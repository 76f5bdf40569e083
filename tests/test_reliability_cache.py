"""The shared reference cache with real processes: two runs at once, damaged entries.

Two *different* experiments that need the same reference share one cache; started at
once, exactly one of them renders the reference (the other waits on the entry's lock
and uses it), and both finish against the same verified entry.  A truncated or
bit-flipped entry is found, reported and rebuilt bit-identically, and the renders
measured against it are not redone.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from harness import store

ROOT = Path(__file__).resolve().parent.parent

# same scene, renderer and reference -> the same cache entry; different samplers
CFG = """experiment: {name}
resolution: 32
cache: {cache}
scenes: [soft-shadow]
renderers: [embree]
samplers: [{sampler}]
spp: [4, 16]
seeds: 2
reference: {{spp: 4096, batches: 4}}
executor: {{kind: local, workers: 1}}
"""


def _start(cfg, out):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        [sys.executable, "-m", "harness.cli", "run", str(cfg), "--out", str(out), "--no-report", "--quiet"],
        cwd=ROOT,
        env=env,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _finish(p, timeout=600):
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate()
        pytest.fail(f"run did not finish: {err[-2000:]}")
    return p.returncode, out, err


def _built(stdout: str) -> tuple[int, int]:
    m = re.search(r"references: (\d+) built, (\d+) cached", stdout)
    assert m, stdout
    return int(m.group(1)), int(m.group(2))


def _entries(cache: Path) -> list[str]:
    return sorted(p.stem for p in (cache / "references").glob("*.json"))


def _rows(out: Path) -> dict:
    return {p.stem: json.loads(p.read_text()) for p in (out / "rows").glob("*.json")}


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_two_experiments_share_one_cache_at_once(tmp_path):
    cache = tmp_path / "cache"
    cfgs = []
    for name, sampler in (("exp-a", "random"), ("exp-b", "stratified")):
        c = tmp_path / f"{name}.yaml"
        c.write_text(CFG.format(name=name, cache=cache, sampler=sampler))
        cfgs.append(c)
    procs = [_start(c, tmp_path / c.stem) for c in cfgs]  # started at once
    try:
        results = [_finish(p) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    for rc, _, err in results:
        assert rc == 0, err
    built = [_built(out) for _, out, _ in results]
    # one reference between them, rendered by exactly one run; the other used its entry
    assert sorted(built) == [(0, 1), (1, 0)], built
    (entry,) = _entries(cache)
    meta = store.verify_cached_reference(cache, entry)
    assert meta is not None
    for c in cfgs:
        rows = _rows(tmp_path / c.stem)
        assert len(rows) == 4
        assert {r["reference_sha256"] for r in rows.values()} == {meta["mean_sha256"]}
        # what the run's jobs read: its installed reference is the verified entry, whole
        installed = store.run_reference_paths(tmp_path / c.stem, "soft-shadow", "embree")
        assert store.sha256_file(installed["mean"]) == meta["mean_sha256"]
        assert store.sha256_file(installed["var"]) == meta["var_sha256"]
    assert not list(cache.rglob(f"*{store.TMP_SUFFIX}"))


def test_entry_lock_excludes_other_processes(tmp_path):
    """The lock is exclusive across processes and dropped when its holder dies."""
    from harness.run.cache import EntryLock

    code = (
        "import sys, time; from harness.run.cache import EntryLock; "
        "l = EntryLock(sys.argv[1], 'abc'); assert l.try_acquire(); print('held', flush=True); "
        "time.sleep(60)"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    holder = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        mine = EntryLock(tmp_path, "abc")
        assert not mine.try_acquire()
        holder.kill()  # SIGKILL: the kernel drops the lock
        holder.wait(timeout=20)
        t0 = time.monotonic()
        while not mine.try_acquire():
            assert time.monotonic() - t0 < 10
            time.sleep(0.05)
        mine.release()
    finally:
        if holder.poll() is None:
            holder.kill()


def _truncate(path: Path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _flip(path: Path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x10
    path.write_bytes(bytes(data))


@pytest.mark.slow
@pytest.mark.timeout(900)
@pytest.mark.parametrize("damage, image", [(_truncate, "mean"), (_flip, "var")], ids=["truncated", "bit-flip"])
def test_damaged_entry_is_reported_and_rebuilt(tmp_path, damage, image):
    cache = tmp_path / "cache"
    cfg = tmp_path / "c.yaml"
    cfg.write_text(CFG.format(name="dmg", cache=cache, sampler="random").replace("spp: 4096", "spp: 256"))
    out = tmp_path / "out"
    rc, _, err = _finish(_start(cfg, out))
    assert rc == 0, err
    (entry,) = _entries(cache)
    paths = store.cache_reference_paths(cache, entry)
    before = paths[image].read_bytes()
    rows = _rows(out)
    # break the cache's file in place (the run folder's hard link breaks with it)
    damage(paths[image])
    assert store.verify_cached_reference(cache, entry) is None
    rc, stdout, err = _finish(_start(cfg, out))
    assert rc == 0, err
    assert f"reference cache entry {entry[:12]}" in err and "damaged" in err, err
    assert f"rebuilt damaged reference cache entry {entry[:12]}" in stdout, stdout
    assert "does not match its sha256" in stdout
    assert _built(stdout) == (1, 0)
    assert store.verify_cached_reference(cache, entry) is not None
    assert paths[image].read_bytes() == before  # rebuilt bit-identically
    after = _rows(out)
    assert after.keys() == rows.keys()
    for k in rows:  # renders were not redone
        assert after[k]["attempt"] == rows[k]["attempt"], k
