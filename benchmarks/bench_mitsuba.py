"""Cost of the shared-sampler bridge in Mitsuba 3: bridged ÷ native wall time.

Pairs (same scene, resolution, spp, threads and process):

* bridged ``random``         ÷ native ``mitsuba:independent``  (hash vs PCG32)
* bridged ``halton`` (owen)  ÷ native ``mitsuba:ldsampler``     (QMC vs QMC)
* bridged ``stratified``     ÷ native ``mitsuba:stratified``    (extra row)

Each configuration is rendered once untimed (kernel compilation and Mitsuba's
kernel cache), then ``--repeats`` times with fresh seeds, alternating the two
members of a pair so that machine drift affects both alike; the median wall time of
``MitsubaRenderer.render`` (sensor set-up + render + copy to numpy) is reported.
Targets (issue 13, 128^2, 64 spp, warm kernels): ``random`` <= 1.05, ``halton`` owen
<= 1.15, ``stratified`` <= 1.15.  At 128^2 x 64 spp (2^20 lanes) the bridge specialises
``halton``'s dimensions (harness.renderers.mitsuba.SPECIALISE_MIN_LANES).

Usage::

    python benchmarks/bench_mitsuba.py [--scene cornell-box] [--resolution 128]
        [--spp 64] [--repeats 5] [--threads N] [--variant llvm_ad_rgb] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

PAIRS = [
    (("random", {}), ("mitsuba:independent", {})),
    (("halton", {"randomization": "owen"}), ("mitsuba:ldsampler", {})),
    (("stratified", {}), ("mitsuba:stratified", {})),
]


def label(name, params):
    return name + (f"({','.join(f'{k}={v}' for k, v in params.items())})" if params else "")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="cornell-box")
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--spp", type=int, default=64,
                    help="samples per pixel (a power of 4 so ldsampler keeps it)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = ap.parse_args(argv)

    from harness.renderers.mitsuba import MitsubaRenderer
    from harness.scenes import load_scene

    r = MitsubaRenderer(variant=args.variant, threads=args.threads)
    scene = load_scene(args.scene, resolution=args.resolution)
    import os

    print(f"{r.version()}; scene {args.scene} {args.resolution}x{args.resolution}, "
          f"spp {args.spp}, {args.repeats} repeats, threads {args.threads or 'all'}, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start")
    rows = []
    for (bname, bparams), (nname, nparams) in PAIRS:
        first = {}
        for name, params in ((bname, bparams), (nname, nparams)):
            t0 = time.perf_counter()
            r.render(scene, name, params, args.spp, 0)
            first[name] = time.perf_counter() - t0
        times = {bname: [], nname: []}
        for rep in range(args.repeats):
            order = [(bname, bparams), (nname, nparams)]
            if rep % 2:
                order.reverse()
            for name, params in order:
                img = r.render(scene, name, params, args.spp, 1 + rep)
                times[name].append(img.render_seconds)
        tb, tn = statistics.median(times[bname]), statistics.median(times[nname])
        row = {"bridged": label(bname, bparams), "native": nname,
               "bridged_s": tb, "native_s": tn, "ratio": tb / tn,
               "bridged_first_s": first[bname], "native_first_s": first[nname]}
        rows.append(row)
        print(f"  {row['bridged']:>22} {tb*1e3:8.1f} ms  /  {nname:<20} {tn*1e3:8.1f} ms"
              f"  = {tb/tn:5.2f}   (first call incl. compile: {first[bname]:.2f} s / {first[nname]:.2f} s)")
    if args.json:
        args.json.write_text(json.dumps({"version": 1, "renderer": r.version(), "scene": args.scene,
                                         "loadavg_end": os.getloadavg()[0],
                                         "resolution": args.resolution, "spp": args.spp,
                                         "repeats": args.repeats, "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
