"""Cost of the shared-sampler bridge in Mitsuba 3: bridged ÷ native wall time.

Pairs (same scene, resolution, spp, threads and process):

* bridged ``random``         ÷ native ``mitsuba:independent``  (hash vs PCG32)
* bridged ``halton`` (owen)  ÷ native ``mitsuba:ldsampler``     (QMC vs QMC)
* bridged ``stratified``     ÷ native ``mitsuba:stratified``    (extra row)

Each configuration is rendered once untimed (kernel compilation and Mitsuba's
kernel cache), then ``repeats`` times with fresh seeds, alternating the two
members of a pair so that machine drift affects both alike; the median wall time of
``MitsubaRenderer.render`` (sensor set-up + render + copy to numpy) is reported.
``ops_<sampler>`` is the operation count of each configuration's largest traced
kernel (Dr.Jit's kernel history, one extra render): load-independent.
Targets (128^2, 64 spp, warm kernels): ``random`` <= 1.05, ``halton`` owen
<= 1.15, ``stratified`` <= 1.15.  At 128^2 x 64 spp (2^20 lanes) the bridge specialises
``halton``'s dimensions (harness.renderers.mitsuba.renderer.SPECIALISE_MIN_LANES).

Run::

    samplerbench bench mitsuba [--param scene=cornell-box] [--param resolution=128]
        [--param spp=64] [--param repeats=5] [--param threads=0] [--param variant=llvm_ad_rgb]
        [--json FILE]
"""

from __future__ import annotations

import os
import statistics
import time

from harness.bench import Param, Suite, Target

PAIRS = [
    (("random", {}), ("mitsuba:independent", {})),
    (("halton", {"randomization": "owen"}), ("mitsuba:ldsampler", {})),
    (("stratified", {}), ("mitsuba:stratified", {})),
]


def label(name, params):
    return name + (f"({','.join(f'{k}={v}' for k, v in params.items())})" if params else "")


def _figure(name, params) -> str:
    return name.replace("mitsuba:", "mitsuba_") + "".join(f"_{v}" for v in params.values())


def measure(args: dict, log) -> dict:
    """Per pair: bridged / native median wall time and both medians (seconds)."""
    from harness.renderers.mitsuba import MitsubaRenderer
    from harness.scenes import load_scene

    r = MitsubaRenderer(variant=args["variant"], threads=args["threads"] or None)
    scene = load_scene(args["scene"], resolution=args["resolution"])
    log(
        f"{r.version()}; scene {args['scene']} {args['resolution']}^2, spp {args['spp']}, "
        f"{args['repeats']} repeats, threads {args['threads'] or 'all'}, {os.cpu_count()} cores, "
        f"load average {os.getloadavg()[0]:.1f} at start"
    )
    out = {}
    for (bname, bparams), (nname, nparams) in PAIRS:
        first = {}
        for name, params in ((bname, bparams), (nname, nparams)):
            t0 = time.perf_counter()
            r.render(scene, name, params, args["spp"], 0)
            first[name] = time.perf_counter() - t0
        ops = {
            name: _traced_ops(r, scene, name, params, args["spp"])
            for name, params in ((bname, bparams), (nname, nparams))
        }
        out[f"ops_{_figure(bname, bparams)}"] = ops[bname]
        out[f"ops_{_figure(nname, nparams)}"] = ops[nname]
        times = {bname: [], nname: []}
        for rep in range(args["repeats"]):
            order = [(bname, bparams), (nname, nparams)]
            if rep % 2:
                order.reverse()
            for name, params in order:
                img = r.render(scene, name, params, args["spp"], 1 + rep)
                times[name].append(img.render_seconds)
        tb, tn = statistics.median(times[bname]), statistics.median(times[nname])
        key = f"{_figure(bname, bparams)}_over_{_figure(nname, nparams)}"
        out[key] = tb / tn
        out[f"{_figure(bname, bparams)}_seconds"] = tb
        out[f"{_figure(nname, nparams)}_seconds"] = tn
        log(
            f"  {label(bname, bparams):>22} {tb * 1e3:8.1f} ms  /  {nname:<20} {tn * 1e3:8.1f} ms"
            f"  = {tb / tn:5.2f}   (first call incl. compile: {first[bname]:.2f} s / {first[nname]:.2f} s; "
            f"traced operations {ops[bname]} / {ops[nname]})"
        )
    if args["fresh_runs"]:
        out.update(fresh_processes(args, log))
    out["load_average_end"] = os.getloadavg()[0]
    return out


def _traced_ops(r, scene, name, params, spp) -> int:
    """Operations of the largest Dr.Jit kernel of one render (its megakernel), from Dr.Jit's
    kernel history: what the sampler adds to the traced code, independent of the load."""
    import drjit as dr

    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()  # clear
        r.render(scene, name, params, spp, 999)
        hist = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    return max((int(k["operation_count"]) for k in hist), default=0)


def fresh_processes(args: dict, log) -> dict:
    """Whole ``samplerbench render`` processes (tracing and compiling, or loading Dr.Jit's
    on-disk kernel cache, included): per pair, bridged / native median wall time."""
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    res = args["fresh_resolution"]
    out = {}
    with tempfile.TemporaryDirectory(prefix="sb-fresh-") as d:

        def one(name, params):
            cmd = [
                sys.executable,
                "-m",
                "harness.cli",
                "render",
                "--scene",
                args["scene"],
                "--renderer",
                "mitsuba",
                "--sampler",
                name,
                "--spp",
                str(args["spp"]),
                "--resolution",
                str(res),
                "-o",
                str(Path(d) / "x.exr"),
                *[a for k, v in params.items() for a in ("--param", f"{k}={v}")],
            ]
            t0 = time.perf_counter()
            r = subprocess.run(
                cmd, cwd=root, capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(root))
            )
            if r.returncode != 0:
                raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr[-2000:]}")
            return time.perf_counter() - t0

        for (bname, bparams), (nname, nparams) in PAIRS:
            times = {bname: [], nname: []}
            for rep in range(args["fresh_runs"]):
                order = [(bname, bparams), (nname, nparams)]
                for name, params in order if rep % 2 == 0 else order[::-1]:
                    times[name].append(one(name, params))
            tb, tn = statistics.median(times[bname]), statistics.median(times[nname])
            out[f"fresh_{_figure(bname, bparams)}_over_{_figure(nname, nparams)}"] = tb / tn
            log(
                f"  fresh processes {res}^2: {label(bname, bparams):>22} {tb:.2f} s / {nname} {tn:.2f} s "
                f"= {tb / tn:.2f}"
            )
    return out


SUITE = Suite(
    name="mitsuba",
    description="cost of the shared-sampler bridge in Mitsuba 3: bridged / native wall time",
    run=measure,
    params={
        "scene": Param("cornell-box", "scene"),
        "resolution": Param(128, "image width and height"),
        "spp": Param(64, "samples per pixel (a power of 4 so ldsampler keeps it)"),
        "repeats": Param(5, "timed renders per sampler (median)"),
        "threads": Param(0, "Mitsuba threads (0: all)"),
        "variant": Param("llvm_ad_rgb", "Mitsuba variant"),
        "fresh_runs": Param(
            0, "also time whole `samplerbench render` processes, this many per sampler (median; 0: skip)"
        ),
        "fresh_resolution": Param(256, "image size of the fresh-process renders"),
    },
    # the targets (128^2, 64 spp, warm kernels); at 2^20 lanes the bridge
    # specialises halton's dimensions (harness.renderers.mitsuba.renderer.SPECIALISE_MIN_LANES)
    targets=(
        Target("random_over_mitsuba_independent", "<=", 1.05, "bridged random / native independent"),
        Target("halton_owen_over_mitsuba_ldsampler", "<=", 1.15, "bridged halton (owen) / native ldsampler"),
        Target("stratified_over_mitsuba_stratified", "<=", 1.15, "bridged stratified / native stratified"),
        Target("fresh_stratified_over_mitsuba_stratified", "<=", 1.2, "fresh processes, 256^2 (fresh_runs=3)"),
        Target("fresh_halton_owen_over_mitsuba_ldsampler", "<=", 1.2, "fresh processes, 256^2 (fresh_runs=3)"),
    ),
)
