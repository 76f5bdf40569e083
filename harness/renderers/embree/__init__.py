"""The in-repo path tracer: wavefront shading in numba kernels over Embree (embreex) ray queries.

>>> from harness.renderers import get_renderer
>>> from harness.scenes import load_scene
>>> img = get_renderer("embree").render(load_scene("cornell-box", resolution=32),
...                                     "random", {}, spp=4, seed=0)

Samples are processed in chunks of at most ``chunk_size`` paths (memory stays
bounded for any resolution and spp), pixel by pixel and, within a pixel, in sample
order (a progressive job: level by level, each level's further samples of every
pixel); per-pixel sums are sequential float64 additions in sample order, so the image
is bit-identical for every chunk size and thread count.
"""

from __future__ import annotations

import functools
import numbers
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from harness import RendererError

from ..level_time import level_seconds
from . import layout
from .tracer import RayStats, scene_data, trace_chunk

__all__ = ["EmbreeRenderer", "layout"]

# bumped whenever images change bit-wise (reference caches key on it): 2 = fewer-op shading,
# 3 = numba kernels (hit distance from a float64 ray-triangle test, libm cos/sin),
# 4 = Embree's non-robust triangle test (tracer.EMBREE_ROBUST)
TRACER_VERSION = "4"


@functools.lru_cache(maxsize=1)
def _cached_versions() -> tuple:
    import importlib.metadata as md
    import platform

    import harness

    out = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "samplerbench": harness.__version__,
        "tracer": TRACER_VERSION,
    }
    try:
        out["embreex"] = md.version("embreex")
    except md.PackageNotFoundError:  # pragma: no cover - embreex is a dependency
        out["embreex"] = "unknown"
    return tuple(out.items())


def _versions() -> dict:
    """Versions that produced an image (looked up once per process: importlib.metadata is slow)."""
    return dict(_cached_versions())


class EmbreeRenderer:
    """Renderer protocol implementation for the in-repo tracer.

    Parameters
    ----------
    threads : int, optional
        Chunks traced concurrently (Embree and the numba kernels release the GIL).
        Default: the number of CPUs available to this process.
    chunk_size : int
        Paths per chunk; bounds memory (path state ~150 B per path, kept per thread,
        plus the sampler's temporaries).  2**15 measured fastest: smaller chunks pay
        per-call overheads, larger ones fall out of the per-core L2 cache.
    """

    name = "embree"
    reference_sampler = "random"  # see harness.run.plan.reference_sampler

    def __init__(self, threads: int | None = None, chunk_size: int = 1 << 15):
        if threads is not None and (
            isinstance(threads, bool) or not isinstance(threads, numbers.Integral) or threads < 1
        ):
            raise RendererError(f"threads must be a positive integer, got {threads!r}", key="threads")
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, numbers.Integral) or chunk_size < 1:
            raise RendererError(f"chunk_size must be a positive integer, got {chunk_size!r}", key="chunk_size")
        if threads is None:
            import os

            threads = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
        self.threads = int(threads)
        self.chunk_size = int(chunk_size)

    def version(self) -> str:
        v = _versions()
        return f"samplerbench-embree {v['samplerbench']}.{v['tracer']} (embreex {v['embreex']})"

    def supports_sampler(self, sampler_name: str) -> bool:
        import samplers

        return not sampler_name.startswith("mitsuba:") and samplers.is_known(sampler_name)

    def render(self, scene, sampler_name: str, sampler_params: dict | None, spp: int, seed: int, *, ray_stats=None):
        """Render ``scene``; returns a :class:`harness.images.Image`.

        NaN/Inf path samples are excluded from their pixel's mean (which averages the
        finite samples) and counted in ``Image.nan_count``.  ``ray_stats`` (a
        :class:`~harness.renderers.embree.tracer.RayStats`, optional) receives the
        render's Embree counters and, up to its ``record_budget``, copies of the rays
        traced (the benchmarks' replay); the image does not depend on it.
        """
        return self._render(scene, sampler_name, sampler_params, [spp], seed, ray_stats)[0]

    def render_levels(self, scene, sampler_name: str, sampler_params: dict | None, levels, seed: int):
        """Images at every spp in ``levels`` from one render at the largest (a nested sampler's).

        Level ``n``'s pixel sums are the running sums after each pixel's first ``n``
        samples: the same float64 additions in the same order as :meth:`render` at
        ``spp = n``, so for a sampler whose first ``n`` samples at spp ``N`` are its
        samples at spp ``n`` (``samplers.facts(name).nested``) each image is bit-identical
        to a separate render.  A level's ``render_seconds`` is what a render of its own
        would take, from the times of the render's level-major passes
        (:func:`harness.renderers.level_time.level_seconds`); ``metadata['progressive_spp']``
        is ``N``.
        """
        import samplers

        if not samplers.facts(sampler_name, sampler_params).nested:
            raise RendererError(f"sampler {sampler_name!r} is not nested: render each level", key="sampler")
        return self._render(scene, sampler_name, sampler_params, sorted(set(levels)), seed)

    def _render(self, scene, sampler_name, sampler_params, levels, seed, ray_stats=None):
        import samplers
        from harness.images import Image

        for spp in levels:
            if isinstance(spp, bool) or not isinstance(spp, numbers.Integral) or spp < 1:
                raise RendererError(f"spp must be a positive integer, got {spp!r}", key="spp")
        spp = int(levels[-1])
        if sampler_name.startswith("mitsuba:"):
            raise RendererError(f"sampler {sampler_name!r} is native to Mitsuba", allowed=", ".join(samplers.names()))
        params = dict(sampler_params or {})
        # samplers indexed by global pixel position (zsobol, ...) get the film size
        effective = samplers.with_image_size(sampler_name, params, scene.camera.width, scene.camera.height)
        try:
            sampler = samplers.create(sampler_name, seed=seed, spp=spp, **effective)
        except samplers.SamplerError:
            raise
        except ValueError as exc:
            raise samplers.SamplerError(str(exc)) from None
        t0 = time.perf_counter()
        scene_hash = scene.content_hash()
        sd = scene_data(scene, scene_hash)  # BVH and tables, cached per content hash
        stats = RayStats() if ray_stats is None else ray_stats
        rays_before = stats.ray_count  # a caller's RayStats may span several renders
        cam = scene.camera
        npix = cam.width * cam.height
        acc = np.zeros((npix, 3), np.float64)
        count = np.zeros(npix, np.int64)
        from .kernels import accumulate

        # Level-major passes: pass [a, b) traces samples a..b-1 of every pixel, and the
        # passes end at every level, so level n's image is the running sums after the
        # pass ending at n.  A pixel's samples are summed by sequential float64 additions
        # in sample order (kernels.accumulate; chunks and passes consumed in order): the
        # same sequence of additions as a render at spp = n, for every chunk size and
        # thread count, so each level's image is bit-identical to a render of its own.
        # Each pass is timed: a level is charged what a render of its own costs
        # (harness.renderers.level_time), not its share of the job.
        bounds = [0, *levels[:-1]]
        snapshots = []
        passes = []  # (samples per pixel, seconds) of each pass

        def run_pass(a, b, pool):
            m = b - a
            total = npix * m
            # chunks hold whole pixels' runs of samples when m <= chunk_size
            step = (self.chunk_size // m) * m if m <= self.chunk_size else self.chunk_size

            def work(start):
                k = np.arange(start, min(start + step, total), dtype=np.int64)
                pixel = (k // m).astype(np.uint32)
                index = (a + k % m).astype(np.uint32)
                return pixel, trace_chunk(sd, cam, scene.integrator, sampler, pixel, index, stats)

            starts = range(0, total, step)
            if pool is None:
                for s in starts:
                    pixel, rad = work(s)
                    accumulate(rad, pixel, acc, count)
                return
            # a window of `threads` chunks in flight keeps memory bounded
            pending = deque()
            for s in starts:
                pending.append(pool.submit(work, s))
                if len(pending) >= self.threads:
                    pixel, rad = pending.popleft().result()
                    accumulate(rad, pixel, acc, count)
            while pending:
                pixel, rad = pending.popleft().result()
                accumulate(rad, pixel, acc, count)

        pool = ThreadPoolExecutor(self.threads) if self.threads != 1 else None
        try:
            setup = time.perf_counter() - t0
            for a, b in zip(bounds, levels):
                t_pass = time.perf_counter()
                run_pass(a, int(b), pool)
                passes.append((int(b) - a, time.perf_counter() - t_pass))
                snapshots.append((int(b), acc.copy() if b != spp else acc, count.copy() if b != spp else count))
        finally:
            if pool is not None:
                pool.shutdown()
        seconds = time.perf_counter() - t0
        charged = [seconds] if len(levels) == 1 else level_seconds(passes, levels, spp, setup, seconds)
        images = []
        for (n, acc_n, count_n), secs in zip(snapshots, charged):
            nan_count = int(npix * n - count_n.sum())
            with np.errstate(invalid="ignore", divide="ignore"):
                mean = np.where(count_n[:, None] > 0, acc_n / np.maximum(count_n, 1)[:, None], 0.0)
            pixels = mean.reshape(cam.height, cam.width, 3).astype(np.float32)
            metadata = {
                "scene": scene.name,
                "scene_source": scene.source,
                "scene_hash": scene_hash,
                "renderer": self.name,
                "renderer_version": self.version(),
                "sampler": sampler_name,
                "sampler_params": params,
                "spp": int(n),
                "seed": int(seed),
                "max_depth": scene.integrator.max_depth,
                "rr_depth": scene.integrator.rr_depth,
                "width": cam.width,
                "height": cam.height,
                "versions": _versions(),
                "nan_count": nan_count,
                "rays": stats.ray_count - rays_before,
                **({"sampler_params_effective": effective} if effective != params else {}),
                **({"progressive_spp": int(spp)} if len(levels) > 1 else {}),
                "dimension_layout": {
                    "pixel": [layout.PIXEL_X, layout.PIXEL_Y],
                    **({"lens": [layout.LENS, layout.LENS + 1]} if cam.has_lens else {}),
                    "bounce_base": layout.bounce_base(cam.has_lens),
                    "bounce_stride": layout.BOUNCE_STRIDE,
                },
            }
            images.append(Image(pixels=pixels, metadata=metadata, nan_count=nan_count, render_seconds=secs))
        return images
