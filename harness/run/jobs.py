"""The two kinds of job an experiment runs, and the worker function that runs them.

A job is a frozen, picklable dataclass built by :func:`harness.run.plan.plan`: it names
everything its outputs depend on, so :func:`execute` writes the same files whichever
process or machine runs it (a local worker, this process, a Dask worker).

* :class:`ReferenceBatchJob` -- one batch of a converged reference: the renderer's
  independent sampler at ``reference.spp / batches`` spp with its own seed, written to
  the reference cache (EXR + sha256 sidecar);
* :class:`RenderJob` -- one (scene, renderer, sampler, spp, seed) render: the EXR
  (+ sidecar) in the run folder, then its metrics row ``rows/<job-id>.json`` against
  the reference, both atomic.

Names used throughout :mod:`harness.run`:

``label``
    a config entry's name in the run folder (``scene``, ``renderer``, ``sampler``
    columns; the config's ``.key`` property);
``reference_id``
    ``(scene label, renderer label)`` of a reference in this run;
``cache_hash``
    a reference's content hash, its name in ``<cache>/references/``;
``job_hash``
    the content hash of a render job's inputs, recorded in its sidecar and row
    (the ``job_key`` field on disk) so that a changed job is redone.
"""

from __future__ import annotations

import json
import os
import signal
import time
import uuid
from dataclasses import dataclass, replace
from typing import ClassVar

from harness import store

THREAD_ENV = (
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "NUMEXPR_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
)


@dataclass(frozen=True)
class SceneSpec:
    """What a worker needs to load a scene (:func:`harness.scenes.load_scene`)."""

    path: str
    resolution: tuple[int, int]
    max_depth: int | None
    rr_depth: int | None
    label: str
    #: analytic renderer: JSON of the integrand to resolve (harness.renderers.analytic.job_integrand)
    integrand: str | None = None


@dataclass(frozen=True)
class RendererSpec:
    """A renderer by registry ``name`` with its constructor ``options``."""

    name: str
    options: dict
    label: str


@dataclass(frozen=True)
class SamplerSpec:
    """A sampler by registry ``name`` with its parameters."""

    name: str
    params: dict
    label: str


@dataclass(frozen=True)
class ReferenceFiles:
    """The run folder's installed reference a render job is measured against."""

    mean: str
    var: str
    spp: int  # spp of one batch
    batches: int
    mean_sha256: str
    half: str | None = None  # mean of the odd batches (None: entry written without it)
    half_batches: int = 0


@dataclass(frozen=True)
class ReferenceBatchJob:
    """One batch image of a reference, written into the reference cache."""

    kind: ClassVar[str] = "ref_batch"
    phase: ClassVar[str | None] = None  # never split in phases (see RenderJob)
    id: str
    scene: SceneSpec
    renderer: RendererSpec
    sampler: SamplerSpec
    spp: int
    seed: int
    out: str  # the batch EXR in the cache
    cost: int  # path samples (pixels x spp): LPT order and estimates
    reference_id: tuple[str, str]
    threads: int | None = None  # renderer threads (None: the worker's default)


@dataclass(frozen=True)
class RenderJob:
    """One render and its metrics row.

    ``phase`` splits a job in two for the local executor (a Mitsuba render on the
    Dr.Jit worker, its metrics beside other jobs): ``"render"`` renders only,
    ``"metrics"`` measures the image the render phase wrote (``rendered_before``
    says whether that phase rendered); ``None`` does both.
    """

    kind: ClassVar[str] = "render"
    id: str
    job_hash: str
    scene: SceneSpec
    renderer: RendererSpec
    sampler: SamplerSpec
    spp: int
    seed: int
    out: str  # the EXR in the run folder
    row_out: str  # rows/<job-id>.json
    reference_id: tuple[str, str]
    cost: int
    row: dict  # the row's columns known before rendering (not changed)
    reference: ReferenceFiles | None = None
    threads: int | None = None
    phase: str | None = None
    rendered_before: bool = False
    metrics_code: str = ""  # plan.metrics_fingerprint() + the optional metrics: recorded in the row file
    #: the optional row metrics (harness.metrics.error.OPTIONAL_METRICS) this level computes
    #: (the config's ``metrics:`` levels); None: all of them
    compute: tuple | None = None
    #: Gaussian sigma (pixels) of the blurred-error columns (config ``metrics.blur_sigma``)
    blur_sigma: float | None = None


@dataclass(frozen=True)
class NestedRenderJob:
    """Every spp level of one (scene, renderer, sampler, seed) of a nested sampler.

    The renderer renders the top level once and returns each level's image from the
    running sums (``Renderer.render_levels``); each level is then stored and measured
    exactly as its own :class:`RenderJob` would be (same EXR, sidecar and row files).
    It runs as a whole: a rerun after an interruption renders every level again.
    """

    kind: ClassVar[str] = "nested"
    phase: ClassVar[str | None] = None  # never split (see RenderJob)
    id: str
    levels: tuple  # RenderJob per level, ascending spp
    cost: int  # path samples of the top level
    threads: int | None = None

    @property
    def scene(self) -> SceneSpec:
        return self.levels[0].scene

    @property
    def renderer(self) -> RendererSpec:
        return self.levels[0].renderer

    @property
    def sampler(self) -> SamplerSpec:
        return self.levels[0].sampler

    @property
    def seed(self) -> int:
        return self.levels[0].seed

    @property
    def reference_id(self) -> tuple[str, str]:
        return self.levels[0].reference_id


Job = RenderJob | ReferenceBatchJob | NestedRenderJob


def with_threads(job: Job, threads: int | None) -> Job:
    """``job`` with its renderer thread count set (unless it has one)."""
    return job if job.threads or not threads else replace(job, threads=threads)


# =========================================================================== worker side
# Per-process caches: a worker renders many jobs of the same scene and renderer.
_SCENES: dict = {}
_RENDERERS: dict = {}
_REFS: dict = {}


def limit_threads(threads: int) -> None:
    """Bound the BLAS/OpenMP thread pools of this process (and of its children)."""
    for k in THREAD_ENV:
        os.environ[k] = str(threads)


def worker_init(threads: int) -> None:
    """Process-pool initializer: bounded BLAS threads, Ctrl-C handled by the parent only."""
    limit_threads(1)
    os.environ["SAMPLERBENCH_THREADS"] = str(threads)
    # The terminal sends SIGINT to the whole process group; the parent decides how to
    # stop (terminate workers, remove temp files), so workers must not die mid-write.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _scene(spec: SceneSpec):
    if spec not in _SCENES and spec.integrand is not None:
        from harness.renderers.analytic import load_scene_spec

        _SCENES[spec] = load_scene_spec(spec)
    if spec not in _SCENES:
        from harness.scenes import load_scene

        _SCENES[spec] = load_scene(
            spec.path, resolution=tuple(spec.resolution), max_depth=spec.max_depth, rr_depth=spec.rr_depth
        )
    return _SCENES[spec]


def _renderer(spec: RendererSpec, threads: int):
    cache_id = (spec.name, json.dumps(spec.options, sort_keys=True), threads)
    if cache_id not in _RENDERERS:
        from harness.renderers import get_renderer

        _RENDERERS[cache_id] = get_renderer(spec.name, threads=threads, **spec.options)
    return _RENDERERS[cache_id]


def _reference(ref: ReferenceFiles):
    cache_id = (ref.mean, ref.mean_sha256)
    if cache_id not in _REFS:
        from harness.images import read_exr
        from harness.metrics import Reference

        mean, _ = read_exr(ref.mean)
        var, _ = read_exr(ref.var)
        half = read_exr(ref.half)[0] if ref.half else None
        if len(_REFS) > 8:
            _REFS.clear()
        _REFS[cache_id] = Reference(
            mean=mean,
            var_of_mean=var,
            spp=ref.spp,
            batches=ref.batches,
            half_mean=half,
            half_batches=ref.half_batches if ref.half else 0,
        )
    return _REFS[cache_id]


def _render(job: Job):
    threads = job.threads or int(os.environ.get("SAMPLERBENCH_THREADS", "1"))
    renderer = _renderer(job.renderer, threads)
    return renderer.render(_scene(job.scene), job.sampler.name, dict(job.sampler.params), job.spp, job.seed)


def execute(job: Job) -> dict:
    """Run one job; returns a summary (``id``, ``render_seconds``, ``seconds``, ...).

    The function is pure with respect to its outputs: the files it writes depend only
    on ``job``, whichever process or machine runs it.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    if isinstance(job, ReferenceBatchJob):
        img = _render(job)
        store.write_exr_with_sidecar(
            job.out, img.pixels, dict(img.metadata), {"render_seconds": img.render_seconds, "nan_count": img.nan_count}
        )
        return {"id": job.id, "render_seconds": img.render_seconds, "seconds": time.perf_counter() - t0}
    if isinstance(job, NestedRenderJob):
        return _execute_nested(job, t0, c0)
    if not isinstance(job, RenderJob):
        raise TypeError(f"not a job: {type(job).__name__}")

    side = store.verify(job.out)
    # a split job (LocalExecutor: a Mitsuba render runs alone, its metrics beside other
    # jobs) reports the render it did in its first phase
    rendered = job.phase == "metrics" and job.rendered_before
    if side is None or side.get("job_key") != job.job_hash:
        img = _render(job)
        pixels, meta = img.pixels, dict(img.metadata)
        sha = store.write_exr_with_sidecar(
            job.out,
            pixels,
            meta,
            {"render_seconds": img.render_seconds, "nan_count": img.nan_count, "job_key": job.job_hash},
        )
        render_seconds, nan_count = img.render_seconds, img.nan_count
        rendered = True
        if job.phase == "render":
            return {
                "id": job.id,
                "render_seconds": float(render_seconds),
                "rendered": True,
                "seconds": time.perf_counter() - t0,
            }
    elif job.phase == "render":
        return {"id": job.id, "render_seconds": 0.0, "rendered": False, "seconds": time.perf_counter() - t0}
    else:
        # the image verified but its row is stale (e.g. a rebuilt reference): metrics only
        from harness.images import read_exr

        pixels, meta = read_exr(job.out)
        sha, render_seconds, nan_count = side["sha256"], side["render_seconds"], side["nan_count"]
    return _measure(job, pixels, meta, sha, render_seconds, nan_count, rendered, t0, c0)


def _execute_nested(job: NestedRenderJob, t0: float, c0: float) -> dict:
    """Render the levels of ``job`` at once (or measure them, if every image verifies)."""
    sides = [store.verify(lv.out) for lv in job.levels]
    if all(sd is not None and sd.get("job_key") == lv.job_hash for sd, lv in zip(sides, job.levels)):
        # every image verified, some rows are stale (e.g. a rebuilt reference): metrics only
        results = [execute(lv) for lv in job.levels]
    else:
        first = job.levels[0]
        threads = job.threads or int(os.environ.get("SAMPLERBENCH_THREADS", "1"))
        renderer = _renderer(first.renderer, threads)
        t_r = time.perf_counter()
        images = renderer.render_levels(
            _scene(first.scene),
            first.sampler.name,
            dict(first.sampler.params),
            [lv.spp for lv in job.levels],
            first.seed,
        )
        job_render = time.perf_counter() - t_r
        results = []
        for lv, img in zip(job.levels, images):
            # the first level's row carries the render's CPU time, each row its metrics'
            t_l, c_l = time.perf_counter(), (c0 if not results else time.process_time())
            sha = store.write_exr_with_sidecar(
                lv.out,
                img.pixels,
                dict(img.metadata),
                {"render_seconds": img.render_seconds, "nan_count": img.nan_count, "job_key": lv.job_hash},
            )
            results.append(
                _measure(lv, img.pixels, dict(img.metadata), sha, img.render_seconds, img.nan_count, True, t_l, c_l)
            )
        # each level's row carries what a render of its own would take (the renderer's
        # render_levels); the job's summary the one render's time (estimates, run summary)
        results[-1] = dict(results[-1], render_seconds=max(job_render, results[-1]["render_seconds"]))
    return {
        "id": job.id,
        "render_seconds": results[-1]["render_seconds"],
        "metrics_seconds": sum(r.get("metrics_seconds", 0.0) for r in results),
        "rendered": any(r.get("rendered") for r in results),
        "levels": len(job.levels),
        "seconds": time.perf_counter() - t0,
    }


def _measure(job: RenderJob, pixels, meta, sha, render_seconds, nan_count, rendered, t0, c0) -> dict:
    """Compute and write the metrics row of a stored image; the job's summary.

    The row's ``timing`` holds the render and metrics seconds, the job's wall seconds
    since ``t0`` and its process CPU seconds since ``c0`` (every thread of the worker:
    what the harness-overhead benchmark divides the run's wall time by).
    """
    from harness.images import Image
    from harness.metrics import compute_row

    reference = _reference(job.reference)
    image = Image(pixels=pixels, metadata=meta, nan_count=nan_count, render_seconds=render_seconds)
    t_m = time.perf_counter()
    kw = {} if job.compute is None else {"compute": job.compute}
    if getattr(job, "blur_sigma", None) is not None:
        kw["blur_sigma"] = job.blur_sigma
    metrics = compute_row(image, reference, seed=job.seed, **kw)
    metrics_seconds = time.perf_counter() - t_m
    row = {
        **job.row,
        "renderer_version": meta.get("renderer_version"),
        "width": int(pixels.shape[1]),
        "height": int(pixels.shape[0]),
        "render_seconds": float(render_seconds),
        "nan_count": int(nan_count),
        "exr_sha256": sha,
        **metrics,
    }
    store.write_json_atomic(
        job.row_out,
        {
            "job_id": job.id,
            "job_key": job.job_hash,
            "metrics_code": job.metrics_code,
            "exr": job.row["exr"],
            "exr_sha256": sha,
            "reference_sha256": job.reference.mean_sha256,
            "attempt": uuid.uuid4().hex,
            "row": row,
            "timing": {
                "render": float(render_seconds) if rendered else 0.0,
                "metrics": metrics_seconds,
                "cpu": time.process_time() - c0,
                "job": time.perf_counter() - t0,
            },
        },
        fsync=False,
    )  # verified on resume (plan.job_done)
    return {
        "id": job.id,
        "render_seconds": float(render_seconds) if rendered else 0.0,
        "metrics_seconds": metrics_seconds,
        "rendered": rendered,
        "seconds": time.perf_counter() - t0,
    }
