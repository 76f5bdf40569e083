"""The job graph of an experiment: which references and renders it needs, and what verifies.

:func:`plan` expands a config into :class:`ReferencePlan` s (each with its batch jobs)
and :class:`~harness.run.jobs.RenderJob` s, each render naming the reference it is
measured against; :func:`mark_done` records which renders' rows and images already
verify, so a rerun recomputes only the rest.  Planning renders nothing and writes
nothing.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

from harness import ConfigError, UserError, store
from harness.run.jobs import NestedRenderJob, ReferenceBatchJob, RendererSpec, RenderJob, SamplerSpec, SceneSpec

ONLY_KEYS = ("scene", "renderer", "sampler", "spp", "seed")


@dataclass
class ReferencePlan:
    """One converged reference: its batch jobs and, once built or found, its cache entry."""

    scene: str  # scene label
    renderer: str  # label of the renderer that renders it
    cache_hash: str  # its name in <cache>/references/
    spp: int  # total spp over all batches
    batches: int
    jobs: list = field(default_factory=list)  # every ReferenceBatchJob
    todo: list = field(default_factory=list)  # the batch jobs that must run
    cached: bool = False
    meta: dict | None = None  # the cache entry's metadata once it verifies
    pixels: int = 0

    @property
    def reference_id(self) -> tuple[str, str]:
        return (self.scene, self.renderer)


@dataclass
class Plan:
    run_dir: Path
    cache_dir: Path
    refs: dict  # reference_id -> ReferencePlan
    renders: list  # every RenderJob
    scene_hash: dict  # scene label -> content hash
    threads: int = 1
    done: set = field(default_factory=set)  # ids of render jobs whose outputs verify
    #: progressive groups: every level (RenderJob, ascending spp) of one (scene,
    #: renderer, sampler, seed) of a nested sampler, rendered once as a NestedRenderJob
    groups: list = field(default_factory=list)
    #: labels of the samplers (per renderer label) that render progressively
    progressive: set = field(default_factory=set)

    def render_todo(self) -> list:
        return [j for j in self.renders if j.id not in self.done]

    def units(self, jobs) -> list:
        """What to run for the render ``jobs``: a NestedRenderJob of every level of each
        progressive group that has a job among them (the group runs whole), the other
        jobs as they are."""
        group_of = {j.id: g for g in self.groups for j in g}
        out, seen = [], set()
        for j in jobs:
            g = group_of.get(j.id)
            if g is None:
                out.append(j)
            elif id(g) not in seen:
                seen.add(id(g))
                out.append(NestedRenderJob(id=f"nested:{g[-1].id}", levels=tuple(g), cost=g[-1].cost))
        return out

    def units_todo(self) -> list:
        return self.units(self.render_todo())


def parse_only(text: str | None, cfg) -> dict:
    """``scene=a,sampler=b,sampler=c`` -> {'scene': {'a'}, 'sampler': {'b', 'c'}} (validated)."""
    if not text:
        return {}
    allowed = {
        "scene": [s.key for s in cfg.scenes],
        "renderer": [r.key for r in cfg.renderers],
        "sampler": [s.key for s in cfg.samplers],
        "spp": [str(x) for x in cfg.spp_levels()],
        "seed": [str(x) for x in cfg.seed_list()],
    }
    out: dict = {}
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        if "=" not in part:
            raise UserError(f"--only: expected KEY=VALUE, got {part!r}", allowed=", ".join(ONLY_KEYS))
        k, v = (x.strip() for x in part.split("=", 1))
        if k not in allowed:
            raise UserError(f"--only: unknown key {k!r}", allowed=", ".join(ONLY_KEYS))
        if v not in allowed[k]:
            raise UserError(f"--only: {k} {v!r} is not in this experiment", key=k, allowed=", ".join(allowed[k]))
        out.setdefault(k, set()).add(v)
    return out


def _hash(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


_ROOT = Path(__file__).resolve().parents[2]
#: Source files whose code determines a renderer's reference image (relative globs).
FINGERPRINT_SOURCES = {
    "embree": ("harness/renderers/embree/*.py",),
    "mitsuba": ("harness/renderers/mitsuba/*.py",),
    "analytic": ("harness/renderers/analytic.py", "harness/integrands/*.py"),
}
FINGERPRINT_COMMON = ("samplers/*.py", "harness/scenes/*.py")
#: Source files whose code determines a row's metrics (relative globs).
METRICS_SOURCES = ("harness/metrics/*.py", "harness/stats/multitest.py", "harness/images.py")
_FINGERPRINTS: dict = {}


def _files_fingerprint(patterns, root: Path) -> str:
    # files hashed by relative path and content, in sorted order
    memo = (tuple(patterns), str(root))
    if memo not in _FINGERPRINTS:
        h = hashlib.sha256()
        files = set()
        for pattern in patterns:
            files.update(root.glob(pattern))
        for f in sorted(files):
            h.update(f.relative_to(root).as_posix().encode() + b"\0")
            h.update(hashlib.sha256(f.read_bytes()).digest())
        _FINGERPRINTS[memo] = h.hexdigest()
    return _FINGERPRINTS[memo]


def code_fingerprint(renderer: str, root: Path | None = None) -> str:
    """sha256 over the source files that determine ``renderer``'s reference images.

    Part of the reference's ``cache_hash`` only, so that a cached reference is rebuilt
    after any change to the tracer, the samplers or the scene loader even when
    nobody bumped the renderer's version.  It is deliberately not part of
    ``renderer_version`` (what ``samplerbench check`` compares to call two runs
    comparable): that stays semantic, or every code edit would disable the CI
    regression check.  Files are hashed by relative path and content, in sorted
    order; a renderer without a listed source hashes the common files only.
    """
    root = Path(root) if root is not None else _ROOT
    return _files_fingerprint(FINGERPRINT_SOURCES.get(renderer, ()) + FINGERPRINT_COMMON, root)


def metrics_fingerprint(root: Path | None = None) -> str:
    """sha256 over the source files that compute a row's metrics (:data:`METRICS_SOURCES`).

    Recorded in every row file; a row measured by other metrics code is stale, so a
    resumed run measures its (verified, reused) image again instead of keeping numbers
    the current code would not produce.
    """
    return _files_fingerprint(METRICS_SOURCES, Path(root) if root is not None else _ROOT)


def reference_sampler(renderer) -> str:
    """The independent sampler a renderer's references are rendered with.

    Each renderer uses its own (``Renderer.reference_sampler``: embree the shared
    ``random``, Mitsuba its native ``independent``), so the two references of a scene are
    statistically independent and the cross-renderer agreement test is not made lenient
    by common random numbers.
    """
    return getattr(renderer, "reference_sampler", "random")


def reference_cache_hash(
    *,
    scene_hash: str,
    renderer: str,
    options: dict,
    renderer_version,
    spp: int,
    batches: int,
    seed: int,
    integrator: dict,
    code: str,
    sampler: str = "random",
) -> str:
    """A reference's name in the cache: a hash of everything that determines its batch images."""
    return _hash(
        {
            "v": store.VERSION,
            "scene": scene_hash,
            "renderer": renderer,
            "options": options,
            "renderer_version": renderer_version,
            "spp": spp,
            "batches": batches,
            "seed": seed,
            "sampler": sampler,
            "integrator": integrator,
            "code": code,
        }
    )[:24]


def renders_levels(renderer, sampler_name: str, params: dict) -> bool:
    """Whether ``renderer`` renders all spp levels of ``sampler_name`` in one render.

    It must offer ``render_levels`` and the sampler must be a nested shared sampler
    (``samplers.facts(name, params).nested``: its first n samples at spp N are its
    samples at spp n); Mitsuba's native samplers are rendered per level.
    """
    import samplers

    if not hasattr(renderer, "render_levels") or sampler_name.startswith("mitsuba:"):
        return False
    try:
        return samplers.facts(sampler_name, params).nested
    except (samplers.SamplerError, ValueError):
        return False


def plan(cfg, run_dir, only: dict | None = None, threads: int = 1) -> Plan:
    """Expand a config into reference and render jobs.

    Loads each scene once (for its content hash) and instantiates each renderer once
    (for its version); renders nothing and writes nothing.  Which renders already
    verify is :func:`mark_done`'s answer.
    """
    from harness.renderers import analytic, get_renderer
    from harness.scenes import load_scene

    run_dir = Path(run_dir).resolve()
    cache_dir = Path(cfg.cache).expanduser().resolve()
    only = only or {}

    scenes, scene_hash = {}, {}
    for i, sc in enumerate(cfg.scenes):
        w, h = cfg.scene_resolution(sc)
        if analytic.is_integrand_scene(sc):  # validated at config load
            spec = SceneSpec(
                path=f"integrand:{sc.key}",
                resolution=(w, h),
                max_depth=None,
                rr_depth=None,
                label=sc.key,
                integrand=analytic.job_integrand(cfg, sc),
            )
            scenes[sc.key] = (spec, analytic.load_scene_spec(spec))
            scene_hash[sc.key] = scenes[sc.key][1].content_hash()
            continue
        spec = SceneSpec(
            path=cfg.scene_path(sc), resolution=(w, h), max_depth=sc.max_depth, rr_depth=sc.rr_depth, label=sc.key
        )
        try:
            scene = load_scene(spec.path, resolution=(w, h), max_depth=sc.max_depth, rr_depth=sc.rr_depth)
        except UserError as exc:  # name the config entry as well as the scene file's own key
            raise ConfigError(f"invalid scene: {exc}", file=cfg.where("scenes", i), key=f"scenes[{i}]") from None
        scenes[sc.key] = (spec, scene)
        scene_hash[sc.key] = scene.content_hash()

    rends, rversion = {}, {}
    for i, r in enumerate(cfg.renderers):
        try:
            inst = get_renderer(r.name, **r.get_options())
            rversion[r.key] = inst.version()
        except UserError as exc:
            raise ConfigError(
                exc.message, file=cfg.where("renderers", i) or exc.file, key=f"renderers[{i}]", allowed=exc.allowed
            ) from None
        except TypeError as exc:  # an option the renderer does not take
            raise ConfigError(
                f"renderer {r.name!r}: {exc}", file=cfg.where("renderers", i, "options"), key=f"renderers[{i}].options"
            ) from None
        rends[r.key] = (r, inst)
        for k, s in enumerate(cfg.samplers):
            if (s.renderers is None or r.key in s.renderers) and not inst.supports_sampler(s.name):
                raise ConfigError(
                    f"renderer {r.key!r} does not support sampler {s.name!r}",
                    file=cfg.where("samplers", k),
                    key=f"samplers[{k}].name",
                )

    def selected(**kv):
        return all(str(kv[k]) in only[k] for k in only if k in kv)

    # which reference each (scene, renderer) is measured against
    reference_of = {}
    for sc in cfg.scenes:
        for r in cfg.renderers:
            # an integrand's reference is the analytic renderer's own (exact) one
            own = analytic.is_integrand_scene(sc)
            reference_of[(sc.key, r.key)] = (sc.key, r.key if own else cfg.reference.renderer or r.key)

    rcfg = cfg.reference
    per_batch = rcfg.spp // rcfg.batches
    refs: dict = {}
    needed = set()
    for sc in cfg.scenes:
        for r in cfg.renderers:
            if selected(scene=sc.key, renderer=r.key) and analytic.renders_scene(r.name, sc):
                needed.add(reference_of[(sc.key, r.key)])
    # agreement needs each (selected) renderer's own reference of the selected scenes
    if rcfg.agreement and rcfg.renderer is None and len(cfg.renderers) > 1:
        for sc in cfg.scenes:
            needed.update(
                (sc.key, r.key)
                for r in cfg.renderers
                if selected(scene=sc.key, renderer=r.key) and analytic.renders_scene(r.name, sc)
            )

    for sk, rk in sorted(needed):
        spec, scene = scenes[sk]
        rspec, inst = rends[rk]
        cache_hash = reference_cache_hash(
            scene_hash=scene_hash[sk],
            renderer=rspec.name,
            options=rspec.get_options(),
            renderer_version=rversion[rk],
            spp=rcfg.spp,
            batches=rcfg.batches,
            seed=rcfg.seed,
            integrator=scene.integrator.to_dict(),
            code=code_fingerprint(rspec.name),
            sampler=reference_sampler(inst),
        )
        rp = ReferencePlan(
            scene=sk,
            renderer=rk,
            cache_hash=cache_hash,
            spp=rcfg.spp,
            batches=rcfg.batches,
            pixels=scene.camera.width * scene.camera.height,
        )
        paths = store.cache_reference_paths(cache_dir, cache_hash)
        rp.meta = store.verify_cached_reference(cache_dir, cache_hash)
        rp.cached = rp.meta is not None
        for b in range(rcfg.batches):
            out = paths["batches"] / f"batch-{b}.exr"
            job = ReferenceBatchJob(
                id=f"ref:{sk}/{rk}/{b}",
                scene=spec,
                renderer=RendererSpec(name=rspec.name, options=rspec.get_options(), label=rk),
                sampler=SamplerSpec(name=reference_sampler(inst), params={}, label=reference_sampler(inst)),
                spp=per_batch,
                seed=rcfg.seed + b,
                out=str(out),
                cost=rp.pixels * per_batch,
                reference_id=(sk, rk),
            )
            rp.jobs.append(job)
            if not rp.cached and store.verify(out) is None:
                rp.todo.append(job)
        refs[(sk, rk)] = rp

    renders, groups, progressive = [], [], set()
    # third-party and file-backed samplers: their code/data hash joins the job hash (a
    # changed plugin re-renders its rows); built-ins add nothing, so their hashes are stable
    sources = cfg.sampler_sources()
    metrics_code = metrics_fingerprint()
    for sc in cfg.scenes:
        spec, scene = scenes[sc.key]
        npx = scene.camera.width * scene.camera.height
        for r in cfg.renderers:
            if not analytic.renders_scene(r.name, sc):  # integrands on analytic, the rest elsewhere
                continue
            for s in cfg.samplers:
                if s.renderers is not None and r.key not in s.renderers:
                    continue
                levels = {}  # seed -> this seed's RenderJobs (ascending spp)
                top_spp = max(cfg.sampler_spp(s))
                for spp in sorted(cfg.sampler_spp(s)):
                    compute = cfg.metrics.computed(spp, top_spp)
                    for seed in cfg.seed_list():
                        if not selected(scene=sc.key, renderer=r.key, sampler=s.key, spp=spp, seed=seed):
                            continue
                        jid = store.job_id(sc.key, r.key, s.key, spp, seed)
                        rel = store.render_relpath(sc.key, r.key, s.key, spp, seed)
                        reference_id = reference_of[(sc.key, r.key)]
                        job_hash = _hash(
                            {
                                "scene": scene_hash[sc.key],
                                "renderer": r.name,
                                "options": r.get_options(),
                                "version": rversion[r.key],
                                "sampler": s.name,
                                "params": s.params,
                                "spp": spp,
                                "seed": seed,
                                **({"sampler_source": sources[s.key]} if s.key in sources else {}),
                            }
                        )
                        job = RenderJob(
                            id=jid,
                            job_hash=job_hash,
                            metrics_code=f"{metrics_code}:{'+'.join(compute)}:blur{cfg.metrics.blur_sigma:g}",
                            compute=compute,
                            blur_sigma=cfg.metrics.blur_sigma,
                            scene=spec,
                            renderer=RendererSpec(name=r.name, options=r.get_options(), label=r.key),
                            sampler=SamplerSpec(name=s.name, params=dict(s.params), label=s.key),
                            spp=spp,
                            seed=seed,
                            out=str(run_dir / rel),
                            row_out=str(store.row_path(run_dir, jid)),
                            reference_id=reference_id,
                            cost=npx * spp,
                            row={
                                "experiment": cfg.experiment,
                                "job_id": jid,
                                "scene": sc.key,
                                "scene_hash": scene_hash[sc.key],
                                "renderer": r.key,
                                "renderer_name": r.name,
                                "sampler": s.name,
                                "label": s.key,
                                "sampler_params": json.dumps(s.params, sort_keys=True),
                                "spp": spp,
                                "seed": seed,
                                "exr": rel,
                                "reference_renderer": reference_id[1],
                                "reference_spp": rcfg.spp,
                                "reference_batches": rcfg.batches,
                            },
                        )
                        renders.append(job)
                        levels.setdefault(seed, []).append(job)
                nested = cfg.progressive and renders_levels(rends[r.key][1], s.name, s.params)
                if nested:
                    progressive.add((r.key, s.key))
                for seed_jobs in levels.values():
                    if nested and len(seed_jobs) > 1:
                        groups.append(seed_jobs)
    return Plan(
        run_dir=run_dir,
        cache_dir=cache_dir,
        refs=refs,
        renders=renders,
        scene_hash=scene_hash,
        threads=threads,
        groups=groups,
        progressive=progressive,
    )


def job_done(job: RenderJob, ref_sha: str | None) -> bool:
    """Whether a render job's row and image verify against the reference ``ref_sha``."""
    row = store.read_json(job.row_out)
    return bool(
        row
        and ref_sha
        and row.get("job_key") == job.job_hash
        and row.get("reference_sha256") == ref_sha
        and row.get("metrics_code") == job.metrics_code
        and store.sha256_file(job.out) == row.get("exr_sha256")
    )


def mark_done(p: Plan) -> None:
    """Record in ``p.done`` the render jobs whose row and image verify against the references.

    For a reference that must be (re)built the final answer comes when it is ready
    (:func:`harness.run.driver.execute_plan` checks again); until then a row counts as
    done if it verifies against the reference it was measured with (the dry-run estimate).
    """
    p.done.clear()
    for j in p.renders:
        rp = p.refs[j.reference_id]
        if rp.meta:
            ok = job_done(j, rp.meta["mean_sha256"])
        else:
            row = store.read_json(j.row_out) or {}
            ok = job_done(j, row.get("reference_sha256"))
        if ok:
            p.done.add(j.id)


def calibrate_rates(p: Plan, spp: int = 4) -> dict:
    """Seconds per path sample of each (renderer, scene) the remaining jobs need, measured now.

    One render per pair at the scene's resolution with the renderer's reference sampler at
    ``spp`` (after an untimed 1-spp render that compiles kernels and builds the BVH), in
    this process, writing nothing: the entries :func:`estimate_seconds` reads from
    ``timings.json``, for a cache without them.  A per-render fixed cost is spread over
    ``spp`` samples only, so at higher spp the estimate errs high.
    """
    import time as _time

    from harness.run import jobs as _jobs

    rates: dict = {}
    todo = [j for rp in p.refs.values() for j in rp.todo] + p.units_todo()
    for j in todo:
        rate_id = f"{j.renderer.name}/{p.scene_hash[j.scene.label]}"
        if rate_id in rates:
            continue
        renderer = _jobs._renderer(j.renderer, p.threads)
        scene = _jobs._scene(j.scene)
        name = reference_sampler(renderer)
        renderer.render(scene, name, {}, 1, 0)
        t0 = _time.perf_counter()
        renderer.render(scene, name, {}, spp, 1)
        npx = int(j.scene.resolution[0]) * int(j.scene.resolution[1])
        rates[rate_id] = {"seconds_per_sample": (_time.perf_counter() - t0) / (npx * spp), "samples": npx * spp}
    return rates


def estimate_seconds(p: Plan, rates: dict | None = None) -> float | None:
    """Estimated render seconds of the remaining jobs from measured rates, if any.

    ``timings.json`` (rates of earlier runs with this cache) first; ``rates`` (e.g.
    :func:`calibrate_rates`) for the (renderer, scene) pairs it lacks.
    """
    t = {**(rates or {}), **(store.read_json(p.cache_dir / "timings.json") or {})}
    total, known = 0.0, False
    jobs = [j for rp in p.refs.values() for j in rp.todo] + p.units_todo()

    def entry(v):
        return (v["seconds_per_sample"], v["samples"]) if isinstance(v, dict) else None

    for j in jobs:
        name = j.renderer.name
        e = entry(t.get(f"{name}/{p.scene_hash[j.scene.label]}"))
        if e is None:
            # another scene or resolution: the sample-weighted rate of this renderer, in which
            # big jobs (little per-call overhead) dominate
            es = [entry(v) for k, v in t.items() if k.startswith(name + "/") and entry(v)]
            n = sum(x[1] for x in es)
            e = (sum(x[0] * x[1] for x in es) / n, n) if n else None
        if e is not None:
            total += e[0] * j.cost
            known = True
    return total if known else None
