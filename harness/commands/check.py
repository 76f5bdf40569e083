"""``samplerbench check RUN_DIR --baseline FILE``: fail on error-level and convergence regressions.

Prints an asv-style table (``+`` worse, ``-`` better, ``!`` new artifact flag, ``x``
missing, ``?`` not comparable, ``n`` new) and exits 1 when any item is ``+``, ``!`` or
``x``; 0 otherwise.  See :mod:`harness.stats.check` for the tests and their Holm correction.
"""

from __future__ import annotations

HELP = "compare a run's error levels and convergence rates with a baseline (exit 1 on regression)"


def add_arguments(parser) -> None:
    from harness.stats.check import CHECK_ALPHA

    parser.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written by `samplerbench run`")
    parser.add_argument("--baseline", metavar="FILE", required=True, help="baseline JSON (samplerbench baseline)")
    parser.add_argument(
        "--alpha",
        type=float,
        default=CHECK_ALPHA,
        metavar="A",
        help=f"family-wise rate of failing a run that differs only in its seeds "
        f"(Holm over all tests; default {CHECK_ALPHA})",
    )
    parser.add_argument("--verbose", action="store_true", help="list unchanged tests too")


def run(args) -> int:
    from harness.assemble import load_run
    from harness.stats.check import check_run, load_baseline

    baseline = load_baseline(args.baseline)
    comps, table = check_run(load_run(args.run_dir), baseline, args.alpha, args.verbose)
    print(table)
    return 1 if any(c.failed for c in comps) else 0
