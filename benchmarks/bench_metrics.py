"""Cost of one results row's metrics against the render it measures.

For the Cornell box at each resolution (default 32, 128, 256): one 64-spp render
with the in-repo tracer (``random``, 1 thread) and the row's metrics
(:func:`harness.metrics.compute_row`: MSE family with tiles, SSIM, HDR-FLIP, the
artifact statistics with their resampled null), timed in thread CPU seconds of this
process (robust when other jobs share the machine) and broken down by part.  Target:
metrics <= 10 % of the render at 128^2 and above (issue 13); each figure is the
median of ``repeats`` timings.

Usage::

    samplerbench bench metrics [--param resolutions=32,128,256] [--param repeats=3] [--json FILE]
"""
from __future__ import annotations

import statistics
import time

from harness.bench import Param, Suite, Target

TARGET = 0.10


def _cpu(fn, repeats):
    out = []
    for _ in range(repeats):
        c0 = time.thread_time()
        fn()
        out.append(time.thread_time() - c0)
    return statistics.median(out)


def measure_one(res: int, spp: int, repeats: int) -> dict:
    import numpy as np

    from harness.metrics import Reference, compute_row
    from harness.metrics import artifacts
    from harness.metrics.error import _prepare, flip, ssim
    from harness.renderers import get_renderer
    from harness.scenes import load_scene

    sc = load_scene("cornell-box", resolution=res)
    r = get_renderer("embree", threads=1)
    r.render(sc, "random", {}, 1, 0)                         # kernels loaded, BVH built
    img = r.render(sc, "random", {}, spp, 1)
    render = _cpu(lambda: r.render(sc, "random", {}, spp, 2), repeats)
    ref_img = r.render(sc, "random", {}, 4 * spp, 3)
    ref = Reference(mean=ref_img.pixels, var_of_mean=np.full_like(ref_img.pixels, 1e-6), spp=4 * spp,
                    batches=4)
    compute_row(img, ref, seed=0)                            # imports, FLIP's first call
    px, rr, _, _ = _prepare(img, ref)
    err = artifacts.error_image(px, rr)
    parts = {
        "row": _cpu(lambda: compute_row(img, ref, seed=0), repeats),
        "ssim": _cpu(lambda: ssim(px, rr), repeats),
        "flip": _cpu(lambda: flip(px, rr), repeats),
        "artifacts": _cpu(lambda: artifacts.artifact_stats(err, seed=0, null=artifacts.DEFAULT_NULL,
                                                            keep_null=False), repeats),
    }
    return {"resolution": res, "spp": spp, "render_cpu_s": render, **{f"{k}_cpu_s": v for k, v in parts.items()},
            "share": parts["row"] / render}


def measure(args: dict, log) -> dict:
    """Per resolution: render and row-metric thread CPU seconds, their ratio, the parts."""
    out = {}
    for res in (int(x) for x in str(args["resolutions"]).split(",")):
        m = measure_one(res, args["spp"], args["repeats"])
        log(f"  {res:4d}^2: render {m['render_cpu_s'] * 1e3:8.1f} ms at {args['spp']} spp; row metrics "
            f"{m['row_cpu_s'] * 1e3:7.1f} ms = {100 * m['share']:5.1f} %  (ssim {m['ssim_cpu_s'] * 1e3:.1f}, "
            f"flip {m['flip_cpu_s'] * 1e3:.1f}, artifacts {m['artifacts_cpu_s'] * 1e3:.1f} ms)")
        for k, v in m.items():
            if k not in ("resolution", "spp"):
                out[f"{k}_{res}"] = v
    return out


SUITE = Suite(
    name="metrics",
    description="thread CPU of one row's metrics (MSE family, SSIM, HDR-FLIP, artifacts) vs a 64-spp render",
    run=measure,
    params={"resolutions": Param("32,128,256", "comma-separated image sizes"),
            "spp": Param(64, "render spp"), "repeats": Param(3, "timings per part (median)")},
    targets=(Target("share_128", "<=", TARGET, "row metrics / 64-spp render at 128^2"),
             Target("share_256", "<=", TARGET, "row metrics / 64-spp render at 256^2")),
)
