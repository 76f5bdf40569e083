"""Measured false-flag rate and power of the artifact flags on real renders.

``python -m harness.studies.artifact_rates`` renders every built-in scene at 32^2 with
the in-repo tracer -- ``random`` (independent: every flag is a false positive),
``fixed`` (one random sequence in every pixel) and ``halton_fixed`` (one unrandomized
Halton sequence in every pixel: seed-independent, so one render per level) at 1-16 spp
-- and prints the share of renders flagged per (sampler, scene, spp), the table quoted
in docs/METHODS.md, with the targets: random <= 1 % of >= 500 renders, fixed and
halton_fixed >= 95 % in every cell.  ``tests/test_artifact_rates.py`` runs the same code
at a CI size (1, 4, 16 spp; 8 random and 6 fixed seeds per cell).

The flags are those of the results rows: :func:`harness.metrics.artifacts.artifact_stats`
on the error against a reference of independent batches, studentized by that
reference's per-pixel variance, permutation null, Holm over the five statistics.
"""
from __future__ import annotations

LEVELS = (1, 2, 4, 8, 16)
#: the "three built-in scenes" of the targets (the built-ins that existed when they were
#: set); ``--scenes`` measures the others (``harness.scenes.builtin_names()``) too
SCENES = ("checker-plane", "cornell-box", "soft-shadow")
#: seeds per (scene, spp) for random: 3 scenes x 5 levels x 34 = 510 renders
RANDOM_SEEDS = 34
FIXED_SEEDS = 20
#: reference: 8 independent batches of 256 spp (seeds far from the renders')
REF_BATCHES, REF_SPP, REF_SEED = 8, 256, 1_000_000


def reference(renderer, scene):
    """The reference the rows would use: independent batches -> mean and variance."""
    from harness.metrics import Reference

    imgs = [renderer.render(scene, "random", {}, REF_SPP, REF_SEED + b) for b in range(REF_BATCHES)]
    ref = Reference.from_batches(imgs, spp=REF_SPP)
    # a run folder's reference has only the channel variances (EXR); use the same
    return Reference(mean=ref.mean, var_of_mean=ref.var_of_mean, spp=ref.spp, batches=ref.batches)


def flag_of(renderer, scene, ref, sampler, spp, seed) -> tuple[bool, float]:
    """Artifact flag and ``artifact_p`` of one render, as its results row has them."""
    from harness.metrics import artifacts
    from harness.metrics.error import independent_sigma

    img = renderer.render(scene, sampler, {}, spp, seed)
    err = artifacts.error_image(img, ref)
    st = artifacts.artifact_stats(err, seed=seed, keep_null=False, sigma=independent_sigma(ref))
    return bool(st["artifact_flag"]), float(st["artifact_p"])


def measure(scenes=None, levels=LEVELS, random_seeds=RANDOM_SEEDS, fixed_seeds=FIXED_SEEDS,
            resolution: int = 32, threads: int = 1, progress=None) -> list[dict]:
    """Rows ``{sampler, scene, spp, renders, flagged}`` for random, fixed and halton_fixed."""
    from harness.renderers import get_renderer
    from harness.scenes import load_scene

    r = get_renderer("embree", threads=threads)
    out = []
    for name in (scenes or SCENES):
        scene = load_scene(name, resolution=(resolution, resolution))
        ref = reference(r, scene)
        for sampler, n in (("random", random_seeds), ("fixed", fixed_seeds), ("halton_fixed", 1)):
            for spp in levels:
                flags = [flag_of(r, scene, ref, sampler, spp, 100 + s)[0] for s in range(n)]
                row = dict(sampler=sampler, scene=name, spp=spp, renders=n, flagged=int(sum(flags)))
                out.append(row)
                if progress:
                    progress(row)
    return out


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m harness.studies.artifact_rates", description=__doc__.splitlines()[0])
    ap.add_argument("--random-seeds", type=int, default=RANDOM_SEEDS)
    ap.add_argument("--fixed-seeds", type=int, default=FIXED_SEEDS)
    ap.add_argument("--scenes", default=",".join(SCENES),
                    help="comma-separated built-in scenes, or 'all'")
    args = ap.parse_args(argv)
    if args.scenes == "all":
        from harness.scenes import builtin_names
        scenes = list(builtin_names())
    else:
        scenes = args.scenes.split(",")
    rows = measure(scenes=scenes, random_seeds=args.random_seeds, fixed_seeds=args.fixed_seeds,
                   progress=lambda r: print(r, flush=True))
    print("| sampler | scene | " + " | ".join(f"{s} spp" for s in LEVELS) + " | all |")
    print("|---|---|" + "---|" * (len(LEVELS) + 1))
    for sampler in ("random", "fixed", "halton_fixed"):
        for scene in sorted({r["scene"] for r in rows}):
            cells = [r for r in rows if r["sampler"] == sampler and r["scene"] == scene]
            tot = sum(c["flagged"] for c in cells), sum(c["renders"] for c in cells)
            print(f"| {sampler} | {scene} | " + " | ".join(f"{c['flagged']}/{c['renders']}" for c in cells)
                  + f" | {tot[0]}/{tot[1]} ({100 * tot[0] / tot[1]:.1f} %) |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
