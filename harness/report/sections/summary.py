"""Summary: one row per convergence curve (convergence.csv), with its slope, theory and verdict."""

from __future__ import annotations

import numpy as np

from ..fmt import e, fmt, interval, num, slug, sort_key, text, verdict_class

ID = "summary"
TITLE = "Summary"


def _theory(lo, hi) -> str:
    if np.isfinite(num(lo)) and np.isfinite(num(hi)) and abs(num(lo) - num(hi)) < 1e-12:
        return fmt(lo, "+.2f")
    return interval(lo, hi)


def _slope_ci(c) -> str:
    if not np.isfinite(num(c.get("slope"))):
        return "—"
    ci = interval(c.get("slope_lo"), c.get("slope_hi"))
    return fmt(c.get("slope"), "+.2f") + ("" if ci == "—" else f" {ci}")


def _rate(v) -> str:
    f = num(v)
    if not np.isfinite(f):
        return "—"
    for div, unit in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if f >= div:
            return f"{f / div:.3g} {unit}"
    return f"{f:.3g}"


#: The summary's caption on the slope column: what convergence.csv's fitter does
#: (:mod:`harness.stats.convergence`), not a least-squares line.
SLOPE_CAPTION = (
    "Slope: the curve's fitted rate from convergence.csv — a quasi-Gamma GLM (log link) of the "
    "per-seed error against log spp with the reference's noise as a known floor — and its 95 % "
    "cluster-robust interval over the seeds (none for deterministic samplers and for one sequence "
    "shared by every pixel)"
)


def _curve_stats(sub):
    """``(N_max, mean RMSE and SSIM at N_max, median samples/s, any reference-noise flag, NaNs)``."""
    if not len(sub):
        return None, np.nan, np.nan, np.nan, False, 0
    spp = sub["spp"].to_numpy()
    nmax = int(spp.max())
    top = spp == nmax
    col = lambda name: sub[name].to_numpy(float) if name in sub else None  # noqa: E731
    rmse, ssim, sps = col("rmse"), col("ssim"), col("samples_per_second")
    ref_noise = bool(sub["reference_noise_flag"].to_numpy(bool).any()) if "reference_noise_flag" in sub else False
    nans = int(np.nansum(col("nan_count"))) if "nan_count" in sub else 0
    return (
        nmax,
        _finite(np.mean, rmse, top),
        _finite(np.mean, ssim, top),
        _finite(np.median, sps, None),
        ref_noise,
        nans,
    )


def _finite(fn, x, sel):
    """``fn`` of the finite values of ``x[sel]`` (NaN when there are none), as pandas skips NaN."""
    if x is None:
        return np.nan
    v = x[sel] if sel is not None else x
    v = v[np.isfinite(v)]
    return float(fn(v)) if v.size else np.nan


def build(b) -> str:
    head = (
        "<tr><th>scene</th><th>renderer</th><th>sampler</th><th>metric</th>"
        "<th>slope [95% CI]</th><th>theory</th><th>verdict</th><th>artifacts</th>"
        "<th>RMSE @ N<sub>max</sub></th><th>SSIM @ N<sub>max</sub></th><th>N<sub>max</sub></th>"
        "<th>samples / s</th></tr>"
    )
    rows = []
    prev = None
    stats: dict = {}
    for _, c in b.conv.iterrows():
        group = (c["scene"], c["renderer"], c["label"])
        first = group != prev
        prev = group
        if group not in stats:  # one curve's rows serve each of its metrics
            stats[group] = _curve_stats(b.subset(*group))
        nmax, rmse, ssim, sps, ref_noise, nans = stats[group]
        flags = []
        if bool(c.get("artifact_flag", False)):
            flags.append('<span class="flag">⚑ structured error</span>')
        if ref_noise:
            flags.append('<span class="warn">reference noise</span>')
        if nans > 0:
            flags.append(f'<span class="warn">{nans} NaN</span>')
        verdict = str(c.get("verdict", ""))
        rows.append(
            f'<tr class="curve{" first" if first else ""}" data-scene="{e(c["scene"])}" '
            f'data-renderer="{e(c["renderer"])}" '
            f'data-sampler="{e(c["label"])}" data-metric="{e(c["metric"])}" '
            f'data-verdict="{e(verdict or "—")}">'
            f"<td>{e(c['scene'])}</td><td>{e(c['renderer'])}</td><td>{e(c['label'])}</td>"
            f"<td>{e(c['metric'])}</td>"
            f'<td class="num" data-v="{sort_key(c.get("slope"))}"><a href="#conv-{slug(c["scene"], c["metric"])}" '
            f'title="convergence plot">{_slope_ci(c)}</a></td>'
            f'<td class="num" title="{e(text(c.get("citation")))}" data-v="{sort_key(c.get("expected_lo"))}">'
            f"{_theory(c.get('expected_lo'), c.get('expected_hi'))}</td>"
            f'<td class="verdict v-{verdict_class(verdict)}" title="{e(text(c.get("note")))}">'
            f"{e(verdict or '—')}</td>"
            f"<td>{' '.join(flags) or '—'}</td>"
            f'<td class="num" data-v="{sort_key(rmse)}">{fmt(rmse, ".3g")}</td>'
            f'<td class="num" data-v="{sort_key(ssim)}">{fmt(ssim, ".4f")}</td>'
            f'<td class="num" data-v="{sort_key(nmax)}">{nmax if nmax else "—"}</td>'
            f'<td class="num" data-v="{sort_key(sps)}">{_rate(sps)}</td></tr>'
        )
    legend = (
        f'<p class="caption">{SLOPE_CAPTION}; theory: the rate range the sampler is expected to '
        "reach for this metric; ⚑: the error image is structured (its statistic lies outside the "
        'shuffled-pixel null, see <a href="#artifacts">Artifacts</a>). RMSE and SSIM are means '
        "over seeds at the highest spp; samples/s is the median over the curve's renders.</p>"
    )
    from harness.metrics.error import skipped_note

    note = skipped_note(b.res)  # metrics the config computed at some levels only
    if note:
        legend += f'<p class="caption" id="metrics-skipped">{e(note)}</p>'
    metrics = b.metrics_to_plot()
    default = metrics[0] if metrics else ""
    return (
        f'<div id="summary-filters"></div>'
        f'<table class="summary" data-default-metric="{e(default)}"><thead>{head}</thead>'
        f"<tbody>{''.join(rows)}</tbody></table>"
        + legend
        + '<p class="caption">Click a column to sort; the filters above choose '
        f"the rows (by default one metric, {e(default)}; the others through the metric filter).</p>"
    )
