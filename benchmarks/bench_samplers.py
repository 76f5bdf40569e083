"""Sampler throughput: values per second at 2^20 points x 8 dimensions (numpy path).

SciPy's ``scipy.stats.qmc`` scrambled Halton and Sobol' are measured in the same run and
the ratios printed.  Workloads:

* ``pixels``: 4096 pixels x 256 samples (a 64 x 64 image at 256 spp), the way a renderer
  calls the samplers: one ``sample(pixel, index, dim)`` call per dimension.
* ``one-pixel``: one pixel, 2^20 samples (the same single-sequence task SciPy does).

SciPy draws one sequence of 2^20 points; our samplers also randomize per pixel, so the
comparison favours SciPy where that costs.  Best of ``--repeat`` runs.

Usage: ``python benchmarks/bench_samplers.py [--repeat 3] [--samplers halton,sobol]``
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import samplers  # noqa: E402

N_POINTS = 1 << 20
N_DIMS = 8

CONFIGS = [
    ("random", {}), ("fixed", {}), ("stratified", {}),
    ("halton", {"randomization": "none"}), ("halton", {"randomization": "rotation"}),
    ("halton", {"randomization": "permute"}), ("halton", {"randomization": "owen"}),
    ("halton_fixed", {}), ("sobol", {}),
]


def best_time(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def ours(name, params, n_pixels, spp):
    s = samplers.create(name, seed=1, spp=spp, **params)
    pixel = np.repeat(np.arange(n_pixels, dtype=np.uint32), spp)
    index = np.tile(np.arange(spp, dtype=np.uint32), n_pixels)

    def run():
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
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--samplers", default="", help="comma-separated names (default: all)")
    args = ap.parse_args(argv)
    want = set(filter(None, args.samplers.split(",")))
    nvals = N_POINTS * N_DIMS
    t_sh = best_time(scipy_engine("halton"), args.repeat)
    t_ss = best_time(scipy_engine("sobol"), args.repeat)
    print(f"2^20 points x {N_DIMS} dims = {nvals} values; best of {args.repeat}")
    print(f"{'sampler':34s} {'workload':10s} {'Mvalues/s':>10s} {'/scipy Halton':>14s} {'/scipy Sobol':>13s}")
    print(f"{'scipy qmc.Halton(scramble=True)':34s} {'sequence':10s} {nvals / t_sh / 1e6:10.1f} {1.0:14.2f} {t_ss / t_sh:13.2f}")
    print(f"{'scipy qmc.Sobol(scramble=True)':34s} {'sequence':10s} {nvals / t_ss / 1e6:10.1f} {t_sh / t_ss:14.2f} {1.0:13.2f}")
    for name, params in CONFIGS:
        if want and name not in want:
            continue
        label = name + ("(" + ",".join(f"{v}" for v in params.values()) + ")" if params else "")
        for wl, (npx, spp) in (("pixels", (4096, 256)), ("one-pixel", (1, N_POINTS))):
            t = best_time(ours(name, params, npx, spp), args.repeat)
            print(f"{label:34s} {wl:10s} {nvals / t / 1e6:10.1f} {t_sh / t:14.2f} {t_ss / t:13.2f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
