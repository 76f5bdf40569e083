"""Benchmark suites: parameters and targets declared in code, versioned result files.

A suite is a module in ``benchmarks/`` that defines ``SUITE``, a :class:`Suite`::

    SUITE = Suite(
        name="samplers",
        description="sampler values per second against scipy.stats.qmc",
        params={"repeat": Param(5, "paired measurements per row")},
        targets=[Target("halton_owen_vs_scipy", ">=", 3.0, "halton (owen) / SciPy Halton")],
        run=measure,                    # measure(params: dict, log) -> {figure: float}
    )

``samplerbench bench NAME [--param K=V ...] [--json FILE]`` (:func:`run_suite`) runs
it, prints a table of the figures with each target's pass or miss, and writes a
result document (``kind: samplerbench-bench``, schema ``version``) with the machine
(CPU model, vector width, cores, versions), the git commit, the parameters, every
figure and the targets -- the way asv's ``track_*`` benchmarks and result files do.
Suites are loaded from their file (no ``sys.path`` edits); a missed target is a
result, not an error.
"""

from __future__ import annotations

import datetime as _dt
import importlib.util
import operator
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from harness import UserError

KIND = "samplerbench-bench"
VERSION = 1
BENCH_DIR = Path(__file__).resolve().parents[1] / "benchmarks"
_OPS = {">=": operator.ge, "<=": operator.le}


@dataclass(frozen=True)
class Param:
    """A suite parameter: its default (whose type ``--param`` values are converted to)."""

    default: Any
    help: str = ""


@dataclass(frozen=True)
class Target:
    """``figure op value``: what the figure must reach (``op`` is ``>=`` or ``<=``)."""

    figure: str
    op: str
    value: float
    text: str = ""

    def __post_init__(self):
        if self.op not in _OPS:
            raise ValueError(f"target op must be one of {sorted(_OPS)}, got {self.op!r}")

    def status(self, figures: dict) -> str:
        """``"pass"``, ``"miss"`` or ``"absent"`` (the run did not measure the figure)."""
        v = figures.get(self.figure)
        if v is None or v != v:  # None or NaN
            return "absent"
        return "pass" if _OPS[self.op](v, self.value) else "miss"


@dataclass(frozen=True)
class Suite:
    name: str
    description: str
    run: Callable[[dict, Callable[[str], None]], dict]
    params: dict = field(default_factory=dict)
    targets: tuple = ()


class BenchError(UserError):
    """Unknown suite or parameter, or a parameter value of the wrong type."""


def available(bench_dir: Path | None = None) -> list[str]:
    """Names of the suites in ``bench_dir`` (default :data:`BENCH_DIR`; ``bench_<name>.py`` files)."""
    return sorted(p.stem[len("bench_") :] for p in Path(bench_dir or BENCH_DIR).glob("bench_*.py"))


def load_suite(name: str, bench_dir: Path | None = None) -> Suite:
    """The ``SUITE`` of ``bench_dir/bench_<name>.py``, imported from its file."""
    bench_dir = Path(bench_dir or BENCH_DIR)
    names = available(bench_dir)
    if not names:
        raise BenchError(f"no benchmarks found in {bench_dir} (they ship with a source checkout only)")
    if name not in names:
        raise BenchError(f"unknown benchmark {name!r}", key="name", allowed=", ".join(names))
    path = Path(bench_dir) / f"bench_{name}.py"
    spec = importlib.util.spec_from_file_location(f"samplerbench_bench_{name}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    suite = getattr(mod, "SUITE", None)
    if not isinstance(suite, Suite):
        raise BenchError(f"{path.name} defines no SUITE = harness.bench.Suite(...)", file=str(path))
    return suite


def resolve_params(suite: Suite, given: dict) -> dict:
    """The suite's defaults updated with ``given`` (converted to each default's type)."""
    out = {k: p.default for k, p in suite.params.items()}
    for k, v in given.items():
        if k not in suite.params:
            raise BenchError(
                f"unknown parameter {k!r} of benchmark {suite.name!r}",
                key="--param",
                allowed=", ".join(sorted(suite.params)) or "none",
            )
        default = suite.params[k].default
        try:
            if isinstance(default, bool):
                ok = isinstance(v, bool)
                if not ok:
                    raise ValueError
            elif default is not None and not isinstance(v, type(default)):
                v = type(default)(v)
        except (TypeError, ValueError):
            raise BenchError(f"parameter {k}={v!r} is not of type {type(default).__name__}", key="--param") from None
        out[k] = v
    return out


def run_suite(suite: Suite, params: dict | None = None, log=None) -> dict:
    """Run ``suite``; returns its result document (see the module docstring)."""
    from harness.machine import machine_info

    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    p = resolve_params(suite, params or {})
    created = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    figures = {k: float(v) for k, v in suite.run(p, log).items()}
    machine = machine_info()
    return {
        "version": VERSION,
        "kind": KIND,
        "suite": suite.name,
        "description": suite.description,
        "created": created,
        "params": p,
        "machine": {
            "cpu": machine["cpu"],
            "vector_width": machine.get("vector"),
            "cores": machine["cores"],
            "platform": machine["platform"],
            "versions": machine["versions"],
        },
        "commit": machine["git"]["commit"],
        "dirty": machine["git"]["dirty"],
        "figures": figures,
        "targets": [
            {
                "figure": t.figure,
                "op": t.op,
                "value": t.value,
                "text": t.text,
                "measured": figures.get(t.figure),
                "status": t.status(figures),
            }
            for t in suite.targets
        ],
    }


def format_table(doc: dict, out=None) -> None:
    """Print a result document: machine line, then one row per figure (targets beside theirs)."""
    from rich.console import Console
    from rich.table import Table

    con = Console(file=out or sys.stdout, width=140)
    m = doc["machine"]
    con.print(
        f"{doc['suite']}: {doc['description']}\n{m['cpu']} ({m.get('vector_width') or '?'}), "
        f"{m['cores']} cores; commit {str(doc.get('commit'))[:10]}{' (dirty)' if doc.get('dirty') else ''}; "
        f"params {doc['params']}"
    )
    t = Table(show_lines=False)
    for c in ("figure", "measured", "target", "status", "what"):
        t.add_column(c)
    targets = {x["figure"]: x for x in doc["targets"]}
    for name, v in doc["figures"].items():
        x = targets.get(name)
        t.add_row(
            name, f"{v:.4g}", f"{x['op']} {x['value']:g}" if x else "", x["status"] if x else "", x["text"] if x else ""
        )
    for name, x in targets.items():
        if name not in doc["figures"]:
            t.add_row(name, "-", f"{x['op']} {x['value']:g}", x["status"], x["text"])
    con.print(t)
