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


def run(args) -> int:
    from harness.report import build_report

    index = build_report(args.run_dir, rebuild_csv=not args.no_assemble)
    print(index)
    return 0
