"""Cost of one results row's metrics against the render it measures.

For the Cornell box at each resolution (default 32, 128, 256): one 64-spp render
with the in-repo tracer (``random``, 1 thread) and the row's metrics
(:func:`harness.metrics.compute_row`: MSE family with tiles, SSIM, HDR-FLIP, the
artifact statistics with their resampled null) against a reference of 4 independent
64-spp batches, timed in thread CPU seconds of this
process (robust when other jobs share the machine) and broken down by part.  Target:
metrics <= 10 % of the render at 128^2 and above with the default ``metrics:`` (FLIP at
each sampler's top spp level only), i.e. ``share_<res>``: a row at a level without FLIP;
``share_top_<res>`` is a top-level row (with FLIP), ``share_flagged_<res>`` a row without
FLIP whose field is flagged.  Each figure is the median of ``repeats`` timings.  ``artifacts_flagged`` is the statistics of a
``fixed``-sampler render's error: a flagged field draws all 999 resamples for the
statistics it is flagged by (the rows of fixed / halton_fixed pay it), where a clean
one usually stops after 64-128.  HDR-FLIP (flip-evaluator, one OpenMP thread) costs in
proportion to its exposure count, which its automatic range sets from the reference
(8 on the Cornell box).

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
    from harness.metrics import Reference, artifacts, compute_row
    from harness.metrics.error import _prepare, flip, independent_sigma, ssim
    from harness.renderers import get_renderer
    from harness.scenes import load_scene

    sc = load_scene("cornell-box", resolution=res)
    r = get_renderer("embree", threads=1)
    r.render(sc, "random", {}, 1, 0)  # kernels loaded, BVH built
    img = r.render(sc, "random", {}, spp, 1)
    render = _cpu(lambda: r.render(sc, "random", {}, spp, 2), repeats)
    # a reference as a run has it: independent batches, their mean and channel variances
    # (which studentize the artifact field; a constant variance would leave the
    # heteroscedastic error unstudentized and its null test running longer than a run's)
    b = Reference.from_batches([r.render(sc, "random", {}, spp, 3 + k) for k in range(4)], spp=spp)
    ref = Reference(mean=b.mean, var_of_mean=b.var_of_mean, spp=spp, batches=4)
    compute_row(img, ref, seed=0)  # imports, FLIP's first call
    px, rr, _, _ = _prepare(img, ref)
    err = artifacts.error_image(px, rr)
    # a flagged field (one sequence in every pixel) cannot stop its null early: the
    # statistics' worst case, which every fixed / halton_fixed row of a run pays
    err_fixed = artifacts.error_image(r.render(sc, "fixed", {}, spp, 1), rr)
    sigma = independent_sigma(ref)
    parts = {
        # the default metrics (harness.config.MetricsSpec: flip at each sampler's top level
        # only): every level but the top computes no FLIP
        "row": _cpu(lambda: compute_row(img, ref, seed=0, compute=("ssim",)), repeats),
        "row_top": _cpu(lambda: compute_row(img, ref, seed=0), repeats),
        "ssim": _cpu(lambda: ssim(px, rr), repeats),
        "flip": _cpu(lambda: flip(px, rr), repeats),
        "artifacts": _cpu(lambda: artifacts.artifact_stats(err, seed=0, keep_null=False, sigma=sigma), repeats),
        "artifacts_flagged": _cpu(
            lambda: artifacts.artifact_stats(err_fixed, seed=0, keep_null=False, sigma=sigma), repeats
        ),
    }
    return {
        "resolution": res,
        "spp": spp,
        "render_cpu_s": render,
        **{f"{k}_cpu_s": v for k, v in parts.items()},
        "share": parts["row"] / render,
        "share_top": parts["row_top"] / render,
        "share_flagged": (parts["row"] - parts["artifacts"] + parts["artifacts_flagged"]) / render,
    }


def measure(args: dict, log) -> dict:
    """Per resolution: render and row-metric thread CPU seconds, their ratio, the parts."""
    out = {}
    for res in (int(x) for x in str(args["resolutions"]).split(",")):
        m = measure_one(res, args["spp"], args["repeats"])
        log(
            f"  {res:4d}^2: render {m['render_cpu_s'] * 1e3:8.1f} ms at {args['spp']} spp; row metrics "
            f"{m['row_cpu_s'] * 1e3:7.1f} ms = {100 * m['share']:5.1f} % at a level without FLIP, "
            f"{m['row_top_cpu_s'] * 1e3:7.1f} ms = {100 * m['share_top']:5.1f} % at the top level  "
            f"(ssim {m['ssim_cpu_s'] * 1e3:.1f}, "
            f"flip {m['flip_cpu_s'] * 1e3:.1f}, artifacts {m['artifacts_cpu_s'] * 1e3:.1f} ms; "
            f"artifacts of a flagged fixed-sampler field {m['artifacts_flagged_cpu_s'] * 1e3:.1f} ms)"
        )
        for k, v in m.items():
            if k not in ("resolution", "spp"):
                out[f"{k}_{res}"] = v
    return out


SUITE = Suite(
    name="metrics",
    description="thread CPU of one row's metrics (MSE family, SSIM, HDR-FLIP, artifacts) vs a 64-spp render",
    run=measure,
    params={
        "resolutions": Param("32,128,256", "comma-separated image sizes"),
        "spp": Param(64, "render spp"),
        "repeats": Param(3, "timings per part (median)"),
    },
    targets=(
        Target(
            "share_128", "<=", TARGET, "row metrics (default metrics: a level without FLIP) / 64-spp render at 128^2"
        ),
        Target("share_256", "<=", TARGET, "the same at 256^2"),
    ),
)
