"""Sampler throughput: values per second at 2^20 points x 8 dimensions (numpy path).

SciPy's ``scipy.stats.qmc`` scrambled Halton and Sobol' are measured in the same run and
the ratios printed.  Workloads:

* ``pixels``: 4096 pixels x 256 samples (a 64 x 64 image at 256 spp), the way a renderer
  calls the samplers: one ``sample(pixel, index, dim)`` call per dimension.
* ``pixels+dims``: the same through ``sample_dims(pixel, index, range(8))``, which lets a
  sampler share per-lane work across dimensions (sobol's index shuffle).
* ``one-pixel``: one pixel, 2^20 samples (the same single-sequence task SciPy does).

SciPy draws one sequence of 2^20 points; our samplers also randomize per pixel, so the
comparison favours SciPy where that costs.  Each row takes ``--repeat`` paired
measurements (our run, then SciPy's Halton and Sobol' right after) and reports the median
of the per-pair ratios, which is robust to the load drifting on a shared machine.
Progress goes to stderr, the table to stdout.

Usage: ``python benchmarks/bench_samplers.py [--repeat 3] [--samplers halton,sobol]``
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import samplers  # noqa: E402

N_POINTS = 1 << 20
N_DIMS = 8

CONFIGS = [
    ("random", {}), ("fixed", {}), ("stratified", {}),
    ("halton", {"randomization": "none"}), ("halton", {"randomization": "rotation"}),
    ("halton", {"randomization": "permute"}), ("halton", {"randomization": "owen"}),
    ("halton_fixed", {}), ("sobol", {}), ("lattice", {}), ("pmj02", {}),
    ("zsobol", {"width": 64, "height": 64}),
]


# (label, pixels, spp, through sample_dims?): every workload is 2^20 points x N_DIMS dims
WORKLOADS = [("pixels", 4096, 256, False), ("pixels+dims", 4096, 256, True),
             ("one-pixel", 1, N_POINTS, False)]


def best_time(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def ours(name, params, n_pixels, spp, batched):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = samplers.create(name, seed=1, spp=spp, **params)
    pixel = np.repeat(np.arange(n_pixels, dtype=np.uint32), spp)
    index = np.tile(np.arange(spp, dtype=np.uint32), n_pixels)

    def run():
        if batched:
            s.sample_dims(pixel, index, range(N_DIMS))
        else:
            for d in range(N_DIMS):
                s.sample(pixel, index, d)
    return run


def scipy_engine(kind):
    from scipy.stats import qmc

    def run():
        eng = qmc.Halton(d=N_DIMS, scramble=True, seed=1) if kind == "halton" else \
            qmc.Sobol(d=N_DIMS, scramble=True, seed=1)
        eng.random(N_POINTS)
    return run


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--samplers", default="", help="comma-separated names (default: all)")
    args = ap.parse_args(argv)
    want = set(filter(None, args.samplers.split(",")))
    nvals = N_POINTS * N_DIMS
    ref_h, ref_s = scipy_engine("halton"), scipy_engine("sobol")
    ref_s()  # first use loads SciPy's direction-number file; not part of generation
    rows = []
    for name, params in CONFIGS:
        if want and name not in want:
            continue
        label = name + ("(" + ",".join(f"{v}" for v in params.values()) + ")" if params else "")
        for wl, npx, spp, batched in WORKLOADS:
            fn = ours(name, params, npx, spp, batched)
            fn()  # warm-up: lazily built tables
            pairs = []
            for _ in range(args.repeat):
                # one paired measurement: ours, then both SciPy engines right after
                pairs.append((best_time(fn, 1), best_time(ref_h, 1), best_time(ref_s, 1)))
            t, th, ts = np.array(pairs).T
            rows.append((label, wl, np.median(t), np.median(th / t), np.median(ts / t),
                         np.median(th), np.median(ts)))
            print(f"  {label} {wl}: {nvals / np.median(t) / 1e6:.1f} Mvalues/s", file=sys.stderr, flush=True)
    th_all = np.median([r[5] for r in rows])
    ts_all = np.median([r[6] for r in rows])
    print(f"2^20 points x {N_DIMS} dims = {nvals} values; each row: median over {args.repeat} paired "
          "runs (ours, then SciPy's two engines), ratio = SciPy time / our time within a pair")
    print("workloads (each 2^20 points x 8 dims; SciPy always draws one 2^20-point sequence):")
    for wl, npx, spp, batched in WORKLOADS:
        how = "one sample_dims(pixel, index, range(8)) call" if batched else "8 sample(pixel, index, d) calls"
        print(f"  {wl:11s} = {npx} pixel{'s' if npx > 1 else ''} x {spp} spp, {how}")
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the end "
          "(shared machine: ratios are paired within a run, absolute rates drift)")
    print(f"scipy qmc.Halton(scramble=True) ~{nvals / th_all / 1e6:.1f} Mvalues/s, "
          f"scipy qmc.Sobol(scramble=True) ~{nvals / ts_all / 1e6:.1f} Mvalues/s (medians)")
    print(f"{'sampler':28s} {'workload':11s} {'Mvalues/s':>10s} {'x scipy Halton':>15s} {'x scipy Sobol':>14s}")
    for label, wl, t, rh, rs, _, _ in rows:
        print(f"{label:28s} {wl:11s} {nvals / t / 1e6:10.1f} {rh:15.2f} {rs:14.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
