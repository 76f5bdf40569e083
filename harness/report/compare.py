"""``samplerbench compare RUN_A RUN_B``: two runs' convergence side by side.

For a researcher tuning a sampler: the ``check`` table with RUN_A as the baseline
(:func:`harness.stats.check.compare`, the same marks and rule as the CI check), and per
(scene, renderer) the error-vs-spp curves of both runs overlaid, one colour per
sampler, solid for RUN_A and dashed for RUN_B.  Written as a static page with its SVGs
in ``OUT`` (default ``RUN_B/compare-<RUN_A name>/``).
"""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from harness.atomic import write_text

from . import plots
from .data import METRIC_PREFERENCE, load_run


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def curve_points(res, metric: str) -> dict | None:
    """Geometric mean over seeds per spp and ×/÷ one geometric s.d. (as the report plots them)."""
    vals = res[["spp", metric]]
    vals = vals[np.isfinite(vals[metric]) & (vals[metric] > 0)]
    if not len(vals):
        return None
    lg = np.log(vals[metric]).groupby(vals["spp"])
    mu, sd = lg.mean(), lg.std(ddof=1).fillna(0.0)
    return dict(spp=mu.index.values, mean=np.exp(mu).values, lo=np.exp(mu - sd).values, hi=np.exp(mu + sd).values)


def _metric(a, b) -> str | None:
    for m in METRIC_PREFERENCE:
        if all(m in r.results.columns and m in set(r.convergence.get("metric", [])) for r in (a, b)):
            return m
    return None


def build_compare(run_a, run_b, out=None, alpha=None) -> tuple[Path, str, list]:
    """Write the comparison page; return ``(index path, check table text, comparisons)``."""
    from harness.stats import check

    a, b = load_run(run_a), load_run(run_b)
    # the same statistical comparison as `samplerbench check`, with A as the baseline
    comps, table = check.check_run(b, check.make_baseline(a), check.CHECK_ALPHA if alpha is None else alpha)
    out = Path(out) if out else b.run_dir / f"compare-{a.run_dir.name}"
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("compare-*.svg"):
        old.unlink()  # a figure of an earlier comparison must not stay linked
    metric = _metric(a, b)
    names = [f"A: {a.run_dir.name}", f"B: {b.run_dir.name}"]
    if names[0] == names[1]:
        names = ["A", "B"]
    labels = list(dict.fromkeys(list(a.labels) + list(b.labels)))
    figs = []
    if metric is not None:
        scenes = list(dict.fromkeys(list(a.scenes) + list(b.scenes)))
        renderers = list(dict.fromkeys(list(a.renderers) + list(b.renderers)))
        for sc in scenes:
            for r in renderers:
                curves = []
                for name, run in zip(names, (a, b)):
                    res = run.results
                    for lab in labels:
                        sub = res[(res["scene"] == sc) & (res["renderer"] == r) & (res["label"] == lab)]
                        pts = curve_points(sub, metric) if len(sub) else None
                        if pts is None:
                            continue
                        conv = run.convergence
                        crow = conv[
                            (conv["scene"] == sc)
                            & (conv["renderer"] == r)
                            & (conv["label"] == lab)
                            & (conv["metric"] == metric)
                        ]
                        slope = float(crow["slope"].iloc[0]) if len(crow) else None
                        curves.append(dict(renderer=name, label=lab, slope=slope, **pts))
                if not curves:
                    continue
                path = out / f"compare-{len(figs)}.svg"
                plots.convergence_plot(path, f"{sc} · {r}", metric, curves, labels, names, {})
                figs.append(
                    f'<figure class="conv"><img src="{path.name}" alt="{_e(sc)} {_e(r)}">'
                    f"<figcaption>{_e(sc)} · {_e(r)}: {_e(metric)}; solid: {_e(names[0])}, dashed: "
                    f"{_e(names[1])}; slopes in the legend (A / B).</figcaption></figure>"
                )
    css = (Path(__file__).parent / "style.css").read_text()
    page = (
        f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>samplerbench compare '
        f"{_e(names[0])} vs {_e(names[1])}</title><style>{css}</style></head><body>"
        f"<h1>samplerbench compare</h1><p>A (baseline): <code>{_e(a.run_dir)}</code><br>B: "
        f"<code>{_e(b.run_dir)}</code></p><h2>Check table (B against A)</h2>"
        f'<pre>{_e(table)}</pre><p class="caption">Marks as in <code>samplerbench check</code>: + worse '
        f"slope, ! new artifact flag, x missing curve, ? versions differ, - better, n new curve.</p>"
        f'<h2>Curves</h2><div class="figrow">{"".join(figs) or "<p>No common error metric.</p>"}</div>'
        f"</body></html>"
    )
    index = out / "index.html"
    write_text(index, page, fsync=False)
    return index, table, comps
