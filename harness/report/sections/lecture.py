"""The lecture's figure: stratified, Halton/QMC and one fixed random sequence side by side.

Shown when the run has stratified, a randomized and an unrandomized Halton and
``fixed`` (``random`` joins as the Monte Carlo baseline when present): at the spp level
nearest the lecture's 10 paths per pixel, the same crop of each render at one exposure
over its signed luminance error on one colour scale (PNG images, no plot).
"""

from __future__ import annotations

import numpy as np

from .. import images as imgs
from ..fmt import e, slug

ID = "lecture"
TITLE = "The lecture's figure"


def lecture_samplers(b) -> list[tuple[str, str]]:
    """``(label, role)`` of the seed lecture's comparison, or [] when the run lacks one of them."""
    roles = {}
    for lab in b.labels:
        try:
            name, params = b.run.sampler_of(lab)
        except (IndexError, KeyError):
            continue
        if name == "halton":
            role = "QMC, unrandomized" if params.get("randomization") == "none" else "QMC, randomized"
        else:
            role = {
                "random": "independent (MC)",
                "stratified": "stratified",
                "halton_fixed": "QMC, unrandomized",
                "fixed": "fixed random sequence",
            }.get(name)
        if role and role not in roles.values():
            roles[lab] = role
    need = {"stratified", "QMC, randomized", "QMC, unrandomized", "fixed random sequence"}
    if not need <= set(roles.values()):
        return []
    order = ["independent (MC)", "stratified", "QMC, randomized", "QMC, unrandomized", "fixed random sequence"]
    return sorted(roles.items(), key=lambda kv: order.index(kv[1]))


def applies(b) -> bool:
    return bool(lecture_samplers(b))


def build(b) -> str:
    chosen = lecture_samplers(b)
    spp = min(b.spps, key=lambda n: abs(np.log(n / 10.0)))  # the lecture's 10 paths per pixel
    bar = imgs.colorbar_png(b.out / "colorbar.png")
    figs = []
    for renderer in b.renderers:
        for scene in b.scenes:
            if not len(b.rows_of(scene, renderer)):
                continue  # a pair the run does not render (an integrand on embree, say)
            ref, _ = b.reference(scene, renderer)
            if ref is None:
                b.plot_missing(f"{scene} · {renderer}", "no reference image: the figure's error maps need it")
                continue
            exposure = imgs.auto_exposure(ref)
            cy, cx, cs = imgs.crop_window(ref, frac=0.5)
            up = max(1, -(-150 // cs))
            cols = []
            for lab, role in chosen:
                p = b.image_path(scene, renderer, lab, spp, b.seed0)
                if p is None:
                    continue
                img = b.exr(p)
                err = imgs.signed_error(img[cy : cy + cs, cx : cx + cs], ref[cy : cy + cs, cx : cx + cs])
                rmse = float(np.sqrt(np.mean((img.astype(np.float64) - ref) ** 2)))
                cols.append((lab, role, img[cy : cy + cs, cx : cx + cs], err, rmse))
            if len(cols) < 2:
                continue
            scale = float(np.percentile(np.concatenate([np.abs(c[3]).ravel() for c in cols]), 99)) or 1.0
            tag = slug(scene, renderer)
            head, crops, errs = [], [], []
            for lab, role, crop, err, rmse in cols:
                c = imgs.preview(b.out / f"lecture-{tag}-{slug(lab)}.png", crop, exposure, upscale=up)
                m = imgs.error_map(
                    b.out / f"lecture-{tag}-{slug(lab)}-err.png",
                    np.repeat(np.repeat(err, up, axis=0), up, axis=1),
                    scale,
                )
                head.append(f'<th>{e(lab)}<br><span class="small">{e(role)}</span></th>')
                crops.append(f'<td><img class="lect" src="{b.rel(c)}" alt="{e(lab)} crop"></td>')
                errs.append(
                    f'<td><img class="lect" src="{b.rel(m)}" alt="{e(lab)} error"><br>'
                    f'<span class="small">RMSE {rmse:.3g}</span></td>'
                )
            flagged = []
            if "artifact_flag" in b.res.columns:
                for lab, _ in chosen:
                    sub = b.subset(scene, renderer, lab)
                    sub = sub[sub["spp"] == spp]
                    if len(sub) and sub["artifact_flag"].any():
                        flagged.append(f"{lab} ({int(sub['artifact_flag'].sum())}/{len(sub)} seeds)")
            fl = (
                f" The run's artifact test flags the error of {', '.join(flagged)} as structured."
                if flagged
                else " The run's artifact test flags none of them."
            )
            figs.append(
                f'<figure class="lecture"><b>{e(scene)} · {e(renderer)} · {spp} paths per pixel (seed '
                f"{b.seed0}), crop x={cx} y={cy} {cs}×{cs} px, exposure {exposure:+.1f} EV</b>"
                f'<table class="lecture"><thead><tr>{"".join(head)}</tr></thead><tbody>'
                f"<tr>{''.join(crops)}</tr><tr>{''.join(errs)}</tr></tbody></table>"
                f"<figcaption>Top: the same crop of each render at one exposure; bottom: its signed "
                f"luminance error against the reference on one colour scale (±{scale:.2g} "
                f'<img src="{b.rel(bar)}" alt="colour scale" class="cbar">), with the RMSE of the whole '
                f"image.{e(fl)}</figcaption></figure>"
            )
    return (
        '<p class="caption">The seed lecture\'s point, on this run: quasi-Monte Carlo points cover '
        "the path space more evenly than independent ones, so Halton and stratified sampling leave less "
        "error than random sampling at the same number of paths; but an unrandomized sequence, or one "
        "random sequence reused in every pixel, is the same in every pixel, so its error is not noise "
        "but a regular pattern that repeats across the image — which the eye finds far more "
        "objectionable than noise, and which more seeds do not average away.</p>" + "".join(figs)
    )
