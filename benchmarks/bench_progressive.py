"""Progressive (nested) spp sweeps: what rendering every level from one render saves.

Two figures, each against the same work with ``progressive: false``:

1. ``configs/full.yaml``'s dry-run path samples (the renders, references excluded),
   progressive ÷ ``progressive: false``, both from today's full.yaml (target <= 0.55).
   The target was first stated against 4.46e10, full.yaml's path samples at the time;
   full.yaml has since grown (more scenes, samplers and Mitsuba's native samplers), so that
   ratio (``full_progressive_over_issue_figure``) no longer compares like with like and is
   printed for the record only.  ``full_floor_over_per_level`` is the ratio if every shared
   sampler were nested (only Mitsuba's native samplers per level): the least any nesting
   of the shared samplers could reach with this config;
2. the wall time of ``samplerbench run`` for a 1..256 spp sweep at 96x96 of the
   Cornell box with ``random``, ``sobol`` and ``pmj02`` (embree, 2 seeds, 1 worker,
   no report), progressive ÷ per level (target <= 0.6).  Both runs share one
   reference cache, built by an untimed first run, so the figure compares the
   renders and their metrics rows.  With ``runs=N`` the two kinds alternate and
   the median of the per-round ratios is the figure;
3. with ``equal_time_runs=N``: headline.csv's ``equal_time_speedup`` of every sampler
   against ``random`` on soft-shadow at 32^2 (embree and Mitsuba, 1..64 spp, 4 seeds, one
   worker of one thread), progressive ÷ per level per cell, median over N alternating
   rounds; ``equal_time_max_deviation_<renderer>`` is the largest ``|ratio - 1|`` (target
   <= 0.10: a progressive job must charge its levels what renders of their own cost).

The CPU model and its vector width are printed with the figures (they change what
the renderer-bound part costs).  Run::

    samplerbench bench progressive [--param runs=3 (0: dry-run figures only)] [--param resolution=96] [--param max_spp=256]
        [--param equal_time_runs=3] [--json FILE]
"""

from __future__ import annotations

import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from harness.bench import Param, Suite, Target

ROOT = Path(__file__).resolve().parent.parent
#: full.yaml's render path samples when the target was first stated (a smaller full.yaml than today's)
FULL_ISSUE_FIGURE = 4.46e10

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


EQUAL_TIME = """experiment: equal-time-bench
resolution: {res}
cache: {cache}
scenes: [soft-shadow]
renderers: [embree, {{name: mitsuba, variant: llvm_ad_rgb}}]
samplers: [random, sobol, stratified, {{name: halton, params: {{randomization: owen}}}}]
spp: [1, 4, 16, 64]
seeds: 4
reference: {{spp: 256, batches: 4}}
executor: {{kind: local, workers: 1, threads: 1}}
report: false
progressive: {progressive}
"""


def _cli(*args) -> subprocess.CompletedProcess:
    r = subprocess.run(
        [sys.executable, "-m", "harness.cli", *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
    )
    if r.returncode != 0:
        raise RuntimeError(f"samplerbench {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stderr[-3000:]}")
    return r


def full_path_samples(progressive: bool, tmp: Path) -> float:
    """Render path samples that ``samplerbench run configs/full.yaml --dry-run`` reports."""
    text = (ROOT / "configs" / "full.yaml").read_text()
    cfg = tmp / f"full-{progressive}.yaml"
    cfg.write_text(text + f"\nprogressive: {str(progressive).lower()}\n")
    out = _cli("run", cfg, "--out", tmp / "full-dry", "--dry-run").stdout
    m = re.search(r"renders: \d+ jobs, \d+ to run, ([0-9.e+]+) path samples", out)
    if not m:
        raise RuntimeError(f"no path samples in the dry run's output:\n{out[-2000:]}")
    return float(m.group(1))


def full_floor_path_samples() -> tuple[float, float]:
    """(floor, per level) render path samples of today's full.yaml, from its plan.

    The floor renders every shared sampler's curve once at its top spp and Mitsuba's
    native samplers per level: what the dry run would print if every shared sampler
    were nested.
    """
    from harness.config import load_config
    from harness.renderers.mitsuba import is_native
    from harness.run.plan import plan

    cfg = load_config(ROOT / "configs" / "full.yaml")
    cfg.progressive = False
    with tempfile.TemporaryDirectory(prefix="sb-floor-") as d:
        p = plan(cfg, Path(d) / "run")
    top: dict = {}  # (scene, renderer, sampler label, seed) of a shared sampler -> top level's cost
    natives = 0
    for j in p.renders:
        if is_native(j.sampler.name):
            natives += j.cost
        else:
            key = (j.scene.label, j.renderer.label, j.sampler.label, j.seed)
            top[key] = max(top.get(key, 0), j.cost)
    per_level = float(sum(j.cost for j in p.renders))
    floor = float(natives + sum(top.values()))
    return floor, per_level


def sweep_wall(progressive: bool, tmp: Path, cache: Path, res: int, max_spp: int, i: int) -> float:
    cfg = tmp / f"sweep-{progressive}-{i}.yaml"
    cfg.write_text(SWEEP.format(res=res, cache=cache, max_spp=max_spp, progressive=str(progressive).lower()))
    t0 = time.perf_counter()
    _cli("run", cfg, "--out", tmp / f"sweep-{progressive}-{i}", "--no-report", "--quiet")
    return time.perf_counter() - t0


def equal_time_speedups(progressive: bool, tmp: Path, cache: Path, res: int, i: int) -> dict:
    """headline.csv's ``equal_time_speedup`` per (renderer, sampler) of one run."""
    import pandas as pd

    cfg = tmp / f"et-{progressive}-{i}.yaml"
    cfg.write_text(EQUAL_TIME.format(res=res, cache=cache, progressive=str(progressive).lower()))
    out = tmp / f"et-{progressive}-{i}"
    _cli("run", cfg, "--out", out, "--quiet")
    h = pd.read_csv(out / "headline.csv")
    return {
        (r["renderer"], r["sampler"]): float(r["equal_time_speedup"])
        for _, r in h.iterrows()
        if r["sampler"] != "random"
    }


def equal_time(args: dict, tmp: Path, log) -> dict:
    """Progressive / per-level equal-time speed-ups, per cell, medians over rounds."""
    cache = tmp / "et-cache"
    res = args["equal_time_resolution"]
    # references and kernels, untimed: one run of each kind, so that no timed run is the
    # first of its kind to compile or load a kernel (the bridge's sample offset is an
    # opaque value; whether a pass's other settings give Mitsuba another kernel is not
    # assumed either way)
    equal_time_speedups(True, tmp, cache, res, -1)
    equal_time_speedups(False, tmp, cache, res, -1)
    ratios: dict = {}
    for i in range(args["equal_time_runs"]):
        order = (True, False) if i % 2 == 0 else (False, True)
        sp = {p: equal_time_speedups(p, tmp, cache, res, i) for p in order}
        for cell, v in sp[True].items():
            ratios.setdefault(cell, []).append(v / sp[False][cell])
    out = {}
    for (renderer, sampler), rs in sorted(ratios.items()):
        r = statistics.median(rs)
        out[f"equal_time_progressive_over_per_level_{renderer}_{sampler}".replace("-", "_")] = r
        log(
            f"  equal-time speed-up, {renderer} {sampler}: progressive / per level {r:.3f} "
            f"({', '.join(f'{x:.3f}' for x in rs)})"
        )
    for renderer in sorted({k[0] for k in ratios}):
        dev = [abs(statistics.median(v) - 1) for k, v in ratios.items() if k[0] == renderer]
        out[f"equal_time_max_deviation_{renderer}"] = max(dev)
    return out


def measure(args: dict, log) -> dict:
    """full.yaml's path-sample ratio and the median wall-time ratio of ``runs`` sweep pairs."""
    with tempfile.TemporaryDirectory(prefix="sb-progressive-") as d:
        tmp = Path(d)
        on, off = full_path_samples(True, tmp), full_path_samples(False, tmp)
        floor, per_level = full_floor_path_samples()
        log(
            f"full.yaml dry-run render path samples: progressive {on:.3g}, per level {off:.3g} "
            f"(ratio {on / off:.3f}); every shared sampler nested would give {floor:.3g} "
            f"(ratio {floor / per_level:.3f}); the target's first figure was {FULL_ISSUE_FIGURE:.3g} for an "
            f"older, smaller full.yaml (progressive / it = {on / FULL_ISSUE_FIGURE:.2f})"
        )
        figures = {
            "full_path_samples_progressive": on,
            "full_path_samples_per_level": off,
            "full_progressive_over_per_level": on / off,
            "full_floor_over_per_level": floor / per_level,
            "full_progressive_over_issue_figure": on / FULL_ISSUE_FIGURE,
        }
        if args["equal_time_runs"] > 0:
            figures.update(equal_time(args, tmp, log))
        if args["runs"] < 1:
            return figures  # runs=0: the dry-run figures only (load-independent)
        cache = tmp / "cache"
        res, max_spp = args["resolution"], args["max_spp"]
        sweep_wall(True, tmp, cache, res, max_spp, -1)  # builds the reference, untimed
        ratios, walls = [], {True: [], False: []}
        for i in range(args["runs"]):
            order = (True, False) if i % 2 == 0 else (False, True)
            w = {p: sweep_wall(p, tmp, cache, res, max_spp, i) for p in order}
            for p in order:
                walls[p].append(w[p])
            ratios.append(w[True] / w[False])
            log(
                f"  round {i}: progressive {w[True]:.2f} s, per level {w[False]:.2f} s, "
                f"ratio {ratios[-1]:.3f} (load {os.getloadavg()[0]:.1f})"
            )
    return {
        **figures,
        "sweep_progressive_over_per_level_wall": statistics.median(ratios),
        "sweep_progressive_seconds": statistics.median(walls[True]),
        "sweep_per_level_seconds": statistics.median(walls[False]),
    }


SUITE = Suite(
    name="progressive",
    description="progressive (nested) spp sweeps: every level from one render vs one render per level",
    run=measure,
    params={
        "runs": Param(
            3, "sweep pairs (alternating order); the wall ratio is their median (0: only full.yaml's dry-run figures)"
        ),
        "resolution": Param(96, "sweep image width and height"),
        "max_spp": Param(256, "largest spp of the 1..max_spp sweep"),
        "equal_time_runs": Param(
            0,
            "rounds of the equal-time comparison (soft-shadow, embree and Mitsuba, progressive vs per level; 0: skip)",
        ),
        "equal_time_resolution": Param(32, "image size of the equal-time comparison"),
    },
    targets=(
        Target(
            "sweep_progressive_over_per_level_wall",
            "<=",
            0.6,
            "samplerbench run wall, 1..256 spp sweep, progressive / per level",
        ),
        Target(
            "equal_time_max_deviation_embree",
            "<=",
            0.10,
            "largest |progressive / per-level equal-time speed-up - 1| over embree's samplers",
        ),
        Target("equal_time_max_deviation_mitsuba", "<=", 0.10, "the same on Mitsuba"),
    ),
)
