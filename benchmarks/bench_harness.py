"""Harness overhead, parallel speed-up and cached-rerun cost of ``samplerbench run``.

For one config (default ``configs/quick.yaml``) each round runs the real command in
fresh folders, each with its own fresh reference cache:

1. 1 worker x 1 renderer thread.  Two overhead ratios, from the same run:
   ``wall / sum of render times`` (renders + reference batches, the renderers' own
   ``render_seconds`` from the sidecars; target <= 1.15) and
   ``wall / (render + metrics)`` (metrics: seconds in ``compute_row``, from the
   rows), with the stage breakdown (setup, jobs, assemble, report) printed as well;
2. 2 workers x 1 thread: speed-up over 1 x 1 (target >= 1.7x on 2 cores), beside two
   ceilings: the machine's (how much faster two CPU-bound spin loops run at once than
   one) and the workload's (2 / how much longer the same renders and metrics took, in
   their own timers, when two ran at once: shared caches, hyperthreads or neighbours
   on a VM slow each job down, and no scheduling can win that back);
3. the 2-worker run again, fully cached: rerun wall / first wall (target <= 0.05);
4. 1 worker x all cores (the default for one worker), for comparison.

The machine may be shared: the load average is printed with every run, and with
``--runs N`` every figure is the median of the N rounds' ratios (each ratio from
runs of the same round).  ``SAMPLERBENCH_DISPATCH=alone|lane`` chooses the local
executor's Mitsuba policy.  Usage::

    python benchmarks/bench_harness.py [--config configs/quick.yaml] [--runs 2] [--no-report]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
PHASES = ("setup", "jobs", "assemble", "report")


def _run(cfg: Path, out: Path, report: bool) -> tuple[float, dict]:
    cmd = [sys.executable, "-m", "harness.cli", "run", str(cfg), "--out", str(out), "--quiet"]
    if not report:
        cmd.append("--no-report")
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        sys.exit(f"run failed ({r.returncode}):\n{r.stderr[-3000:]}")
    phases = {k: float(v) for k, v in re.findall(r"\b(%s) ([0-9.]+) s" % "|".join(PHASES), r.stdout)}
    return wall, phases


def _seconds(out: Path, cache: Path) -> dict:
    """Render seconds of the renders and reference batches, renders, compute_row seconds."""
    rend, n = 0.0, 0
    for side in (out / "renders").rglob("*.exr.json"):
        rend += json.loads(side.read_text())["render_seconds"]
        n += 1
    ref = sum(json.loads(s.read_text())["render_seconds"]
              for s in (cache / "references").rglob("batch-*.exr.json"))
    metrics = sum(json.loads(p.read_text()).get("timing", {}).get("metrics", 0.0)
                  for p in (out / "rows").glob("*.json"))
    return {"render": rend, "reference": ref, "n": n, "metrics": metrics}


_SPIN = """
import time
import numpy as np
a = np.random.default_rng(0).random((64, 64))
t = time.perf_counter()
x = 0
for i in range(300):
    x += sum(range(3000))
    np.fft.fft2(a)
print(time.perf_counter() - t)
"""


def _capacity(n: int) -> float:
    """Throughput of ``n`` concurrent CPU-bound processes relative to one alone.

    The ceiling of any n-worker speed-up on this machine right now: a VM's vCPUs may
    be hyperthreads or shared with other tenants (on the 2-vCPU sandbox two processes
    at once ran 1.1-1.6x as fast as one, depending on the neighbours).
    """
    def spin(k):
        procs = [subprocess.Popen([sys.executable, "-c", _SPIN], stdout=subprocess.PIPE, text=True)
                 for _ in range(k)]
        return [float(p.communicate()[0]) for p in procs]

    # alone and together back to back, thrice: the neighbours' load drifts
    return statistics.median(n * spin(1)[0] / statistics.mean(spin(n)) for _ in range(3))


def _round(src: Path, tmp: Path, report: bool, cores: int) -> dict:
    res = {}
    for workers, threads in ((1, 1), (2, 1), (1, cores)):
        d = tmp / f"w{workers}t{threads}"
        d.mkdir()
        cfg = d / src.name
        # same experiment, own fresh cache: the references are part of the measured work
        data = yaml.safe_load(src.read_text())
        data["cache"] = str(d / "cache")
        data["executor"] = {"kind": "local", "workers": workers, "threads": threads}
        cfg.write_text(yaml.safe_dump(data, sort_keys=False))
        load = os.getloadavg()[0]
        wall, phases = _run(cfg, d / "run", report)
        sec = _seconds(d / "run", d / "cache")
        res[(workers, threads)] = {"wall": wall, "phases": phases, **sec}
        ph = ", ".join(f"{k} {phases[k]:.1f}" for k in PHASES if k in phases)
        print(f"load {load:.1f}; workers={workers} threads={threads}: wall {wall:.1f} s "
              f"(stages: {ph} s); render {sec['render']:.1f} s + reference batches {sec['reference']:.1f} s "
              f"({sec['n']} renders), metrics {sec['metrics']:.1f} s", flush=True)
    d = tmp / "w2t1"
    res["cached"], _ = _run(d / src.name, d / "run", report)
    print(f"cached rerun (2 workers): {res['cached']:.2f} s", flush=True)
    res["capacity"] = _capacity(2)
    print(f"machine: 2 CPU-bound processes at once run {res['capacity']:.2f}x as fast as one", flush=True)
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "quick.yaml"))
    ap.add_argument("--runs", type=int, default=1, help="rounds; figures are medians of per-round ratios")
    ap.add_argument("--no-report", action="store_true", help="leave the HTML report out of every run")
    args = ap.parse_args(argv)
    report = not args.no_report
    src = Path(args.config).resolve()
    cores = os.cpu_count() or 1
    rounds = []
    for i in range(args.runs):
        with tempfile.TemporaryDirectory(prefix="bench-harness-") as tmp:
            print(f"-- round {i + 1}/{args.runs}", flush=True)
            rounds.append(_round(src, Path(tmp), report, cores))

    def med(f):
        return statistics.median(f(r) for r in rounds)

    def one(r):
        return r[(1, 1)]

    def base(r):
        return one(r)["render"] + one(r)["reference"]

    print()
    print(f"config: {src.relative_to(ROOT) if src.is_relative_to(ROOT) else src}, cores: {cores}, "
          f"report: {'yes' if report else 'no'}, rounds: {args.runs} (medians), "
          f"dispatch: {os.environ.get('SAMPLERBENCH_DISPATCH', 'lane')}")
    print(f"{'measure':46s} {'value':>8s} {'target':>8s}")
    print(f"{'wall / sum of render times (1 worker x 1)':46s} {med(lambda r: one(r)['wall'] / base(r)):8.2f} "
          f"{'<= 1.15':>8s}")
    print(f"{'wall / (render + metrics) (1 worker x 1)':46s} "
          f"{med(lambda r: one(r)['wall'] / (base(r) + one(r)['metrics'])):8.2f}")
    print(f"{'speed-up 2 workers vs 1 (1 thread each)':46s} "
          f"{med(lambda r: one(r)['wall'] / r[(2, 1)]['wall']):7.2f}x {'>= 1.7x':>8s}")
    def work(r, k):
        return r[k]["render"] + r[k]["reference"] + r[k]["metrics"]

    def inflation(r):
        return work(r, (2, 1)) / work(r, (1, 1))

    print(f"{'  machine ceiling (2 spin loops vs 1)':46s} {med(lambda r: r['capacity']):7.2f}x")
    print(f"{'  job seconds 2 workers / 1 worker':46s} {med(inflation):8.2f}")
    print(f"{'  workload ceiling (2 / that)':46s} {med(lambda r: 2 / inflation(r)):7.2f}x")
    print(f"{'  speed-up / workload ceiling':46s} "
          f"{med(lambda r: one(r)['wall'] / r[(2, 1)]['wall'] * inflation(r) / 2):8.2f}")
    print(f"{'  1 worker x %d threads vs 1 x 1' % cores:46s} "
          f"{med(lambda r: one(r)['wall'] / r[(1, cores)]['wall']):7.2f}x")
    print(f"{'fully cached rerun / first run (2 workers)':46s} {med(lambda r: r['cached'] / r[(2, 1)]['wall']):8.3f} "
          f"{'<= 0.05':>8s}")
    print("stage breakdown, 1 worker x 1 (median seconds):")
    parts = {"render (renders)": lambda r: one(r)["render"],
             "render (reference batches)": lambda r: one(r)["reference"],
             "metrics (compute_row)": lambda r: one(r)["metrics"],
             "jobs stage, rest (IO, scheduling, import)": lambda r: one(r)["phases"].get("jobs", 0.0)
             - base(r) - one(r)["metrics"]}
    for k in PHASES:
        if k != "jobs":
            parts[f"{k} stage"] = (lambda k: lambda r: one(r)["phases"].get(k, 0.0))(k)
    parts["unaccounted (process start, exit)"] = lambda r: one(r)["wall"] - sum(
        one(r)["phases"].get(k, 0.0) for k in PHASES)
    parts["wall"] = lambda r: one(r)["wall"]
    for name, f in parts.items():
        print(f"  {name:44s} {med(f):8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
