"""Images: sampler x spp grid of renders, zoomed crops and signed error maps (seed 0), and the viewer.

Each cell: the render, its crop at the window of most gradient energy that no emitter
clips, and the signed luminance error against the reference with one colour scale per
spp column.  Clicking an image opens the viewer (:mod:`harness.report.viewer`), whose
per-(scene, renderer, spp) data files this section writes.
"""

from __future__ import annotations

import numpy as np

from .. import images as imgs, viewer
from ..fmt import e, fmt, slug

ID = "images"
TITLE = "Images"
MAX_GRID_COLUMNS = 5  # spp columns of the image grid (more would not fit a screen)


def grid_spps(b) -> list[int]:
    s = b.spps
    if len(s) <= MAX_GRID_COLUMNS:
        return s
    idx = np.unique(np.round(np.linspace(0, len(s) - 1, MAX_GRID_COLUMNS)).astype(int))
    return [s[i] for i in idx]


def build(b) -> str:
    parts = []
    spps = grid_spps(b)
    bar = imgs.colorbar_png(b.out / "colorbar.png")
    for scene in b.scenes:
        for renderer in b.renderers:
            ref, _ = b.reference(scene, renderer)
            paths = {(lab, n): b.image_path(scene, renderer, lab, n, b.seed0) for lab in b.labels for n in spps}
            paths = {k: p for k, p in paths.items() if p is not None}
            if not paths:
                continue
            base = ref if ref is not None else b.exr(paths[max(paths, key=lambda k: k[1])])
            exposure = imgs.auto_exposure(base)
            cy, cx, cs = imgs.crop_window(base)
            # thumbnails as large as the row allows: fewer spp columns, bigger images
            th = int(np.clip((1230 / len(spps) - 12) / 3, 78, 170))
            up = max(1, -(-th // cs))
            ts = f' style="width:{th}px;height:{th}px"'
            tag = slug(scene, renderer)
            errs = {}
            if ref is not None:
                for k, p in paths.items():
                    errs[k] = imgs.signed_error(b.exr(p), ref)
            # one colour scale per spp column: samplers are compared at equal cost
            scales = {}
            for n in spps:
                vals = [np.abs(e) for (lab, m), e in errs.items() if m == n]
                scales[n] = float(np.percentile(np.concatenate([v.ravel() for v in vals]), 99)) if vals else 1.0
            head = "".join(
                f'<th>N = {n}<br><span class="small">error scale ±{fmt(scales[n], ".2g")}</span></th>' for n in spps
            )
            rows = []
            groups = {n: [] for n in spps}
            for lab in b.labels:
                cells = []
                for n in spps:
                    p = paths.get((lab, n))
                    if p is None:
                        cells.append(
                            '<td class="missing" title="no render on disk (see the headline\'s '
                            'list of what is missing)">—</td>'
                        )
                        continue
                    img = b.exr(p)
                    stem = f"img-{tag}-{slug(lab)}-{n}"
                    full = imgs.preview(b.out / f"{stem}.png", img, exposure)
                    crop = imgs.preview(
                        b.out / f"{stem}-crop.png", img[cy : cy + cs, cx : cx + cs], exposure, upscale=up
                    )
                    key = b.rel(b.out / f"view-{tag}-{n}.js")
                    b.view[(scene, renderer, lab, n)] = (key, lab)
                    rmse = float(np.sqrt(np.mean((img.astype(np.float64) - ref) ** 2))) if ref is not None else None
                    groups[n].append(dict(name=lab, rgb=img, png=b.rel(full), exr=b.rel(p), rmse=rmse))
                    va = f' data-view="{e(key)}" data-item="{e(lab)}"'
                    cell = (
                        f'<img class="thumb"{ts}{va} src="{b.rel(full)}" alt="{e(lab)} N={n}" '
                        f'title="{e(lab)}, N={n}, seed {b.seed0}: click for the viewer">'
                        f'<img class="thumb"{ts}{va} src="{b.rel(crop)}" alt="{e(lab)} N={n} crop">'
                    )
                    if (lab, n) in errs:
                        em = imgs.error_map(b.out / f"{stem}-err.png", errs[(lab, n)], scales[n])
                        cell += f'<img class="thumb"{ts}{va} src="{b.rel(em)}" alt="{e(lab)} N={n} error">'
                    cells.append(f"<td>{cell}</td>")
                rows.append(f'<tr><th class="rowhead">{e(lab)}</th>{"".join(cells)}</tr>')
            refcell = ""
            rp = None
            if ref is not None:
                rp = imgs.preview(b.out / f"ref-{tag}.png", ref, exposure)
            ref_exr = b.run.reference_paths(scene, renderer)[0]
            for n, items in groups.items():
                if not items:
                    continue
                if ref is not None:
                    items = items + [
                        dict(
                            name="reference", rgb=ref, png=b.rel(rp), exr=b.rel(ref_exr) if ref_exr else None, rmse=None
                        )
                    ]
                h, w = items[0]["rgb"].shape[:2]
                viewer.write_group(
                    b.out / f"view-{tag}-{n}.js",
                    b.rel(b.out / f"view-{tag}-{n}.js"),
                    title=f"{scene} · {renderer} · N = {n} · seed {b.seed0}",
                    width=w,
                    height=h,
                    exposure=exposure,
                    scale=scales[n],
                    items=items,
                )
            if ref is not None:
                rc = imgs.preview(b.out / f"ref-{tag}-crop.png", ref[cy : cy + cs, cx : cx + cs], exposure, upscale=up)
                refcell = (
                    f'<div class="refbox"><img class="thumb"{ts} src="{b.rel(rp)}" alt="reference">'
                    f'<img class="thumb"{ts} src="{b.rel(rc)}" alt="reference crop">'
                    f'<span class="small">reference ({e(renderer)}); crop at x={cx}, y={cy}, '
                    f"{cs}×{cs} px (×{up}); exposure {exposure:+.1f} EV</span></div>"
                )
            parts.append(
                f"<h3>{e(scene)} · {e(renderer)}</h3>{refcell}"
                f'<p class="caption">Each cell: the render (seed {b.seed0}), the zoomed crop, and the '
                f"signed luminance error against the reference "
                f'<img src="{b.rel(bar)}" alt="colour scale" class="cbar"> (blue: too dark, red: too '
                f"bright, saturating at the column's scale = 99th percentile of |error|). Click any image "
                f"for the full-resolution viewer: flip samplers and the reference, split, zoom, exposure, "
                f"error map, links to the PNG and EXR.</p>"
                f'<div class="scroll"><table class="grid"><thead><tr><th></th>{head}</tr></thead>'
                f"<tbody>{''.join(rows)}</tbody></table></div>"
            )
    return "\n".join(parts) or "<p>No renders found on disk.</p>"
