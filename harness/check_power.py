"""Power and level of `samplerbench check`, measured on real renders with injected regressions.

``python -m harness.check_power`` renders a small study (the in-repo tracer,
``checker-plane`` at 16^2, samplers ``random``, ``stratified``, ``sobol``, spp 4-16,
8 seeds, one cached reference), writes a baseline from seeds 0-7, then checks
reseeded runs against it -- unchanged code (the level: how often a seed-only change
fails) and three injected regressions, each done by rendering with a wrapped sampler
(the sampler module is not edited):

``stratified-is-random``
    the ``stratified`` curve is rendered with ``random`` (same seed);
``every-sample-twice``
    every sampler's sample index ``i`` becomes ``i // 2`` (half the sample budget);
``sobol-no-owen``
    ``sobol`` with its per-dimension Owen scrambling removed (the per-pixel index
    shuffle kept).

It prints the table quoted in README.md and docs/METHODS.md: for each condition the
share of runs whose check fails (exit 1).  The study uses exactly the check's code path
(:func:`harness.convergence.fit_curves`, :func:`harness.check.compare`) on rows computed
as the runner computes them (squared-error columns, studentized artifact statistics).
``tests/test_check_power.py`` runs a reduced version.
"""
from __future__ import annotations

import numpy as np

SCENE = "checker-plane"
RESOLUTION = 16
SAMPLERS = ("random", "stratified", "sobol")
LEVELS = (4, 8, 16)
SEEDS = 8
REF_BATCHES, REF_SPP, REF_SEED = 8, 512, 1_000_000
METRICS = ("mse_corrected", "mse")
VERSIONS = {"samplerbench": "study", "renderers": {"embree": "study"}}
INJECTIONS = ("none", "stratified-is-random", "every-sample-twice", "sobol-no-owen")


def _register_injected():
    """Register the wrapped samplers (idempotent); returns {injection: {label: sampler name}}."""
    import samplers
    from samplers.base import _REGISTRY
    from samplers._hash import hash2, hash4, reverse_bits32
    from samplers.sobol import _PAD_SALT, _SHUF_SALT, SobolSampler
    from samplers.sobol_core import float_of_reversed, laine_karras, lookup_reversed

    def twice(cls):
        class Twice(cls):
            """Every sample index used twice: ``i -> i // 2``."""

            # a sampler's _sample_dims may call its _sample: halve the index once
            _halved = False

            def _sample(self, xp, pixel, index, dim):
                return self._once(super()._sample, xp, pixel, index, dim)

            def _sample_dims(self, xp, pixel, index, dims):
                return self._once(super()._sample_dims, xp, pixel, index, dims)

            def _once(self, fn, xp, pixel, index, arg):
                if self._halved:
                    return fn(xp, pixel, index, arg)
                self._halved = True
                try:
                    return fn(xp, pixel, index >> 1, arg)
                finally:
                    self._halved = False

        return Twice

    class SobolNoOwen(SobolSampler):
        """Sobol' with the per-pixel index shuffle but no per-dimension scrambling."""

        def _sample(self, xp, pixel, index, dim):
            return self._sample_dims(xp, pixel, index, [int(dim)])[0]

        def _sample_dims(self, xp, pixel, index, dims):
            seed = xp.opaque(self.seed)
            shuf = hash2(seed ^ _SHUF_SALT, pixel)
            y = laine_karras(reverse_bits32(index), shuf)             # = reverse(i')
            out = []
            for dim in dims:
                if dim >= self.max_dims:
                    out.append(xp.to_float(hash4(seed ^ _PAD_SALT, xp.asuint(dim), pixel, index)))
                else:
                    out.append(float_of_reversed(xp, lookup_reversed(xp, y, dim)))   # sobol(i'), unscrambled
            return out

    names = {}
    for s in SAMPLERS:
        n = f"{s}__twice"
        if n not in _REGISTRY:
            samplers.register(n)(twice(samplers.get_class(s)))
        names[s] = n
    if "sobol__noowen" not in _REGISTRY:
        samplers.register("sobol__noowen")(SobolNoOwen)
    return {"none": {}, "stratified-is-random": {"stratified": "random"}, "every-sample-twice": names,
            "sobol-no-owen": {"sobol": "sobol__noowen"}}


class Study:
    """The renderer, scene and reference of the study (built once)."""

    def __init__(self, threads: int = 1):
        from harness.metrics import Reference
        from harness.renderers import get_renderer
        from harness.scenes import load_scene

        self.renderer = get_renderer("embree", threads=threads)
        self.scene = load_scene(SCENE, resolution=(RESOLUTION, RESOLUTION))
        imgs = [self.renderer.render(self.scene, "random", {}, REF_SPP // REF_BATCHES, REF_SEED + b)
                for b in range(REF_BATCHES)]
        ref = Reference.from_batches(imgs, spp=REF_SPP // REF_BATCHES)
        # as the runner has it: channel variances only
        self.reference = Reference(mean=ref.mean, var_of_mean=ref.var_of_mean, spp=ref.spp, batches=ref.batches)
        self.injected = _register_injected()

    def rows(self, seeds, injection: str = "none"):
        """Results rows of one run (pandas DataFrame)."""
        import pandas as pd

        from harness.metrics import artifacts, error_columns
        from harness.metrics.error import independent_sigma

        sigma = independent_sigma(self.reference)
        swap = self.injected[injection]
        out = []
        for label in SAMPLERS:
            name = swap.get(label, label)
            for seed in seeds:
                for spp in LEVELS:
                    img = self.renderer.render(self.scene, name, {}, spp, seed)
                    row = error_columns(img, self.reference)
                    row.pop("tiles")
                    st = artifacts.artifact_stats(artifacts.error_image(img, self.reference), seed=seed,
                                                  keep_null=False, sigma=sigma)
                    out.append(dict(scene=SCENE, renderer="embree", label=label, sampler=label, sampler_params="",
                                    spp=spp, seed=int(seed), artifact_p=st["artifact_p"],
                                    artifact_flag=st["artifact_flag"], **row))
        return pd.DataFrame(out)


def baseline_doc(rows) -> dict:
    from harness.check import KIND, SCHEMA_VERSION, curves_of_table, levels_of_table
    from harness.convergence import fit_curves

    conv = fit_curves(rows, metrics=METRICS)
    return {"version": SCHEMA_VERSION, "kind": KIND, "versions": VERSIONS, "curves": curves_of_table(conv),
            "levels": levels_of_table(rows)}


def check(baseline: dict, rows):
    """The comparisons of one run against the baseline; (failed, failing items)."""
    from harness.check import compare, curves_of_table, levels_of_table
    from harness.convergence import fit_curves

    conv = fit_curves(rows, metrics=METRICS)
    comps = compare(baseline, curves_of_table(conv), levels_of_table(rows), VERSIONS)
    bad = [f"{c.mark}{'/'.join(map(str, c.key))}:{c.test}" for c in comps if c.failed]
    return bool(bad), bad


def measure(runs: dict, seed_base: int = 1000, progress=None) -> list[dict]:
    """``runs``: {injection: number of reseeded runs}.  Rows of the power table."""
    study = Study()
    base = baseline_doc(study.rows(range(SEEDS)))
    out = []
    k = 0
    for inj, n in runs.items():
        fails, reasons = 0, {}
        for _ in range(n):
            seeds = range(seed_base + SEEDS * k, seed_base + SEEDS * (k + 1))
            k += 1
            failed, bad = check(base, study.rows(seeds, inj))
            fails += failed
            for b in bad:
                what = b.split(":")[-1]
                reasons[what] = reasons.get(what, 0) + 1
            if progress:
                progress(inj, failed, bad)
        out.append(dict(injection=inj, runs=n, failed=fails, share=fails / n if n else float("nan"),
                        reasons=reasons))
    return out


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed-only", type=int, default=100, help="reseeded runs of unchanged code")
    ap.add_argument("--injected", type=int, default=20, help="reseeded runs of each injected regression")
    args = ap.parse_args(argv)
    # injected regressions first: each needs its >= 20 runs; the seed-only runs follow
    runs = {**{i: args.injected for i in INJECTIONS[1:]}, "none": args.seed_only}
    rows = measure(runs, progress=lambda inj, f, bad: print(inj, "FAIL" if f else "pass", bad[:4], flush=True))
    print(f"\n{SCENE} {RESOLUTION}^2, {', '.join(SAMPLERS)}, spp {LEVELS}, {SEEDS} seeds per run")
    print("| change | runs | check failed (exit 1) | failing tests (count over runs) |")
    print("|---|---|---|---|")
    for r in rows:
        name = "seeds only (no change)" if r["injection"] == "none" else r["injection"]
        why = ", ".join(f"{k} {v}" for k, v in sorted(r["reasons"].items())) or "—"
        print(f"| {name} | {r['runs']} | {r['failed']}/{r['runs']} ({100 * r['share']:.0f} %) | {why} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
