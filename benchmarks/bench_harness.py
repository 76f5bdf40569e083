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
   The 2-worker run also gives the harness overhead, wall without the report
   stage / (sum of job CPU seconds / 2) (target <= 1.15), and its report stage's
   seconds (the figures drawn by the workers' pool; target <= 5 s for quick.yaml);
3. the 2-worker run again, fully cached: rerun wall / first wall (target <= 0.05);
4. 1 worker x all cores (the default for one worker), for comparison.

The machine may be shared: the load average is printed with every run, and with
``runs=N`` every figure is the median of the N rounds' ratios (each ratio from
runs of the same round).  ``SAMPLERBENCH_DISPATCH=alone|lane`` chooses the local
executor's Mitsuba policy.  Run::

    samplerbench bench harness [--param config=configs/quick.yaml] [--param runs=2]
        [--param report=false] [--json FILE]
"""

from __future__ import annotations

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

from harness import UserError
from harness.bench import Param, Suite, Target

ROOT = Path(__file__).resolve().parent.parent
PHASES = ("setup", "jobs", "assemble", "report")


def _run(cfg: Path, out: Path, report: bool) -> tuple[float, dict]:
    cmd = [sys.executable, "-m", "harness.cli", "run", str(cfg), "--out", str(out), "--quiet"]
    if not report:
        cmd.append("--no-report")
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"samplerbench run failed ({r.returncode}):\n{r.stderr[-3000:]}")
    phases = {k: float(v) for k, v in re.findall(r"\b(%s) ([0-9.]+) s" % "|".join(PHASES), r.stdout)}
    return wall, phases


def _progressive_level(meta: dict) -> bool:
    """Whether a render is a lower level of a progressive job (its seconds are a share of
    the top level's render, which it did not run separately)."""
    top = meta.get("progressive_spp")
    return top is not None and meta.get("spp") != top


def _seconds(out: Path, cache: Path) -> dict:
    """Render seconds of the renders and reference batches, renders, compute_row seconds."""
    rend, n = 0.0, 0
    progressive = set()  # run-relative EXR paths of progressive jobs' levels
    for side in (out / "renders").rglob("*.exr.json"):
        sd = json.loads(side.read_text())
        meta = sd.get("metadata") or {}
        if meta.get("progressive_spp") is not None:
            progressive.add(side.relative_to(out).as_posix()[: -len(".json")])
        if not _progressive_level(meta):  # a progressive job's render counted once, at its top
            rend += sd["render_seconds"]
        n += 1
    ref = sum(json.loads(s.read_text())["render_seconds"] for s in (cache / "references").rglob("batch-*.exr.json"))
    rows = [json.loads(p.read_text()) for p in (out / "rows").glob("*.json")]
    metrics = sum(r.get("timing", {}).get("metrics", 0.0) for r in rows)
    # a job's process CPU seconds (harness.run.jobs records them): a progressive job's
    # first level carries its render, the others their metrics only, so their CPU is
    # what they did; a Mitsuba job split in a render and a metrics phase (LocalExecutor)
    # records the metrics phase's only, so its render seconds (one Dr.Jit thread: CPU ~
    # wall) stand in when larger
    cpu = 0.0
    for r in rows:
        t = r.get("timing", {})
        if r.get("exr") in progressive:
            cpu += t.get("cpu", 0.0)
        else:
            cpu += max(t.get("cpu", 0.0), t.get("render", 0.0) + t.get("metrics", 0.0))
    return {"render": rend, "reference": ref, "n": n, "metrics": metrics, "job_cpu": cpu + ref}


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
        procs = [subprocess.Popen([sys.executable, "-c", _SPIN], stdout=subprocess.PIPE, text=True) for _ in range(k)]
        return [float(p.communicate()[0]) for p in procs]

    # alone and together back to back, thrice: the neighbours' load drifts
    return statistics.median(n * spin(1)[0] / statistics.mean(spin(n)) for _ in range(3))


def _round(src: Path, tmp: Path, report: bool, cores: int, print=print) -> dict:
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
        print(
            f"load {load:.1f}; workers={workers} threads={threads}: wall {wall:.1f} s "
            f"(stages: {ph} s); render {sec['render']:.1f} s + reference batches {sec['reference']:.1f} s "
            f"({sec['n']} renders), metrics {sec['metrics']:.1f} s"
        )
    d = tmp / "w2t1"
    res["cached"], _ = _run(d / src.name, d / "run", report)
    print(f"cached rerun (2 workers): {res['cached']:.2f} s")
    res["capacity"] = _capacity(2)
    print(f"machine: 2 CPU-bound processes at once run {res['capacity']:.2f}x as fast as one")
    return res


def measure(params: dict, log) -> dict:
    """Figures: medians over ``runs`` rounds of the per-round ratios (see the module docstring)."""
    report = bool(params["report"])
    src = Path(params["config"])
    src = (src if src.is_absolute() else ROOT / src).resolve()
    if not src.is_file():
        raise UserError("no such config", file=str(src), key="--param config")
    cores = os.cpu_count() or 1
    rounds = []
    for i in range(int(params["runs"])):
        with tempfile.TemporaryDirectory(prefix="bench-harness-") as tmp:
            log(f"-- round {i + 1}/{params['runs']}")
            rounds.append(_round(src, Path(tmp), report, cores, print=log))

    def med(f):
        return statistics.median(f(r) for r in rounds)

    def one(r):
        return r[(1, 1)]

    def base(r):
        return one(r)["render"] + one(r)["reference"]

    def work(r, k):
        return r[k]["render"] + r[k]["reference"] + r[k]["metrics"]

    def inflation(r):
        return work(r, (2, 1)) / work(r, (1, 1))

    out = {
        "wall_over_render": med(lambda r: one(r)["wall"] / base(r)),
        "wall_over_render_and_metrics": med(lambda r: one(r)["wall"] / (base(r) + one(r)["metrics"])),
        "speedup_2_workers": med(lambda r: one(r)["wall"] / r[(2, 1)]["wall"]),
        "machine_ceiling_2_processes": med(lambda r: r["capacity"]),
        "job_seconds_2_over_1_workers": med(inflation),
        "workload_ceiling_2_workers": med(lambda r: 2 / inflation(r)),
        "speedup_over_workload_ceiling": med(lambda r: one(r)["wall"] / r[(2, 1)]["wall"] * inflation(r) / 2),
        f"speedup_1_worker_{cores}_threads": med(lambda r: one(r)["wall"] / r[(1, cores)]["wall"]),
        "cached_rerun_over_first_run": med(lambda r: r["cached"] / r[(2, 1)]["wall"]),
        # the harness overhead: 2 workers' wall (report stage excluded) over the
        # jobs' CPU seconds (renders, metrics, reference batches) per worker
        "wall_over_job_cpu_per_worker": med(
            lambda r: (r[(2, 1)]["wall"] - r[(2, 1)]["phases"].get("report", 0.0)) / (r[(2, 1)]["job_cpu"] / 2)
        ),
        "seconds_render_renders": med(lambda r: one(r)["render"]),
        "seconds_render_reference_batches": med(lambda r: one(r)["reference"]),
        "seconds_metrics": med(lambda r: one(r)["metrics"]),
        "seconds_wall_1_worker": med(lambda r: one(r)["wall"]),
        # the user's command as the README gives it: 2 workers, fresh reference cache, report
        "seconds_wall_2_workers": med(lambda r: r[(2, 1)]["wall"]),
    }
    for k in PHASES:
        out[f"seconds_stage_{k}"] = med(lambda r, k=k: one(r)["phases"].get(k, 0.0))
        # the 2-worker run's stages: its report draws the figures in the 2 workers' pool
        out[f"seconds_stage_{k}_2_workers"] = med(lambda r, k=k: r[(2, 1)]["phases"].get(k, 0.0))
    if not report:
        del out["seconds_stage_report_2_workers"]  # not built: absent, not 0
    return out


SUITE = Suite(
    name="harness",
    description="harness overhead, 2-worker speed-up and cached-rerun cost of `samplerbench run`",
    run=measure,
    params={
        "config": Param("configs/quick.yaml", "experiment config (relative to the repository root)"),
        "runs": Param(1, "rounds; figures are medians of per-round ratios"),
        "report": Param(True, "build the HTML report in every run"),
    },
    targets=(
        Target("wall_over_render", "<=", 1.15, "run wall / sum of render times, 1 worker x 1 thread"),
        Target("speedup_2_workers", ">=", 1.7, "2 workers / 1 worker wall, 1 thread each"),
        Target("cached_rerun_over_first_run", "<=", 0.05, "fully cached rerun / first run, 2 workers"),
        Target(
            "wall_over_job_cpu_per_worker",
            "<=",
            1.15,
            "2 workers: run wall without the report / (sum of job CPU seconds / 2)",
        ),
        Target(
            "seconds_stage_report_2_workers",
            "<=",
            5.0,
            "2 workers: the report stage (figures drawn by the 2 workers' pool), seconds",
        ),
        Target(
            "seconds_wall_2_workers",
            "<=",
            120.0,
            "2 workers, fresh reference cache, report included (quick.yaml: the 2-minute target)",
        ),
    ),
)
