"""Benchmark: the in-repo tracer against Mitsuba 3 on the Cornell box.

Cornell box 256x256, max_depth 8, 64 spp, ``random`` sampler (ours) vs Mitsuba 3
``llvm_ad_rgb`` ``path`` integrator with its ``independent`` sampler and a box filter
on the same meshes (harness.renderers.mitsuba.scene_dict).  Prints, from one run:

(a) our samples/s divided by Mitsuba's (both using every core; both timed warm,
    after one render that compiles or loads their kernels), by wall time and per CPU-second of
    the process (the latter is robust when other jobs share the machine);
(b) the share of our wall time spent inside embreex calls (single-threaded render,
    so the per-call timers add up to wall time), and raw embreex rays/s when the same
    recorded rays are replayed through Embree alone (the tracer's queries: closest
    triangle, occlusion);
plus the wall-clock speedup of our all-core render over the single-thread one.
The comparison is repeated ``--runs`` times and medians of the per-run ratios are
printed (with each run's value), since other jobs may share the machine.

Usage::

    python benchmarks/bench_tracer.py [--resolution 256] [--spp 64] [--repeat 1]
        [--runs 3] [--skip-mitsuba] [--json out.json] [--profile] [--breakdown]

``--breakdown`` times one single-thread render by stage (thread CPU time of the
Embree calls, the sampler, each numba kernel): the profile in numbers, since
statistical profilers see the compiled kernels only as anonymous native frames.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def bench_ours(scene, spp, repeat, threads):
    from harness.renderers import get_renderer

    r = get_renderer("embree", threads=threads)
    best = None
    for i in range(repeat):
        c0 = time.process_time()
        img = r.render(scene, "random", {}, spp, i)
        stats = dict(r.last_stats, process_cpu_seconds=time.process_time() - c0)
        if best is None or img.render_seconds < best[0]:
            best = (img.render_seconds, stats)
    return best


def replay(sd, recorded, rounds=3):
    """Raw Embree throughput on the recorded ray batches (best of ``rounds``)."""
    best = None
    n = sum(len(o) for _, o, _, _ in recorded)
    for _ in range(rounds):
        t0 = time.perf_counter()
        for query, o, d, tfar in recorded:
            if query == "INTERSECT":
                sd.embree.run(o, d)
            else:
                sd.embree.run(o, d, dists=tfar, query="OCCLUDED")
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
    return n, best


class MitsubaBench:
    """Mitsuba 3 on the same scene, loaded and compiled once, timed warm."""

    def __init__(self, scene, spp):
        from harness.renderers.mitsuba import load_mitsuba, scene_dict

        self.mi = load_mitsuba("llvm_ad_rgb")
        import numpy as np

        self.spp = spp
        self.scene = self.mi.load_dict(scene_dict(self.mi, scene,
                                                  sampler={"type": "independent", "sample_count": spp}))
        t0 = time.perf_counter()
        np.asarray(self.mi.render(self.scene, spp=spp, seed=0))
        self.cold = time.perf_counter() - t0
        self.version = self.mi.__version__
        self.seed = 0

    def run(self, repeat):
        """Best (wall, process CPU) of ``repeat`` warm renders."""
        import drjit as dr
        import numpy as np

        warm = []
        for _ in range(repeat):
            self.seed += 1
            t0, c0 = time.perf_counter(), time.process_time()
            img = self.mi.render(self.scene, spp=self.spp, seed=self.seed)
            np.asarray(img)  # forces evaluation
            dr.sync_thread()
            warm.append((time.perf_counter() - t0, time.process_time() - c0))
        return min(warm)


def breakdown(scene, spp):
    """Thread CPU seconds per stage of one single-thread render: {stage: seconds}."""
    import samplers.base as sb
    from harness.renderers import get_renderer
    from harness.renderers.embree import kernels

    spent: dict = {}

    def timed(owner, name, key):
        f = getattr(owner, name)

        def wrapper(*a, **kw):
            c0 = time.thread_time()
            try:
                return f(*a, **kw)
            finally:
                spent[key] = spent.get(key, 0.0) + time.thread_time() - c0
        setattr(owner, name, wrapper)
        return f

    r = get_renderer("embree", threads=1)
    r.render(scene, "random", {}, 1, 0)           # kernels compiled / loaded from cache
    patched = [(kernels, n, timed(kernels, n, f"kernel {n}"))
               for n in ("init_paths", "hits", "shade", "finish", "retire", "accumulate")]
    patched += [(sb.Sampler, n, timed(sb.Sampler, n, "sampler")) for n in ("sample", "sample_dims")]
    try:
        c0 = time.thread_time()
        r.render(scene, "random", {}, spp, 0)
        total = time.thread_time() - c0
    finally:
        for owner, name, f in patched:
            setattr(owner, name, f)
    spent["embree"] = r.last_stats["embree_cpu_seconds"]
    spent["other (python, numpy glue)"] = total - sum(spent.values())
    spent["total"] = total
    return spent


def one_run(scene, args, cores, samples, mitsuba):
    """All figures of one comparison, ours and Mitsuba back to back."""
    from harness.renderers import get_renderer

    out = {"load_before": os.getloadavg()[0]}
    # (a) all cores, as Mitsuba uses them
    t_all, stats_all = bench_ours(scene, args.spp, args.repeat, threads=cores)
    out["ours_seconds"] = t_all
    out["ours_samples_per_s"] = samples / t_all
    out["ours_rays"] = stats_all["rays"]
    out["ours_cpu_seconds"] = stats_all["process_cpu_seconds"]

    # (b) single thread: Embree's share of wall time, and the rays replayed raw
    r1 = get_renderer("embree", threads=1, record_rays=4_000_000)
    img1 = r1.render(scene, "random", {}, args.spp, 0)
    st = r1.last_stats
    out["ours_1thread_seconds"] = img1.render_seconds
    out["ours_1thread_samples_per_s"] = samples / img1.render_seconds
    # wall-clock speedup of `cores` threads over one (embreex and large numpy ops release the GIL)
    out["thread_speedup"] = img1.render_seconds / t_all
    out["embree_share"] = st["embree_seconds"] / st["render_seconds"]
    out["embree_cpu_share"] = st["embree_cpu_seconds"] / st["cpu_seconds"]
    out["ours_rays_per_s_1thread"] = st["rays"] / st["render_seconds"]
    n, dt = replay(r1.last_scene_data, r1.last_recorded)
    out["embree_raw_rays_per_s_1thread"] = n / dt
    out["replayed_rays"] = n

    if mitsuba is not None:
        warm, cpu = mitsuba.run(args.repeat)
        out.update(mitsuba_seconds=warm, mitsuba_cpu_seconds=cpu, mitsuba_samples_per_s=samples / warm,
                   ratio_vs_mitsuba=warm / t_all,
                   # per CPU-second of the whole process: robust when the machine is shared
                   cpu_ratio_vs_mitsuba=cpu / out["ours_cpu_seconds"])
    out["load_after"] = os.getloadavg()[0]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, default=256)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--max-depth", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=1, help="renders per figure and run (best kept)")
    ap.add_argument("--runs", type=int, default=3,
                    help="whole comparisons; medians of their ratios are reported (shared machine)")
    ap.add_argument("--skip-mitsuba", action="store_true")
    ap.add_argument("--json", default=None)
    ap.add_argument("--profile", action="store_true",
                    help="also profile one single-thread render with pyinstrument and print the tree")
    ap.add_argument("--breakdown", action="store_true",
                    help="also time one single-thread render by stage (Embree, sampler, kernels)")
    args = ap.parse_args(argv)

    from harness.renderers import get_renderer
    from harness.scenes import load_scene

    scene = load_scene("cornell-box", resolution=args.resolution, max_depth=args.max_depth)
    samples = args.resolution ** 2 * args.spp
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    out = {"scene": "cornell-box", "resolution": args.resolution, "spp": args.spp,
           "max_depth": args.max_depth, "samples": samples, "cores": cores}
    mitsuba = None if args.skip_mitsuba else MitsubaBench(scene, args.spp)
    # ours timed warm too: the first render loads (or compiles) the numba kernels
    t0 = time.perf_counter()
    get_renderer("embree", threads=1).render(scene, "random", {}, 1, 0)
    out["ours_cold_seconds"] = time.perf_counter() - t0
    if mitsuba is not None:
        out.update(mitsuba_version=mitsuba.version, mitsuba_cold_seconds=mitsuba.cold)
    runs = [one_run(scene, args, cores, samples, mitsuba) for _ in range(args.runs)]
    out["runs"] = runs
    # medians over runs: the machine is shared, each ratio pairs figures from one run
    for key in runs[0]:
        out[key] = statistics.median(r[key] for r in runs)

    def per_run(key, fmt="{:.3f}"):
        return "[" + ", ".join(fmt.format(r[key]) for r in runs) + "]"

    print(f"cornell-box {args.resolution}^2, max_depth {args.max_depth}, {args.spp} spp "
          f"({samples / 1e6:.2f} M samples), {cores} cores; medians of {len(runs)} runs "
          f"(1-min load {per_run('load_before', '{:.1f}')})")
    print(f"  ours (embree, random, {cores} threads): {out['ours_seconds']:7.2f} s  "
          f"{out['ours_samples_per_s'] / 1e6:6.3f} M samples/s (cold: a 1-spp render "
          f"loading the kernels {out['ours_cold_seconds']:.2f} s)")
    if mitsuba is not None:
        print(f"  mitsuba {mitsuba.version} llvm_ad_rgb path:  {out['mitsuba_seconds']:7.2f} s  "
              f"{out['mitsuba_samples_per_s'] / 1e6:6.3f} M samples/s (cold {mitsuba.cold:.2f} s)")
        print(f"  (a) ours / mitsuba samples per second: {out['ratio_vs_mitsuba']:.3f} (wall, "
              f"{cores} threads each) {per_run('ratio_vs_mitsuba')}; {out['cpu_ratio_vs_mitsuba']:.3f} "
              f"per CPU-second {per_run('cpu_ratio_vs_mitsuba')} (ours {out['ours_cpu_seconds']:.2f} s, "
              f"mitsuba {out['mitsuba_cpu_seconds']:.2f} s CPU)")
    print(f"  ours single-thread: {out['ours_1thread_seconds']:.2f} s, "
          f"{out['ours_rays_per_s_1thread'] / 1e6:.2f} M rays/s overall; {cores} threads are "
          f"{out['thread_speedup']:.2f}x faster {per_run('thread_speedup', '{:.2f}')}")
    print(f"  (b) share of wall time inside embreex: {out['embree_share']:.1%} "
          f"(of CPU time: {out['embree_cpu_share']:.1%}) {per_run('embree_cpu_share', '{:.1%}')}; "
          f"raw embreex on {out['replayed_rays'] / 1e6:.1f} M recorded rays: "
          f"{out['embree_raw_rays_per_s_1thread'] / 1e6:.2f} M rays/s (1 thread)")
    if args.breakdown:
        spent = breakdown(scene, args.spp)
        out["breakdown_cpu_seconds"] = spent
        total = spent.pop("total")
        print(f"  single-thread CPU by stage ({total:.2f} s): " + ", ".join(
            f"{k} {v / total:.1%}" for k, v in sorted(spent.items(), key=lambda kv: -kv[1])))
    if args.profile:
        from pyinstrument import Profiler

        prof = Profiler(interval=0.002)
        r = get_renderer("embree", threads=1)
        prof.start()
        r.render(scene, "random", {}, args.spp, 0)
        prof.stop()
        print(prof.output_text(unicode=False, color=False, show_all=False))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
