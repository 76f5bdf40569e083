"""Progressive (nested) spp sweeps: what rendering every level from one render saves.

Two figures, each against the same work with ``progressive: false``:

1. ``configs/full.yaml``'s dry-run path samples (the renders, references excluded):
   progressive ÷ today's 4.46e10 (target <= 0.55) and ÷ ``progressive: false``;
2. the wall time of ``samplerbench run`` for a 1..256 spp sweep at 96x96 of the
   Cornell box with ``random``, ``sobol`` and ``pmj02`` (embree, 2 seeds, 1 worker,
   no report), progressive ÷ per level (target <= 0.6).  Both runs share one
   reference cache, built by an untimed first run, so the figure compares the
   renders and their metrics rows.  With ``--runs N`` the two kinds alternate and
   the median of the per-round ratios is printed.

The CPU model and its vector width are printed with the figures (they change what
the renderer-bound part costs).  Usage::

    python benchmarks/bench_progressive.py [--runs 3] [--resolution 96] [--max-spp 256] [--json out.json]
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

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

ROOT = Path(__file__).resolve().parent.parent
#: full.yaml's render path samples before progressive sweeps (issue 13)
FULL_BEFORE = 4.46e10

SWEEP = """experiment: progressive-bench
resolution: {res}
cache: {cache}
scenes: [cornell-box]
renderers: [embree]
samplers: [random, sobol, pmj02]
spp: {{min: 1, max: {max_spp}, factor: 2}}
seeds: 2
reference: {{spp: 256, batches: 4}}
executor: {{kind: local, workers: 1, threads: 1}}
progressive: {progressive}
"""


def _cli(*args) -> subprocess.CompletedProcess:
    r = subprocess.run([sys.executable, "-m", "harness.cli", *map(str, args)], cwd=ROOT, capture_output=True,
                       text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    if r.returncode != 0:
        sys.exit(f"samplerbench {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stderr[-3000:]}")
    return r


def full_path_samples(progressive: bool, tmp: Path) -> float:
    """Render path samples that ``samplerbench run configs/full.yaml --dry-run`` reports."""
    text = (ROOT / "configs" / "full.yaml").read_text()
    cfg = tmp / f"full-{progressive}.yaml"
    cfg.write_text(text + f"\nprogressive: {str(progressive).lower()}\n")
    out = _cli("run", cfg, "--out", tmp / "full-dry", "--dry-run").stdout
    m = re.search(r"renders: \d+ jobs, \d+ to run, ([0-9.e+]+) path samples", out)
    if not m:
        sys.exit(f"no path samples in the dry run's output:\n{out[-2000:]}")
    return float(m.group(1))


def sweep_wall(progressive: bool, tmp: Path, cache: Path, res: int, max_spp: int, i: int) -> float:
    cfg = tmp / f"sweep-{progressive}-{i}.yaml"
    cfg.write_text(SWEEP.format(res=res, cache=cache, max_spp=max_spp, progressive=str(progressive).lower()))
    t0 = time.perf_counter()
    _cli("run", cfg, "--out", tmp / f"sweep-{progressive}-{i}", "--no-report", "--quiet")
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--resolution", type=int, default=96)
    ap.add_argument("--max-spp", type=int, default=256)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)

    from harness.machine import cpu_summary

    cpu = cpu_summary()
    print(f"CPU {cpu['cpu']} ({cpu['vector']}, {cpu['cores']} cores), "
          f"load average {os.getloadavg()[0]:.1f} at start")
    with tempfile.TemporaryDirectory(prefix="sb-progressive-") as d:
        tmp = Path(d)
        on, off = full_path_samples(True, tmp), full_path_samples(False, tmp)
        print(f"full.yaml dry-run render path samples: progressive {on:.3g}, per level {off:.3g}; "
              f"progressive / {FULL_BEFORE:.3g} = {on / FULL_BEFORE:.3f} (target <= 0.55), "
              f"/ per level = {on / off:.3f}")
        cache = tmp / "cache"
        sweep_wall(True, tmp, cache, args.resolution, args.max_spp, -1)  # builds the reference, untimed
        ratios, walls = [], {True: [], False: []}
        for i in range(args.runs):
            order = (True, False) if i % 2 == 0 else (False, True)
            w = {p: sweep_wall(p, tmp, cache, args.resolution, args.max_spp, i) for p in order}
            for p in order:
                walls[p].append(w[p])
            ratios.append(w[True] / w[False])
            print(f"  round {i}: progressive {w[True]:.2f} s, per level {w[False]:.2f} s, "
                  f"ratio {ratios[-1]:.3f} (load {os.getloadavg()[0]:.1f})")
        ratio = statistics.median(ratios)
        print(f"sweep 1..{args.max_spp} spp at {args.resolution}^2 (random, sobol, pmj02; 2 seeds): "
              f"progressive / per level wall = {ratio:.3f} (target <= 0.6)")
    if args.json:
        args.json.write_text(json.dumps({
            "version": 1, "cpu": cpu, "full_path_samples": {"progressive": on, "per_level": off,
                                                              "before": FULL_BEFORE},
            "full_ratio": on / FULL_BEFORE, "sweep": {"resolution": args.resolution, "max_spp": args.max_spp,
                                                      "walls": {"progressive": walls[True],
                                                                "per_level": walls[False]},
                                                      "ratios": ratios, "ratio": ratio}}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
