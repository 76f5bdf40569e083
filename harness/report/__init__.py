"""Static HTML report of a run folder: summary, convergence, images, artifacts, samplers.

:func:`build_report` reads ``results.csv`` / ``convergence.csv`` (assembling them from
``rows/`` if needed), the renders and references of a run folder, writes PNG/SVG
files under ``RUN_DIR/report/`` and ``RUN_DIR/index.html`` (plots drawn in the page by plotly.js).  Every link is relative
and no external asset is used, so the folder can be zipped, copied or opened offline.
"""

from __future__ import annotations

from pathlib import Path

from .data import Run, RunFolderError, load_run  # noqa: F401

__all__ = ["build_report", "write_headline_csv", "load_run", "Run", "RunFolderError"]


def build_report(run_dir, rebuild_csv: bool = False, submit=None) -> Path:
    """Build ``RUN_DIR/index.html`` and its figures; return the index path.

    Parameters
    ----------
    run_dir : path
        A run folder written by ``samplerbench run``.
    rebuild_csv : bool
        Re-assemble results.csv / convergence.csv from ``rows/`` first, unless they are
        those of the last assembly of the same rows by the same code
        (:func:`harness.assemble.assemble_if_changed`: the same tables either way).
    submit : callable, optional
        ``Executor.submit`` of a process pool that fits the curves (when re-assembling)
        and runs the sections' slow computations (see
        :class:`~harness.report.builder.ReportBuilder`); default: all here.
    """
    from .builder import ReportBuilder

    if rebuild_csv and (Path(run_dir) / "rows").is_dir():
        from harness.assemble import assemble_if_changed

        # the curves of each (scene, renderer) fitted in the pool, when they are fitted
        assemble_if_changed(run_dir, submit=submit)
    run = load_run(run_dir)
    return ReportBuilder(run, submit=submit).build()


def write_headline_csv(run_dir) -> Path:
    """Write only ``RUN_DIR/headline.csv`` (no figures, no page); return its path.

    ``samplerbench run --no-report`` (or ``report: false``) still leaves the headline
    table, so every run folder with curves has one.
    """
    from .headline import write_headline

    write_headline(load_run(run_dir))
    return Path(run_dir) / "headline.csv"
