"""Power and level of `samplerbench check`, measured on real renders with injected regressions.

``python -m harness.studies.check_power`` renders a small study with ci.yaml's kinds of curve
(:data:`CURVES`: the in-repo tracer on ``checker-plane`` at 16^2 with ``random`` and
``stratified`` at 4-16 spp; the analytic renderer on ``gaussian-2d`` and ``disk-2d`` at
16^2 with ``random``, ``stratified`` and ``sobol`` at 4-64 spp, exact references;
8 seeds, one cached tracer reference), writes a baseline from seeds 0-7, then checks
reseeded runs against it -- unchanged code (the level: how often a seed-only change
fails) and three injected regressions:

``stratified-is-random``
    the ``stratified`` curve is rendered with ``random`` (same seed);
``every-sample-twice``
    every sampler's sample index ``i`` becomes ``i // 2`` (half the sample budget);
``sobol-no-owen``
    ``sobol`` with ``scramble: false`` (the sampler's own switch: per-pixel index
    shuffle kept, per-dimension Owen scrambling off).

It prints the table quoted in docs/CI.md and docs/METHODS.md: for each condition the
share of runs whose check fails (exit 1).  The study uses exactly the check's code path
(:func:`harness.stats.convergence.fit_curves`, :func:`harness.stats.check.compare`) on rows computed
as the runner computes them (squared-error columns, studentized artifact statistics).
``tests/test_check_power.py`` tests the injected samplers (without rendering); the study
itself (~1 min per reseeded run on one core) is run by hand.
"""

from __future__ import annotations

import numpy as np

#: (renderer, scene, resolution, samplers, spp levels): ci.yaml's kinds of curve, smaller.
#: ``sobol`` runs on the analytic integrands only, as in ci.yaml: on a path-traced scene
#: at 4-16 spp its Owen scramble changes little, on a smooth integrand it sets the rate.
CURVES = (
    ("embree", "checker-plane", 16, ("random", "stratified"), (4, 8, 16)),
    ("analytic", "gaussian-2d", 16, ("random", "stratified", "sobol"), (4, 8, 16, 32, 64)),
    ("analytic", "disk-2d", 16, ("random", "stratified", "sobol"), (4, 8, 16, 32, 64)),
)
SAMPLERS = ("random", "stratified", "sobol")
SEEDS = 8
REF_BATCHES, REF_SPP, REF_SEED = 8, 512, 1_000_000
METRICS = ("mse_corrected", "mse")
VERSIONS = {"samplerbench": "study", "renderers": {"embree": "study", "analytic": "study"}}
INJECTIONS = ("none", "stratified-is-random", "every-sample-twice", "sobol-no-owen")


def _register_injected():
    """Register the wrapped samplers (idempotent).

    Returns {injection: {label: (sampler name, params)}}; labels not listed render as
    themselves with no params.
    """
    import samplers
    from samplers.base import _REGISTRY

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

    names = {}
    for s in SAMPLERS:
        n = f"{s}__twice"
        if n not in _REGISTRY:
            samplers.register(n)(twice(samplers.get_class(s)))
        names[s] = (n, {})
    return {
        "none": {},
        "stratified-is-random": {"stratified": ("random", {})},
        "every-sample-twice": names,
        # the sampler module's own switch: per-pixel index shuffle kept, Owen scramble off
        "sobol-no-owen": {"sobol": ("sobol", {"scramble": False})},
    }


class Study:
    """The renderers, scenes and references of the study (built once)."""

    def __init__(self, threads: int = 1):
        from harness.integrands import resolve
        from harness.metrics import Reference
        from harness.renderers import get_renderer
        from harness.renderers.analytic import Film, IntegrandScene
        from harness.scenes import load_scene

        self.renderers = {
            "embree": get_renderer("embree", threads=threads),
            "analytic": get_renderer("analytic", threads=threads),
        }
        self.scenes, self.references = {}, {}
        for rname, scene, res, _, _ in CURVES:
            r = self.renderers[rname]
            if rname == "analytic":
                f = resolve(scene)
                sc = IntegrandScene(name=f.name, source=f.source, integrand=f, camera=Film(res, res))
                exact = np.full((res, res, 3), f.integral, dtype=np.float32)
                ref = Reference(mean=exact, var_of_mean=np.zeros_like(exact), spp=0, batches=0)
            else:
                sc = load_scene(scene, resolution=(res, res))
                imgs = [r.render(sc, "random", {}, REF_SPP // REF_BATCHES, REF_SEED + b) for b in range(REF_BATCHES)]
                full = Reference.from_batches(imgs, spp=REF_SPP // REF_BATCHES)
                # as the runner has it: channel variances only
                ref = Reference(mean=full.mean, var_of_mean=full.var_of_mean, spp=full.spp, batches=full.batches)
            self.scenes[scene], self.references[scene] = sc, ref
        self.injected = _register_injected()

    def rows(self, seeds, injection: str = "none"):
        """Results rows of one run (pandas DataFrame)."""
        import pandas as pd

        from harness.metrics import artifacts, error_columns
        from harness.metrics.error import independent_sigma

        swap = self.injected[injection]
        out = []
        for rname, scene, _, labels, levels in CURVES:
            ref, sc, r = self.references[scene], self.scenes[scene], self.renderers[rname]
            sigma = independent_sigma(ref)
            for label in labels:
                name, params = swap.get(label, (label, {}))
                for seed in seeds:
                    for spp in levels:
                        img = r.render(sc, name, params, spp, seed)
                        row = error_columns(img, ref)
                        row.pop("tiles")
                        st = artifacts.artifact_stats(
                            artifacts.error_image(img, ref), seed=seed, keep_null=False, sigma=sigma
                        )
                        out.append(
                            dict(
                                scene=scene,
                                renderer=rname,
                                label=label,
                                sampler=label,
                                sampler_params="",
                                spp=spp,
                                seed=int(seed),
                                artifact_p=st["artifact_p"],
                                artifact_flag=st["artifact_flag"],
                                **row,
                            )
                        )
        return pd.DataFrame(out)


def baseline_doc(rows) -> dict:
    from harness.stats.check import KIND, SCHEMA_VERSION, curves_of_table, levels_of_table
    from harness.stats.convergence import fit_curves

    conv = fit_curves(rows, metrics=METRICS)
    return {
        "version": SCHEMA_VERSION,
        "kind": KIND,
        "versions": VERSIONS,
        "curves": curves_of_table(conv),
        "levels": levels_of_table(rows),
    }


def check(baseline: dict, rows):
    """The comparisons of one run against the baseline; (failed, failing items)."""
    from harness.stats.check import compare, curves_of_table, levels_of_table
    from harness.stats.convergence import fit_curves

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
        out.append(dict(injection=inj, runs=n, failed=fails, share=fails / n if n else float("nan"), reasons=reasons))
    return out


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m harness.studies.check_power", description=__doc__.splitlines()[0])
    ap.add_argument("--seed-only", type=int, default=100, help="reseeded runs of unchanged code")
    ap.add_argument("--injected", type=int, default=20, help="reseeded runs of each injected regression")
    ap.add_argument("--seed-base", type=int, default=1000, help="first seed of the reseeded runs")
    ap.add_argument("--only", choices=INJECTIONS, action="append", help="run only these conditions")
    args = ap.parse_args(argv)
    # injected regressions first: each needs its >= 20 runs; the seed-only runs follow
    runs = {**{i: args.injected for i in INJECTIONS[1:]}, "none": args.seed_only}
    if args.only:
        runs = {k: v for k, v in runs.items() if k in args.only}
    rows = measure(
        runs,
        seed_base=args.seed_base,
        progress=lambda inj, f, bad: print(inj, "FAIL" if f else "pass", bad[:4], flush=True),
    )
    print()
    for rname, scene, res, labels, levels in CURVES:
        print(f"{rname} {scene} {res}^2: {', '.join(labels)}, spp {levels}")
    print(f"{SEEDS} seeds per run")
    print("| change | runs | check failed (exit 1) | failing tests (count over runs) |")
    print("|---|---|---|---|")
    for r in rows:
        name = "seeds only (no change)" if r["injection"] == "none" else r["injection"]
        why = ", ".join(f"{k} {v}" for k, v in sorted(r["reasons"].items())) or "—"
        print(f"| {name} | {r['runs']} | {r['failed']}/{r['runs']} ({100 * r['share']:.0f} %) | {why} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
