"""Run-folder store: atomic writes, sha256 verification, the run lock, assembly."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from harness import assemble, store


def test_atomic_write_leaves_old_file_on_failure(tmp_path, monkeypatch):
    p = tmp_path / "a.json"
    store.write_json_atomic(p, {"x": 1})

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        store.write_json_atomic(p, {"x": 2})
    # the old content is intact and no temp file is left behind
    assert json.loads(p.read_text()) == {"version": store.VERSION, "x": 1}
    assert sorted(q.name for q in tmp_path.iterdir()) == ["a.json"]


def test_json_has_schema_version(tmp_path):
    store.write_json_atomic(tmp_path / "b.json", {"a": np.float32(0.5), "b": np.arange(2)})
    assert json.loads((tmp_path / "b.json").read_text()) == {"version": store.VERSION, "a": 0.5, "b": [0, 1]}


def test_verify_detects_truncation_and_bitflip(tmp_path):
    px = np.random.default_rng(1).random((4, 5, 3)).astype(np.float32)
    p = tmp_path / "img.exr"
    sha = store.write_exr_with_sidecar(p, px, {"spp": 1})
    assert store.verify(p)["sha256"] == sha
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])  # truncated
    assert store.verify(p) is None
    flipped = bytearray(data)
    flipped[-1] ^= 1  # one bit of pixel data
    p.write_bytes(bytes(flipped))
    assert store.verify(p) is None
    p.write_bytes(data)
    assert store.verify(p) is not None
    store.sidecar_path(p).write_text("{trunc")  # a torn sidecar never verifies
    assert store.verify(p) is None


def test_read_json_rejects_garbage(tmp_path):
    (tmp_path / "x.json").write_bytes(b"\x00\x01")
    assert store.read_json(tmp_path / "x.json") is None
    assert store.read_json(tmp_path / "missing.json") is None
    (tmp_path / "l.json").write_text("[1, 2]")
    assert store.read_json(tmp_path / "l.json") is None


def test_remove_tmp_files(tmp_path):
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / ".a.exr.x1y2.tmp").write_text("partial")
    (tmp_path / "d" / "a.exr").write_text("whole")
    assert store.remove_tmp_files(tmp_path) == 1
    assert [p.name for p in (tmp_path / "d").iterdir()] == ["a.exr"]


def test_run_lock_excludes_second_holder(tmp_path):
    with store.RunLock(tmp_path):
        # flock conflicts between open file descriptions, so a second process is refused
        code = (
            "import sys; from harness import store\n"
            "try:\n store.RunLock(sys.argv[1]).acquire()\nexcept store.RunLockedError as e:\n"
            " print(e); sys.exit(3)\n"
        )
        r = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True)
        assert r.returncode == 3
        assert f"pid {os.getpid()}" in r.stdout and "another samplerbench run" in r.stdout
    # released: the same process can take it again
    store.RunLock(tmp_path).acquire().release()


def test_lock_released_when_holder_is_killed(tmp_path):
    code = (
        "import sys, time; from harness import store\n"
        "store.RunLock(sys.argv[1]).acquire(); print('locked', flush=True); time.sleep(60)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "locked"
        with pytest.raises(store.RunLockedError):
            store.RunLock(tmp_path).acquire()
        p.kill()
        p.wait()
        store.RunLock(tmp_path).acquire().release()  # the kernel dropped the dead holder's lock
    finally:
        if p.poll() is None:
            p.kill()


def _row(scene, sampler, spp, seed, rmse):
    return {"scene": scene, "renderer": "embree", "sampler": sampler, "spp": spp, "seed": seed, "rmse": rmse}


def test_assemble_sorts_rows_and_versions_csv(tmp_path):
    import pandas as pd

    rows = [_row("b", "random", 4, 0, 0.5), _row("a", "random", 16, 1, 0.25), _row("a", "random", 4, 1, 0.5)]
    for i, r in enumerate(rows):
        store.write_json_atomic(store.row_path(tmp_path, f"j{i}"), {"row": r})
    (tmp_path / "rows" / "junk.json").write_text("{")  # an unreadable row is not a result
    out = assemble.assemble(tmp_path)
    assert out["rows"] == 3
    df = pd.read_csv(tmp_path / "results.csv")
    assert list(df.columns[:1]) == ["version"] and (df["version"] == store.VERSION).all()
    assert list(zip(df["scene"], df["spp"])) == [("a", 4), ("a", 16), ("b", 4)]


def test_assemble_fits_scenes_in_a_pool_to_the_same_table(tmp_path):
    # assemble(submit=) fits each scene's curves as its own task: curves never span
    # scenes and each has its own bootstrap seed, so convergence.csv is byte-identical
    from concurrent.futures import Future

    from harness.metrics import error_columns

    rng = np.random.default_rng(3)
    mu = rng.uniform(0.2, 0.8, (16, 16, 3))
    i = 0
    for scene in ("s2", "s1", "s3"):
        for sampler in ("random", "stratified"):
            for spp in (4, 8, 16, 32):
                for seed in range(3):
                    r = error_columns(mu + 0.3 * spp**-0.5 * rng.normal(size=mu.shape), mu)
                    r["tiles"] = json.dumps(r["tiles"])
                    row = dict(scene=scene, renderer="embree", sampler=sampler, spp=spp, seed=seed, **r)
                    store.write_json_atomic(store.row_path(tmp_path, f"j{i}"), {"row": row})
                    i += 1
    assemble.assemble(tmp_path)
    whole = (tmp_path / "convergence.csv").read_bytes()
    calls = []

    def submit(fn, *args):
        calls.append(args[0]["scene"].unique().tolist())
        fut = Future()
        fut.set_result(fn(*args))
        return fut

    assemble.assemble(tmp_path, submit=submit)
    assert calls == [["s1"], ["s2"], ["s3"]]  # one task per (scene, renderer), in sort order
    assert (tmp_path / "convergence.csv").read_bytes() == whole


def test_assemble_without_rows_is_a_user_error(tmp_path):
    from harness import UserError

    with pytest.raises(UserError):
        assemble.assemble(tmp_path)


# --------------------------------------------------------------------------- versioned JSON
def test_load_json_checks_kind_and_version_and_names_the_file(tmp_path):
    p = tmp_path / "doc.json"
    with pytest.raises(store.RunFolderError, match="file not found"):
        store.load_json(p)
    assert store.load_json(p, missing_ok=True) is None
    p.write_text('{"version": 1, "kind": "thing"')
    with pytest.raises(store.RunFolderError, match="not valid JSON") as exc:
        store.load_json(p)
    assert exc.value.file == str(p)
    p.write_text("[1, 2]")
    with pytest.raises(store.RunFolderError, match="not a JSON object"):
        store.load_json(p)
    p.write_text(json.dumps({"version": 1, "kind": "other"}))
    with pytest.raises(store.RunFolderError, match="not a thing file") as exc:
        store.load_json(p, kind="thing")
    assert exc.value.key == "kind"
    p.write_text(json.dumps({"version": 7, "kind": "thing"}))
    with pytest.raises(store.RunFolderError, match="schema version 7") as exc:
        store.load_json(p, kind="thing")
    assert exc.value.key == "version" and exc.value.allowed == str(store.VERSION)


def test_load_json_upgrades_old_versions_one_step_at_a_time(tmp_path):
    p = tmp_path / "doc.json"
    p.write_text(json.dumps({"version": 1, "kind": "test-upgrade", "old_name": 3}))
    calls = []

    @store.register_upgrade("test-upgrade", 1)
    def _to_2(doc):
        calls.append(doc["version"])
        doc["new_name"] = doc.pop("old_name")
        return doc

    @store.register_upgrade("test-upgrade", 2)
    def _to_3(doc):
        calls.append(doc["version"])
        doc["doubled"] = 2 * doc["new_name"]
        return doc

    try:
        doc = store.load_json(p, kind="test-upgrade", version=3)
        assert doc == {"version": 3, "kind": "test-upgrade", "new_name": 3, "doubled": 6}
        assert calls == [1, 2]
        assert store.load_json(p, kind="test-upgrade", version=2)["new_name"] == 3
        with pytest.raises(store.RunFolderError, match="schema version 3"):  # no hook 3 -> 4
            store.load_json(p, kind="test-upgrade", version=4)
    finally:
        store.UPGRADES.pop(("test-upgrade", 1))
        store.UPGRADES.pop(("test-upgrade", 2))
    assert json.loads(p.read_text())["version"] == 1  # upgrading never rewrites the file


def test_load_json_raises_the_callers_error_class(tmp_path):
    from harness import UserError

    class MyError(UserError):
        pass

    with pytest.raises(MyError, match="baseline file not found"):
        store.load_json(tmp_path / "x.json", error=MyError, what="baseline file")


def test_up_to_date_needs_same_inputs_and_unchanged_outputs(tmp_path):
    out, stamp = tmp_path / "out.csv", tmp_path / ".stamp.json"
    assert not store.up_to_date(stamp, {"a": 1}, [out])  # never done
    out.write_text("x\n")
    store.write_stamp(stamp, {"a": 1}, [out])
    assert store.up_to_date(stamp, {"a": 1}, [out])
    assert not store.up_to_date(stamp, {"a": 2}, [out])  # other inputs
    out.write_text("y\n")
    assert not store.up_to_date(stamp, {"a": 1}, [out])  # output changed since
    store.write_stamp(stamp, {"a": 1}, [out])
    out.unlink()
    assert not store.up_to_date(stamp, {"a": 1}, [out])  # output gone
    # inputs compare as JSON: a tuple recorded reads back as a list
    out.write_text("z\n")
    store.write_stamp(stamp, [("s", "embree")], [out])
    assert store.up_to_date(stamp, [("s", "embree")], [out])


def test_run_folder_names_its_files_without_reading(tmp_path):
    folder = store.RunFolder(run_dir=tmp_path / "none")
    assert folder.results_csv == tmp_path / "none" / "results.csv"
    assert folder.info() is None
    with pytest.raises(store.RunFolderError, match="no such run folder"):
        store.RunFolder.load(tmp_path / "none")
    tmp_path.joinpath("run").mkdir()
    with pytest.raises(store.RunFolderError, match="missing results.csv, convergence.csv"):
        store.RunFolder.load(tmp_path / "run")
