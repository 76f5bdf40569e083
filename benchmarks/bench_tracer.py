"""Benchmark: the in-repo tracer against Mitsuba 3 on the Cornell box, veach-mis and dof.

Each scene at 256x256, max_depth 8, 64 spp, ``random`` sampler (ours) vs Mitsuba 3
``llvm_ad_rgb`` ``path`` integrator with its ``independent`` sampler and a box filter
on the same meshes, materials, emitters and camera (harness.renderers.mitsuba.conversion.scene_dict).
Prints, from one run, for the Cornell box (figures without a suffix):

(a) our samples/s divided by Mitsuba's (both using every core; both timed warm,
    after one render that compiles or loads their kernels), by wall time and per CPU-second of
    the process (the latter is robust when other jobs share the machine);
(b) the share of our wall time spent inside embreex calls (single-threaded render,
    so the per-call timers add up to wall time), and raw embreex rays/s when the same
    recorded rays are replayed through Embree alone (the tracer's queries: closest
    triangle, occlusion);
plus the wall-clock speedup of our all-core render over the single-thread one.
and for every other scene of ``scenes`` (default ``veach-mis,dof``: GGX plates under
four lights with MIS; thin lens and bitmap textures) the figures of (a), suffixed
with the scene name (``ratio_vs_mitsuba_veach_mis``, ``cpu_ratio_vs_mitsuba_dof``, ...).
The comparison is repeated ``runs`` times and medians of the per-run ratios are
printed (with each run's value), since other jobs may share the machine.

Run::

    samplerbench bench tracer [--param resolution=256] [--param spp=64] [--param repeat=1]
        [--param runs=3] [--param scenes=veach-mis,dof] [--param skip_mitsuba=true]
        [--param breakdown=true] [--json FILE]

``breakdown`` times one single-thread render by stage (thread CPU time of the
Embree calls, the sampler, each numba kernel): the profile in numbers, since
statistical profilers see the compiled kernels only as anonymous native frames.
The Embree counters come from a :class:`~harness.renderers.embree.tracer.RayStats`
the benchmark passes to ``render(..., ray_stats=)``, which also records the rays for
the replay.
"""

from __future__ import annotations

import os
import statistics
import time

from harness.bench import Param, Suite, Target


def bench_ours(scene, spp, repeat, threads):
    from harness.renderers import get_renderer
    from harness.renderers.embree.tracer import RayStats

    r = get_renderer("embree", threads=threads)
    best = None
    for i in range(repeat):
        ray_stats = RayStats()
        c0 = time.process_time()
        img = r.render(scene, "random", {}, spp, i, ray_stats=ray_stats)
        stats = {"rays": ray_stats.ray_count, "process_cpu_seconds": time.process_time() - c0}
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
        from harness.renderers.mitsuba.conversion import scene_dict
        from harness.renderers.mitsuba.loading import load_mitsuba

        self.mi = load_mitsuba("llvm_ad_rgb")
        import numpy as np

        self.spp = spp
        self.scene = self.mi.load_dict(scene_dict(self.mi, scene, sampler={"type": "independent", "sample_count": spp}))
        t0 = time.perf_counter()
        np.asarray(self.mi.render(self.scene, spp=spp, seed=0))
        self.cold = time.perf_counter() - t0
        self.seed = 0
        self.warmups = self._warm_up()
        self.version = self.mi.__version__

    def _warm_up(self, limit=5) -> int:
        """Render until every JIT kernel of a render comes from Dr.Jit's in-memory cache.

        The first renders of a scene may compile again (seen: the third render of the
        second scene in a process compiled a new kernel, 0.5 s of a 0.53 s render at
        16^2, while later ones hit the cache); a timed render must not include that.
        Returns the number of warm-up renders (at most ``limit``).
        """
        import drjit as dr
        import numpy as np

        for i in range(1, limit + 1):
            self.seed += 1
            dr.set_flag(dr.JitFlag.KernelHistory, True)
            try:
                dr.kernel_history()  # clear
                np.asarray(self.mi.render(self.scene, spp=self.spp, seed=self.seed))
                hist = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
            finally:
                dr.set_flag(dr.JitFlag.KernelHistory, False)
            if all(k.get("cache_hit") for k in hist):
                return i
        return limit

    def run(self, repeat):
        """Best (wall, process CPU) of ``repeat`` warm renders (new seeds: no recompilation)."""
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
    from harness.renderers.embree.tracer import RayStats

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
    r.render(scene, "random", {}, 1, 0)  # kernels compiled / loaded from cache
    patched = [
        (kernels, n, timed(kernels, n, f"kernel {n}"))
        for n in ("init_paths", "hits", "shade", "finish", "retire", "accumulate")
    ]
    patched += [(sb.Sampler, n, timed(sb.Sampler, n, "sampler")) for n in ("sample", "sample_dims")]
    ray_stats = RayStats()
    try:
        c0 = time.thread_time()
        r.render(scene, "random", {}, spp, 0, ray_stats=ray_stats)
        total = time.thread_time() - c0
    finally:
        for owner, name, f in patched:
            setattr(owner, name, f)
    spent["embree"] = ray_stats.embree_cpu_seconds
    spent["other (python, numpy glue)"] = total - sum(spent.values())
    spent["total"] = total
    return spent


def one_run(scene, args, cores, samples, mitsuba, deep=True):
    """All figures of one comparison, ours and Mitsuba back to back (``deep``: also (b))."""
    from harness.renderers import get_renderer
    from harness.renderers.embree.tracer import RayStats, scene_data

    out = {"load_before": os.getloadavg()[0]}
    # (a) all cores, as Mitsuba uses them
    t_all, stats_all = bench_ours(scene, args["spp"], args["repeat"], threads=cores)
    out["ours_seconds"] = t_all
    out["ours_samples_per_s"] = samples / t_all
    out["ours_rays"] = stats_all["rays"]
    out["ours_cpu_seconds"] = stats_all["process_cpu_seconds"]
    if not deep:
        return _with_mitsuba(out, args, samples, t_all, mitsuba)

    # (b) single thread: Embree's share of wall time, and the rays replayed raw
    r1 = get_renderer("embree", threads=1)
    st = RayStats(record_budget=4_000_000)  # also keeps the first 4 M rays for the replay
    c0 = time.thread_time()
    img1 = r1.render(scene, "random", {}, args["spp"], 0, ray_stats=st)
    cpu1 = time.thread_time() - c0
    out["ours_1thread_seconds"] = img1.render_seconds
    out["ours_1thread_samples_per_s"] = samples / img1.render_seconds
    # wall-clock speedup of `cores` threads over one (embreex and large numpy ops release the GIL)
    out["thread_speedup"] = img1.render_seconds / t_all
    out["embree_share"] = st.embree_seconds / img1.render_seconds
    out["embree_cpu_share"] = st.embree_cpu_seconds / cpu1
    out["ours_rays_per_s_1thread"] = st.ray_count / img1.render_seconds
    n, dt = replay(scene_data(scene), st.recorded)
    out["embree_raw_rays_per_s_1thread"] = n / dt
    out["replayed_rays"] = n

    return _with_mitsuba(out, args, samples, t_all, mitsuba)


def _with_mitsuba(out, args, samples, t_all, mitsuba):
    if mitsuba is not None:
        warm, cpu = mitsuba.run(args["repeat"])
        out.update(
            mitsuba_seconds=warm,
            mitsuba_cpu_seconds=cpu,
            mitsuba_samples_per_s=samples / warm,
            # ours / Mitsuba samples per second = Mitsuba's time / ours (same samples)
            ratio_vs_mitsuba=warm / t_all,
            # per CPU-second of the whole process: robust when the machine is shared
            cpu_ratio_vs_mitsuba=cpu / out["ours_cpu_seconds"],
        )
    out["load_after"] = os.getloadavg()[0]
    return out


#: the figures reported for the scenes after the Cornell box (suffixed with the scene)
SCENE_FIGURES = ("ours_samples_per_s", "mitsuba_samples_per_s", "ratio_vs_mitsuba", "cpu_ratio_vs_mitsuba")


def _scene_list(text: str) -> list[str]:
    from harness import UserError
    from harness.scenes import builtin_names

    names = [t.strip() for t in str(text).split(",") if t.strip()]
    bad = [n for n in names if n not in builtin_names() or n == "cornell-box"]
    if bad:
        raise UserError(
            f"bench tracer: unknown scene {bad[0]!r} in --param scenes",
            allowed="comma-separated built-ins other than cornell-box: "
            + ", ".join(n for n in builtin_names() if n != "cornell-box"),
        )
    return names


def measure(args: dict, log) -> dict:
    """One comparison per ``runs`` and scene; figures are the medians of the per-run values."""
    from harness.renderers import get_renderer
    from harness.scenes import load_scene

    others = _scene_list(args["scenes"])
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    out = {"cores": cores}
    for name in ["cornell-box", *others]:
        scene = load_scene(name, resolution=args["resolution"], max_depth=args["max_depth"])
        samples = scene.camera.width * scene.camera.height * args["spp"]
        mitsuba = None if args["skip_mitsuba"] else MitsubaBench(scene, args["spp"])
        deep = name == "cornell-box"
        suffix = "" if deep else "_" + name.replace("-", "_")
        # ours timed warm too: the first render loads (or compiles) the numba kernels
        t0 = time.perf_counter()
        get_renderer("embree", threads=1).render(scene, "random", {}, 1, 0)
        if deep:
            out["samples"] = samples
            out["ours_cold_seconds"] = time.perf_counter() - t0
            if mitsuba is not None:
                out["mitsuba_cold_seconds"] = mitsuba.cold
        runs = [one_run(scene, args, cores, samples, mitsuba, deep) for _ in range(args["runs"])]
        # medians over runs: the machine is shared, each ratio pairs figures from one run
        for key in runs[0]:
            if not deep and key not in SCENE_FIGURES:
                continue
            out[key + suffix] = statistics.median(r[key] for r in runs)
            if len(runs) > 1:
                log(f"  {key + suffix}: " + ", ".join(f"{r[key]:.4g}" for r in runs))
    scene = load_scene("cornell-box", resolution=args["resolution"], max_depth=args["max_depth"])
    if args["breakdown"]:
        spent = breakdown(scene, args["spp"])
        total = spent.pop("total")
        log(
            f"  single-thread CPU by stage ({total:.2f} s): "
            + ", ".join(f"{k} {v / total:.1%}" for k, v in sorted(spent.items(), key=lambda kv: -kv[1]))
        )
        out.update({f"breakdown_share_{k.split(' (')[0].replace(' ', '_')}": v / total for k, v in spent.items()})
    return out


SUITE = Suite(
    name="tracer",
    description="the in-repo tracer against Mitsuba 3 llvm_ad_rgb on the Cornell box, veach-mis and dof "
    "(random vs independent)",
    run=measure,
    params={
        "resolution": Param(256, "image width and height"),
        "spp": Param(64, "samples per pixel"),
        "max_depth": Param(8, "path depth"),
        "repeat": Param(1, "renders per figure and run (best kept)"),
        "runs": Param(5, "whole comparisons; figures are medians over runs (shared machine)"),
        "scenes": Param("veach-mis,dof", "built-in scenes compared after the Cornell box (comma-separated)"),
        "skip_mitsuba": Param(False, "measure ours only"),
        "breakdown": Param(False, "also time one single-thread render by stage"),
    },
    targets=(
        Target("ratio_vs_mitsuba", ">=", 0.75, "ours / Mitsuba samples per second, wall, all cores each"),
        Target("cpu_ratio_vs_mitsuba", ">=", 0.5, "ours / Mitsuba samples per CPU-second"),
        Target("embree_cpu_share", ">=", 0.5, "share of our single-thread CPU time inside embreex"),
    ),
)
