"""The run-folder API: layout, versioned JSON, atomic writes, verification, cache, lock.

Layout (docs/ARCHITECTURE.md, "Run folder")::

    <run>/config.yaml  machine.json  run.json  results.csv  convergence.csv  reference_agreement.csv
    <run>/renders/<scene>/<renderer>/<sampler>/spp<N>-seed<S>.exr  (+ .exr.json sidecar)
    <run>/rows/<job-id>.json                    one metrics row per render
    <run>/references/<scene>/<renderer>.exr     (+ .var.exr, .json) copied from the cache
    <cache>/references/<hash>.exr  .var.exr  .json   (+ <hash>/batch-<k>.exr batches)

Every file is written to a temporary name in its folder and renamed into place, so a
reader (or a resumed run) sees either the old file or the whole new one.  Sidecars
carry the sha256 of the file they describe; a file "verifies" when its bytes hash to
the sidecar's value.  Every JSON and CSV carries a schema ``version``; files a user
hands in are read by :func:`load_json` (kind and version checked, old versions
upgraded by registered hooks), files this program verifies itself by :func:`read_json`.
Work whose outputs depend only on known inputs is skipped by :func:`up_to_date`.
:class:`RunFolder` names a run folder's files and reads its tables.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from harness import UserError, atomic

VERSION = 1
ROW_SUFFIX = ".json"
TMP_SUFFIX = atomic.TMP_SUFFIX


class RunLockedError(UserError):
    """Another ``samplerbench run`` holds the run folder."""


class RunFolderError(UserError):
    """The folder is not a samplerbench run folder (or misses a file the command needs)."""


# --------------------------------------------------------------------------- versioned JSON
#: (kind, version) -> function turning a document of that version into the next one.
UPGRADES: dict = {}


def register_upgrade(kind: str | None, from_version: int):
    """Decorator: ``fn(doc) -> doc`` upgrades ``kind`` documents from ``from_version``.

    :func:`load_json` applies the hooks one version at a time until the document has
    the version its caller reads (asv's ``Results.load`` -> ``update_to_N`` pattern).
    """

    def deco(fn):
        UPGRADES[(kind, from_version)] = fn
        return fn

    return deco


def load_json(
    path,
    kind: str | None = None,
    version: int = VERSION,
    *,
    missing_ok: bool = False,
    error: type[UserError] = RunFolderError,
    allowed: str | None = None,
    what: str = "file",
) -> dict | None:
    """A versioned JSON document that a user may have handed in (one line on any problem).

    Parameters
    ----------
    path
        the file.
    kind
        the document's ``kind`` field, if its schema has one (checked).
    version
        the ``version`` the caller reads; an older document is upgraded by the hooks
        :func:`register_upgrade` registered, a newer or unknown one is refused.
    missing_ok
        a missing file gives None instead of an error.
    error, allowed, what
        the :class:`harness.UserError` subclass raised (file, key, what is allowed) and
        the file's name in its message (``"baseline file not found"``).

    Files this program verifies itself (sidecars, rows, stamps: unreadable means
    "recompute") are read with :func:`read_json` instead.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        if missing_ok:
            return None
        raise error(f"{what} not found", file=str(path), allowed=allowed) from None
    except json.JSONDecodeError as exc:
        raise error(f"not valid JSON ({exc.msg} at line {exc.lineno})", file=str(path)) from None
    except (UnicodeDecodeError, IsADirectoryError):
        raise error("not a JSON text file", file=str(path), allowed=allowed) from None
    if not isinstance(doc, dict):
        raise error("not a JSON object", file=str(path), allowed=allowed)
    if kind is not None and doc.get("kind") != kind:
        raise error(f"not a {kind} file", file=str(path), key="kind", allowed=kind)
    have = doc.get("version")
    while isinstance(have, int) and have < version and (kind, have) in UPGRADES:
        doc = UPGRADES[(kind, have)](dict(doc))
        have, doc["version"] = have + 1, have + 1
    if have != version:
        raise error(f"schema version {have!r} is not supported", file=str(path), key="version", allowed=str(version))
    return doc


def up_to_date(stamp, inputs, outputs) -> bool:
    """Whether the work recorded in ``stamp`` is still done: same inputs, outputs unchanged.

    ``inputs`` is any JSON value that identifies what the work read (hashes, names);
    ``outputs`` the paths it wrote.  True when the stamp file records exactly these
    inputs and the sha256 of each output as it is now (a missing output is never up
    to date).  :func:`write_stamp` writes the record after the work.
    """
    old = read_json(stamp)
    if not old or old.get("inputs") != json.loads(json.dumps(inputs, default=str)):
        return False
    now = {Path(o).name: sha256_file(o) for o in outputs}
    return all(now.values()) and old.get("outputs") == now


def write_stamp(stamp_path, inputs, outputs) -> None:
    """Record that the work reading ``inputs`` wrote ``outputs`` (see :func:`up_to_date`)."""
    write_json_atomic(
        stamp_path,
        {
            "inputs": json.loads(json.dumps(inputs, default=str)),
            "outputs": {Path(o).name: sha256_file(o) for o in outputs},
        },
    )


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
    return write_text_atomic(path, json.dumps(obj, indent=1, sort_keys=True, default=_json_default) + "\n", fsync=fsync)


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
    write_json_atomic(
        sidecar_path(path), {"file": path.name, "sha256": sha, "metadata": metadata, **(extra or {})}, fsync=False
    )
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
    """A run folder's copy of a reference: ``mean``, ``var`` (and ``half``) EXRs and the ``meta`` JSON."""
    base = Path(run_dir) / "references" / scene
    return {
        "mean": base / f"{renderer}.exr",
        "var": base / f"{renderer}.var.exr",
        "meta": base / f"{renderer}.json",
        "half": base / f"{renderer}.half.exr",
    }


def cache_reference_paths(cache_dir, key: str) -> dict:
    base = Path(cache_dir) / "references"
    return {
        "mean": base / f"{key}.exr",
        "var": base / f"{key}.var.exr",
        "meta": base / f"{key}.json",
        "batches": base / key,
        "half": base / f"{key}.half.exr",
    }


def verify_cached_reference(cache_dir, key: str) -> dict | None:
    """The cache entry's metadata if mean and variance images match their recorded sha256."""
    p = cache_reference_paths(cache_dir, key)
    meta = read_json(p["meta"])
    if not meta or meta.get("key") != key:
        return None
    if sha256_file(p["mean"]) != meta.get("mean_sha256") or sha256_file(p["var"]) != meta.get("var_sha256"):
        return None
    if meta.get("half_sha256") and sha256_file(p["half"]) != meta["half_sha256"]:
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
    # the odd batches' mean (relMSE's denominator; verified above): entries written
    # without it have none
    half = bool(meta.get("half_sha256"))
    if not (
        have
        and have.get("key") == key
        and sha256_file(dst) == meta["mean_sha256"]
        and sha256_file(dst_var) == meta["var_sha256"]
        and (not half or sha256_file(run_paths["half"]) == meta["half_sha256"])
    ):
        link_or_copy(p["mean"], dst)
        link_or_copy(p["var"], dst_var)
        if half:
            link_or_copy(p["half"], run_paths["half"])
        write_json_atomic(
            dst_meta,
            {
                **meta,
                "scene": scene,
                "renderer": renderer,
                "mean": dst.name,
                "var": dst_var.name,
                **({"half": run_paths["half"].name} if half else {}),
            },
        )
    return meta


# --------------------------------------------------------------------------- locks
class FileLock:
    """An exclusive, non-blocking ``flock`` on ``path``; the file holds the holder's pid.

    The kernel drops the lock when the holder dies (even by SIGKILL), so a crashed
    process never leaves a stale lock behind.  ``flock`` is advisory and local to one
    machine's kernel.
    """

    def __init__(self, path):
        self.path = Path(path)
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def try_acquire(self) -> bool:
        """Take the lock if no other process holds it; True if this object holds it now."""
        import fcntl

        if self._fd is not None:
            return True
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return False
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self._fd = fd
        return True

    def holder(self) -> str:
        """The pid the lock file names ("unknown" if none)."""
        try:
            return self.path.read_bytes()[:200].decode(errors="replace").strip() or "unknown"
        except OSError:
            return "unknown"

    def release(self) -> None:
        if self._fd is not None:
            import fcntl

            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


class RunLock(FileLock):
    """The lock on a run folder (``<run>/.lock``): one run writes into a folder at a time."""

    def __init__(self, run_dir):
        super().__init__(Path(run_dir) / ".lock")

    def acquire(self) -> RunLock:
        if not self.try_acquire():
            raise RunLockedError(
                f"another samplerbench run is writing into this run folder (pid {self.holder()}); "
                "wait for it to finish or choose another --out",
                file=str(self.path.parent),
            )
        return self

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


def write_results(run_dir, rows: list | None = None):
    """Write ``results.csv`` from the rows (default: :func:`load_rows`); returns the DataFrame.

    One row per render, ordered by scene, renderer, label, sampler, spp, seed.
    Raises :class:`RunFolderError` (a UserError) when there are no rows.
    """
    import pandas as pd

    run_dir = Path(run_dir)
    rows = load_rows(run_dir) if rows is None else rows
    if not rows:
        raise RunFolderError("run folder has no result rows (rows/*.json)", file=str(run_dir))
    df = pd.DataFrame(rows)
    order = [c for c in ("scene", "renderer", "label", "sampler", "spp", "seed") if c in df.columns]
    df = df.sort_values(order, kind="stable").reset_index(drop=True)
    write_csv_atomic(run_dir / "results.csv", df)
    return df


def row_files(run_dir) -> list[tuple[str, bytes]]:
    """(name, bytes) of every file in ``rows/``, read once (hash them, then :func:`parse_rows`)."""
    return _row_bytes(run_dir)


def parse_rows(files) -> list[dict]:
    """The metrics rows among :func:`row_files` (unreadable ones are not results)."""
    return _parse_rows(files)


# --------------------------------------------------------------------------- the run folder
def _read_yaml(path: Path) -> dict:
    import yaml

    try:
        return yaml.safe_load(path.read_text()) or {}
    except FileNotFoundError:
        return {}
    except yaml.YAMLError as exc:
        raise RunFolderError(f"not valid YAML: {' '.join(str(exc).split())}", file=str(path)) from None
    except UnicodeDecodeError:
        raise RunFolderError("not a text file", file=str(path)) from None


@dataclass
class RunFolder:
    """One run folder: its layout and, once :meth:`load` ed, its tables and metadata.

    ``RunFolder(run_dir=path)`` names the files (``results_csv``, ``run_json``, ...)
    without reading anything; :meth:`load` reads ``results.csv``, ``convergence.csv``,
    ``config.yaml`` and ``machine.json`` (raising :class:`RunFolderError` on a
    missing or malformed file).  Renders and references are found by
    :meth:`image_path` and :meth:`reference_paths`.
    """

    run_dir: Path
    results: object = None  # pandas DataFrame, one row per render
    convergence: object = None  # pandas DataFrame, one row per curve
    config: dict = field(default_factory=dict)
    machine: dict = field(default_factory=dict)

    def __post_init__(self):
        self.run_dir = Path(self.run_dir)

    # -- layout ------------------------------------------------------------
    @property
    def results_csv(self) -> Path:
        return self.run_dir / "results.csv"

    @property
    def convergence_csv(self) -> Path:
        return self.run_dir / "convergence.csv"

    @property
    def agreement_csv(self) -> Path:
        return self.run_dir / "reference_agreement.csv"

    @property
    def run_json(self) -> Path:
        return self.run_dir / "run.json"

    @property
    def rows_dir(self) -> Path:
        return self.run_dir / "rows"

    def info(self) -> dict | None:
        """``run.json`` (config hash, experiment, creation time), or None if absent."""
        return load_json(self.run_json, missing_ok=True)

    def config_metrics(self) -> list | None:
        """The ``metrics.curves`` list of the resolved config.yaml (None: the fitter's defaults)."""
        import yaml

        try:
            cfg = yaml.safe_load((self.run_dir / "config.yaml").read_text())
        except (OSError, yaml.YAMLError):
            return None
        m = cfg.get("metrics") if isinstance(cfg, dict) else None
        if isinstance(m, dict):  # metrics: {curves: [...], flip: top, ...}
            m = m.get("curves")
        return list(m) if isinstance(m, list) and m else None

    # -- reading -------------------------------------------------------------
    @classmethod
    def load(cls, run_dir) -> RunFolder:
        """Read a run folder's tables (both CSVs must exist: see :mod:`harness.assemble`)."""
        import pandas as pd

        from harness.values import as_bool

        run_dir = Path(run_dir)
        if not run_dir.is_dir():
            raise RunFolderError("no such run folder", file=str(run_dir))
        missing = [n for n in ("results.csv", "convergence.csv") if not (run_dir / n).exists()]
        if missing:
            raise RunFolderError(
                f"missing {', '.join(missing)} and no rows/ folder to assemble them from",
                file=str(run_dir),
                allowed="a run folder written by `samplerbench run`",
            )
        try:
            results = pd.read_csv(run_dir / "results.csv", keep_default_na=True)
            convergence = pd.read_csv(run_dir / "convergence.csv", keep_default_na=True)
        except pd.errors.EmptyDataError as exc:
            raise RunFolderError(f"empty table: {exc}", file=str(run_dir)) from None
        need = {"scene", "renderer", "sampler", "spp", "seed"}
        if not need <= set(results.columns):
            raise RunFolderError(
                f"results.csv lacks columns {sorted(need - set(results.columns))}", file=str(run_dir / "results.csv")
            )
        if "label" not in results.columns:
            results["label"] = results["sampler"]
        results["label"] = results["label"].astype(str)
        results["spp"] = results["spp"].astype(int)
        results["seed"] = results["seed"].astype(int)
        for col in ("artifact_flag", "reference_noise_flag"):
            if col in results.columns:
                results[col] = as_bool(results[col])
        if "artifact_flag" in convergence.columns:
            convergence["artifact_flag"] = as_bool(convergence["artifact_flag"])
        for col in ("scene", "renderer", "sampler", "metric"):
            if col in convergence.columns:
                convergence[col] = convergence[col].astype(str)
        if "label" not in convergence.columns:
            convergence["label"] = _curve_labels(results, convergence)
        convergence["label"] = convergence["label"].astype(str)
        machine = load_json(run_dir / "machine.json", missing_ok=True) or {}
        return cls(
            run_dir=run_dir,
            results=results,
            convergence=convergence,
            config=_read_yaml(run_dir / "config.yaml"),
            machine=machine,
        )

    # -- identities ---------------------------------------------------------
    @property
    def scenes(self) -> list[str]:
        return _ordered(self.results["scene"])

    @property
    def renderers(self) -> list[str]:
        return _ordered(self.results["renderer"])

    @property
    def labels(self) -> list[str]:
        return _ordered(self.results["label"])

    @property
    def spps(self) -> list[int]:
        return sorted(int(s) for s in set(self.results["spp"]))

    def sampler_of(self, label: str) -> tuple[str, dict]:
        """Registry name and parameters of the sampler behind ``label``."""
        from harness.values import sampler_params

        row = self.results[self.results["label"] == label].iloc[0]
        name = row["sampler_name"] if "sampler_name" in row.index else row["sampler"]
        return str(name), sampler_params(row.get("sampler_params", ""))

    def image_path(self, scene, renderer, label, spp, seed) -> Path | None:
        """Path of one render, or None when it is not on disk."""
        sel = self.results
        sel = sel[
            (sel["scene"] == scene)
            & (sel["renderer"] == renderer)
            & (sel["label"] == label)
            & (sel["spp"] == spp)
            & (sel["seed"] == seed)
        ]
        for col in ("path", "image", "exr"):
            if col in sel.columns and len(sel) and isinstance(sel.iloc[0][col], str):
                p = self.run_dir / sel.iloc[0][col]
                if p.exists():
                    return p
        names = [label]
        if len(sel):
            names.append(str(sel.iloc[0]["sampler"]))
        for name in names:
            p = self.run_dir / "renders" / scene / renderer / name / f"spp{int(spp)}-seed{int(seed)}.exr"
            if p.exists():
                return p
        return None

    def reference_paths(self, scene, renderer) -> tuple[Path | None, Path | None]:
        paths = run_reference_paths(self.run_dir, scene, renderer)
        mean, var = paths["mean"], paths["var"]
        return (mean if mean.exists() else None), (var if var.exists() else None)

    def versions(self) -> dict:
        """Versions that make two runs comparable: samplerbench and each renderer's."""
        out = {}
        m = self.machine or {}
        vers = m.get("versions", {}) if isinstance(m.get("versions"), dict) else {}
        sb = vers.get("samplerbench") or m.get("samplerbench") or m.get("samplerbench_version")
        if sb is None:
            import harness

            sb = harness.__version__
        out["samplerbench"] = str(sb)
        renderers = {}
        for src in (m.get("renderers"), vers.get("renderers")):
            if isinstance(src, dict):
                for k, v in src.items():
                    renderers[k] = v.get("version") if isinstance(v, dict) else v
        if "renderer_version" in self.results.columns:
            for r, g in self.results.groupby("renderer"):
                renderers.setdefault(str(r), str(g["renderer_version"].iloc[0]))
        for r in self.renderers:
            renderers.setdefault(r, None)
            if renderers[r] is not None:
                renderers[r] = str(renderers[r])
        out["renderers"] = {k: renderers[k] for k in sorted(renderers)}
        return out


def _ordered(values) -> list:
    """Unique values in first-seen order (keeps the config's order)."""
    seen = {}
    for v in values:
        seen.setdefault(v, None)
    return list(seen)


def _params_text(value) -> str:
    from harness.values import sampler_params

    return json.dumps(sampler_params(value), sort_keys=True)


def _curve_labels(results, convergence) -> list[str]:
    """Sampler label of each convergence row.

    Curves are fitted per (scene, renderer, sampler, sampler_params); the label the
    config gave that sampler is looked up in results.csv (falls back to the name).
    """
    if not len(convergence):
        return []
    labels = {}
    has_params = "sampler_params" in results.columns and "sampler_params" in convergence.columns
    for _, r in results.drop_duplicates(["scene", "renderer", "sampler", "label"]).iterrows():
        curve = (
            r["scene"],
            r["renderer"],
            str(r["sampler"]),
            _params_text(r.get("sampler_params")) if has_params else "",
        )
        labels.setdefault(curve, str(r["label"]))
    out = []
    for _, c in convergence.iterrows():
        curve = (
            c["scene"],
            c["renderer"],
            str(c["sampler"]),
            _params_text(c.get("sampler_params")) if has_params else "",
        )
        out.append(labels.get(curve, str(c["sampler"])))
    return out
