"""The run folder and the reference cache: layout, atomic writes, verification, lock.

Layout (see DESIGN.md, "Run folder")::

    <run>/config.yaml  machine.json  results.csv  convergence.csv  reference_agreement.csv
    <run>/renders/<scene>/<renderer>/<sampler>/spp<N>-seed<S>.exr  (+ .exr.json sidecar)
    <run>/rows/<job-id>.json                    one metrics row per render
    <run>/references/<scene>/<renderer>.exr     (+ .var.exr, .json) copied from the cache
    <cache>/references/<hash>.exr  .var.exr  .json   (+ <hash>/batch-<k>.exr batches)

Every file is written to a temporary name in its folder and renamed into place, so a
reader (or a resumed run) sees either the old file or the whole new one.  Sidecars
carry the sha256 of the file they describe; a file "verifies" when its bytes hash to
the sidecar's value.  Every JSON and CSV carries a schema ``version``.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from harness import UserError, atomic

VERSION = 1
ROW_SUFFIX = ".json"
TMP_SUFFIX = atomic.TMP_SUFFIX


class RunLockedError(UserError):
    """Another ``samplerbench run`` holds the run folder."""


# --------------------------------------------------------------------------- atomic I/O
# fsync'd temp file + rename (harness.atomic); the names are the store's public API
write_bytes_atomic = atomic.write_bytes
write_text_atomic = atomic.write_text


def write_json_atomic(path, obj: dict, fsync: bool = True) -> Path:
    """Atomic JSON write; adds the schema ``version`` if missing.

    ``fsync=False`` for files that are verified before use (sidecars, rows): one lost
    to a power cut reads as missing or fails its sha256, and is recomputed.
    """
    if "version" not in obj:
        obj = {"version": VERSION, **obj}
    return write_text_atomic(path, json.dumps(obj, indent=1, sort_keys=True, default=_json_default) + "\n",
                             fsync=fsync)


def _json_default(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def read_json(path) -> dict | None:
    """The parsed JSON object at ``path``, or None if missing/unreadable/truncated."""
    try:
        with open(path, "rb") as f:
            obj = json.loads(f.read())
    except (OSError, ValueError):
        return None
    return obj if isinstance(obj, dict) else None


def sha256_file(path) -> str | None:
    """Hex sha256 of a file's bytes, or None if it cannot be read."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
    except OSError:
        return None
    return h.hexdigest()


def write_exr_with_sidecar(path, pixels, metadata: dict, extra: dict | None = None) -> str:
    """Write an EXR atomically, then its ``.json`` sidecar (sha256, metadata); returns the sha."""
    from harness.images import write_exr

    path = Path(path)
    write_exr(path, pixels, metadata)
    sha = sha256_file(path)
    # no fsync: the image is not fsync'd either; a torn pair fails verify() and is redone
    write_json_atomic(sidecar_path(path), {"file": path.name, "sha256": sha, "metadata": metadata,
                                           **(extra or {})}, fsync=False)
    return sha


def sidecar_path(path) -> Path:
    path = Path(path)
    return path.with_name(path.name + ".json")


def verify(path) -> dict | None:
    """The sidecar dict if ``path`` exists and matches its sidecar's sha256, else None."""
    side = read_json(sidecar_path(path))
    if not side or "sha256" not in side:
        return None
    if sha256_file(path) != side["sha256"]:
        return None
    return side


def remove_tmp_files(*roots, min_age: float = 0.0, recursive: bool = True) -> int:
    """Delete leftover ``.<name>.*.tmp`` files (from a killed writer) under ``roots``.

    ``min_age`` (seconds) spares temp files that may belong to a writer that is still
    alive (another run sharing the cache).
    """
    import time

    n = 0
    now = time.time()
    for root in roots:
        root = Path(root)
        if not root.is_dir():
            continue
        for p in (root.rglob if recursive else root.glob)(f".*{TMP_SUFFIX}"):
            try:
                if min_age and now - p.stat().st_mtime < min_age:
                    continue
                p.unlink()
                n += 1
            except OSError:
                pass
    return n


def remove_unverified(root) -> int:
    """Delete ``.exr`` files under ``root`` whose sidecar is missing or does not match,
    and sidecars whose image is gone.

    A writer killed between renaming an image into place and writing its sidecar
    leaves a whole image that nothing vouches for; an interrupted run removes it so
    that every image in the run folder verifies.
    """
    n = 0
    root = Path(root)
    if not root.is_dir():
        return 0
    for p in root.rglob("*.exr"):
        if verify(p) is None:
            p.unlink(missing_ok=True)
            sidecar_path(p).unlink(missing_ok=True)
            n += 1
    for side in root.rglob("*.exr.json"):
        if not side.with_name(side.name[:-5]).exists():
            side.unlink(missing_ok=True)
            n += 1
    return n


# --------------------------------------------------------------------------- layout
def render_relpath(scene: str, renderer: str, sampler: str, spp: int, seed: int) -> str:
    return f"renders/{scene}/{renderer}/{sampler}/spp{spp}-seed{seed}.exr"


def job_id(scene: str, renderer: str, sampler: str, spp: int, seed: int) -> str:
    return f"{scene}--{renderer}--{sampler}--spp{spp}-seed{seed}"


def row_path(run_dir, jid: str) -> Path:
    return Path(run_dir) / "rows" / f"{jid}{ROW_SUFFIX}"


def run_reference_paths(run_dir, scene: str, renderer: str) -> dict:
    """A run folder's copy of a reference: ``mean`` and ``var`` EXRs and the ``meta`` JSON."""
    base = Path(run_dir) / "references" / scene
    return {"mean": base / f"{renderer}.exr", "var": base / f"{renderer}.var.exr",
            "meta": base / f"{renderer}.json"}


def cache_reference_paths(cache_dir, key: str) -> dict:
    base = Path(cache_dir) / "references"
    return {"mean": base / f"{key}.exr", "var": base / f"{key}.var.exr", "meta": base / f"{key}.json",
            "batches": base / key}


def verify_cached_reference(cache_dir, key: str) -> dict | None:
    """The cache entry's metadata if mean and variance images match their recorded sha256."""
    p = cache_reference_paths(cache_dir, key)
    meta = read_json(p["meta"])
    if not meta or meta.get("key") != key:
        return None
    if sha256_file(p["mean"]) != meta.get("mean_sha256") or sha256_file(p["var"]) != meta.get("var_sha256"):
        return None
    return meta


def link_or_copy(src, dst) -> None:
    """Hard-link ``src`` to ``dst`` (atomically replacing it), copying across file systems."""
    import shutil

    src, dst = Path(src), Path(dst)
    with atomic.atomic_path(dst) as tmp:
        os.unlink(tmp)  # os.link needs a free name
        try:
            os.link(src, tmp)
        except OSError:
            shutil.copyfile(src, tmp)


def install_reference(run_dir, scene: str, renderer: str, cache_dir, key: str) -> dict:
    """Make ``references/<scene>/<renderer>.exr`` (+ .var.exr, .json) in the run folder."""
    meta = verify_cached_reference(cache_dir, key)
    if meta is None:
        raise RuntimeError(f"cached reference {key} does not verify")
    p = cache_reference_paths(cache_dir, key)
    run_paths = run_reference_paths(run_dir, scene, renderer)
    dst, dst_var, dst_meta = run_paths["mean"], run_paths["var"], run_paths["meta"]
    have = read_json(dst_meta)
    if not (have and have.get("key") == key and sha256_file(dst) == meta["mean_sha256"]
            and sha256_file(dst_var) == meta["var_sha256"]):
        link_or_copy(p["mean"], dst)
        link_or_copy(p["var"], dst_var)
        write_json_atomic(dst_meta, {**meta, "scene": scene, "renderer": renderer,
                                     "mean": dst.name, "var": dst_var.name})
    return meta


# --------------------------------------------------------------------------- lock
class RunLock:
    """An exclusive, non-blocking lock on a run folder (``<run>/.lock``, ``flock``).

    The kernel drops the lock when the holder dies (even by SIGKILL), so a crashed
    run never leaves a stale lock behind.
    """

    def __init__(self, run_dir):
        self.path = Path(run_dir) / ".lock"
        self._fd = None

    def acquire(self) -> "RunLock":
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = os.read(fd, 200).decode(errors="replace").strip() or "unknown"
            finally:
                os.close(fd)
            raise RunLockedError(
                f"another samplerbench run is writing into this run folder (pid {holder}); "
                "wait for it to finish or choose another --out", file=str(self.path.parent)) from None
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            import fcntl

            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()


# --------------------------------------------------------------------------- assembly
def load_rows(run_dir) -> list[dict]:
    """Every verified metrics row in ``<run>/rows`` (sorted by job id)."""
    return _parse_rows(_row_bytes(run_dir))


def _row_bytes(run_dir) -> list[tuple[str, bytes]]:
    out = []
    for p in sorted((Path(run_dir) / "rows").glob(f"*{ROW_SUFFIX}")):
        try:
            out.append((p.name, p.read_bytes()))
        except OSError:
            pass
    return out


def _parse_rows(files) -> list[dict]:
    rows = []
    for _, data in files:
        try:
            obj = json.loads(data)
        except ValueError:
            continue
        if isinstance(obj, dict) and isinstance(obj.get("row"), dict):
            rows.append(obj["row"])
    return rows


def write_csv_atomic(path, df) -> Path:
    """Write a DataFrame as CSV atomically; a ``version`` column is added first if missing."""
    if "version" not in df.columns:
        df = df.copy()
        df.insert(0, "version", VERSION)
    return write_text_atomic(path, df.to_csv(index=False))


def _fit_part(df, metrics):
    from harness.convergence import fit_curves

    return fit_curves(df, metrics=metrics) if metrics else fit_curves(df)


def assemble(run_dir, submit=None, rows: list | None = None) -> dict:
    """(Re)write ``results.csv`` and ``convergence.csv`` of a run folder from its rows.

    ``results.csv`` has one row per render (the rows in ``rows/``, ordered by scene,
    renderer, sampler, spp, seed); ``convergence.csv`` is
    :func:`harness.convergence.fit_curves` of it.

    ``submit`` (``Executor.submit`` of a process pool, optional) fits the curves of
    each (scene, renderer) as one task: curves never span them, each curve's bootstrap
    has its own seed and the tasks are concatenated in the fitter's sort order, so the
    table is the same as one :func:`fit_curves` call.

    Returns
    -------
    dict with the paths written and the number of rows.
    """
    import pandas as pd

    run_dir = Path(run_dir)
    rows = load_rows(run_dir) if rows is None else rows
    if not rows:
        raise UserError("run folder has no result rows (rows/*.json)", file=str(run_dir))
    df = pd.DataFrame(rows)
    order = [c for c in ("scene", "renderer", "label", "sampler", "spp", "seed") if c in df.columns]
    df = df.sort_values(order, kind="stable").reset_index(drop=True)
    out = {"results": write_csv_atomic(run_dir / "results.csv", df), "rows": len(df)}
    metrics = _config_metrics(run_dir)
    keys = ["scene", "renderer"]
    parts = sorted(df.groupby(keys, sort=False).groups.items(), key=lambda kv: tuple(map(str, kv[0]))) \
        if submit is not None and set(keys) <= set(df.columns) else []
    if len(parts) > 1:
        futs = [submit(_fit_part, df.loc[idx], metrics) for _, idx in parts]
        conv = pd.concat([f.result() for f in futs], ignore_index=True)
    else:
        conv = _fit_part(df, metrics)
    out["convergence"] = write_csv_atomic(run_dir / "convergence.csv", conv)
    return out


def _config_metrics(run_dir: Path) -> list | None:
    """The ``metrics:`` list of the run's resolved config.yaml (None: fitter defaults)."""
    import yaml

    try:
        cfg = yaml.safe_load((Path(run_dir) / "config.yaml").read_text())
    except (OSError, yaml.YAMLError):
        return None
    m = cfg.get("metrics") if isinstance(cfg, dict) else None
    return list(m) if isinstance(m, list) and m else None


def assemble_if_changed(run_dir, submit=None) -> bool:
    """:func:`assemble` unless the rows and the CSVs are exactly those of the last assembly.

    Keeps a fully cached rerun cheap (the convergence bootstrap is the costly part).
    Returns whether it assembled.
    """
    run_dir = Path(run_dir)
    h = hashlib.sha256()
    files = _row_bytes(run_dir)   # read once: hashed here, parsed by assemble
    for name, data in files:
        h.update(name.encode())
        h.update(hashlib.sha256(data).digest())
    h.update(json.dumps(_config_metrics(run_dir)).encode())
    stamp_path = run_dir / ".assembled.json"
    stamp = read_json(stamp_path)
    outs = {n: sha256_file(run_dir / n) for n in ("results.csv", "convergence.csv")}
    if stamp and stamp.get("rows") == h.hexdigest() and stamp.get("outputs") == outs and all(outs.values()):
        return False
    assemble(run_dir, submit=submit, rows=_parse_rows(files))
    outs = {n: sha256_file(run_dir / n) for n in ("results.csv", "convergence.csv")}
    write_json_atomic(stamp_path, {"rows": h.hexdigest(), "outputs": outs})
    return True
