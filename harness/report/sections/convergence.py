"""Convergence: error against spp (log-log) per scene and metric, and error against render seconds.

Each point is the geometric mean over the seeds (the natural centre on a log axis) with
×/÷ one geometric standard deviation as its bar; its hover names the 95 % interval of
that geometric mean, the seeds and the results.csv lines it comes from and the curve's
fitted slope (convergence.csv).  Guides N⁻¹ and N⁻² (RMSE: N⁻¹ᐟ² and N⁻¹) and the
reference-noise floor (:func:`noise_floor`) are drawn with the curves.
"""

from __future__ import annotations

import numpy as np

from ..fmt import e, fmt, interval, line_ranges, num, slug

ID = "convergence"
TITLE = "Convergence"

#: metric -> (measured column, corrected column): their difference is the reference's noise
FLOOR_COLUMNS = {
    "mse": ("mse", "mse_corrected"),
    "mse_corrected": ("mse", "mse_corrected"),
    "rmse": ("mse", "mse_corrected"),
    "rmse_corrected": ("mse", "mse_corrected"),
    "relmse": ("relmse", "relmse_corrected"),
    "relmse_corrected": ("relmse", "relmse_corrected"),
    # the blurred error's floor, as the fitter takes it (harness.stats.convergence.METRICS)
    "blur_mse": ("blur_mse", "blur_mse_corrected"),
    "blur_mse_corrected": ("blur_mse", "blur_mse_corrected"),
    "blur_rmse_corrected": ("blur_mse", "blur_mse_corrected"),
}
CONFIDENCE = 0.95


def noise_floor(b, scene, renderer, metric) -> float | None:
    """The part of ``metric`` the reference's own noise contributes (a line on the plot).

    Taken from the rows, as the fitter takes its floor (:mod:`harness.stats.convergence`):
    the median over the curve's rows of measured minus corrected value, so the line is
    the floor the rows were corrected by (relMSE: the odd-batch half reference's
    denominator, :func:`harness.metrics.error.relmse_columns`).  Rows without the
    corrected column: the reference's mean variance of the mean (MSE metrics only).
    """
    cols = FLOOR_COLUMNS.get(metric)
    if cols is None:
        return None
    sub = b.rows_of(scene, renderer)
    v = None
    if len(sub) and all(c in sub.columns for c in cols):
        d = (sub[cols[0]].astype(float) - sub[cols[1]].astype(float)).to_numpy()
        d = d[np.isfinite(d)]
        v = float(np.median(d)) if d.size else None
    elif cols[0] == "mse":
        _, var = b.reference(scene, renderer)
        v = float(np.mean(np.nan_to_num(var))) if var is not None else None
    if v is None or not v > 0:
        return None
    return float(np.sqrt(v)) if _is_rmse(metric) else v


def _is_rmse(metric: str) -> bool:
    return metric.startswith(("rmse", "blur_rmse"))


def metric_exponent_scale(metric: str) -> float:
    """Rate of ``metric`` relative to MSE: RMSE-like metrics fall at half the MSE rate."""
    return 0.5 if _is_rmse(metric) else 1.0


def axis_label(metric: str) -> str:
    return metric.replace("_", " ").upper() if len(metric) <= 6 else metric.replace("_", " ")


def _slope_text(crow) -> str:
    if crow is None or not np.isfinite(num(crow.get("slope"))):
        return "no fitted slope"
    ci = interval(crow.get("slope_lo"), crow.get("slope_hi"))
    return f"slope {fmt(crow.get('slope'), '+.2f')}" + ("" if ci == "—" else f" {ci}")


def curve_points(sub, metric):
    """Per spp level: geometric mean, ×/÷ 1 geometric s.d., 95 % interval of the mean, lines.

    Non-finite and non-positive values (a corrected metric below zero) are left out.
    Returns a list of dicts (spp, mean, lo, hi, ci_lo, ci_hi, n, lines) in spp order.
    """
    from scipy.special import stdtrit  # Student t quantile (scipy.stats' import costs ~0.5 s)

    spp = sub["spp"].to_numpy()
    y = sub[metric].to_numpy(float)
    lines = sub.index.to_numpy() + 2
    ok = np.isfinite(y) & (y > 0)
    out = []
    for n in np.unique(spp[ok]):
        sel = ok & (spp == n)
        lg = np.log(y[sel])
        k = len(lg)
        mu = float(lg.mean())
        sd = float(lg.std(ddof=1)) if k > 1 else 0.0
        if k > 1:
            half = float(stdtrit(k - 1, 0.5 + CONFIDENCE / 2)) * sd / np.sqrt(k)
            ci = (float(np.exp(mu - half)), float(np.exp(mu + half)))
        else:
            ci = (float("nan"), float("nan"))
        out.append(
            dict(
                spp=int(n),
                mean=float(np.exp(mu)),
                lo=float(np.exp(mu - sd)),
                hi=float(np.exp(mu + sd)),
                ci_lo=ci[0],
                ci_hi=ci[1],
                n=k,
                lines=[int(i) for i in lines[sel]],
            )
        )
    return out


def _hover(label, renderer, metric, p, slope_text, conv_line) -> str:
    ci = (
        f"95 % interval of the geometric mean: [{p['ci_lo']:.4g}, {p['ci_hi']:.4g}]"
        if np.isfinite(p["ci_lo"])
        else "one seed: no interval"
    )
    return (
        f"<b>{e(label)}</b> · {e(renderer)} · N = {p['spp']}<br>"
        f"{e(metric)} {p['mean']:.4g} (geometric mean of {p['n']} seed{'s' if p['n'] != 1 else ''})<br>"
        f"{ci}<br>bar: ×/÷ 1 geometric s.d. [{p['lo']:.4g}, {p['hi']:.4g}]<br>"
        f"results.csv lines {line_ranges(p['lines'])}<br>{e(slope_text)}"
        + (f" (convergence.csv line {conv_line})" if conv_line else "")
    )


def convergence_spec(b, scene, metric) -> dict | None:
    """The plot spec of one scene and metric (None when no curve has a positive value)."""
    series, slopes, drawn, first = [], {}, {}, []
    single = len(b.spps) == 1
    for renderer in b.renderers:
        for label in b.labels:
            sub = b.subset(scene, renderer, label)
            if not len(sub) or metric not in sub:
                continue
            pts = curve_points(sub, metric)
            if not pts:
                continue
            crow, line = b.curve_row(scene, renderer, label, metric)
            st = _slope_text(crow)
            if crow is not None and np.isfinite(num(crow.get("slope"))):
                slopes.setdefault(label, {})[renderer] = float(num(crow.get("slope")))
            drawn.setdefault(label, []).append(renderer)
            if single:  # side by side per renderer around the sampler's tick
                w = 0.6 / max(len(b.renderers), 1)
                xs = [b.labels.index(label) - 0.3 + w * (b.renderers.index(renderer) + 0.5)] * len(pts)
            else:
                xs = [p["spp"] for p in pts]
            series.append(
                dict(
                    type="points" if single else "line",
                    label=label,
                    renderer=renderer,
                    x=xs,
                    y=[p["mean"] for p in pts],
                    lo=[p["lo"] for p in pts],
                    hi=[p["hi"] for p in pts],
                    legend=len(drawn[label]) == 1,
                    hover=[_hover(label, renderer, metric, p, st, line) for p in pts],
                )
            )
            first.append(pts[0]["mean"])
    if not series:
        return None
    used = [r for r in b.renderers if any(r in rs for rs in drawn.values())]
    for s in series:
        sl = slopes.get(s["label"], {})
        s["name"] = (
            s["label"]
            if single
            else f"{s['label']}  "
            + " / ".join(fmt(sl[r], "+.2f") if r in sl else "—" for r in used if r in drawn[s["label"]])
        )
    hlines = []
    for r in used:
        f = noise_floor(b, scene, r, metric)
        if f is None:
            continue
        for h in hlines:  # renderers whose references are equally noisy share one line
            if abs(np.log(f / h["y"])) < np.log(1.25):
                h["renderers"].append(r)
                break
        else:
            hlines.append(dict(type="hline", y=f, renderer=r, renderers=[r]))
    hlines.sort(key=lambda h: h["y"])
    for i, h in enumerate(hlines):
        h["text"] = f"reference noise ({', '.join(h['renderers'])})"
        # a floor within 2x of the next one up has its label under the line: no overlap
        h["below"] = i + 1 < len(hlines) and hlines[i + 1]["y"] < 2 * h["y"]
        h["hover"] = (
            f"reference-noise floor ({', '.join(h['renderers'])}): {h['y']:.4g} — the {metric} the "
            f"reference's own variance contributes (median of measured − corrected over the rows)"
        )
    panel = dict(xlabel="samples per pixel N", ylabel=axis_label(metric), ylog=True, series=series + hlines)
    if single:
        panel.update(
            xlog=False,
            xticks=list(range(len(b.labels))),
            xticklabels=list(b.labels),
            xrange=[-0.6, len(b.labels) - 0.4],
            xlabel="",
        )
        title = f"{scene}: {metric} at N = {b.spps[0]}"
    else:
        spps = sorted({x for s in series for x in s["x"]})
        panel.update(xlog=True, xbase=2, xticks=spps)
        k = metric_exponent_scale(metric)
        x0, x1 = spps[0], spps[-1]
        y0 = 1.6 * max(first)  # guides start above the highest curve's first point
        for ex, lab in ((1.0, "N⁻¹"), (2.0, "N⁻²")) if k == 1 else ((0.5, "N⁻¹ᐟ²"), (1.0, "N⁻¹")):
            panel["series"].append(
                dict(type="guide", x=[x0, x1], y=[y0, y0 * (x1 / x0) ** (-ex)], text=f"∝ {lab}", hover=f"guide ∝ {lab}")
            )
        title = f"{scene}: {metric} vs. spp"
    return dict(
        id=f"conv-{slug(scene, metric)}",
        title=title,
        panels=[panel],
        renderers_used=used,
        legend_title="sampler" if single else "sampler  slope (" + " / ".join(used) + ")",
    )


def efficiency_spec(b, scene, metric) -> dict | None:
    """Error against render seconds (median over seeds per level; geometric mean error)."""
    series = []
    seen = set()
    for renderer in b.renderers:
        for label in b.labels:
            sub = b.subset(scene, renderer, label)
            if not len(sub) or metric not in sub:
                continue
            spp, y = sub["spp"].to_numpy(), sub[metric].to_numpy(float)
            t, lines = sub["render_seconds"].to_numpy(float), sub.index.to_numpy() + 2
            ok = np.isfinite(y) & (y > 0) & (t > 0)
            pts = []
            for n in np.unique(spp[ok]):
                sel = ok & (spp == n)
                pts.append(
                    (
                        int(n),
                        float(np.median(t[sel])),
                        float(np.exp(np.log(y[sel]).mean())),
                        [int(i) for i in lines[sel]],
                    )
                )
            if not pts:
                continue
            series.append(
                dict(
                    type="line",
                    label=label,
                    renderer=renderer,
                    name=label,
                    legend=label not in seen,
                    x=[p[1] for p in pts],
                    y=[p[2] for p in pts],
                    hover=[
                        f"<b>{e(label)}</b> · {e(renderer)} · N = {n}<br>{e(metric)} {err:.4g} "
                        f"(geometric mean of {len(ln)} seeds)<br>render seconds {sec:.4g} (median)"
                        f"<br>results.csv lines {line_ranges(ln)}"
                        for n, sec, err, ln in pts
                    ],
                )
            )
            seen.add(label)
    if not series:
        return None
    used = [r for r in b.renderers if any(s["renderer"] == r for s in series)]
    panel = dict(
        xlabel="render seconds (median over seeds)", ylabel=axis_label(metric), xlog=True, ylog=True, series=series
    )
    return dict(
        id=f"eff-{slug(scene, metric)}",
        title=f"{scene}: {metric} vs. render time",
        panels=[panel],
        renderers_used=used,
        legend_title="sampler",
    )


def build(b) -> str:
    parts = []
    metrics = b.metrics_to_plot()
    if not metrics:
        b.plot_missing("convergence plots", "convergence.csv has no curves of an error metric in results.csv")
        return "<p>No convergence curves (convergence.csv is empty).</p>"
    rend = e(", ".join(b.renderers))
    for scene in b.scenes:
        figs = []
        for metric in metrics:
            spec = convergence_spec(b, scene, metric)
            if spec is None:
                b.plot_missing(f"{scene}: {metric} against spp", f"no finite positive {metric} values in results.csv")
                continue
            corr = (
                " Non-positive corrected values (a render closer to the truth than the reference "
                "can resolve) are left out of the means."
                if metric.endswith("_corrected")
                else ""
            )
            what = (
                f"one spp level, so no slopes: the samplers compared at equal cost (markers: {rend})"
                if len(b.spps) == 1
                else f"line styles are the renderers ({rend}), grey dashed lines the theory rates"
            )
            floors = [s for s in spec["panels"][0]["series"] if s["type"] == "hline"]
            nofloor = (
                ""
                if floors
                else " No reference-noise floor: the rows carry no corrected column and "
                "no reference variance was found."
            )
            figs.append(
                b.plot(
                    spec,
                    f"{e(scene)}: {e(metric)}, geometric mean over seeds with ×/÷ one "
                    f"geometric s.d. bars; {what}; black lines the reference-noise floor (the "
                    f"error the reference itself contributes).{corr}{nofloor}",
                    page_note="Hover a point for its value, interval and rows; click a sampler in "
                    "the legend to hide it in every plot of this section.",
                )
            )
        if metrics and "render_seconds" not in b.res.columns:
            b.plot_missing(f"{scene}: error against render time", "results.csv has no render_seconds column")
        elif metrics:
            spec = efficiency_spec(b, scene, metrics[0])
            if spec is None:
                b.plot_missing(
                    f"{scene}: error against render time", f"no rows with positive {metrics[0]} and render_seconds"
                )
            else:
                figs.insert(
                    1,
                    b.plot(
                        spec,
                        f"{e(scene)}: {e(metrics[0])} against render seconds (median over "
                        f"seeds per spp level, geometric mean error): lower-left is better; a "
                        f"sampler that costs more per sample moves right. Render times are "
                        f"wall-clock seconds of each render on the run's machine.",
                    ),
                )
        if figs:
            parts.append(f'<h3>{e(scene)}</h3><div class="figrow">{"".join(figs)}</div>')
    return "\n".join(parts)
