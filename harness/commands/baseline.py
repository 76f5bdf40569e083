"""``samplerbench baseline RUN_DIR -o FILE``: record a run's convergence rates as a baseline.

The JSON (schema ``version`` 2, ``kind: samplerbench-baseline``) holds one entry per
curve (scene, renderer, sampler label, metric) with slope and interval, the comparison
with random, verdict and artifact flag share, the per-seed ``log MSE`` of every spp
level, and the samplerbench and renderer versions that make a later run comparable
(see :mod:`harness.stats.check`).
"""

from __future__ import annotations

HELP = "write a baseline JSON of convergence rates from a run folder"


def add_arguments(parser) -> None:
    parser.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written by `samplerbench run`")
    parser.add_argument(
        "-o", "--output", metavar="FILE", required=True, help="baseline JSON to write, e.g. configs/baselines/ci.json"
    )


def run(args) -> int:
    from harness.assemble import load_run
    from harness.stats.check import write_baseline

    run_ = load_run(args.run_dir)
    path = write_baseline(run_, args.output)
    print(f"{len(run_.convergence)} curves -> {path}")
    return 0
