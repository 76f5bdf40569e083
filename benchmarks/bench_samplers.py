"""Sampler throughput: values per second at 2^20 points x 8 dimensions (numpy path).

SciPy's ``scipy.stats.qmc`` scrambled Halton and Sobol' are measured in the same run and
the ratios printed.  Workloads:

* ``pixels``: 4096 pixels x 256 samples (a 64 x 64 image at 256 spp), the way a renderer
  calls the samplers: one ``sample(pixel, index, dim)`` call per dimension.
* ``pixels+dims``: the same through ``sample_dims(pixel, index, range(8))``, which lets a
  sampler share per-lane work across dimensions (sobol's index shuffle).
* ``one-pixel``: one pixel, 2^20 samples (the same single-sequence task SciPy does).

SciPy draws one sequence of 2^20 points; our samplers also randomize per pixel, so the
comparison favours SciPy where that costs.  Each row takes ``repeat`` paired
measurements (our run, then SciPy's Halton and Sobol' right after) and reports the median
of the per-pair ratios, which is robust to the load drifting on a shared machine.
Progress goes to stderr, the table to stdout.

Run: ``samplerbench bench samplers [--param repeat=3] [--param samplers=halton,sobol] [--json FILE]``
"""

from __future__ import annotations

import os
import time
import warnings

import numpy as np

import samplers
from harness.bench import Param, Suite, Target

N_POINTS = 1 << 20
N_DIMS = 8

CONFIGS = [
    ("random", {}),
    ("fixed", {}),
    ("stratified", {}),
    ("halton", {"randomization": "none"}),
    ("halton", {"randomization": "rotation"}),
    ("halton", {"randomization": "permute"}),
    ("halton", {"randomization": "owen"}),
    ("halton_fixed", {}),
    ("sobol", {}),
    ("lattice", {}),
    ("pmj02", {}),
    ("zsobol", {"width": 64, "height": 64}),
]


# (label, pixels, spp, through sample_dims?): every workload is 2^20 points x N_DIMS dims
WORKLOADS = [("pixels", 4096, 256, False), ("pixels+dims", 4096, 256, True), ("one-pixel", 1, N_POINTS, False)]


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
        eng = (
            qmc.Halton(d=N_DIMS, scramble=True, seed=1)
            if kind == "halton"
            else qmc.Sobol(d=N_DIMS, scramble=True, seed=1)
        )
        eng.random(N_POINTS)

    return run


def _figure_name(name, params, workload) -> str:
    tag = "_".join(str(v) for k, v in params.items() if k not in ("width", "height"))
    return f"{name}{'_' + tag if tag else ''}_{workload.replace('+', '_').replace('-', '_')}"


def measure(params: dict, log) -> dict:
    """Figures: per sampler and workload, Mvalues/s and the ratios to SciPy's Halton and Sobol'."""
    want = set(filter(None, str(params["samplers"]).split(",")))
    repeat = int(params["repeat"])
    nvals = N_POINTS * N_DIMS
    ref_h, ref_s = scipy_engine("halton"), scipy_engine("sobol")
    ref_s()  # first use loads SciPy's direction-number file; not part of generation
    figures, th_all, ts_all = {}, [], []
    for name, sparams in CONFIGS:
        if want and name not in want:
            continue
        for wl, npx, spp, batched in WORKLOADS:
            fn = ours(name, sparams, npx, spp, batched)
            fn()  # warm-up: lazily built tables
            pairs = []
            for _ in range(repeat):
                # one paired measurement: ours, then both SciPy engines right after
                pairs.append((best_time(fn, 1), best_time(ref_h, 1), best_time(ref_s, 1)))
            t, th, ts = np.array(pairs).T
            key = _figure_name(name, sparams, wl)
            figures[f"{key}_mvalues_per_s"] = nvals / np.median(t) / 1e6
            figures[f"{key}_vs_scipy_halton"] = float(np.median(th / t))
            figures[f"{key}_vs_scipy_sobol"] = float(np.median(ts / t))
            th_all.append(np.median(th))
            ts_all.append(np.median(ts))
            log(f"  {key}: {nvals / np.median(t) / 1e6:.1f} Mvalues/s")
    if th_all:
        figures["scipy_halton_mvalues_per_s"] = nvals / float(np.median(th_all)) / 1e6
        figures["scipy_sobol_mvalues_per_s"] = nvals / float(np.median(ts_all)) / 1e6
    figures["load_average_end"] = os.getloadavg()[0]
    return figures


_HALTON = ("none", "rotation", "permute", "owen")
SUITE = Suite(
    name="samplers",
    description=f"sampler throughput, 2^20 points x {N_DIMS} dims, paired with scipy.stats.qmc (ratio = SciPy time / ours)",
    run=measure,
    params={
        "repeat": Param(5, "paired measurements per row (median of the per-pair ratios)"),
        "samplers": Param("", "comma-separated sampler names (default: all)"),
    },
    targets=tuple(
        [
            Target(f"halton_{r}_pixels_vs_scipy_halton", ">=", 3.0, f"halton ({r}) / SciPy Halton, 4096 px x 256 spp")
            for r in _HALTON
        ]
        + [
            Target(f"halton_{r}_one_pixel_vs_scipy_halton", ">=", 3.0, f"halton ({r}) / SciPy Halton, 1 px x 2^20")
            for r in _HALTON
        ]
        + [
            Target("sobol_one_pixel_vs_scipy_sobol", ">=", 0.5, "sobol / SciPy Sobol', 1 px x 2^20"),
            Target("sobol_pixels_dims_vs_scipy_sobol", ">=", 0.5, "sobol / SciPy Sobol', 4096 px x 256, sample_dims"),
            Target("sobol_pixels_vs_scipy_sobol", ">=", 0.5, "sobol / SciPy Sobol', 4096 px x 256, per-dim calls"),
        ]
    ),
)
