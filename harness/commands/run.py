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
    parser.add_argument("--only", metavar="K=V,...",
                        help="run a subset: scene=,renderer=,sampler=,spp=,seed= (repeat a key for several)")
    parser.add_argument("--no-report", action="store_true", help="skip the HTML report")
    parser.add_argument("--overwrite", action="store_true",
                        help="empty an existing run folder of another config first (only a samplerbench run folder)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--force", action="store_true",
                        help="run even if the outputs' estimated size exceeds the free disk space")


def _resolve(args):
    """Config + overrides + run folder; raises UserError, writes nothing."""
    from harness import ConfigError, UserError
    from harness.safeyaml import CONFIG_LIMITS, check_events, read_text_bounded

    # the size and YAML limits first, with only PyYAML imported: a hostile config is
    # refused before numpy, pydantic and the samplers are (load_config checks again)
    check_events(read_text_bounded(args.config, CONFIG_LIMITS, ConfigError), str(args.config),
                 CONFIG_LIMITS, ConfigError)
    from harness.config import load_config

    cfg = load_config(args.config)
    if args.workers is not None:
        if args.workers < 1:
            raise UserError(f"--workers must be >= 1, got {args.workers}")
        cfg.executor.workers = args.workers
    if args.scheduler:
        from harness.config import ExecutorSpec

        try:
            cfg.executor = ExecutorSpec(kind="dask", scheduler=args.scheduler, threads=cfg.executor.threads)
        except Exception as exc:  # pydantic ValidationError -> one line
            msg = exc.errors()[0]["msg"].removeprefix("Value error, ") if hasattr(exc, "errors") else str(exc)
            raise UserError(f"--scheduler: {msg}") from None
    run_dir = Path(args.out) if args.out else Path(cfg.output) / cfg.experiment / cfg.default_run_id()
    return cfg, run_dir.expanduser().resolve()


def _check_run_dir(cfg, run_dir: Path, overwrite: bool = False) -> bool:
    """Refuse folders that are not this config's run folder; True if it must be emptied."""
    from harness import UserError
    from harness.store import RunFolder

    if run_dir.exists() and not run_dir.is_dir():
        raise UserError("run folder path exists and is not a folder", file=str(run_dir))
    info = RunFolder(run_dir=run_dir).info() if run_dir.is_dir() else None
    if info and info.get("config_hash") != cfg.content_hash() and overwrite:
        return True
    if info and info.get("config_hash") != cfg.content_hash():
        raise UserError("run folder holds results of a different config; choose another --out "
                        "(or --overwrite to empty it)", file=str(run_dir))
    if run_dir.is_dir() and not info and any(p.name not in (".lock",) for p in run_dir.iterdir()):
        raise UserError("folder is not empty and is not a samplerbench run folder; choose another --out",
                        file=str(run_dir))
    return False


def _print_dry_run(p, cfg, workers, threads, out) -> None:
    from rich.console import Console
    from rich.table import Table

    from harness.run.plan import estimate_seconds

    con = Console(file=out, width=120)
    t = Table(title=f"{cfg.experiment}: job matrix", show_lines=False)
    for c in ("scene", "resolution", "renderer", "sampler", "progressive", "spp", "seeds", "jobs", "to run",
              "path samples"):
        t.add_column(c)
    groups: dict = {}
    for j in p.renders:
        labels = (j.scene.label, j.renderer.label, j.sampler.label)
        g = groups.setdefault(labels, {"spp": set(), "seeds": set(), "n": 0, "todo": 0, "cost": 0,
                                       "res": "x".join(map(str, j.scene.resolution))})
        g["spp"].add(j.spp)
        g["seeds"].add(j.seed)
        g["n"] += 1
        g["todo"] += 0 if j.id in p.done else 1
    # path samples as they will be rendered: a progressive group once, at its top spp
    for u in p.units(p.renders):
        groups[(u.scene.label, u.renderer.label, u.sampler.label)]["cost"] += u.cost
    for (sk, rk, lk), g in groups.items():
        spp = sorted(g["spp"])
        t.add_row(sk, g["res"], rk, lk, "yes" if (rk, lk) in p.progressive else "no",
                  f"{spp[0]}..{spp[-1]} ({len(spp)})", str(len(g["seeds"])),
                  str(g["n"]), str(g["todo"]), f"{g['cost']:.3g}")
    con.print(t)
    nref = sum(len(rp.todo) for rp in p.refs.values())
    ref_cost = sum(j.cost for rp in p.refs.values() for j in rp.todo)
    con.print(f"references: {len(p.refs)} ({sum(rp.cached for rp in p.refs.values())} cached), "
              f"{nref} batch jobs to run, {ref_cost:.3g} path samples at {cfg.reference.spp} spp")
    todo = p.render_todo()
    cost = sum(u.cost for u in p.units(todo))
    est = estimate_seconds(p)
    line = (f"renders: {len(p.renders)} jobs, {len(todo)} to run, {cost:.3g} path samples; "
            f"executor: {cfg.executor.kind}")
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
        con.print(f"estimated render time: {est:.3g} s of CPU, ~{est / par:.3g} s wall "
                  "(from rates measured by earlier runs with this cache)")
    else:
        con.print("estimated render time: unknown (no earlier run measured these renderers with this cache)")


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
        for c in ("scene", "renderer", "sampler", "images", "render s", f"{metric or 'metric'} @max spp",
                  "slope"):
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
    con.print(f"{stats.rendered} rendered, {stats.cached} cached, {len(stats.failed)} failed; "
              f"references: {stats.ref_rendered} built, {stats.ref_cached} cached; wall {wall:.1f} s")
    for cache_hash, why in getattr(stats, "ref_damaged", []):
        con.print(f"  rebuilt damaged reference cache entry {cache_hash[:12]}: {why}")
    if stats.job_seconds:
        phases = ", ".join(f"{k} {v:.1f} s" for k, v in stats.phase_seconds.items())
        con.print(f"time in jobs {stats.job_seconds:.1f} s (rendering {stats.render_seconds:.1f} s, "
                  f"metrics {stats.metrics_seconds:.1f} s); {phases}")
    if stats.rendered:   # this run measured render times: say if other processes competed
        from harness import store
        from harness.machine import busy_warning

        busy = busy_warning(store.read_json(run_dir / "machine.json") or {})
        if busy:
            con.print(f"warning: {busy}", markup=False)
    for jid, why in stats.failed[:10]:
        con.print(f"  failed: {jid}: {why}")


def run(args) -> int:
    import warnings

    t0 = time.perf_counter()
    cfg, run_dir = _resolve(args)   # first: a refused config waits for no other import

    from harness import resources, store
    from harness.assemble import assemble_if_changed
    from harness.run import driver, executors
    from harness.run.plan import mark_done, parse_only, plan
    from harness.run.references import write_agreement

    only = parse_only(args.only, cfg)
    if cfg.executor.kind == "dask":
        if args.scheduler:
            executors.check_scheduler(cfg.executor.scheduler, key="--scheduler")
        else:
            executors.check_scheduler(cfg.executor.scheduler, file=cfg.where("executor", "scheduler"))
    workers, threads = executors.workers_threads(cfg.executor)
    # scenes and renderers are loaded here: their errors name the config entry
    p = plan(cfg, run_dir, only=only, threads=executors.job_threads(cfg.executor))
    # peak memory and output size from the plan, before anything is written
    est = resources.estimate(p, workers, local=cfg.executor.kind != "dask")
    if not args.dry_run:
        resources.check(est, run_dir, p.cache_dir, force=getattr(args, "force", False),
                        where=cfg.where("resolution"), where_disk=cfg.where("output"))
    empty_first = _check_run_dir(cfg, run_dir, overwrite=getattr(args, "overwrite", False))
    if args.dry_run:
        mark_done(p)  # a real run marks after removing unverified files (execute_plan)
        _print_dry_run(p, cfg, workers, threads, sys.stdout)
        print(est.summary())
        return 0

    lock = store.RunLock(run_dir)
    lock.acquire()
    try:
        if empty_first:  # --overwrite of another config's run folder (checked: has run.json)
            import shutil

            for child in run_dir.iterdir():
                if child.name != ".lock":
                    shutil.rmtree(child) if child.is_dir() else child.unlink()
        store.remove_tmp_files(run_dir)
        driver.cleanup_cache_tmp(p)
        # other runs may share the cache: elsewhere only temp files no live writer owns
        store.remove_tmp_files(p.cache_dir / "references", min_age=3600)
        store.remove_unverified(run_dir / "renders")   # left by a run killed mid-write
        _write_run_files(cfg, run_dir)
        ex = executors.make_executor(cfg.executor)
        t_jobs = time.perf_counter()
        try:
            stats = driver.execute_plan(p, ex, progress=not args.quiet)
            stats.phase_seconds["setup"] = t_jobs - t0
            stats.phase_seconds["jobs"] = time.perf_counter() - t_jobs
            # the executor's workers are idle now: they fit the curves and draw the figures
            # (workers that ran jobs get the fits' imports while this process reads the rows)
            ex.warm_up(executors.FIT_IMPORTS)
            t = time.perf_counter()
            if cfg.reference.agreement:
                write_agreement(p)
            if any((run_dir / "rows").glob("*.json")):
                assemble_if_changed(run_dir, submit=ex.submit_call)
                from harness.integrands import koksma_hlawka  # analytic renders' KH table

                koksma_hlawka.write(run_dir)
            driver.update_timings(p)
            stats.phase_seconds["assemble"] = time.perf_counter() - t
            if cfg.report and not args.no_report:
                t = time.perf_counter()
                inputs = _report_inputs(run_dir)
                if _report_stale(run_dir, inputs):
                    ex.warm_up(executors.REPORT_IMPORTS)  # while this process loads the tables
                _report(run_dir, submit=ex.submit_call, inputs=inputs)
                stats.phase_seconds["report"] = time.perf_counter() - t
            elif (run_dir / "convergence.csv").exists():
                from harness.report import write_headline_csv

                write_headline_csv(run_dir)  # the headline table for every run, also without the page
        except BaseException as exc:
            ex.close(kill=True)  # Ctrl-C: queued fits and figures never start
            full = resources.disk_full(exc)  # a write in this process (reference, tables)
            if full is not None:
                store.remove_tmp_files(run_dir)
                raise full from None
            raise
        ex.close()
    finally:
        lock.release()
    _summary(run_dir, stats, time.perf_counter() - t0, sys.stdout)
    index = run_dir / "index.html"
    print(f"run folder: {run_dir}  report: {index if index.exists() else '(no index.html)'}", flush=True)
    if stats.failed:
        warnings.warn(f"{len(stats.failed)} jobs failed", stacklevel=1)
        return 1
    return 0


def _write_run_files(cfg, run_dir: Path) -> None:
    import yaml

    from harness import store
    from harness.machine import machine_info

    run_dir.mkdir(parents=True, exist_ok=True)
    resolved = cfg.model_dump(mode="json")
    resolved["spp"] = cfg.spp_levels()
    resolved["seeds"] = cfg.seed_list()
    for sc, d in zip(cfg.scenes, resolved["scenes"]):
        d["resolution"] = list(cfg.scene_resolution(sc))
        if sc.file:
            d["file"] = cfg.scene_path(sc)
        d["label"] = sc.key
    for s, d in zip(cfg.samplers, resolved["samplers"]):
        d["label"] = s.key
    for r, d in zip(cfg.renderers, resolved["renderers"]):
        d["label"] = r.key
    text = "# resolved samplerbench config (schema version %d)\n" % store.VERSION + \
        yaml.safe_dump(resolved, sort_keys=False)
    old = (run_dir / "config.yaml").read_text() if (run_dir / "config.yaml").exists() else None
    if old != text:
        store.write_text_atomic(run_dir / "config.yaml", text)
    info = store.read_json(run_dir / "run.json")
    if not info:
        store.write_json_atomic(run_dir / "run.json", {
            "config_hash": cfg.content_hash(), "experiment": cfg.experiment, "run_id": run_dir.name,
            "source": str(Path(cfg._source).resolve()) if cfg._source else None,
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
    store.write_json_atomic(run_dir / "machine.json", machine_info())
    sources = cfg.sampler_sources()     # third-party samplers: package, version, source sha256
    if sources:
        store.write_json_atomic(run_dir / "sampler_sources.json", {"version": store.VERSION, "samplers": sources})


def _report_inputs(run_dir: Path) -> dict:
    from harness import store

    return {n: store.sha256_file(run_dir / n) for n in ("results.csv", "convergence.csv", "reference_agreement.csv")}


def _report_stale(run_dir: Path, inputs: dict) -> bool:
    """Whether index.html is missing or older than the CSVs (``inputs``: their sha256s)."""
    from harness import store

    return not store.up_to_date(run_dir / "report" / ".built.json", inputs, [run_dir / "index.html"])


def _report(run_dir: Path, submit=None, inputs: dict | None = None) -> None:
    """Build index.html unless it is up to date with results.csv (a fully cached rerun)."""
    import warnings

    from harness import store

    stamp_path = run_dir / "report" / ".built.json"
    inputs = inputs if inputs is not None else _report_inputs(run_dir)
    if not _report_stale(run_dir, inputs):
        return
    from harness.report import build_report

    if not (run_dir / "convergence.csv").exists():
        warnings.warn("report skipped: no convergence.csv (no result rows)", stacklevel=2)
        return
    build_report(run_dir, submit=submit)
    store.write_stamp(stamp_path, inputs, [run_dir / "index.html"])
