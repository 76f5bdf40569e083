"""``samplerbench check RUN_DIR --baseline FILE``: fail on convergence-rate regressions.

Prints an asv-style table (``+`` worse, ``-`` better, ``!`` new artifact flag, ``x``
missing curve, ``?`` not comparable, ``n`` new curve) and exits 1 when any curve is
``+``, ``!`` or ``x``; 0 otherwise.  See :mod:`harness.check` for the rule.
"""
from __future__ import annotations

HELP = "compare a run's convergence rates with a baseline (exit 1 on regression)"


def add_arguments(parser) -> None:
    from harness.check import DEFAULT_TOLERANCE

    parser.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written by `samplerbench run`")
    parser.add_argument("--baseline", metavar="FILE", required=True, help="baseline JSON (samplerbench baseline)")
    parser.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE, metavar="T",
                        help=f"slope increase (log-log units) tolerated before a curve counts as worse "
                             f"(default {DEFAULT_TOLERANCE})")


def run(args) -> int:
    from harness.check import check_run, load_baseline
    from harness.assemble import load_run

    baseline = load_baseline(args.baseline)
    comps, table = check_run(load_run(args.run_dir), baseline, args.tolerance)
    print(table)
    return 1 if any(c.failed for c in comps) else 0
