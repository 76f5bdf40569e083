"""The stratified sampler's own cost in the in-repo tracer: render seconds per sample
against ``random`` on the same scene, resolution, spp and seeds.

Stratified sampling should cost what its samples cost: the ratio measures the numpy
sampler (stratum permutation, cell lookup, jitter) on top of a path tracer whose other
work is the same for both samplers.  Per scene (default ``cornell-box,veach-mis``) each
seed renders with both samplers, alternating which goes first, timed by the process's
CPU seconds (one render thread: robust when other jobs share the machine) and by wall
time; the figure is the ratio of the summed seconds.  Target: <= 1.3 (above it the
equal-time column of a report measures the sampler's numpy cost more than its
stratification).

Usage::

    samplerbench bench stratified [--param resolution=128] [--param spp=256] [--param seeds=4]
        [--param scenes=cornell-box,veach-mis] [--json FILE]
"""

from __future__ import annotations

import time

from harness.bench import Param, Suite, Target

TARGET = 1.3


def _slug(name: str) -> str:
    return name.replace("-", "_")


def measure(args: dict, log) -> dict:
    from harness.renderers import get_renderer
    from harness.scenes import load_scene

    r = get_renderer("embree", threads=1)
    out = {}
    for k, scene_name in enumerate(s.strip() for s in str(args["scenes"]).split(",") if s.strip()):
        sc = load_scene(scene_name, resolution=args["resolution"])
        for name in ("random", "stratified"):
            r.render(sc, name, {}, 4, 0)  # kernels compiled, BVH built
        cpu = {"random": 0.0, "stratified": 0.0}
        wall = dict(cpu)
        for seed in range(args["seeds"]):
            for name in ("random", "stratified") if seed % 2 == 0 else ("stratified", "random"):
                c0, t0 = time.process_time(), time.perf_counter()
                r.render(sc, name, {}, args["spp"], 1 + seed)
                cpu[name] += time.process_time() - c0
                wall[name] += time.perf_counter() - t0
        suffix = "" if k == 0 else f"_{_slug(scene_name)}"
        out[f"stratified_over_random{suffix}"] = cpu["stratified"] / cpu["random"]
        out[f"stratified_over_random_wall{suffix}"] = wall["stratified"] / wall["random"]
        out[f"random_cpu_s{suffix}"] = cpu["random"]
        out[f"stratified_cpu_s{suffix}"] = cpu["stratified"]
        log(
            f"  {scene_name} {args['resolution']}^2, {args['spp']} spp, {args['seeds']} seeds: "
            f"stratified {cpu['stratified']:.2f} s / random {cpu['random']:.2f} s CPU = "
            f"{cpu['stratified'] / cpu['random']:.3f} (wall {wall['stratified'] / wall['random']:.3f})"
        )
    return out


SUITE = Suite(
    name="stratified",
    description="embree tracer: stratified / random render seconds per sample (one thread, same seeds)",
    run=measure,
    params={
        "resolution": Param(128, "image width and height"),
        "spp": Param(256, "samples per pixel"),
        "seeds": Param(4, "seeds per sampler"),
        "scenes": Param(
            "cornell-box,veach-mis", "built-in scenes (comma-separated); the first gives the unsuffixed figures"
        ),
    },
    targets=(
        Target("stratified_over_random", "<=", TARGET, "stratified / random CPU seconds, Cornell box"),
        Target("stratified_over_random_veach_mis", "<=", TARGET, "the same on veach-mis"),
    ),
)
