"""``samplerbench figures RUN_DIR``: the report's plots as paper or slide figures in RUN_DIR/figures/.

Reads the run folder's plot data (``report/plots.json``, building the report first when
it is missing or older than the run's tables) and draws each plot with matplotlib
(:mod:`harness.report.figures`).  The last line printed is the path of ``figures.tex``.
"""

from __future__ import annotations

HELP = "draw the report's plots as paper/slide figures (PDF, SVG or PNG) with a figures.tex snippet"


def add_arguments(parser) -> None:
    parser.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written by `samplerbench run`")
    parser.add_argument(
        "--format",
        choices=("pdf", "svg", "png"),
        default="pdf",
        help="file format of the figures (default pdf, fonts embedded)",
    )
    parser.add_argument(
        "--style",
        choices=("paper", "slides"),
        default="paper",
        help="paper: 3.3 in / 6.9 in wide, 8-9 pt type; slides: larger type and titles",
    )
    parser.add_argument(
        "--only",
        action="append",
        metavar="PATTERN",
        help="draw only the plots whose id matches (shell pattern, e.g. 'conv-*'; repeatable)",
    )


def run(args) -> int:
    from harness.report.figures import build_figures

    paths = build_figures(args.run_dir, fmt=args.format, style=args.style, only=args.only)
    print(f"{len(paths) - 1} figures in {paths[-1].parent}")
    print(paths[-1])
    return 0
