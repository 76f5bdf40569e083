"""``samplerbench compare RUN_A RUN_B``: the check table of B against A and both runs' curves.

Prints the table; the last line is the path of the HTML page.
"""

from __future__ import annotations

HELP = "compare two run folders: check table (B against A) and both runs' curves overlaid (HTML)"


def add_arguments(parser) -> None:
    parser.add_argument("run_a", metavar="RUN_A", help="the run compared against (the baseline)")
    parser.add_argument("run_b", metavar="RUN_B", help="the run being judged")
    parser.add_argument(
        "--out", metavar="DIR", default=None, help="folder of the page (default RUN_B/compare-<RUN_A name>/)"
    )
    parser.add_argument(
        "--alpha",
        type=float,
        default=None,
        metavar="A",
        help="family-wise level of the Holm-corrected tests (as for check; default 0.005)",
    )


def run(args) -> int:
    from harness.report.compare import build_compare

    index, table, _ = build_compare(args.run_a, args.run_b, out=args.out, alpha=args.alpha)
    print(table)
    print(index)
    return 0
