"""``samplerbench report RUN_DIR``: (re)build results.csv, convergence.csv and index.html.

Reads only the run folder (rows, renders, references); nothing is rendered.  results.csv
and convergence.csv are kept when the last assembly recorded the same rows, config and
table code (:func:`harness.assemble.assemble_if_changed`: a refit would write the same
bytes).  The last line printed is the path of ``index.html``.
"""

from __future__ import annotations

HELP = "(re)build results.csv, convergence.csv and index.html of a run folder"


def add_arguments(parser) -> None:
    parser.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written by `samplerbench run`")
    parser.add_argument(
        "--no-assemble",
        action="store_true",
        help="use the existing results.csv/convergence.csv instead of re-assembling rows/",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="processes that fit the curves and compute the artifact and sampler views "
        "(default: 2 where the machine has 2 cores or more; 1: all in this one)",
    )


#: BLAS/OpenMP thread pools of the report's processes: one thread each (unless the
#: environment says otherwise), set before numpy loads.  The report's parallelism is its
#: worker processes; idle BLAS threads spinning beside them cost CPU time on a small
#: machine (measured: the convergence fits of a quick.yaml run folder took ~1/3 more CPU
#: time on 2 cores with OpenBLAS's default threads than with one).
THREAD_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def run(args) -> int:
    import os

    for k in THREAD_ENV:
        os.environ.setdefault(k, "1")

    from harness import UserError
    from harness.report import build_report

    workers = args.workers if args.workers is not None else min(2, os.cpu_count() or 1)
    if workers < 1:
        raise UserError(f"--workers must be >= 1, got {workers}")
    if workers == 1:
        index = build_report(args.run_dir, rebuild_csv=not args.no_assemble)
    else:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(workers, mp_context=_context()) as pool:
            index = build_report(args.run_dir, rebuild_csv=not args.no_assemble, submit=pool.submit)
    print(index)
    return 0


def _context():
    """Forked workers where that is safe: they start with this process's imports (pandas,
    numpy, the report) instead of importing them again, ~1-2 s of CPU each; spawned ones
    where fork is unavailable or an LLVM JIT (Dr.Jit) is loaded."""
    import multiprocessing as mp
    import sys

    if "fork" in mp.get_all_start_methods() and "drjit" not in sys.modules:
        # what the workers' tasks import, imported once here before the fork (the fits'
        # module and the artifact test's), instead of once in each worker
        from harness.run.executors import FIT_IMPORTS, REPORT_IMPORTS, warm_imports

        warm_imports(FIT_IMPORTS + REPORT_IMPORTS + ("harness.metrics.artifacts",))
        return mp.get_context("fork")
    return mp.get_context("spawn")
