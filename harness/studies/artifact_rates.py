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


#: ``--blue-noise``: samplers whose error is blue (negatively correlated between
#: neighbouring pixels), measured with the same method: how often the flags fire and
#: which kind (:func:`harness.metrics.artifacts.artifact_kind`) they call it
BLUE_NOISE = (
    ("zsobol", {}),
    ("sobol", {"dither": "blue_noise"}),
    ("pmj02bn", {"dither": "blue_noise"}),
    ("pmj02bn", {}),
    ("padded_sobol", {}),
)


def flag_of(renderer, scene, ref, sampler, spp, seed, params=None) -> tuple[bool, float]:
    """Artifact flag and ``artifact_p`` of one render, as its results row has them."""
    st = stats_of(renderer, scene, ref, sampler, spp, seed, params)
    return bool(st["artifact_flag"]), float(st["artifact_p"])


def stats_of(renderer, scene, ref, sampler, spp, seed, params=None) -> dict:
    """:func:`harness.metrics.artifacts.artifact_stats` of one render (as its row has them)."""
    import samplers
    from harness.metrics import artifacts
    from harness.metrics.error import independent_sigma

    params = samplers.with_image_size(sampler, params or {}, scene.camera.width, scene.camera.height)
    img = renderer.render(scene, sampler, params, spp, seed)
    err = artifacts.error_image(img, ref)
    return artifacts.artifact_stats(err, seed=seed, keep_null=False, sigma=independent_sigma(ref))


def measure(
    scenes=None,
    levels=LEVELS,
    random_seeds=RANDOM_SEEDS,
    fixed_seeds=FIXED_SEEDS,
    resolution: int = 32,
    threads: int = 1,
    progress=None,
    blue_noise: bool = False,
) -> list[dict]:
    """Rows ``{sampler, scene, spp, renders, flagged}`` for random, fixed and halton_fixed
    (and, with ``blue_noise``, :data:`BLUE_NOISE` at ``fixed_seeds`` seeds, with
    ``structured`` and ``blue`` counts of the split verdict)."""
    from harness.renderers import get_renderer
    from harness.scenes import load_scene

    r = get_renderer("embree", threads=threads)
    out = []
    for name in scenes or SCENES:
        scene = load_scene(name, resolution=(resolution, resolution))
        ref = reference(r, scene)
        for sampler, n in (("random", random_seeds), ("fixed", fixed_seeds), ("halton_fixed", 1)):
            for spp in levels:
                flags = [flag_of(r, scene, ref, sampler, spp, 100 + s)[0] for s in range(n)]
                row = dict(sampler=sampler, scene=name, spp=spp, renders=n, flagged=int(sum(flags)))
                out.append(row)
                if progress:
                    progress(row)
        for sampler, params in BLUE_NOISE if blue_noise else ():
            label = sampler + "".join(f" {k}={v}" for k, v in params.items())
            for spp in levels:
                kinds = [
                    stats_of(r, scene, ref, sampler, spp, 100 + s, params)["artifact_kind"] for s in range(fixed_seeds)
                ]
                row = dict(
                    sampler=label,
                    scene=name,
                    spp=spp,
                    renders=len(kinds),
                    flagged=sum(k != "none" for k in kinds),
                    structured=kinds.count("structured"),
                    blue=kinds.count("blue noise"),
                )
                out.append(row)
                if progress:
                    progress(row)
    return out


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m harness.studies.artifact_rates", description=__doc__.splitlines()[0])
    ap.add_argument("--random-seeds", type=int, default=RANDOM_SEEDS)
    ap.add_argument("--fixed-seeds", type=int, default=FIXED_SEEDS)
    ap.add_argument("--scenes", default=",".join(SCENES), help="comma-separated built-in scenes, or 'all'")
    ap.add_argument(
        "--blue-noise",
        action="store_true",
        help="also the blue-noise samplers (zsobol, dithered sobol/pmj02bn, pmj02bn, padded_sobol) "
        "at --fixed-seeds seeds, with the structured / blue-noise split",
    )
    args = ap.parse_args(argv)
    if args.scenes == "all":
        from harness.scenes import builtin_names

        scenes = list(builtin_names())
    else:
        scenes = args.scenes.split(",")
    rows = measure(
        scenes=scenes,
        random_seeds=args.random_seeds,
        fixed_seeds=args.fixed_seeds,
        progress=lambda r: print(r, flush=True),
        blue_noise=args.blue_noise,
    )
    print("| sampler | scene | " + " | ".join(f"{s} spp" for s in LEVELS) + " | all |")
    print("|---|---|" + "---|" * (len(LEVELS) + 1))
    for sampler in dict.fromkeys(r["sampler"] for r in rows):
        for scene in sorted({r["scene"] for r in rows}):
            cells = [r for r in rows if r["sampler"] == sampler and r["scene"] == scene]
            tot = sum(c["flagged"] for c in cells), sum(c["renders"] for c in cells)
            if not cells:
                continue
            split = (
                f", structured {sum(c['structured'] for c in cells)}, blue noise {sum(c['blue'] for c in cells)}"
                if "blue" in cells[0]
                else ""
            )
            print(
                f"| {sampler} | {scene} | "
                + " | ".join(f"{c['flagged']}/{c['renders']}" for c in cells)
                + f" | {tot[0]}/{tot[1]} ({100 * tot[0] / tot[1]:.1f} %{split}) |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
