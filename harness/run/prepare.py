"""Preparing a run: config + command-line overrides -> run folder, plan and resource checks.

Everything the user can get wrong is checked here, before anything is written:
:func:`resolve` reads the config (its size and YAML limits first, with only PyYAML
imported: a hostile config is refused before numpy, pydantic and the samplers are)
and applies the overrides; :func:`prepare` checks the scheduler, plans the jobs
(scenes and renderers are loaded here, so their errors name the config entry),
estimates peak memory and output size, and checks the run folder.  The result,
a :class:`Prepared`, is what :func:`harness.run.driver.run_experiment` runs and what
``samplerbench run --dry-run`` prints.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path


def resolve(config, out=None, workers: int | None = None, scheduler: str | None = None):
    """``(cfg, run_dir)``: the config with the overrides applied; raises UserError, writes nothing."""
    from harness import ConfigError, UserError
    from harness.safeyaml import CONFIG_LIMITS, check_events, read_text_bounded

    check_events(read_text_bounded(config, CONFIG_LIMITS, ConfigError), str(config), CONFIG_LIMITS, ConfigError)
    from harness.config import load_config

    cfg = load_config(config)
    if workers is not None:
        if workers < 1:
            raise UserError(f"--workers must be >= 1, got {workers}")
        cfg.executor.workers = workers
    if scheduler:
        from harness.config import ExecutorSpec

        try:
            cfg.executor = ExecutorSpec(kind="dask", scheduler=scheduler, threads=cfg.executor.threads)
        except Exception as exc:  # pydantic ValidationError -> one line
            msg = exc.errors()[0]["msg"].removeprefix("Value error, ") if hasattr(exc, "errors") else str(exc)
            raise UserError(f"--scheduler: {msg}") from None
    run_dir = Path(out) if out else Path(cfg.output) / cfg.experiment / cfg.default_run_id()
    return cfg, run_dir.expanduser().resolve()


def check_run_dir(cfg, run_dir: Path, overwrite: bool = False) -> bool:
    """Refuse folders that are not this config's run folder; True if it must be emptied."""
    from harness import UserError
    from harness.store import RunFolder

    if run_dir.exists() and not run_dir.is_dir():
        raise UserError("run folder path exists and is not a folder", file=str(run_dir))
    info = RunFolder(run_dir=run_dir).info() if run_dir.is_dir() else None
    if info and info.get("config_hash") != cfg.content_hash() and overwrite:
        return True
    if info and info.get("config_hash") != cfg.content_hash():
        raise UserError(
            "run folder holds results of a different config; choose another --out (or --overwrite to empty it)",
            file=str(run_dir),
        )
    if run_dir.is_dir() and not info and any(p.name not in (".lock",) for p in run_dir.iterdir()):
        raise UserError(
            "folder is not empty and is not a samplerbench run folder; choose another --out", file=str(run_dir)
        )
    return False


@dataclass
class Prepared:
    """A checked run, ready for :func:`harness.run.driver.run_experiment`."""

    cfg: object
    run_dir: Path
    plan: object  # harness.run.plan.Plan
    estimate: object  # harness.resources.Estimate
    workers: int
    threads: int
    empty_first: bool  # --overwrite of another config's run folder


def prepare(
    cfg,
    run_dir: Path,
    only: str | None = None,
    scheduler_given: bool = False,
    dry_run: bool = False,
    force: bool = False,
    overwrite: bool = False,
) -> Prepared:
    """Plan the run and check what it needs; raises UserError, writes nothing.

    ``scheduler_given``: the scheduler came from ``--scheduler`` (its errors name the
    option, else the config entry).  A dry run skips the resource check (it prints the
    estimate instead) and marks which renders already verify.
    """
    from harness import resources
    from harness.run import executors
    from harness.run.plan import mark_done, parse_only, plan

    only_sel = parse_only(only, cfg)
    if cfg.executor.kind == "dask":
        if scheduler_given:
            executors.check_scheduler(cfg.executor.scheduler, key="--scheduler")
        else:
            executors.check_scheduler(cfg.executor.scheduler, file=cfg.where("executor", "scheduler"))
    workers, threads = executors.workers_threads(cfg.executor)
    # scenes and renderers are loaded here: their errors name the config entry
    p = plan(cfg, run_dir, only=only_sel, threads=executors.job_threads(cfg.executor))
    # peak memory and output size from the plan, before anything is written
    est = resources.estimate(p, workers, local=cfg.executor.kind != "dask")
    if not dry_run:
        resources.check(
            est, run_dir, p.cache_dir, force=force, where=cfg.where("resolution"), where_disk=cfg.where("output")
        )
        from harness.survey.conversion import check_config_scenes

        check_config_scenes(cfg, p.cache_dir)  # XML scenes: 16^2 renders once per file (cached)
    empty_first = check_run_dir(cfg, run_dir, overwrite=overwrite)
    if dry_run:
        mark_done(p)  # a real run marks after removing unverified files (execute_plan)
    return Prepared(
        cfg=cfg, run_dir=run_dir, plan=p, estimate=est, workers=workers, threads=threads, empty_first=empty_first
    )


def write_run_files(cfg, run_dir: Path) -> None:
    """The run folder's own files: resolved config.yaml, run.json, machine.json, sampler_sources.json."""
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
    text = "# resolved samplerbench config (schema version %d)\n" % store.VERSION + yaml.safe_dump(
        resolved, sort_keys=False
    )
    old = (run_dir / "config.yaml").read_text() if (run_dir / "config.yaml").exists() else None
    if old != text:
        store.write_text_atomic(run_dir / "config.yaml", text)
    info = store.read_json(run_dir / "run.json")
    if not info:
        store.write_json_atomic(
            run_dir / "run.json",
            {
                "config_hash": cfg.content_hash(),
                "experiment": cfg.experiment,
                "run_id": run_dir.name,
                "source": str(Path(cfg._source).resolve()) if cfg._source else None,
                "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            },
        )
    store.write_json_atomic(run_dir / "machine.json", machine_info())
    sources = cfg.sampler_sources()  # third-party samplers: package, version, source sha256
    if sources:
        store.write_json_atomic(run_dir / "sampler_sources.json", {"version": store.VERSION, "samplers": sources})
