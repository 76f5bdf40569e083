"""``samplerbench report RUN_DIR``: (re)build results.csv, convergence.csv and index.html.

Reads only the run folder (rows, renders, references); nothing is rendered.  The last
line printed is the path of ``index.html``.
"""
from __future__ import annotations

HELP = "(re)build results.csv, convergence.csv and index.html of a run folder"


def add_arguments(parser) -> None:
    parser.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written by `samplerbench run`")
    parser.add_argument("--no-assemble", action="store_true",
                        help="use the existing results.csv/convergence.csv instead of re-assembling rows/")
    parser.add_argument("--workers", type=int, default=1, metavar="N",
                        help="processes that draw the figures (default 1: this one)")


def run(args) -> int:
    from harness import UserError
    from harness.report import build_report

    if args.workers < 1:
        raise UserError(f"--workers must be >= 1, got {args.workers}")
    if args.workers == 1:
        index = build_report(args.run_dir, rebuild_csv=not args.no_assemble)
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(args.workers, mp_context=mp.get_context("spawn")) as pool:
            index = build_report(args.run_dir, rebuild_csv=not args.no_assemble, submit=pool.submit)
    print(index)
    return 0
