"""Artifacts: each sampler's error image against the run's own artifact test.

Per (scene, renderer): the radially averaged power spectrum of the luminance error
(white noise is flat, structure peaks) and each statistic of the error against its
sign-flip null with the run's own resampling (:mod:`harness.metrics.artifacts`, same
field, seed and studentization), so the thresholds and flags shown are exactly the
run's.  The resampling test runs in the builder's pool (:meth:`ReportBuilder.task`).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ..fmt import e, fmt, slug, text

ID = "artifacts"
TITLE = "Artifacts"
FIRST = True  # its tasks go to the pool first: the workers compute while the other sections build
COLUMNS = ("spectral_flatness", "lowfreq_ratio", "autocorr_lag1", "moran_z", "peak_score")
#: statistics drawn on a log axis when every value is positive (matplotlib's symlog before)
LOG_STATISTICS = ("peak_score", "lowfreq_ratio")


def _alpha_text() -> str:
    from harness.metrics import artifacts

    return f"{artifacts.ALPHA:g} per statistic (Monte Carlo test, {artifacts.N_NULL} resamples)"


def artifact_view(err, seed, sigma=None) -> dict:
    """Statistics, null samples and spectrum of one error image (harness.metrics.artifacts).

    The same resampling as the run's metrics (``N_NULL`` resamples, the row's seed) and
    the same studentization (``sigma``: :func:`harness.metrics.error.independent_sigma`
    of the reference), so the plotted thresholds are the ones its flags were decided by.
    """
    from harness.metrics import artifacts

    st = artifacts.artifact_stats(err, seed=seed, keep_null=True, null=artifacts.DEFAULT_NULL, sigma=sigma)
    stats = {}
    for k in artifacts.STATISTICS:
        stats[k] = dict(
            observed=float(st[k]),
            null=np.asarray(st["null_samples"][k], float),
            threshold=float(st[f"{k}_threshold"]),
            flag=bool(st[f"{k}_flag"]),
            direction=int(artifacts.DIRECTION[k]),
        )
    f, pw = st["spectrum"]
    return dict(stats=stats, freq=np.asarray(f), power=np.asarray(pw), null=str(st["null"]))


def artifact_plots(tag: str, title: str, nmax, items, seed, sigma, table_html: str):
    """The pool task of one (scene, renderer): spectra and null-test specs, and the HTML around them.

    ``items``: ``(label, error image, flagged statistics or None, results.csv line)``;
    ``flagged`` (the run's recorded flags) overrides the view's own, which come from the
    same test; ``sigma``: the reference's per-pixel independent-error s.d. the rows were
    studentized by.
    """
    from harness.metrics import artifacts

    spectra = []
    views = []
    for lab, err, flagged, line in items:
        av = artifact_view(err, seed=seed, sigma=sigma)
        if flagged is not None:
            for k, v in av["stats"].items():
                v["flag"] = k in flagged
        views.append((lab, av, line))
        f, p = np.asarray(av["freq"], float), np.asarray(av["power"], float)
        ok = (f > 0) & np.isfinite(p) & (p > 0)
        spectra.append(
            dict(
                type="line",
                label=lab,
                name=lab,
                legend=True,
                marker=False,
                x=f[ok].tolist(),
                y=p[ok].tolist(),
                hover=[
                    f"<b>{e(lab)}</b> · N = {nmax}, seed {seed}<br>frequency {a:.3g} cycles/px: "
                    f"error power {b:.4g}<br>results.csv line {line}"
                    for a, b in zip(f[ok], p[ok])
                ],
            )
        )
    null_name = views[0][1]["null"] if views else artifacts.DEFAULT_NULL
    spec = dict(
        id=f"spectrum-{tag}",
        title=f"{title}: error power spectrum at N = {nmax}",
        legend_title="sampler",
        panels=[dict(xlabel="radial frequency (cycles / pixel)", ylabel="error power", ylog=True, series=spectra)],
        _caption=(
            f"Radially averaged power spectrum of the luminance error (seed {seed}); white noise "
            f"is flat, structured error peaks."
        ),
        _class="spectrum",
    )
    names = list(views[0][1]["stats"]) if views else []
    ylabels = [lab for lab, _, _ in views]
    panels = []
    for name in names:
        series, vals = [], []
        direction = views[0][1]["stats"][name]["direction"]
        for row, (lab, av, line) in enumerate(views):
            st = av["stats"][name]
            null = st["null"][np.isfinite(st["null"])]
            q = np.percentile(null, [1, 25, 50, 75, 99]).tolist() if null.size else None
            vals += (q or []) + [st["observed"], st["threshold"]]
            series.append(
                dict(
                    type="null",
                    label=lab,
                    y=row,
                    q=q,
                    observed=st["observed"],
                    threshold=st["threshold"],
                    flag=st["flag"],
                    hover=(
                        f"<b>{e(lab)}</b>: {e(name)} {st['observed']:.4g}"
                        f"{' — flagged' if st['flag'] else ''}<br>threshold {st['threshold']:.4g} "
                        f"({'low' if direction < 0 else 'high'} = structured)<br>"
                        + (f"null 1/25/50/75/99 %: {', '.join(f'{v:.3g}' for v in q)}<br>" if q else "")
                        + f"results.csv line {line}"
                    ),
                )
            )
        vals = np.asarray(vals, float)
        log = name in LOG_STATISTICS and vals.size and bool(np.all(vals[np.isfinite(vals)] > 0))
        panels.append(
            dict(
                title=f"{name.replace('_', ' ')}<br>({'low' if direction < 0 else 'high'} = structured)",
                xlog=bool(log),
                yticks=list(range(len(ylabels))),
                yticklabels=ylabels,
                yrange=[len(ylabels) - 0.5, -0.5],
                series=series,
            )
        )
    null = dict(
        id=f"null-{tag}",
        title=f"{title}: artifact statistics vs. {null_name} null (N = {nmax})",
        kind="null",
        panels=panels,
        columns=max(len(panels), 1),
        legend_title="sampler",
        _class="wide",
        _caption=(
            f"Each statistic of each sampler's error image (dot; red × when flagged) against its "
            f"distribution over {artifacts.N_NULL} {e(artifacts.DEFAULT_NULL)} resamples of the same "
            f"error, which keep every pixel's error magnitude and destroy spatial correlation (box: "
            f"quartiles, whiskers 1st–99th percentile, | the flag threshold)."
        ),
    )
    html = f'<div class="figrow">{{{{plot:spectrum-{tag}}}}}{table_html}{{{{plot:null-{tag}}}}}</div>'
    return html, [spec, null]


def build(b) -> str:
    from harness.metrics import artifacts
    from harness.metrics.error import independent_sigma

    parts = []
    nmax = max(b.spps) if b.spps else None
    cols = [c for c in COLUMNS if c in b.res.columns]
    for scene in b.scenes:
        for renderer in b.renderers:
            ref, var = b.reference(scene, renderer)
            # the rows' studentization: the reference's variance, as the run's metrics used it
            sigma = independent_sigma(SimpleNamespace(var_of_mean=var)) if var is not None else None
            tag = slug(scene, renderer)
            items, rows, lost = [], [], []
            for lab in b.labels:
                sub = b.subset(scene, renderer, lab)
                if not len(sub):
                    continue
                n = int(sub["spp"].max())
                top = sub[sub["spp"] == n]
                flag = bool(top["artifact_flag"].any()) if "artifact_flag" in top else False
                vals = "".join(f'<td class="num">{fmt(top[c].mean(), ".3g")}</td>' for c in cols)
                rows.append(
                    f'<tr><td>{e(lab)}</td><td class="num">{n}</td>{vals}'
                    f"<td>{'⚑ ' + str(int(top['artifact_flag'].sum())) + '/' + str(len(top)) if flag else '—'}"
                    f"</td></tr>"
                )
                p = b.image_path(scene, renderer, lab, n, b.seed0)
                if ref is None:
                    continue
                if p is None:
                    lost.append(lab)
                    continue
                row0 = top[top["seed"] == b.seed0]
                # the run's flags are authoritative (same test, recorded at render time)
                flagged = (
                    sorted(set(text(row0["artifact_metrics"].iloc[0]).split("+")) - {""})
                    if len(row0) and "artifact_metrics" in row0
                    else None
                )
                line = int(row0.index[0]) + 2 if len(row0) else None
                # the very field the run's metrics tested (same function, same seed)
                items.append((lab, artifacts.error_image(b.exr(p), ref), flagged, line))
            if not rows:
                continue
            if ref is None:
                b.plot_missing(
                    f"{scene} · {renderer}: error spectra and artifact null test",
                    "no reference image (the error image needs it)",
                )
            elif lost:
                b.plot_missing(
                    f"{scene} · {renderer}: spectra and null test of {', '.join(lost)}",
                    f"no render at N = {nmax}, seed {b.seed0} on disk",
                )
            head = "".join(f"<th>{e(c)}</th>" for c in cols)
            table = (
                f'<div class="side"><table class="stats"><thead><tr><th>sampler</th><th>N</th>{head}'
                f"<th>flagged seeds</th></tr></thead><tbody>{''.join(rows)}</tbody></table>"
                f'<p class="caption">Means over seeds at the highest spp (from results.csv); '
                f"flagged seeds: renders whose error is structured at level "
                f"{_alpha_text()}.</p></div>"
            )
            if items:
                body = b.task(artifact_plots, tag, f"{scene} · {renderer}", nmax, items, b.seed0, sigma, table)
            else:
                body = f'<div class="figrow">{table}</div>'
            parts.append(f"<h3>{e(scene)} · {e(renderer)}</h3>{body}")
    return "\n".join(parts) or "<p>No artifact statistics.</p>"
