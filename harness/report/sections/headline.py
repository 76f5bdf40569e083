"""Headline (first screen): each sampler against random at the top spp, as a heat map and in words.

The numbers are :mod:`harness.report.headline`'s (``headline.csv``); the box above lists
what the run folder lacks (:mod:`harness.report.missing`) and the plots other sections
could not draw.
"""

from __future__ import annotations

from ..fmt import e

ID = "headline"
TITLE = "Headline"
LAST = True  # links its cells to the image grid's viewer groups; lists the others' missing plots


def build(b) -> str:
    from .. import headline as hl

    table = hl.write_headline(b.run)
    parts = [missing_html(b)]
    if not len(table):
        return "".join(parts) + "<p>No renders with an error metric: nothing to compare.</p>"
    metric = str(table["metric"].iloc[0])
    lines = [
        f"<li>{e(hl.conclusion(sc, table[table['scene'] == sc]))}</li>"
        for sc in b.scenes
        if (table["scene"] == sc).any()
    ]
    view = {
        (sc, r, lab): b.view[(sc, r, lab, n)]
        for (sc, r, lab, n) in zip(table["scene"], table["renderer"], table["sampler"], table["spp"])
        if (sc, r, lab, n) in b.view
    }
    spp = sorted(set(int(n) for n in table["spp"]))
    basis = set(table["speedup_basis"].dropna())
    src = set(table["ratio_source"].dropna()) - {"baseline", "none"}
    parts.append(f'<ul class="concl">{"".join(lines)}</ul>')
    parts.append(hl.heatmap_html(table, b.scenes, b.renderers, b.labels, view))
    blur = hl.heatmap_html(table, b.scenes, b.renderers, b.labels, view, quantity="blur")
    if blur:  # the second view: the error you see (Gaussian-blurred error), when the rows have it
        parts.append(f"<h3>Error you see</h3>{blur}")
    seeds = "the seeds' means at that spp (delta-method interval, Welch degrees of freedom)"
    how = (
        "the fitter's joint fit of both curves (convergence.csv)"
        if src == {"convergence.csv"}
        else "the fitter's joint fit of both curves (convergence.csv), otherwise " + seeds
        if "convergence.csv" in src
        else seeds
    )
    fit = (
        "random's fitted MSE slope"
        if basis == {"fit"}
        else "MSE ∝ 1/N, the closed form for independent samples (one spp level: no fit)"
        if basis == {"theory"}
        else "random's fitted slope, or 1/N where it has no fit"
    )
    parts.append(
        f'<p class="caption">At {"/".join(map(str, spp))} spp, {e(metric)}: MSE ratio to random from '
        f"{how}; equal-error speed-up = ratio<sup>1/b</sup> with b {fit} (how many times more samples "
        f"random needs for this error; 95 % interval propagates the ratio's and the slope's); equal-time "
        f"speed-up = random's render seconds at that sample count (a line through its measured times) "
        f"over this sampler's. Rank 1 = largest equal-time speed-up. One test sets both the sentences "
        f"and the upright cells: the ratio's 95 % interval below (better) or above (worse) 1; fixed and "
        f"seed-independent samplers have no seed interval (docs/METHODS.md). All numbers: "
        f'<a href="headline.csv">headline.csv</a>.</p>'
    )
    from harness.machine import busy_warning

    busy = busy_warning(b.run.machine or {})
    if busy:  # equal-time speed-ups are render-time ratios: say when others shared the cores
        parts.append(f'<p class="caption busy"><strong>Timing:</strong> {e(busy[0].upper() + busy[1:])}.</p>')
    return "".join(parts)


def missing_html(b) -> str:
    """The box of what the run folder lacks (renders, rows, references, curves, plots)."""
    m = b.missing
    titles = {
        "rows": "renders of the config without a results row",
        "renders": "render files missing or changed",
        "references": "references missing",
        "curves": "convergence curves missing",
        "plots": "plots not drawn",
    }
    kinds = list(m.items()) if m else []
    order = {sid: i for i, sid in enumerate(b.page_order)}  # page order, whatever the build order
    missing = sorted(b.missing_plots, key=lambda m: order.get(m[0], len(order)))
    plots = [f"{sid}: {what} — {why}" for sid, what, why in missing]
    if plots:
        kinds.append(("plots", plots))
    if not any(v for _, v in kinds):
        return ""
    body = "".join(
        f"<h3>{e(titles[k])}</h3><ul>{''.join(f'<li>{e(x)}</li>' for x in v[:20])}"
        f"{f'<li>… {len(v) - 20} more</li>' if len(v) > 20 else ''}</ul>"
        for k, v in kinds
        if v
    )
    return (
        f'<div class="missing-report" id="missing"><b>This run folder is incomplete</b>: the report '
        f"shows what is there; figures and numbers that need what is missing are left out, not taken "
        f"from an earlier build.{body}</div>"
    )
