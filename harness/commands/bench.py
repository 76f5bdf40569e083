"""``samplerbench bench NAME [ARGS...]``: run one of the benchmarks in ``benchmarks/``.

The benchmarks live beside the package in a source checkout (they are not installed);
this command finds ``benchmarks/bench_<NAME>.py`` from the repository root and runs it
with the remaining arguments, exactly like ``python benchmarks/bench_<NAME>.py ARGS``.
"""
from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path

from harness import UserError

BENCH_DIR = Path(__file__).resolve().parents[2] / "benchmarks"


def _available() -> list[str]:
    return sorted(p.stem[len("bench_"):] for p in BENCH_DIR.glob("bench_*.py"))


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", help="samplers | tracer | mitsuba | harness | progressive")
    p.add_argument("args", nargs=argparse.REMAINDER, help="arguments passed to the benchmark")


def run(args) -> int:
    names = _available()
    if not names:
        raise UserError(f"no benchmarks found in {BENCH_DIR} (they ship with a source checkout only)")
    if args.name not in names:
        raise UserError(f"unknown benchmark {args.name!r}", key="name", allowed=", ".join(names))
    path = BENCH_DIR / f"bench_{args.name}.py"
    old_argv = sys.argv
    sys.argv = [str(path), *args.args]
    try:
        runpy.run_path(str(path), run_name="__main__")
    except SystemExit as exc:  # the benchmark's own exit status
        return int(exc.code or 0) if not isinstance(exc.code, str) else 1
    finally:
        sys.argv = old_argv
    return 0
