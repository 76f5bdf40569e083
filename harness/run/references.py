"""Converged references: combining batch images into a cache entry, and their agreement.

A reference is the renderer's independent sampler at ``reference.spp`` spp, rendered
as ``B`` batches with independent seeds (:class:`~harness.run.jobs.ReferenceBatchJob`).
When all batches exist, :func:`combine_reference` writes the mean, the
variance-of-the-mean image (sample variance of the batch means / B, the batch-means
estimator [1]_) and the mean of the odd-numbered batches (relMSE's independent
denominator, :func:`harness.metrics.error.relmse_columns`) into ``<cache>/references/<cache_hash>``; :func:`write_agreement`
compares the references of each scene's renderers.

References
----------
.. [1] G. S. Fishman, "Monte Carlo: Concepts, Algorithms, and Applications",
   Springer 1996, section 6.6 (batch means).
"""

from __future__ import annotations

from pathlib import Path

from harness import store
from harness.run.plan import Plan, ReferencePlan


def combine_reference(rp: ReferencePlan, cache_dir: Path) -> dict:
    """Mean and variance-of-the-mean of the batch images -> cache entry; returns its meta."""
    from harness.images import read_exr, write_exr
    from harness.metrics import Reference

    imgs, nan = [], 0
    meta0 = {}
    for j in rp.jobs:
        side = store.verify(j.out)
        if side is None:
            raise RuntimeError(f"reference batch {j.out} does not verify")
        px, meta0 = read_exr(j.out)
        imgs.append(px)
        nan += int(side.get("nan_count", 0))
    # batch-means estimator of Var[mean]: sample variance of the B batch means / B
    ref = Reference.from_batches(imgs, spp=rp.spp // rp.batches)
    mean, var = ref.mean, ref.var_of_mean
    paths = store.cache_reference_paths(cache_dir, rp.cache_hash)
    md = {
        k: meta0.get(k)
        for k in ("scene", "scene_hash", "renderer", "renderer_version", "max_depth", "rr_depth", "width", "height")
    }
    md.update(spp=rp.spp, batches=rp.batches, kind="reference")
    write_exr(paths["mean"], mean, {**md, "image": "mean"})
    write_exr(paths["var"], var, {**md, "image": "var_of_mean"})
    # the odd-numbered batches' mean: relMSE's independent denominator
    write_exr(paths["half"], ref.half_mean, {**md, "image": "half_mean", "half_batches": ref.half_batches})
    # "key" on disk is the cache hash (the file's name)
    meta = {
        "key": rp.cache_hash,
        "spp": rp.spp,
        "batches": rp.batches,
        "nan_count": nan,
        "mean_sha256": store.sha256_file(paths["mean"]),
        "var_sha256": store.sha256_file(paths["var"]),
        "half_sha256": store.sha256_file(paths["half"]),
        "half_batches": ref.half_batches,
        "batch_seeds": [j.seed for j in rp.jobs],
        "sampler": rp.jobs[0].sampler.name,
        **md,
    }
    store.write_json_atomic(paths["meta"], meta)
    return meta


def write_agreement(p: Plan) -> Path | None:
    """``reference_agreement.csv``: every pair of renderer references of each scene.

    One row per pair (:func:`harness.metrics.agreement.reference_agreement`); skipped
    when the references are those of the table already there (a cached rerun).
    """
    rows = []
    by_scene: dict = {}
    for (scene, _), rp in p.refs.items():
        if rp.meta:
            by_scene.setdefault(scene, []).append(rp)
    inputs = sorted(
        [sk, rp.renderer, rp.meta["mean_sha256"], rp.meta["var_sha256"]] for sk, rps in by_scene.items() for rp in rps
    )
    out = p.run_dir / "reference_agreement.csv"
    stamp = p.run_dir / ".agreement.json"
    if store.up_to_date(stamp, inputs, [out]):
        return out
    import pandas as pd

    from harness.images import read_exr
    from harness.metrics import Reference
    from harness.metrics.agreement import reference_agreement

    for sk, rps in sorted(by_scene.items()):
        rps = sorted(rps, key=lambda r: r.renderer)
        for i in range(len(rps)):
            for k in range(i + 1, len(rps)):
                a, b = rps[i], rps[k]
                refs = []
                for rp in (a, b):
                    pth = store.cache_reference_paths(p.cache_dir, rp.cache_hash)
                    refs.append(
                        Reference(
                            mean=read_exr(pth["mean"])[0],
                            var_of_mean=read_exr(pth["var"])[0],
                            spp=rp.spp // rp.batches,
                            batches=rp.batches,
                        )
                    )
                rows.append(reference_agreement(refs[0], refs[1], sk, a.renderer, b.renderer))
    if not rows:
        return None
    store.write_csv_atomic(out, pd.DataFrame(rows))
    store.write_stamp(stamp, inputs, [out])
    return out
