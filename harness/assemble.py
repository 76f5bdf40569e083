"""A run folder's tables from its rows: ``results.csv`` (store) and ``convergence.csv`` (fits).

The store writes the per-render table; curve fitting is :mod:`harness.stats.convergence`'s
(:func:`harness.stats.convergence.fit_curves`, called here through its interface only).
:func:`load_run` is how the report, the check and the baseline read a run folder:
the tables are assembled from ``rows/`` first when they are missing.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from harness import store
from harness.store import RunFolder, RunFolderError


def _fit_part(df, metrics, fit_range=(None, None)):
    from harness.stats.convergence import fit_curves

    return fit_curves(df, metrics=metrics, fit_range=fit_range) if metrics else fit_curves(df, fit_range=fit_range)


def fit(results, metrics: list | None = None, submit=None, fit_range=(None, None)):
    """``convergence.csv``'s table of a results table.

    ``submit`` (``Executor.submit_call``'s signature, optional) fits the curves of each
    (scene, renderer) as one task: curves never span them, the fits are deterministic
    and the tasks are concatenated in the fitter's sort order, so the
    table is the same as one :func:`~harness.stats.convergence.fit_curves` call.
    """
    import pandas as pd

    keys = ["scene", "renderer"]
    parts = (
        sorted(results.groupby(keys, sort=False).groups.items(), key=lambda kv: tuple(map(str, kv[0])))
        if submit is not None and set(keys) <= set(results.columns)
        else []
    )
    if len(parts) > 1:
        futs = [submit(_fit_part, results.loc[idx], metrics, fit_range) for _, idx in parts]
        return pd.concat([f.result() for f in futs], ignore_index=True)
    return _fit_part(results, metrics, fit_range)


def assemble(run_dir, submit=None, rows: list | None = None) -> dict:
    """(Re)write ``results.csv`` and ``convergence.csv`` of a run folder from its rows.

    ``results.csv`` has one row per render (:func:`harness.store.write_results`);
    ``convergence.csv`` is :func:`fit` of it with the config's ``metrics``.

    Returns
    -------
    dict with the paths written and the number of rows.
    """
    folder = RunFolder(run_dir=Path(run_dir))
    df = store.write_results(folder.run_dir, rows)
    from harness.stats.convergence import config_fit_range

    conv = fit(df, folder.config_metrics(), submit=submit, fit_range=config_fit_range(folder.run_dir))
    return {
        "results": folder.results_csv,
        "rows": len(df),
        "convergence": store.write_csv_atomic(folder.convergence_csv, conv),
    }


#: What the two tables are a function of besides the rows and the config's ``metrics`` and
#: ``fit``: the code that parses the rows and writes results.csv (store), the fits and
#: their verdicts (stats), the samplers' declared facts the verdicts read (samplers), and
#: the libraries that compute and format the numbers.  Relative to the repository root.
TABLE_SOURCES = (
    "harness/__init__.py",
    "harness/assemble.py",
    "harness/store.py",
    "harness/values.py",
    "harness/stats/*.py",
    "samplers/*.py",
)
TABLE_LIBRARIES = ("numpy", "pandas", "scipy")
_ROOT = Path(__file__).resolve().parents[1]


def code_fingerprint(root: Path | None = None) -> str:
    """sha256 over :data:`TABLE_SOURCES` (path and content, sorted), the versions of
    :data:`TABLE_LIBRARIES` and Python's: the same rows give the same tables under the same
    fingerprint (the fits are deterministic), so :func:`assemble_if_changed` may keep them."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    root = Path(root) if root is not None else _ROOT
    h = hashlib.sha256()
    for f in sorted({f for pattern in TABLE_SOURCES for f in root.glob(pattern)}):
        h.update(f.relative_to(root).as_posix().encode() + b"\0")
        h.update(hashlib.sha256(f.read_bytes()).digest())
    for lib in TABLE_LIBRARIES:
        try:
            v = version(lib)
        except PackageNotFoundError:
            v = "-"
        h.update(f"{lib} {v}\0".encode())
    h.update(f"python {platform.python_version()}".encode())
    return h.hexdigest()


def assemble_if_changed(run_dir, submit=None) -> bool:
    """:func:`assemble` unless the rows, the code and the CSVs are exactly those of the last
    assembly (``.assembled.json`` records the inputs and the tables' sha256).

    Keeps a fully cached rerun and a repeated ``samplerbench report`` cheap (the fits are
    the costly part); any changed row file, config ``metrics``/``fit``, source file of
    :data:`TABLE_SOURCES`, library version, or an edited or missing table re-assembles.
    Returns whether it assembled.
    """
    folder = RunFolder(run_dir=Path(run_dir))
    files = store.row_files(folder.run_dir)  # read once: hashed here, parsed by assemble
    h = hashlib.sha256()
    for name, data in files:
        h.update(name.encode())
        h.update(hashlib.sha256(data).digest())
    from harness.stats.convergence import config_fit_range

    inputs = {
        "rows": h.hexdigest(),
        "metrics": json.dumps(folder.config_metrics()),
        "fit": json.dumps(config_fit_range(folder.run_dir)),
        "code": code_fingerprint(),
    }
    outputs = (folder.results_csv, folder.convergence_csv)
    stamp = folder.run_dir / ".assembled.json"
    if store.up_to_date(stamp, inputs, outputs):
        return False
    assemble(folder.run_dir, submit=submit, rows=store.parse_rows(files))
    store.write_stamp(stamp, inputs, outputs)
    return True


def ensure_csvs(run_dir, rebuild: bool = False) -> None:
    """Make sure results.csv and convergence.csv exist, assembling them from ``rows/``.

    ``rebuild`` re-assembles even when they exist (``samplerbench report``).
    """
    folder = RunFolder(run_dir=Path(run_dir))
    have = folder.results_csv.exists() and folder.convergence_csv.exists()
    if folder.rows_dir.is_dir() and (rebuild or not have):
        assemble(folder.run_dir)


def load_run(run_dir, rebuild: bool = False) -> RunFolder:
    """Read a run folder (assembling its CSVs from ``rows/`` if needed, or if ``rebuild``)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunFolderError("no such run folder", file=str(run_dir))
    ensure_csvs(run_dir, rebuild=rebuild)
    return RunFolder.load(run_dir)
