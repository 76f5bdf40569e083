"""Harness overhead, parallel speed-up and cached-rerun cost of ``samplerbench run``.

For one config (default ``configs/quick.yaml``) this runs the real command four
times in fresh folders, each with its own fresh reference cache:

1. 1 worker x 1 renderer thread: wall time / sum of the renderers' own render
   times (reference batches + renders, from the sidecars): the harness overhead
   (target <= 1.15);
2. 2 workers x 1 thread: speed-up over 1 x 1 (target >= 1.7x on 2 cores);
3. the 2-worker run again, fully cached: rerun wall / first wall (target <= 0.05);
4. 1 worker x all cores (the default for one worker), for comparison.

It also prints where non-render time goes (metrics per row, report).  Usage::

    python benchmarks/bench_harness.py [--config configs/quick.yaml] [--no-report]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent


def _run(cfg: Path, out: Path, workers: int, report: bool) -> float:
    cmd = [sys.executable, "-m", "harness.cli", "run", str(cfg), "--out", str(out), "--quiet"]
    if not report:
        cmd.append("--no-report")
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        sys.exit(f"run failed ({r.returncode}):\n{r.stderr[-3000:]}")
    import re

    phases = {k: float(v) for k, v in re.findall(r"(assemble|report) ([0-9.]+) s", r.stdout)}
    _PHASES[(str(out), workers, len(_PHASES))] = phases
    return wall


_PHASES: dict = {}


def _render_seconds(out: Path, cache: Path) -> tuple[float, float, int, float]:
    """(render seconds of the renders, of the reference batches, number of renders,
    seconds spent in harness.metrics.compute_row)."""
    rend, n = 0.0, 0
    for side in (out / "renders").rglob("*.exr.json"):
        rend += json.loads(side.read_text())["render_seconds"]
        n += 1
    ref = sum(json.loads(s.read_text())["render_seconds"]
              for s in (cache / "references").rglob("batch-*.exr.json"))
    metrics = sum(json.loads(p.read_text()).get("timing", {}).get("metrics", 0.0)
                  for p in (out / "rows").glob("*.json"))
    return rend, ref, n, metrics


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "quick.yaml"))
    ap.add_argument("--no-report", action="store_true", help="leave the HTML report out of every run")
    args = ap.parse_args(argv)
    report = not args.no_report
    src = Path(args.config).resolve()
    with tempfile.TemporaryDirectory(prefix="bench-harness-") as tmp:
        tmp = Path(tmp)
        walls, sums = {}, {}
        # (workers, renderer threads per job): 1x1 and 2x1 compare process parallelism on
        # equal terms; 1x<cores> is the default for one worker (the renderers use every core)
        cores = os.cpu_count() or 1
        for workers, threads in ((1, 1), (2, 1), (1, cores)):
            d = tmp / f"w{workers}t{threads}"
            d.mkdir()
            cfg = d / src.name
            # same experiment, own fresh cache: the references are part of the measured work
            data = yaml.safe_load(src.read_text())
            data["cache"] = str(d / "cache")
            data["executor"] = {"kind": "local", "workers": workers, "threads": threads}
            cfg.write_text(yaml.safe_dump(data, sort_keys=False))
            key = (workers, threads)
            walls[key] = _run(cfg, d / "run", workers, report)
            sums[key] = _render_seconds(d / "run", d / "cache")
            print(f"load average {os.getloadavg()[0]:.1f}; workers={workers} threads={threads}: "
                  f"wall {walls[key]:.1f} s, render {sums[key][0]:.1f} s + reference batches "
                  f"{sums[key][1]:.1f} s ({sums[key][2]} renders), metrics {sums[key][3]:.1f} s", flush=True)
        d = tmp / "w2t1"
        cached = _run(d / src.name, d / "run", 2, report)
        rend, ref, n, metrics = sums[(1, 1)]
        w1, w2 = walls[(1, 1)], walls[(2, 1)]
        overhead = w1 / (rend + ref)
        overhead_m = w1 / (rend + ref + metrics)
        speedup = w1 / w2
        rerun = cached / w2
        print()
        print(f"config: {src.relative_to(ROOT) if src.is_relative_to(ROOT) else src}, cores: {os.cpu_count()}, "
              f"report: {'yes' if report else 'no'}")
        print(f"{'measure':42s} {'value':>8s} {'target':>8s}")
        print(f"{'wall / sum of render times (1 worker x 1)':42s} {overhead:8.2f} {'<= 1.15':>8s}")
        print(f"{'  same, render + metrics time as the base':42s} {overhead_m:8.2f}")
        print(f"{'  (metrics: compute_row seconds, 1 worker)':42s} {metrics:8.1f}")
        ph = next(iter(_PHASES.values()))
        if ph:
            rest = w1 - ph.get("assemble", 0.0) - ph.get("report", 0.0)
            print(f"{'  same, without assemble + report phases':42s} {rest / (rend + ref + metrics):8.2f}"
                  f"   (assemble {ph.get('assemble', 0):.1f} s, report {ph.get('report', 0):.1f} s)")
        print(f"{'speed-up 2 workers vs 1 (1 thread each)':42s} {speedup:7.2f}x {'>= 1.7x':>8s}")
        print(f"{'  1 worker x %d threads vs 1 x 1' % cores:42s} {w1 / walls[(1, cores)]:7.2f}x")
        print(f"{'fully cached rerun / first run (2 workers)':42s} {rerun:8.3f} {'<= 0.05':>8s}")
        print(f"(cached rerun {cached:.2f} s; first run {w2:.1f} s; 1 worker {w1:.1f} s; "
              f"1 worker x {cores} threads {walls[(1, cores)]:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
