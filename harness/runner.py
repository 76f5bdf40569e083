"""The job graph of an experiment and the executors that run it.

An experiment expands into two kinds of jobs:

* **reference batches** — the ``random`` sampler at ``reference.spp / batches`` spp,
  one independent seed per batch, cached under ``<cache>/references/<key>/`` where
  ``key`` is a content hash of everything that determines the reference (scene
  content, renderer name/options/version, spp, batches, seeds, integrator settings).
  When all batches of a reference exist the main process combines them into the
  mean and the variance-of-the-mean image (sample variance of the batch means / B,
  the batch-means estimator [1]_) and installs them in the run folder;
* **renders** — (scene, renderer, sampler, spp, seed): the EXR (+ sha256 sidecar) and
  then its metrics row ``rows/<job-id>.json`` against the reference, both atomic.

The same pure job function :func:`execute` runs in a local process pool or on Dask
workers, so both executors produce bit-identical files.  A rerun skips every job
whose outputs verify (sha256 sidecars) and recomputes the rest.  Render jobs of a
reference are submitted as soon as that reference is ready, and jobs are submitted
longest first (LPT order), which keeps all workers busy until the end.

References
----------
.. [1] G. S. Fishman, "Monte Carlo: Concepts, Algorithms, and Applications",
   Springer 1996, section 6.6 (batch means).
"""
from __future__ import annotations

import hashlib
import json
import os
import signal
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from harness import ConfigError, UserError
from harness import store

THREAD_ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS",
              "VECLIB_MAXIMUM_THREADS")
ONLY_KEYS = ("scene", "renderer", "sampler", "spp", "seed")


# =========================================================================== worker side
# Per-process caches: a worker renders many jobs of the same scene and renderer.
_SCENES: dict = {}
_RENDERERS: dict = {}
_REFS: dict = {}


def _limit_threads(threads: int) -> None:
    for k in THREAD_ENV:
        os.environ[k] = str(threads)


def worker_init(threads: int) -> None:
    """Process-pool initializer: bounded BLAS threads, Ctrl-C handled by the parent only."""
    _limit_threads(1)
    os.environ["SAMPLERBENCH_THREADS"] = str(threads)
    # The terminal sends SIGINT to the whole process group; the parent decides how to
    # stop (terminate workers, remove temp files), so workers must not die mid-write.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _scene(spec: dict):
    key = json.dumps(spec, sort_keys=True)
    if key not in _SCENES:
        from harness.scenes import load_scene

        _SCENES[key] = load_scene(spec["path"], resolution=tuple(spec["resolution"]),
                                  max_depth=spec.get("max_depth"), rr_depth=spec.get("rr_depth"))
    return _SCENES[key]


def _renderer(name: str, options: dict, threads: int):
    key = (name, json.dumps(options, sort_keys=True), threads)
    if key not in _RENDERERS:
        from harness.renderers import get_renderer

        _RENDERERS[key] = get_renderer(name, threads=threads, **options)
    return _RENDERERS[key]


def _reference(mean_path: str, var_path: str, spp: int, batches: int, sha: str):
    key = (mean_path, sha)
    if key not in _REFS:
        from harness.images import read_exr
        from harness.metrics import Reference

        mean, _ = read_exr(mean_path)
        var, _ = read_exr(var_path)
        if len(_REFS) > 8:
            _REFS.clear()
        _REFS[key] = Reference(mean=mean, var_of_mean=var, spp=spp, batches=batches)
    return _REFS[key]


def _render(job: dict):
    threads = job.get("threads") or int(os.environ.get("SAMPLERBENCH_THREADS", "1"))
    scene = _scene(job["scene"])
    r = _renderer(job["renderer"]["name"], job["renderer"]["options"], threads)
    return r.render(scene, job["sampler"]["name"], dict(job["sampler"]["params"]), job["spp"], job["seed"])


def execute(job: dict) -> dict:
    """Run one job (a plain, picklable dict built by :func:`plan`); returns a summary.

    The function is pure with respect to its outputs: the files it writes depend only
    on ``job``, whichever process or machine runs it.
    """
    t0 = time.perf_counter()
    if job["kind"] == "ref_batch":
        img = _render(job)
        meta = dict(img.metadata)
        store.write_exr_with_sidecar(job["out"], img.pixels, meta,
                                     {"render_seconds": img.render_seconds, "nan_count": img.nan_count})
        return {"id": job["id"], "render_seconds": img.render_seconds, "seconds": time.perf_counter() - t0}
    if job["kind"] != "render":
        raise ValueError(f"unknown job kind {job['kind']!r}")

    side = store.verify(job["out"])
    # a split job (LocalExecutor: a Mitsuba render runs alone, its metrics beside other
    # jobs) reports the render it did in its first phase
    rendered = bool(job.get("phase") == "metrics" and job.get("rendered_before"))
    if side is None or side.get("job_key") != job["job_key"]:
        img = _render(job)
        pixels, meta = img.pixels, dict(img.metadata)
        sha = store.write_exr_with_sidecar(
            job["out"], pixels, meta, {"render_seconds": img.render_seconds, "nan_count": img.nan_count,
                                       "job_key": job["job_key"]})
        render_seconds, nan_count = img.render_seconds, img.nan_count
        rendered = True
        if job.get("phase") == "render":
            return {"id": job["id"], "render_seconds": float(render_seconds), "rendered": True,
                    "seconds": time.perf_counter() - t0}
    elif job.get("phase") == "render":
        return {"id": job["id"], "render_seconds": 0.0, "rendered": False, "seconds": time.perf_counter() - t0}
    else:
        # the image verified but its row is stale (e.g. a rebuilt reference): metrics only
        from harness.images import read_exr

        pixels, meta = read_exr(job["out"])
        sha, render_seconds, nan_count = side["sha256"], side["render_seconds"], side["nan_count"]
    from harness.images import Image
    from harness.metrics import compute_row

    ref = job["reference"]
    reference = _reference(ref["mean"], ref["var"], ref["spp"], ref["batches"], ref["mean_sha256"])
    image = Image(pixels=pixels, metadata=meta, nan_count=nan_count, render_seconds=render_seconds)
    t_m = time.perf_counter()
    metrics = compute_row(image, reference, seed=job["seed"])
    metrics_seconds = time.perf_counter() - t_m
    row = {**job["row"], "renderer_version": meta.get("renderer_version"),
           "width": int(pixels.shape[1]), "height": int(pixels.shape[0]),
           "render_seconds": float(render_seconds), "nan_count": int(nan_count),
           "exr_sha256": sha, **metrics}
    store.write_json_atomic(job["row_out"], {
        "job_id": job["id"], "job_key": job["job_key"], "exr": job["row"]["exr"], "exr_sha256": sha,
        "reference_sha256": ref["mean_sha256"], "attempt": uuid.uuid4().hex, "row": row,
        "timing": {"render": float(render_seconds) if rendered else 0.0, "metrics": metrics_seconds,
                   "job": time.perf_counter() - t0}}, fsync=False)  # verified on resume (job_done)
    return {"id": job["id"], "render_seconds": float(render_seconds) if rendered else 0.0,
            "metrics_seconds": metrics_seconds, "rendered": rendered, "seconds": time.perf_counter() - t0}


# =========================================================================== planning
@dataclass
class RefPlan:
    scene: str
    renderer: str                # renderer label that renders it
    key: str
    spp: int
    batches: int
    jobs: list = field(default_factory=list)  # all batch jobs
    todo: list = field(default_factory=list)  # batch jobs that must run
    cached: bool = False
    meta: dict | None = None
    pixels: int = 0


@dataclass
class Plan:
    run_dir: Path
    cache_dir: Path
    refs: dict                  # (scene, ref renderer label) -> RefPlan
    renders: list               # all render jobs (dicts)
    scene_hash: dict
    threads: int = 1

    def render_todo(self) -> list:
        return [j for j in self.renders if not j.get("done")]


def parse_only(text: str | None, cfg) -> dict:
    """``scene=a,sampler=b,sampler=c`` -> {'scene': {'a'}, 'sampler': {'b', 'c'}} (validated)."""
    if not text:
        return {}
    allowed = {"scene": [s.key for s in cfg.scenes], "renderer": [r.key for r in cfg.renderers],
               "sampler": [s.key for s in cfg.samplers], "spp": [str(x) for x in cfg.spp_levels()],
               "seed": [str(x) for x in cfg.seed_list()]}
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
            raise UserError(f"--only: {k} {v!r} is not in this experiment", key=k,
                            allowed=", ".join(allowed[k]))
        out.setdefault(k, set()).add(v)
    return out


def _hash(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


_ROOT = Path(__file__).resolve().parent.parent
#: Source files whose code determines a renderer's reference image (relative globs).
FINGERPRINT_SOURCES = {
    "embree": ("harness/renderers/embree/*.py",),
    "mitsuba": ("harness/renderers/mitsuba.py",),
}
FINGERPRINT_COMMON = ("samplers/*.py", "harness/scenes/*.py")
_FINGERPRINTS: dict = {}


def code_fingerprint(renderer: str, root: Path | None = None) -> str:
    """sha256 over the source files that determine ``renderer``'s reference images.

    Part of the reference *cache key* only, so that a cached reference is rebuilt
    after any change to the tracer, the samplers or the scene loader even when
    nobody bumped the renderer's version.  It is deliberately not part of
    ``renderer_version`` (what ``samplerbench check`` compares to call two runs
    comparable): that stays semantic, or every code edit would disable the CI
    regression check.  Files are hashed by relative path and content, in sorted
    order; a renderer without a listed source hashes the common files only.
    """
    root = Path(root) if root is not None else _ROOT
    key = (renderer, str(root))
    if key in _FINGERPRINTS:
        return _FINGERPRINTS[key]
    h = hashlib.sha256()
    files = set()
    for pattern in FINGERPRINT_SOURCES.get(renderer, ()) + FINGERPRINT_COMMON:
        files.update(root.glob(pattern))
    for f in sorted(files):
        h.update(f.relative_to(root).as_posix().encode() + b"\0")
        h.update(hashlib.sha256(f.read_bytes()).digest())
    _FINGERPRINTS[key] = h.hexdigest()
    return _FINGERPRINTS[key]


def reference_sampler(renderer) -> str:
    """The independent sampler a renderer's references are rendered with.

    Each renderer uses its own (``Renderer.reference_sampler``: embree the shared
    ``random``, Mitsuba its native ``independent``), so the two references of a scene are
    statistically independent and the cross-renderer agreement test is not made lenient
    by common random numbers.
    """
    return getattr(renderer, "reference_sampler", "random")


def reference_key(*, scene_hash: str, renderer: str, options: dict, renderer_version, spp: int,
                  batches: int, seed: int, integrator: dict, code: str, sampler: str = "random") -> str:
    """Cache key of a reference: everything that determines its batch images."""
    return _hash({"v": store.VERSION, "scene": scene_hash, "renderer": renderer, "options": options,
                  "renderer_version": renderer_version, "spp": spp, "batches": batches, "seed": seed,
                  "sampler": sampler, "integrator": integrator, "code": code})[:24]


def plan(cfg, run_dir, only: dict | None = None, threads: int = 1) -> Plan:
    """Expand a config into reference and render jobs and mark what already verifies.

    Loads each scene once (for its content hash) and instantiates each renderer once
    (for its version); renders nothing and writes nothing.
    """
    from harness.renderers import get_renderer
    from harness.scenes import load_scene

    run_dir = Path(run_dir).resolve()
    cache_dir = Path(cfg.cache).expanduser().resolve()
    only = only or {}

    scenes, scene_hash = {}, {}
    for i, sc in enumerate(cfg.scenes):
        w, h = cfg.scene_resolution(sc)
        spec = {"path": cfg.scene_path(sc), "resolution": [w, h], "max_depth": sc.max_depth,
                "rr_depth": sc.rr_depth, "key": sc.key}
        try:
            scene = load_scene(spec["path"], resolution=(w, h), max_depth=sc.max_depth,
                               rr_depth=sc.rr_depth)
        except UserError as exc:  # name the config entry as well as the scene file's own key
            raise ConfigError(f"invalid scene: {exc}", file=cfg.where("scenes", i),
                              key=f"scenes[{i}]") from None
        scenes[sc.key] = (spec, scene)
        scene_hash[sc.key] = scene.content_hash()

    rends, rversion = {}, {}
    for i, r in enumerate(cfg.renderers):
        try:
            inst = get_renderer(r.name, **r.get_options())
            rversion[r.key] = inst.version()
        except UserError as exc:
            raise ConfigError(exc.message, file=cfg.where("renderers", i) or exc.file,
                              key=f"renderers[{i}]", allowed=exc.allowed) from None
        except TypeError as exc:  # an option the renderer does not take
            raise ConfigError(f"renderer {r.name!r}: {exc}", file=cfg.where("renderers", i, "options"),
                              key=f"renderers[{i}].options") from None
        rends[r.key] = (r, inst)
        for k, s in enumerate(cfg.samplers):
            if (s.renderers is None or r.key in s.renderers) and not inst.supports_sampler(s.name):
                raise ConfigError(f"renderer {r.key!r} does not support sampler {s.name!r}",
                                  file=cfg.where("samplers", k), key=f"samplers[{k}].name")

    def selected(**kv):
        return all(str(kv[k]) in only[k] for k in only if k in kv)

    # which reference each (scene, renderer) is measured against
    ref_for = {}
    for sc in cfg.scenes:
        for r in cfg.renderers:
            ref_for[(sc.key, r.key)] = (sc.key, cfg.reference.renderer or r.key)

    rcfg = cfg.reference
    per_batch = rcfg.spp // rcfg.batches
    refs: dict = {}
    needed = set()
    for sc in cfg.scenes:
        for r in cfg.renderers:
            if selected(scene=sc.key, renderer=r.key):
                needed.add(ref_for[(sc.key, r.key)])
    # agreement needs each (selected) renderer's own reference of the selected scenes
    if rcfg.agreement and rcfg.renderer is None and len(cfg.renderers) > 1:
        for sc in cfg.scenes:
            needed.update((sc.key, r.key) for r in cfg.renderers if selected(scene=sc.key, renderer=r.key))

    for sk, rk in sorted(needed):
        spec, scene = scenes[sk]
        rspec, inst = rends[rk]
        key = reference_key(scene_hash=scene_hash[sk], renderer=rspec.name, options=rspec.get_options(),
                            renderer_version=rversion[rk], spp=rcfg.spp, batches=rcfg.batches,
                            seed=rcfg.seed, integrator=scene.integrator.to_dict(),
                            code=code_fingerprint(rspec.name), sampler=reference_sampler(inst))
        rp = RefPlan(scene=sk, renderer=rk, key=key, spp=rcfg.spp, batches=rcfg.batches,
                     pixels=scene.camera.width * scene.camera.height)
        paths = store.cache_reference_paths(cache_dir, key)
        rp.meta = store.verify_cached_reference(cache_dir, key)
        rp.cached = rp.meta is not None
        for b in range(rcfg.batches):
            out = paths["batches"] / f"batch-{b}.exr"
            job = {"kind": "ref_batch", "id": f"ref:{sk}/{rk}/{b}", "scene": spec,
                   "renderer": {"name": rspec.name, "options": rspec.get_options(), "key": rk},
                   "sampler": {"name": reference_sampler(inst), "params": {}}, "spp": per_batch,
                   "seed": rcfg.seed + b,
                   "out": str(out), "cost": rp.pixels * per_batch, "ref": (sk, rk)}
            rp.jobs.append(job)
            if not rp.cached and store.verify(out) is None:
                rp.todo.append(job)
        refs[(sk, rk)] = rp

    renders = []
    for sc in cfg.scenes:
        spec, scene = scenes[sc.key]
        npx = scene.camera.width * scene.camera.height
        for r in cfg.renderers:
            for s in cfg.samplers:
                if s.renderers is not None and r.key not in s.renderers:
                    continue
                for spp in cfg.sampler_spp(s):
                    for seed in cfg.seed_list():
                        if not selected(scene=sc.key, renderer=r.key, sampler=s.key, spp=spp, seed=seed):
                            continue
                        jid = store.job_id(sc.key, r.key, s.key, spp, seed)
                        rel = store.render_relpath(sc.key, r.key, s.key, spp, seed)
                        ref_key = ref_for[(sc.key, r.key)]
                        job_key = _hash({"scene": scene_hash[sc.key], "renderer": r.name,
                                         "options": r.get_options(), "version": rversion[r.key],
                                         "sampler": s.name, "params": s.params, "spp": spp, "seed": seed})
                        renders.append({
                            "kind": "render", "id": jid, "job_key": job_key, "scene": spec,
                            "renderer": {"name": r.name, "options": r.get_options(), "key": r.key},
                            "sampler": {"name": s.name, "params": dict(s.params), "key": s.key},
                            "spp": spp, "seed": seed, "out": str(run_dir / rel),
                            "row_out": str(store.row_path(run_dir, jid)), "ref": ref_key,
                            "cost": npx * spp,
                            "row": {"experiment": cfg.experiment, "job_id": jid, "scene": sc.key,
                                    "scene_hash": scene_hash[sc.key], "renderer": r.key,
                                    "renderer_name": r.name, "sampler": s.name, "label": s.key,
                                    "sampler_params": json.dumps(s.params, sort_keys=True),
                                    "spp": spp, "seed": seed, "exr": rel,
                                    "reference_renderer": ref_key[1], "reference_spp": rcfg.spp,
                                    "reference_batches": rcfg.batches}})
    return Plan(run_dir=run_dir, cache_dir=cache_dir, refs=refs, renders=renders, scene_hash=scene_hash,
                threads=threads)


def job_done(j: dict, ref_sha: str | None) -> bool:
    """Whether a render job's row and image verify against the reference ``ref_sha``."""
    row = store.read_json(j["row_out"])
    return bool(row and ref_sha and row.get("job_key") == j["job_key"]
                and row.get("reference_sha256") == ref_sha
                and store.sha256_file(j["out"]) == row.get("exr_sha256"))


def mark_done(p: Plan) -> None:
    """Mark render jobs whose row and image verify against the current references.

    For a reference that must be (re)built the final answer comes when it is ready
    (:func:`execute_plan` checks again); until then a row counts as done if it
    verifies against the reference it was measured with (the dry-run estimate).
    """
    for j in p.renders:
        rp = p.refs[j["ref"]]
        if rp.meta:
            j["done"] = job_done(j, rp.meta["mean_sha256"])
        else:
            row = store.read_json(j["row_out"]) or {}
            j["done"] = job_done(j, row.get("reference_sha256"))


# =========================================================================== references
def combine_reference(rp: RefPlan, cache_dir: Path) -> dict:
    """Mean and variance-of-the-mean of the batch images -> cache entry; returns its meta."""
    from harness.images import read_exr, write_exr
    from harness.metrics import Reference

    imgs, nan = [], 0
    meta0 = {}
    for j in rp.jobs:
        side = store.verify(j["out"])
        if side is None:
            raise RuntimeError(f"reference batch {j['out']} does not verify")
        px, meta0 = read_exr(j["out"])
        imgs.append(px)
        nan += int(side.get("nan_count", 0))
    # batch-means estimator of Var[mean]: sample variance of the B batch means / B
    ref = Reference.from_batches(imgs, spp=rp.spp // rp.batches)
    mean, var = ref.mean, ref.var_of_mean
    paths = store.cache_reference_paths(cache_dir, rp.key)
    md = {k: meta0.get(k) for k in ("scene", "scene_hash", "renderer", "renderer_version", "max_depth",
                                     "rr_depth", "width", "height")}
    md.update(spp=rp.spp, batches=rp.batches, kind="reference")
    write_exr(paths["mean"], mean, {**md, "image": "mean"})
    write_exr(paths["var"], var, {**md, "image": "var_of_mean"})
    meta = {"key": rp.key, "spp": rp.spp, "batches": rp.batches, "nan_count": nan,
            "mean_sha256": store.sha256_file(paths["mean"]), "var_sha256": store.sha256_file(paths["var"]),
            "batch_seeds": [j["seed"] for j in rp.jobs], "sampler": rp.jobs[0]["sampler"]["name"], **md}
    store.write_json_atomic(paths["meta"], meta)
    return meta


def reference_agreement(a, b, scene: str, ra: str, rb: str, alpha: float = 0.01) -> dict:
    """Compare two independent converged references of one scene (one CSV row).

    Per pixel and channel, ``t = (a - b) / sqrt(var_a + var_b)`` with the batch-means
    variances of the two means.  The variances are estimated from few batches, so
    ``t`` follows Student's t with the Welch–Satterthwaite degrees of freedom [2]_
    rather than a normal law (with 4 batches a normal Z-test would reject about four
    times too often).  Reported: the per-channel ratio of image means, the fraction of
    pixel-channels with a two-sided p-value below ``alpha`` (expected: ``alpha`` when
    both renderers compute the same image), the mean ``|t|`` and the Šidák-corrected
    global p-value over all pixel-channels, as in Mitsuba 3's statistical image
    regression tests [1]_.

    References
    ----------
    .. [1] Mitsuba 3, ``src/python/python/testing.py`` (Z-test with Šidák correction);
       Z. Šidák, "Rectangular confidence regions for the means of multivariate normal
       distributions", JASA 62(318), 1967.
    .. [2] B. L. Welch, "The generalization of 'Student's' problem when several
       different population variances are involved", Biometrika 34, 1947.
    """
    import numpy as np
    from scipy.special import stdtr  # Student's t CDF (scipy.stats imports much more)

    ma, va = np.asarray(a.mean, np.float64), np.asarray(a.var_of_mean, np.float64)
    mb, vb = np.asarray(b.mean, np.float64), np.asarray(b.var_of_mean, np.float64)
    v = va + vb
    ok = v > 0
    t = np.zeros_like(ma)
    t[ok] = (ma[ok] - mb[ok]) / np.sqrt(v[ok])
    dfa, dfb = max(a.batches - 1, 1), max(b.batches - 1, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        df = np.where(ok, v ** 2 / (va ** 2 / dfa + vb ** 2 / dfb), 1.0)
    p = 2.0 * stdtr(np.maximum(df, 1.0), -np.abs(t))
    # zero variance on both sides: equal values agree, different ones cannot
    p[~ok] = np.where(ma[~ok] == mb[~ok], 1.0, 0.0)
    pmin = float(p.min()) if p.size else 1.0
    n = p.size
    global_p = float(-np.expm1(n * np.log1p(-pmin))) if pmin < 1 else 1.0
    row = {"version": store.VERSION, "scene": scene, "renderer_a": ra, "renderer_b": rb,
           "reference_spp_a": a.spp * a.batches, "reference_spp_b": b.spp * b.batches,
           "batches_a": a.batches, "batches_b": b.batches}
    for c, name in enumerate("rgb"):
        sa, sb = float(ma[..., c].mean()), float(mb[..., c].mean())
        row[f"mean_ratio_{name}"] = sa / sb if sb != 0 else float("nan")
    row["test"] = "welch-t"
    row["alpha"] = alpha
    row["reject_fraction"] = float((p < alpha).mean())
    row["t_abs_mean"] = float(np.abs(t).mean())
    row["sidak_global_p"] = global_p
    diff = ma - mb
    row["rel_rmse"] = float(np.sqrt((diff ** 2).mean()) / max(np.abs(mb).mean(), 1e-12))
    return row


# =========================================================================== executors
def warm_imports(modules) -> None:
    """Import ``modules`` (a worker's call before the fits and figures that need them)."""
    import importlib

    for m in modules:
        importlib.import_module(m)


#: What the work after the jobs imports in a worker: pandas (fits), and for a report
#: matplotlib (figures) and scipy.stats (the sampler view's discrepancies).
FIT_IMPORTS = ("pandas", "harness.convergence")
REPORT_IMPORTS = ("matplotlib.figure", "harness.report.builder", "scipy.stats")


def _future_outcome(fut):
    """(result, None) or (None, exception) of a finished concurrent.futures.Future."""
    exc = fut.exception()
    return (None, exc) if exc else (fut.result(), None)


class InlineExecutor:
    """Runs jobs one at a time in this process (``workers: 1``): no worker start-up cost."""

    def __init__(self, threads: int):
        self.threads = threads
        self._queue: list = []

    def submit(self, job):
        from concurrent.futures import Future

        fut = Future()
        self._queue.append((fut, job))
        return fut

    def wait_any(self, futures):
        wanted = set(futures)
        for i, (fut, job) in enumerate(self._queue):
            if fut in wanted:
                del self._queue[i]
                try:
                    fut.set_result(execute(job))
                except Exception as exc:  # noqa: BLE001 - reported per job like the pools do
                    fut.set_exception(exc)
                return {fut}
        return set()

    outcome = staticmethod(_future_outcome)

    def dispatch(self) -> None:
        """Nothing to start early: jobs run inside ``wait_any``."""

    def close(self, kill: bool = False):
        self._queue.clear()


class LocalExecutor:
    """Worker processes (``spawn``: no forked Dr.Jit/Embree thread state), one job each.

    Each worker is a one-process pool and this class decides which job goes where.
    Jobs of the renderers in ``exclusive`` (Mitsuba, Dr.Jit's LLVM backend) never run
    two at a time: two Dr.Jit processes rendering at once on the 2-core sandbox gave
    1.1x throughput.  ``policy``:

    ``"lane"`` (default)
        exclusive renders run back-to-back on worker 0, whose process keeps Dr.Jit's
        compiled kernels warm (a warm 32x32 Mitsuba render is ~10-60 ms, the first
        one ~0.4 s of compilation); all other jobs fill the free workers, worker 0
        included when no exclusive job is queued.  A Dr.Jit process with one thread
        uses one core (measured: CPU time == wall time), so embree jobs beside it
        only share the machine the usual way;
    ``"alone"``
        an exclusive job starts only when every worker is idle and nothing else
        starts while it runs (the earlier policy; ``SAMPLERBENCH_DISPATCH=alone``).

    With more than one worker an exclusive render job is split: its render phase
    runs under the policy above, its metrics (~20 ms of numpy/FLIP per 32x32 row,
    as long as the warm render itself) are queued first as an ordinary job, and its
    future resolves after both.  With "alone" the metrics of every Mitsuba row used
    to hold all other workers idle, which is why 2 workers gained little.
    """

    POLICIES = ("lane", "alone")

    def __init__(self, workers: int, threads: int, exclusive=("mitsuba",), policy: str = "lane"):
        if policy not in self.POLICIES:
            raise ValueError(f"unknown dispatch policy {policy!r}; allowed: {', '.join(self.POLICIES)}")
        self.workers, self.threads, self.policy = workers, threads, policy
        self.exclusive = set(exclusive)
        self._pools: list = [None] * workers
        self._busy: list = [None] * workers     # (real future, proxy future, exclusive?) per worker
        self._queue: list = []                  # (proxy future, job), in submission order
        self._split: dict = {}                  # proxy -> job whose render phase runs now
        self._render_wall: dict = {}            # proxy -> seconds of its render phase
        self._calls_lock = threading.Lock()     # submit_call's queue, fed from result callbacks
        self._calls: list = []                  # (proxy, fn, args) waiting
        self._calls_busy = [False] * workers

    def _pool(self, i):
        if self._pools[i] is None:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            self._pools[i] = ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"),
                                                 initializer=worker_init, initargs=(self.threads,))
        return self._pools[i]

    def _is_exclusive(self, job) -> bool:
        # the metrics phase of a split render reads the EXR only: no Dr.Jit
        return job["renderer"]["name"] in self.exclusive and job.get("phase") != "metrics"

    def _start(self, i, proxy, job, exclusive):
        if exclusive and job.get("kind") == "render" and self.workers > 1:
            # render on the Dr.Jit worker, then queue its metrics as an ordinary job:
            # metrics are ~25 ms of a ~30 ms warm Mitsuba job at 32x32
            self._split[proxy] = job
            job = dict(job, phase="render")
        self._busy[i] = (self._pool(i).submit(execute, job), proxy, exclusive)

    def _dispatch(self):
        if self.policy == "alone":
            if any(b is not None and b[2] for b in self._busy):
                return  # an exclusive job runs alone
            for i in range(self.workers):
                if self._busy[i] is not None:
                    continue
                pick = next((k for k, (_, j) in enumerate(self._queue) if not self._is_exclusive(j)), None)
                if pick is None:
                    break
                proxy, job = self._queue.pop(pick)
                self._start(i, proxy, job, False)
            if all(b is None for b in self._busy) and self._queue:
                proxy, job = self._queue.pop(0)  # only exclusive jobs are left queued
                self._start(0, proxy, job, True)
            return
        # "lane": exclusive jobs one at a time, always on worker 0, whose process keeps
        # Dr.Jit's compiled kernels warm; every other job runs on any free worker
        for i in range(self.workers):
            if self._busy[i] is not None:
                continue
            pick = None
            if i == 0:
                pick = next((k for k, (_, j) in enumerate(self._queue) if self._is_exclusive(j)), None)
            if pick is None:
                pick = next((k for k, (_, j) in enumerate(self._queue) if not self._is_exclusive(j)), None)
            if pick is None:
                continue
            proxy, job = self._queue.pop(pick)
            self._start(i, proxy, job, self._is_exclusive(job))

    def submit(self, job):
        from concurrent.futures import Future

        proxy = Future()
        # queued only: wait_any dispatches, so it chooses among all jobs submitted so far
        self._queue.append((proxy, job))
        return proxy

    def dispatch(self) -> None:
        """Start queued jobs on idle workers now (wait_any also does)."""
        self._dispatch()

    def started(self) -> bool:
        """Whether any worker process was started (jobs ran)."""
        return any(p is not None for p in self._pools)

    def wait_any(self, futures):
        from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, wait

        self._dispatch()
        real = [b[0] for b in self._busy if b is not None]
        if not real:
            return set()
        done, _ = wait(real, timeout=0.5, return_when=FIRST_COMPLETED)
        out = set()
        for i, b in enumerate(self._busy):
            if b is None or b[0] not in done:
                continue
            fut, proxy, _ = b
            self._busy[i] = None
            exc = fut.exception()
            if exc is not None:
                proxy.set_exception(exc)
                if isinstance(exc, BrokenExecutor):  # the worker died: a fresh one next time
                    self._pools[i].shutdown(wait=False, cancel_futures=True)
                    self._pools[i] = None
            elif proxy in self._split:
                # first phase of a split render done: its metrics go first in the queue
                job = self._split.pop(proxy)
                res = fut.result()
                self._render_wall[proxy] = res["seconds"]
                self._queue.insert(0, (proxy, dict(job, phase="metrics", rendered_before=res["rendered"])))
                continue
            else:
                res = fut.result()
                if self._render_wall.get(proxy):
                    res = dict(res, seconds=res["seconds"] + self._render_wall.pop(proxy))
                proxy.set_result(res)
            out.add(proxy)
        self._dispatch()
        return out

    outcome = staticmethod(_future_outcome)

    def submit_call(self, fn, *args):
        """``fn(*args)`` on the next idle worker; returns a Future.

        For the work after the jobs (convergence fits, report figures): the job queue
        must be empty, the worker processes are warm and otherwise idle.  Calls wait in
        one queue and each worker takes the next when it finishes one, so calls of
        uneven length keep every worker busy to the end.
        """
        from concurrent.futures import Future

        if self._queue or any(b is not None for b in self._busy):
            raise RuntimeError("submit_call while jobs are running")
        proxy = Future()
        with self._calls_lock:
            self._calls.append((proxy, fn, args))
        self._next_call()
        return proxy

    def _next_call(self, worker: int | None = None) -> None:
        # called by submit_call and by each call's done-callback (a pool thread)
        with self._calls_lock:
            if worker is not None:
                self._calls_busy[worker] = False
            idle = [i for i in range(self.workers) if not self._calls_busy[i]]
            starts = []
            while idle and self._calls:
                i = idle.pop(0)
                self._calls_busy[i] = True
                starts.append((i, self._calls.pop(0)))
        for i, (proxy, fn, args) in starts:
            try:
                fut = self._pool(i).submit(fn, *args)
            except Exception as exc:  # noqa: BLE001 - a broken or shut-down pool
                proxy.set_exception(exc)
                self._next_call(i)
                continue
            fut.add_done_callback(lambda f, i=i, proxy=proxy: self._call_done(f, i, proxy))

    def _call_done(self, fut, worker: int, proxy) -> None:
        exc = fut.exception() if not fut.cancelled() else RuntimeError("cancelled")
        if exc is not None:
            proxy.set_exception(exc)
        else:
            proxy.set_result(fut.result())
        self._next_call(worker)

    def close(self, kill: bool = False):
        self._queue.clear()
        self._split.clear()
        with self._calls_lock:
            waiting, self._calls[:] = list(self._calls), []
        for proxy, _, _ in waiting:
            proxy.cancel()
        self._render_wall.clear()
        idle = not any(b is not None for b in self._busy) and not any(self._calls_busy)
        for i, pool in enumerate(self._pools):
            if pool is None:
                continue
            if kill or idle:
                # idle workers hold no half-written file (every write is atomic and their
                # futures are done): ending them skips an interpreter teardown with
                # Dr.Jit, numba and matplotlib loaded, ~0.5-1 s each at the end of a run
                for proc in list(getattr(pool, "_processes", {}).values()):
                    try:
                        proc.terminate()
                    except Exception:  # noqa: BLE001 - already gone
                        pass
                pool.shutdown(wait=True, cancel_futures=True)
            else:
                pool.shutdown(wait=True)
            self._pools[i] = None
        self._busy = [None] * self.workers


class DaskExecutor:
    """Jobs as Dask ``distributed`` tasks (workers must see the same file system)."""

    def __init__(self, address: str, threads: int | None):
        self.address, self.threads = address, threads
        self._client = None
        self._futures: set = set()

    def connect(self, timeout: float = 10.0):
        from distributed import Client

        try:
            # the default client: distributed.wait() finds it (closed again in close())
            self._client = Client(self.address, timeout=timeout, set_as_default=True)
        except (OSError, TimeoutError) as exc:
            raise UserError(f"cannot reach the Dask scheduler {self.address} ({type(exc).__name__})",
                            key="executor.scheduler") from None
        return self

    def submit(self, job):
        if self._client is None:
            self.connect()
        job = dict(job, threads=job.get("threads") or self.threads or 1)
        fut = self._client.submit(execute, job, pure=False, key=f"{job['id']}-{uuid.uuid4().hex[:8]}")
        self._futures.add(fut)
        return fut

    def wait_any(self, futures):
        from distributed import TimeoutError as DaskTimeout
        from distributed import wait

        try:
            done, _ = wait(list(futures), timeout=0.5, return_when="FIRST_COMPLETED")
        except (TimeoutError, DaskTimeout):
            return set()
        return done

    @staticmethod
    def outcome(fut):
        if fut.status == "error":
            return None, fut.exception()
        if fut.status == "cancelled":
            return None, RuntimeError("cancelled")
        return fut.result(), None

    def dispatch(self) -> None:
        """Nothing to start early: the scheduler starts tasks as they are submitted."""

    def close(self, kill: bool = False):
        if self._client is not None:
            if kill:
                # queued tasks never start; running ones finish their atomic writes
                self._client.cancel([f for f in self._futures if not f.done()])
            self._client.close()
            self._client = None
        self._futures.clear()


def check_scheduler(address: str, timeout: float = 3.0, file: str | None = None,
                    key: str = "executor.scheduler") -> None:
    """Fail fast (UserError) if nothing listens at a tcp:// scheduler address."""
    import socket

    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    if not host:
        host, port = hostport, "8786"
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as exc:
        raise UserError(f"cannot reach the Dask scheduler {address}: {exc.strerror or exc}",
                        file=file, key=key, allowed="a running `dask scheduler` address") from None


# =========================================================================== driver
@dataclass
class Stats:
    rendered: int = 0
    cached: int = 0
    failed: list = field(default_factory=list)
    render_seconds: float = 0.0
    metrics_seconds: float = 0.0
    job_seconds: float = 0.0
    phase_seconds: dict = field(default_factory=dict)
    ref_rendered: int = 0
    ref_cached: int = 0


def _bar(total, desc):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="job", file=sys.stderr, disable=None, dynamic_ncols=True,
                leave=True)


def execute_plan(p: Plan, executor, progress: bool = True) -> Stats:
    """Run the plan: reference batches, then renders as their references become ready.

    Raises KeyboardInterrupt after stopping the executor and deleting temp files.
    """
    st = Stats()
    mark_done(p)
    todo_refs = {k: rp for k, rp in p.refs.items() if not rp.cached}
    st.ref_cached = len(p.refs) - len(todo_refs)
    pending_renders: dict = {}
    for j in p.renders:
        if j.get("done") and p.refs[j["ref"]].cached:
            st.cached += 1
        else:
            pending_renders.setdefault(j["ref"], []).append(j)

    n_batches = sum(len(rp.todo) for rp in todo_refs.values())
    n_render = sum(len(v) for v in pending_renders.values())
    bar_ref = _bar(n_batches, "references") if progress and n_batches else None
    bar_rend = _bar(n_render, "renders") if progress and n_render else None
    futures = {}

    def submit_renders(ref_key):
        rp = p.refs[ref_key]
        run_paths = store.run_reference_paths(p.run_dir, *ref_key)
        ref_info = {"mean": str(run_paths["mean"]), "var": str(run_paths["var"]),
                    "spp": rp.spp // rp.batches, "batches": rp.batches,
                    "mean_sha256": rp.meta["mean_sha256"]}
        for j in sorted(pending_renders.pop(ref_key, []), key=lambda j: -j["cost"]):
            if job_done(j, rp.meta["mean_sha256"]):  # a rebuilt reference came out identical
                j["done"] = True
                st.cached += 1
                if bar_rend:
                    bar_rend.update(1)
                continue
            job = dict(j, reference=ref_info, threads=p.threads)
            futures[executor.submit(job)] = job

    def ref_ready(ref_key):
        rp = p.refs[ref_key]
        store.install_reference(p.run_dir, rp.scene, rp.renderer, p.cache_dir, rp.key)
        submit_renders(ref_key)
        # start them now: combining the next finished reference takes ~0.1 s in this
        # process, during which idle workers would otherwise wait for wait_any
        executor.dispatch()

    try:
        # cached references: install now and start their renders first
        for k, rp in p.refs.items():
            if rp.cached:
                ref_ready(k)
        remaining = {}
        batch_jobs = []
        for k, rp in todo_refs.items():
            remaining[k] = len(rp.todo)
            batch_jobs.extend(rp.todo)
        for job in sorted(batch_jobs, key=lambda j: -j["cost"]):
            futures[executor.submit(dict(job, threads=p.threads))] = job
        for k, n in remaining.items():
            if n == 0:  # all batches verified from an interrupted earlier run
                p.refs[k].meta = combine_reference(p.refs[k], p.cache_dir)
                st.ref_rendered += 1
                ref_ready(k)
        while futures:
            done = executor.wait_any(list(futures))
            for fut in done:
                job = futures.pop(fut)
                res, exc = executor.outcome(fut)
                if exc is not None:
                    if isinstance(exc, UserError):
                        raise exc  # e.g. RendererError: the same for every job, stop now
                    st.failed.append((job["id"], f"{type(exc).__name__}: {exc}"))
                    bar = bar_ref if job["kind"] == "ref_batch" else bar_rend
                    if bar:
                        bar.update(1)
                    if job["kind"] == "ref_batch" and job["ref"] in remaining:
                        # the renders of this reference cannot be measured
                        remaining.pop(job["ref"])
                        for j in pending_renders.pop(job["ref"], []):
                            st.failed.append((j["id"], "its reference failed"))
                    continue
                st.render_seconds += res.get("render_seconds", 0.0)
                st.metrics_seconds += res.get("metrics_seconds", 0.0)
                st.job_seconds += res.get("seconds", 0.0)
                if job["kind"] == "ref_batch":
                    if bar_ref:
                        bar_ref.update(1)
                    k = job["ref"]
                    if k in remaining:
                        remaining[k] -= 1
                        if remaining[k] == 0:
                            p.refs[k].meta = combine_reference(p.refs[k], p.cache_dir)
                            st.ref_rendered += 1
                            ref_ready(k)
                else:
                    if bar_rend:
                        bar_rend.update(1)
                    st.rendered += 1
    except BaseException:
        executor.close(kill=True)
        store.remove_tmp_files(p.run_dir)
        cleanup_cache_tmp(p)
        store.remove_unverified(p.run_dir / "renders")
        raise
    finally:
        for b in (bar_ref, bar_rend):
            if b:
                b.close()
    return st


def cleanup_cache_tmp(p: Plan) -> int:
    """Remove temp files of this plan's references from the (possibly shared) cache.

    Only this plan's reference keys are touched: another run sharing the cache would
    have to be building the very same reference at the same moment to own one.
    """
    n = 0
    base = p.cache_dir / "references"
    for rp in p.refs.values():
        n += store.remove_tmp_files(base / rp.key)
        if base.is_dir():
            for f in base.glob(f".{rp.key}.*{store.TMP_SUFFIX}"):
                f.unlink(missing_ok=True)
                n += 1
    return n


def write_agreement(p: Plan) -> Path | None:
    """``reference_agreement.csv``: every pair of renderer references of each scene."""
    rows = []
    by_scene: dict = {}
    for (sk, rk), rp in p.refs.items():
        if rp.meta:
            by_scene.setdefault(sk, []).append(rp)
    # unchanged references (a cached rerun): the table is already there
    inputs = sorted([sk, rp.renderer, rp.meta["mean_sha256"], rp.meta["var_sha256"]]
                    for sk, rps in by_scene.items() for rp in rps)
    out = p.run_dir / "reference_agreement.csv"
    stamp = store.read_json(p.run_dir / ".agreement.json")
    if stamp and stamp.get("inputs") == inputs and stamp.get("sha256") == store.sha256_file(out):
        return out
    import pandas as pd

    from harness.images import read_exr
    from harness.metrics import Reference
    for sk, rps in sorted(by_scene.items()):
        rps = sorted(rps, key=lambda r: r.renderer)
        for i in range(len(rps)):
            for k in range(i + 1, len(rps)):
                a, b = rps[i], rps[k]
                refs = []
                for rp in (a, b):
                    pth = store.cache_reference_paths(p.cache_dir, rp.key)
                    refs.append(Reference(mean=read_exr(pth["mean"])[0], var_of_mean=read_exr(pth["var"])[0],
                                          spp=rp.spp // rp.batches, batches=rp.batches))
                rows.append(reference_agreement(refs[0], refs[1], sk, a.renderer, b.renderer))
    if not rows:
        return None
    store.write_csv_atomic(out, pd.DataFrame(rows))
    store.write_json_atomic(p.run_dir / ".agreement.json", {"inputs": inputs, "sha256": store.sha256_file(out)})
    return out


def update_timings(p: Plan) -> None:
    """Record measured seconds per path sample per (renderer, scene) for --dry-run estimates."""
    path = p.cache_dir / "timings.json"
    t = store.read_json(path) or {}
    t.setdefault("version", store.VERSION)
    acc: dict = {}
    for j in p.renders:
        side = store.read_json(store.sidecar_path(j["out"]))
        if side and "render_seconds" in side:
            k = f"{j['renderer']['name']}/{p.scene_hash[j['scene']['key']]}"
            a = acc.setdefault(k, [0.0, 0])
            a[0] += side["render_seconds"]
            a[1] += j["cost"]
    for k, (sec, samples) in acc.items():
        if samples:
            t[k] = {"seconds_per_sample": sec / samples, "samples": samples}
    p.cache_dir.mkdir(parents=True, exist_ok=True)
    store.write_json_atomic(path, t)


def estimate_seconds(p: Plan) -> float | None:
    """Estimated render seconds of the remaining jobs from past measured rates, if any."""
    t = store.read_json(p.cache_dir / "timings.json") or {}
    total, known = 0.0, False
    jobs = [j for rp in p.refs.values() for j in rp.todo] + p.render_todo()
    def entry(v):
        return (v["seconds_per_sample"], v["samples"]) if isinstance(v, dict) else None

    for j in jobs:
        name = j["renderer"]["name"]
        e = entry(t.get(f"{name}/{p.scene_hash[j['scene']['key']]}"))
        if e is None:
            # another scene or resolution: the sample-weighted rate of this renderer, in which
            # big jobs (little per-call overhead) dominate
            es = [entry(v) for k, v in t.items() if k.startswith(name + "/") and entry(v)]
            n = sum(x[1] for x in es)
            e = (sum(x[0] * x[1] for x in es) / n, n) if n else None
        if e is not None:
            total += e[0] * j["cost"]
            known = True
    return total if known else None


def machine_info() -> dict:
    """Versions, CPU and git commit for ``machine.json``."""
    import platform
    import subprocess
    from importlib import metadata

    versions = {"python": platform.python_version()}
    for pkg in ("samplerbench", "numpy", "scipy", "embreex", "mitsuba", "drjit", "pandas", "pydantic",
                "OpenEXR", "scikit-image", "flip-evaluator", "dask", "distributed"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    repo = Path(__file__).resolve().parent.parent
    git = {"commit": None, "dirty": None}
    try:
        git["commit"] = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True,
                                       timeout=5).stdout.strip() or None
        st = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=repo,
                            capture_output=True, text=True, timeout=5).stdout
        git["dirty"] = bool(st.strip())
    except (OSError, subprocess.SubprocessError):
        pass
    return {"version": store.VERSION, "versions": versions, "cpu": cpu, "cores": os.cpu_count(),
            "platform": platform.platform(), "git": git}
