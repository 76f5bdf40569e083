"""``samplerbench run CONFIG``: run an experiment (references, renders, metrics, report).

The run folder defaults to ``<output>/<experiment>/<run-id>/`` (run-id: a hash of the
config's content, so rerunning the same config resumes it); ``--out DIR`` puts it at
DIR.  Everything the user can get wrong is checked before anything is written.  The
last line printed names the run folder and its ``index.html``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

HELP = "run an experiment from a YAML config (renders, metrics, report)"


def add_arguments(parser) -> None:
    parser.add_argument("config", metavar="CONFIG", help="experiment YAML (see `samplerbench schema`)")
    parser.add_argument("--out", metavar="DIR", help="run folder (default: <output>/<experiment>/<run-id>)")
    parser.add_argument("--scheduler", metavar="ADDR", help="run on a Dask scheduler, e.g. tcp://HOST:8786")
    parser.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: cores)")
    parser.add_argument("--dry-run", action="store_true", help="print the job matrix and a cost estimate")
    parser.add_argument(
        "--calibrate",
        action="store_true",
        help="with --dry-run: time one small render per scene and renderer the cache has "
        "no measured rate for, so the estimate covers every job (writes nothing)",
    )
    parser.add_argument(
        "--only",
        metavar="K=V,...",
        help="run a subset: scene=,renderer=,sampler=,spp=,seed= (repeat a key for several)",
    )
    parser.add_argument("--no-report", action="store_true", help="skip the HTML report")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="empty an existing run folder of another config first (only a samplerbench run folder)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument(
        "--force", action="store_true", help="run even if the outputs' estimated size exceeds the free disk space"
    )


def _print_dry_run(p, cfg, workers, threads, out, calibrate: bool = False) -> None:
    from rich.console import Console
    from rich.table import Table

    from harness.run.plan import calibrate_rates, estimate_seconds

    con = Console(file=out, width=120)
    t = Table(title=f"{cfg.experiment}: job matrix", show_lines=False)
    for c in (
        "scene",
        "resolution",
        "renderer",
        "sampler",
        "progressive",
        "spp",
        "seeds",
        "jobs",
        "to run",
        "path samples",
    ):
        t.add_column(c)
    groups: dict = {}
    for j in p.renders:
        labels = (j.scene.label, j.renderer.label, j.sampler.label)
        g = groups.setdefault(
            labels,
            {"spp": set(), "seeds": set(), "n": 0, "todo": 0, "cost": 0, "res": "x".join(map(str, j.scene.resolution))},
        )
        g["spp"].add(j.spp)
        g["seeds"].add(j.seed)
        g["n"] += 1
        g["todo"] += 0 if j.id in p.done else 1
    # path samples as they will be rendered: a progressive group once, at its top spp
    for u in p.units(p.renders):
        groups[(u.scene.label, u.renderer.label, u.sampler.label)]["cost"] += u.cost
    for (sk, rk, lk), g in groups.items():
        spp = sorted(g["spp"])
        t.add_row(
            sk,
            g["res"],
            rk,
            lk,
            "yes" if (rk, lk) in p.progressive else "no",
            f"{spp[0]}..{spp[-1]} ({len(spp)})",
            str(len(g["seeds"])),
            str(g["n"]),
            str(g["todo"]),
            f"{g['cost']:.3g}",
        )
    con.print(t)
    nref = sum(len(rp.todo) for rp in p.refs.values())
    ref_cost = sum(j.cost for rp in p.refs.values() for j in rp.todo)
    con.print(
        f"references: {len(p.refs)} ({sum(rp.cached for rp in p.refs.values())} cached), "
        f"{nref} batch jobs to run, {ref_cost:.3g} path samples at {cfg.reference.spp} spp"
    )
    todo = p.render_todo()
    cost = sum(u.cost for u in p.units(todo))
    rates = calibrate_rates(p) if calibrate else None
    est = estimate_seconds(p, rates)
    line = f"renders: {len(p.renders)} jobs, {len(todo)} to run, {cost:.3g} path samples; executor: {cfg.executor.kind}"
    if cfg.executor.kind == "local":
        line += f" ({workers} workers x {threads} threads)"
    if p.progressive:
        labels = sorted({f"{lk} ({rk})" for rk, lk in p.progressive})
        line += f"\nprogressive (all spp levels from one render): {', '.join(labels)}"
    elif not cfg.progressive:
        line += "\nprogressive: false (every spp level is its own render)"
    con.print(line)
    if not todo and nref == 0:
        con.print("nothing to run: every job's outputs verify (a rerun only re-assembles and reports)")
    elif est is not None:
        par = workers if cfg.executor.kind == "local" else 1
        src = (
            "rates measured by earlier runs with this cache"
            if not rates
            else "rates of earlier runs with this cache, else of 4-spp calibration renders (high for "
            "large spp: their fixed cost is spread over 4 samples)"
        )
        con.print(f"estimated render time: {est:.3g} s of CPU, ~{est / par:.3g} s wall ({src})")
    else:
        con.print(
            "estimated render time: unknown (no earlier run measured these renderers with this cache; "
            "--calibrate times one small render per scene and renderer)"
        )


def _read_csv_rows(path: Path) -> list[dict] | None:
    import csv

    try:
        with open(path, newline="") as f:
            return list(csv.DictReader(f))
    except OSError:
        return None


def _summary(run_dir: Path, stats, wall: float, out) -> None:
    # the csv module, not pandas: a fully cached rerun prints this and little else, and
    # importing pandas was a quarter of its time
    import math

    from rich.console import Console
    from rich.table import Table

    from harness.values import to_float

    con = Console(file=out, width=140)
    rows = _read_csv_rows(run_dir / "results.csv")
    if rows:
        conv = _read_csv_rows(run_dir / "convergence.csv")
        cols = set(rows[0])
        t = Table(title="summary (error at the highest spp, mean over seeds)")
        metric = next((m for m in ("rmse_corrected", "relmse", "rmse", "mse") if m in cols), None)
        for c in ("scene", "renderer", "sampler", "images", "render s", f"{metric or 'metric'} @max spp", "slope"):
            t.add_column(c)
        lab = "label" if "label" in cols else "sampler"
        groups: dict = {}
        for r in rows:
            groups.setdefault((r["scene"], r["renderer"], r[lab]), []).append(r)
        conv_ok = bool(conv) and {"scene", "renderer", "sampler", "slope"} <= set(conv[0])
        for (sk, rk, lk), g in sorted(groups.items()):
            nmax = max(to_float(r["spp"]) for r in g)
            vals = [to_float(r[metric]) for r in g if to_float(r["spp"]) == nmax] if metric else []
            vals = [v for v in vals if not math.isnan(v)]
            val = (f"{sum(vals) / len(vals):.4g}" if vals else "nan") if metric else "-"
            slope = "-"
            if conv_ok:
                name = g[0]["sampler"]
                c = [x for x in conv if x["scene"] == sk and x["renderer"] == rk and x["sampler"] == name]
                if c and "sampler_params" in c[0] and len({x["sampler_params"] for x in c}) > 1:
                    c = [x for x in c if x["sampler_params"] == g[0].get("sampler_params", "")]
                if c and "metric" in c[0] and metric in {x["metric"] for x in c}:
                    c = [x for x in c if x["metric"] == metric]
                if c:
                    slope = f"{to_float(c[0]['slope']):.2f}"
            secs = sum(to_float(r.get("render_seconds")) for r in g)
            t.add_row(str(sk), str(rk), str(lk), str(len(g)), f"{secs:.2f}", val, slope)
        con.print(t)
    con.print(
        f"{stats.rendered} rendered, {stats.cached} cached, {len(stats.failed)} failed; "
        f"references: {stats.ref_rendered} built, {stats.ref_cached} cached; wall {wall:.1f} s"
    )
    for cache_hash, why in getattr(stats, "ref_damaged", []):
        con.print(f"  rebuilt damaged reference cache entry {cache_hash[:12]}: {why}")
    if stats.job_seconds:
        phases = ", ".join(f"{k} {v:.1f} s" for k, v in stats.phase_seconds.items())
        con.print(
            f"time in jobs {stats.job_seconds:.1f} s (rendering {stats.render_seconds:.1f} s, "
            f"metrics {stats.metrics_seconds:.1f} s); {phases}"
        )
    if stats.rendered:  # this run measured render times: say if other processes competed
        from harness import store
        from harness.machine import busy_warning

        busy = busy_warning(store.read_json(run_dir / "machine.json") or {})
        if busy:
            con.print(f"warning: {busy}", markup=False)
    for jid, why in stats.failed[:10]:
        con.print(f"  failed: {jid}: {why}")


def run(args) -> int:
    """Build the plan (:mod:`harness.run.prepare`), hand it to the driver, print the summary."""
    import warnings

    from harness.run import prepare

    t0 = time.perf_counter()
    # first: a refused config waits for no other import
    cfg, run_dir = prepare.resolve(args.config, out=args.out, workers=args.workers, scheduler=args.scheduler)
    prep = prepare.prepare(
        cfg,
        run_dir,
        only=args.only,
        scheduler_given=bool(args.scheduler),
        dry_run=args.dry_run,
        force=getattr(args, "force", False),
        overwrite=getattr(args, "overwrite", False),
    )
    if args.dry_run:
        _print_dry_run(
            prep.plan, cfg, prep.workers, prep.threads, sys.stdout, calibrate=getattr(args, "calibrate", False)
        )
        print(prep.estimate.summary())
        return 0

    from harness.run import driver

    stats = driver.run_experiment(prep, report=bool(cfg.report) and not args.no_report, progress=not args.quiet, t0=t0)
    _summary(run_dir, stats, time.perf_counter() - t0, sys.stdout)
    index = run_dir / "index.html"
    print(f"run folder: {run_dir}  report: {index if index.exists() else '(no index.html)'}", flush=True)
    if stats.failed:
        warnings.warn(f"{len(stats.failed)} jobs failed", stacklevel=1)
        return 1
    return 0
