"""Error rates of the rate verdicts on integrands with known answers (a simulation with real samplers).

``python -m harness.studies.verdict_sim --sets 100`` renders, for each case (an
integrand and a correct sampler), many independent *seed sets* the size of
``configs/integrands.yaml``'s (16 seeds, 4 x 4 replicate pixels) at reduced levels
(N = 4..1024, factor 4), with the shared samplers' real points and the exact integral.
Each seed set is fitted exactly as a run is (:func:`harness.stats.convergence.fit_curves` on
the per-seed image MSE) and judged by the two verdicts an analytic run shows:

* the report section's rate verdict (:func:`harness.integrands.rates.rate_verdict`:
  the slope's 95 % interval against the class's declared rate, widened by the
  finite-N allowances of :func:`harness.integrands.rates.acceptance_range`);
* ``convergence.csv``'s own verdict (against the ``rendering``-class range, with the
  curvature test: :func:`harness.stats.convergence.fit_curves`).

For a correct sampler every verdict other than ``as expected`` is a false one
(``inconclusive (curved)`` is counted apart: a refusal to judge, not a wrong judgement).
Power is measured two ways on the same fits: against a declared rate that is off by
``delta`` (the accepted range shifted by ``delta``: a sampler whose claim is that much
too fast or too slow), and against the declared rate of another sampler class (e.g.
``random``'s curve judged as if it were jittered sampling).  Proportions carry
Clopper–Pearson 95 % intervals (:func:`scipy.stats.binomtest`).

Deterministic samplers (``halton_fixed``) have one point set per N, hence no seed
distribution: their verdict is one fact per level set, not a rate, and is left out.
``fixed`` (one sequence shared by every pixel) gets no interval (docs/METHODS.md) and
is left out too.  Results are quoted in docs/METHODS.md ("Rate verdicts on known answers").
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

#: (integrand, sampler, params): the randomized, per-pixel-independent samplers of
#: configs/integrands.yaml on the integrands whose class has a declared theory.
CASES = (
    ("gaussian-2d", "random", {}),
    ("disk-2d", "random", {}),
    ("gaussian-2d", "stratified", {}),
    ("disk-2d", "stratified", {}),
    ("halfplane-2d", "stratified", {}),
    ("gaussian-2d", "sobol", {}),
    ("product-4d", "sobol", {}),
    ("genz-oscillatory-4d", "sobol", {}),
    ("disk-2d", "sobol", {}),
    ("gaussian-2d", "halton", {"randomization": "owen"}),
    ("gaussian-2d", "pmj02", {}),
    ("gaussian-2d", "lattice", {}),
)
#: Wrong-claim cases: (integrand, sampler rendered, sampler whose declared rate is claimed).
WRONG = (
    ("gaussian-2d", "random", "stratified"),  # MC claimed to be jittered: -1 vs -2
    ("gaussian-2d", "stratified", "sobol"),  # jittered claimed to be a scrambled net: -2 vs <= -2.5
    ("disk-2d", "stratified", "random"),  # jittered with an edge claimed to be MC: -1.5 vs -1
    ("gaussian-2d", "sobol", "stratified"),  # a scrambled net claimed to be only jittered: <= -2.5 vs -2
    ("gaussian-2d", "halton", "sobol"),  # scrambled Halton (not a net) claimed to be a net: -2 vs <= -2.5
)
LEVELS = (4, 16, 64, 256, 1024)
SEEDS, PIXELS = 16, 16
DELTAS = (-1.0, -0.5, -0.25, 0.25, 0.5, 1.0)


def seed_set_mse(integrand: str, sampler: str, params: dict, seeds, levels=LEVELS, pixels: int = PIXELS):
    """Per-seed image MSE against the exact integral at each level: rows for :func:`fit_curves`.

    Nested samplers are evaluated once at the top level and each level is the mean of
    the pixel's first N values (bit for bit what a progressive run renders); the
    others are evaluated per level.
    """
    import samplers
    from harness.integrands import get_integrand

    f = get_integrand(integrand)
    side = int(round(math.sqrt(pixels)))
    nested = samplers.facts(sampler, params).nested
    rows = []
    pjson = json.dumps(params, sort_keys=True) if params else ""
    for seed in seeds:
        for spp in [max(levels)] if nested else levels:
            s = samplers.create(
                sampler, seed=int(seed), spp=spp, **samplers.with_image_size(sampler, params, side, side)
            )
            pix = np.repeat(np.arange(pixels, dtype=np.uint32), spp)
            idx = np.tile(np.arange(spp, dtype=np.uint32), pixels)
            v = f.func(s.sample_dims(pix, idx, list(range(f.dims))).astype(np.float64)).reshape(pixels, spp)
            for n in levels if nested else [spp]:
                # the image stores float32 pixels: the error is measured on them, as a run does
                est = v[:, :n].mean(axis=1).astype(np.float32).astype(np.float64)
                mse = float(np.mean((est - np.float32(f.integral)) ** 2))
                rows.append(
                    {
                        "scene": integrand,
                        "renderer": "analytic",
                        "sampler": sampler,
                        "sampler_params": pjson,
                        "label": sampler,
                        "spp": n,
                        "seed": int(seed),
                        "mse": mse,
                        "mse_corrected": mse,
                    }
                )
    return rows


def judge(rows, integrand: str, sampler: str, params: dict, levels=LEVELS) -> dict:
    """Both verdicts of one seed set (and the fitted interval)."""
    import pandas as pd

    from harness.integrands import get_integrand
    from harness.integrands.rates import declared_rate, rate_verdict
    from harness.stats.convergence import fit_curves

    f = get_integrand(integrand)
    conv = fit_curves(pd.DataFrame(rows), metrics=("mse",))
    c = conv.iloc[0]
    declared, det = declared_rate(sampler, params, f.kind)
    lo, hi = float(c["slope_lo"]), float(c["slope_hi"])
    verdict, _, acc = rate_verdict(declared, f.dims, lo, hi, min(levels), max(levels), det)
    return {
        "slope": float(c["slope"]),
        "lo": lo,
        "hi": hi,
        "accepted": acc,
        "report": verdict,
        "convergence": str(c["verdict"]),
    }


def _verdict_in(lo, hi, a_lo, a_hi) -> str:
    if hi < a_lo:
        return "faster than expected"
    if lo > a_hi:
        return "slower than expected"
    return "as expected"


def _ci(k: int, n: int) -> str:
    from scipy.stats import binomtest

    if n == 0:
        return "—"
    ci = binomtest(k, n).proportion_ci(method="exact")
    return f"{k}/{n} = {k / n:.3f} [{ci.low:.3f}, {ci.high:.3f}]"


def simulate(
    n_sets: int,
    cases=CASES,
    wrong=WRONG,
    levels=LEVELS,
    seed0: int = 1_000_000,
    seeds: int = SEEDS,
    pixels: int = PIXELS,
    deltas=DELTAS,
    progress=None,
) -> dict:
    """Run ``n_sets`` seed sets per case; returns counts (see :func:`format_table`).

    Seed set ``k`` of every case uses seeds ``seed0 + k * seeds ...`` (disjoint sets,
    none of them the seeds 0..15 of configs/integrands.yaml).
    """
    from harness.integrands import get_integrand
    from harness.integrands.rates import declared_rate

    out = {"n_sets": n_sets, "levels": list(levels), "seeds": seeds, "pixels": pixels, "cases": {}, "wrong": {}}
    fits = {}
    for integrand, sampler, params in cases:
        key = f"{integrand}/{sampler}" + (f" {json.dumps(params, sort_keys=True)}" if params else "")
        rec = {"report": {}, "convergence": {}, "slopes": [], "power": {str(d): 0 for d in deltas}}
        for k in range(n_sets):
            sd = range(seed0 + k * seeds, seed0 + (k + 1) * seeds)
            j = judge(seed_set_mse(integrand, sampler, params, sd, levels, pixels), integrand, sampler, params, levels)
            fits.setdefault((integrand, sampler), []).append(j)
            rec["report"][j["report"]] = rec["report"].get(j["report"], 0) + 1
            rec["convergence"][j["convergence"]] = rec["convergence"].get(j["convergence"], 0) + 1
            rec["slopes"].append(j["slope"])
            a_lo, a_hi = j["accepted"]
            for d in deltas:
                if _verdict_in(j["lo"], j["hi"], a_lo + d, a_hi + d) != "as expected":
                    rec["power"][str(d)] += 1
            if progress:
                progress(key, k)
        rec["accepted"] = list(j["accepted"]) if n_sets else None
        out["cases"][key] = rec
    for integrand, sampler, claimed in wrong:
        js = fits.get((integrand, sampler), [])
        f = get_integrand(integrand)
        declared, _ = declared_rate(claimed, {}, f.kind)
        from harness.integrands.rates import rate_verdict

        n_off = sum(
            rate_verdict(declared, f.dims, j["lo"], j["hi"], min(levels), max(levels))[0] != "as expected" for j in js
        )
        out["wrong"][f"{integrand}/{sampler} judged as {claimed}"] = {"detected": n_off, "n": len(js)}
    return out


def format_table(res: dict) -> str:
    """Markdown tables of :func:`simulate`'s counts (as quoted in docs/METHODS.md)."""
    n = res["n_sets"]
    lines = [
        f"{n} seed sets per case, {res['seeds']} seeds x {res['pixels']} pixels, N = "
        f"{', '.join(map(str, res['levels']))}; proportions with Clopper-Pearson 95 % intervals",
        "",
        "| case | mean slope (sd) | accepted | report: false verdicts | convergence.csv: false | curved |",
        "|---|---|---|---|---|---|",
    ]
    for key, r in res["cases"].items():
        s = np.asarray(r["slopes"], float)
        false_rep = n - r["report"].get("as expected", 0) - r["report"].get("no expectation", 0)
        conv = r["convergence"]
        curved = conv.get("inconclusive (curved)", 0)
        false_conv = n - conv.get("as expected", 0) - curved
        acc = r["accepted"]
        lines.append(
            f"| {key} | {s.mean():+.3f} ({s.std(ddof=1) if len(s) > 1 else 0:.3f}) | "
            f"[{acc[0]:+.2f}, {acc[1]:+.2f}] | {_ci(false_rep, n)} | {_ci(false_conv, n)} | "
            f"{_ci(curved, n)} |"
        )
    deltas = list(next(iter(res["cases"].values()))["power"]) if res["cases"] else []
    lines += [
        "",
        "Power against a declared rate off by delta (accepted range shifted by delta):",
        "",
        "| case | " + " | ".join(f"delta {float(d):+g}" for d in deltas) + " |",
        "|---|" + "---|" * len(deltas),
    ]
    for key, r in res["cases"].items():
        lines.append(f"| {key} | " + " | ".join(f"{r['power'][d] / n:.2f}" for d in deltas) + " |")
    lines += ["", "| wrong claim | detected (verdict not 'as expected') |", "|---|---|"]
    for key, w in res["wrong"].items():
        lines.append(f"| {key} | {_ci(w['detected'], w['n'])} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harness.studies.verdict_sim", description=__doc__.split("\n")[0])
    ap.add_argument("--sets", type=int, default=100, help="seed sets per case (default 100)")
    ap.add_argument("--json", help="also write the counts to this JSON file")
    a = ap.parse_args(argv)
    if a.sets < 1:
        print("verdict_sim: --sets must be >= 1", file=sys.stderr)
        return 2
    t = time.perf_counter()
    res = simulate(a.sets, progress=lambda key, k: print(f"\r{key}: {k + 1}/{a.sets}", end="", file=sys.stderr))
    print(file=sys.stderr)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=1)
    print(format_table(res))
    print(f"\n({time.perf_counter() - t:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
