"""``samplerbench bench NAME [--param K=V ...] [--json FILE]``: run one benchmark suite.

The suites live beside the package in a source checkout (``benchmarks/bench_<NAME>.py``,
each defining a :class:`harness.bench.Suite` with its parameters and targets); see
:mod:`harness.bench`.  Prints a table of figures and targets (pass / miss) and, with
``--json``, writes the versioned result document.
"""

from __future__ import annotations

HELP = "run a benchmark suite (figures, targets) from benchmarks/"


def add_arguments(p) -> None:
    p.add_argument("name", metavar="NAME", help="suite: samplers | tracer | mitsuba | harness | progressive")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="K=V",
        help="override a suite parameter (repeatable; see --list)",
    )
    p.add_argument("--json", metavar="FILE", help="write the result document (kind samplerbench-bench) here")
    p.add_argument("--list", action="store_true", help="print the suite's parameters and targets, run nothing")


def run(args) -> int:
    from harness import bench, store
    from harness.values import sampler_params

    suite = bench.load_suite(args.name)
    if args.list:
        print(f"{suite.name}: {suite.description}")
        for k, p in suite.params.items():
            print(f"  --param {k}={p.default!r}  {p.help}")
        for t in suite.targets:
            print(f"  target {t.figure} {t.op} {t.value:g}  {t.text}")
        return 0
    doc = bench.run_suite(suite, sampler_params(list(args.param), what="--param"))
    bench.format_table(doc)
    if args.json:
        store.write_json_atomic(args.json, doc)
        print(f"results: {args.json}")
    return 0
