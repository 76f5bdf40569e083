"""Report section "Integrands with known answers": the analytic renderer's runs.

Reads ``koksma_hlawka.csv`` (written by ``samplerbench run``; rebuilt here from the render
sidecars when missing), ``results.csv`` and ``convergence.csv``; shows

* the integrands with their exact integrals and Hardy–Krause variations;
* per finite-variation integrand, |error| of the Koksma–Hlawka pixel and the bound
  ``V_HK · D*`` against N per sampler (log–log); per infinite-variation integrand the
  same errors, the bound marked not applicable;
* whether the inequality held on every point set, and how tight it was;
* the fitted MSE rates beside the theory each sampler declares
  (:func:`samplers.facts`, by integrand class): random −1; jittered −2 smooth / −1.5
  discontinuous in 2D (Mitchell 1996); Owen-scrambled nets −3 smooth at powers of two,
  measured ≤ −2.5 over these ranges (Owen 1997); unrandomized Halton |error| =
  O((log N)^d / N) (Koksma–Hlawka with Niederreiter's discrepancy bound).
"""

from __future__ import annotations

import html
import json
import math
import re
from pathlib import Path

import numpy as np

from harness.integrands.rates import (  # noqa: F401
    OWEN_SLOW_END,
    RATE_TOLERANCE,
    acceptance_range,
    declared_rate,
    log_flattening,
    owen_slow_end,
    rate_verdict,
)
from harness.values import to_float

ID = "integrands"
TITLE = "Integrands with known answers"
#: Convergence metric whose fitted slope is shown (the MSE: the analytic reference is exact).
RATE_METRICS = ("mse", "mse_corrected")
#: Most integrands drawn per kind (finite / infinite variation): one figure each.
MAX_FIGURES = 3


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _fmt(v, spec=".3g") -> str:
    f = to_float(v)
    if math.isinf(f):
        return "∞"
    if not math.isfinite(f):
        return "—"
    return format(f, spec).replace("-", "−")


def _slug(*parts) -> str:
    return "-".join(re.sub(r"[^A-Za-z0-9_.]+", "_", str(p)) for p in parts)


def applies(b) -> bool:
    """Shown when the run has analytic renders."""
    res = b.res
    return "renderer_name" in res.columns and bool((res["renderer_name"] == "analytic").any())


def _facts_of_run(run_dir: Path) -> dict:
    """Integrand facts by scene label, from one render sidecar per analytic scene."""
    from harness import store

    out = {}
    for row in store.load_rows(run_dir):
        if row.get("renderer_name") != "analytic" or row.get("scene") in out:
            continue
        side = store.read_json(store.sidecar_path(run_dir / row["exr"])) or {}
        facts = (side.get("metadata") or {}).get("integrand")
        if isinstance(facts, dict):
            out[row["scene"]] = facts
    return out


def build(builder) -> str:
    from harness.integrands import koksma_hlawka as khmod, parse_variation

    run_dir = builder.run.run_dir
    kh = khmod.read(run_dir)
    if kh is None:
        khmod.write(run_dir)
        kh = khmod.read(run_dir)
    facts = _facts_of_run(run_dir)
    if kh is None or not len(kh):
        builder.plot_missing(
            "Koksma–Hlawka panels",
            "koksma_hlawka.csv is missing and no analytic render sidecar holds the integrand facts to rebuild it",
        )
        return "<p>No analytic renders with Koksma–Hlawka data (koksma_hlawka.csv is missing).</p>"
    labels = list(builder.labels)
    parts = [_intro(), _facts_table(facts)]
    finite = [s for s in sorted(facts) if math.isfinite(parse_variation(facts[s].get("variation_hk")))]
    infinite = [s for s in sorted(facts) if math.isinf(parse_variation(facts[s].get("variation_hk")))]
    figs = []
    for scene in finite[:MAX_FIGURES] + infinite[:MAX_FIGURES]:
        sub = kh[kh["integrand"] == scene]
        if not len(sub):
            continue
        curves = _curves(sub)
        v = parse_variation(facts[scene].get("variation_hk"))
        method = ", ".join(sorted(set(map(str, sub["discrepancy_method"]))))
        spec = kh_spec(scene, curves, labels, v, facts[scene].get("dims"))
        if math.isfinite(v):
            cap = (
                f"{_e(scene)} (V<sub>HK</sub> = {_fmt(v)}), one panel per sampler: |error| of pixel 0's "
                f"estimate (solid; geometric mean over seeds; random's in grey) and the Koksma–Hlawka bound "
                f"V<sub>HK</sub>·D* of the very point set that pixel used (dashed; D*: {_e(method)})"
                + (
                    "; the shaded band runs from V<sub>HK</sub> times the discrepancy's lower bound to the "
                    "dashed upper one: the true bound lies in it."
                    if "upper bound" in method
                    else "."
                )
            )
        else:
            cap = (
                f"{_e(scene)}: infinite Hardy–Krause variation, so the bound is not applicable (∞): "
                f"only the errors (geometric mean over seeds of pixel 0's |error|; random's in grey) are "
                f"drawn, one panel per sampler. QMC still converges here, which the inequality neither "
                f"promises nor forbids."
            )
        figs.append(builder.plot(spec, cap))
    if figs:
        parts.append(f'<div class="figrow">{"".join(figs)}</div>')
    parts.append(_holds_table(kh))
    parts.append(_rates_table(builder, facts))
    return "\n".join(parts)


def _intro() -> str:
    return (
        "<p>The <code>analytic</code> renderer integrates functions on [0,1]<sup>d</sup> whose "
        "integrals are known exactly: each pixel is an independent estimate (the sampler's mean of "
        "f over dimensions 0…d−1 at that pixel), the reference is the exact value with zero variance, "
        "so the image MSE is the estimator's mean squared error. The Koksma–Hlawka inequality "
        "|error| ≤ V<sub>HK</sub>(f)·D*(P) holds for every point set P when the Hardy–Krause variation "
        'is finite; <a href="koksma_hlawka.csv"><code>koksma_hlawka.csv</code></a> checks it on the point set of pixel 0 of every render '
        "(D* exact in 2D up to 4096 points, a delta-cover upper bound above, named in its "
        "<code>discrepancy_method</code> column).</p>"
    )


def _facts_table(facts: dict) -> str:
    rows = []
    for scene, f in sorted(facts.items()):
        rows.append(
            f'<tr><td>{_e(scene)}</td><td class="num">{_e(f.get("dims"))}</td>'
            f'<td>{_e(f.get("kind"))}</td><td class="num">{_fmt(f.get("integral"), ".10g")}</td>'
            f'<td class="num">{_fmt(_variation(f.get("variation_hk")), ".6g")}</td>'
            f"<td>{_e(f.get('description', ''))}</td>"
            f"<td>{_e(f.get('integral_note', ''))}; V<sub>HK</sub>: {_e(f.get('variation_note', ''))}</td></tr>"
        )
    return (
        '<table class="stats"><thead><tr><th>integrand</th><th>d</th><th>kind</th><th>integral</th>'
        "<th>V<sub>HK</sub></th><th>definition</th><th>how the numbers are known</th></tr></thead>"
        f"<tbody>{''.join(rows)}</tbody></table>"
    )


def _variation(v):
    from harness.integrands import parse_variation

    try:
        return parse_variation(v)
    except (TypeError, ValueError):
        return math.nan


def _curves(sub) -> list[dict]:
    """Per sampler label and N: geometric-mean |error| over seeds, mean bound and its lower end.

    ``bound_lower`` is ``V_HK`` times the discrepancy's lower bound (equal to ``bound``
    where D* is exact): the true ``V_HK · D*`` lies between the two.
    """
    out = []
    for lab, g in sub.groupby("sampler", sort=True):
        by = g.groupby("spp")
        err = by["abs_error"].apply(lambda s: float(np.exp(np.mean(np.log(np.maximum(s.to_numpy(float), 1e-300))))))
        bound = by["bound"].mean()
        lower = (g["variation_hk"].astype(float) * g["star_discrepancy_lower"].astype(float)).groupby(g["spp"]).mean()
        out.append(
            {
                "label": str(lab),
                "spp": [int(x) for x in err.index],
                "error": err.to_numpy(float).tolist(),
                "bound": bound.to_numpy(float).tolist(),
                "bound_lower": lower.to_numpy(float).tolist(),
            }
        )
    return out


#: Panels per row of the Koksma–Hlawka figure (one panel per sampler).
KH_COLUMNS = 3
#: The sampler drawn in grey in every panel, for comparison.
KH_BASELINE = "random"


def kh_spec(scene: str, curves: list[dict], labels, variation: float, dims) -> dict:
    """One log–log panel per sampler: |error| (solid) and V_HK·D* (dashed) against N.

    Small multiples rather than one crowded panel: nine samplers' errors and nine
    bounds on one axis could not be told apart.  Every panel has the same axes and
    shows ``random``'s error in grey for comparison; where D* is only bracketed (above
    2D) the band between V_HK times the discrepancy's lower and upper bounds is shaded
    (the true bound lies in it) and the dashed line is its upper end, the one checked.
    """
    order = {lab: i for i, lab in enumerate(labels)}
    curves = sorted(curves, key=lambda c: (order.get(c["label"], len(order)), c["label"]))
    finite = math.isfinite(variation)
    base = next((c for c in curves if c["label"] == KH_BASELINE), None)
    xs = sorted({x for c in curves for x in c["spp"]})
    vals = [
        v
        for c in curves
        for v in c["error"] + (c["bound"] + c["bound_lower"] if finite else [])
        if np.isfinite(v) and v > 0
    ]
    yrange = [min(vals) / 2, max(vals) * 2] if vals else None
    panels = []
    for c in curves:
        lab = c["label"]
        series = []
        if base is not None and base is not c:
            be = np.asarray(base["error"], float)
            ok = be > 0
            series.append(
                dict(
                    type="line",
                    label=KH_BASELINE,
                    grey=True,
                    marker=False,
                    legend=False,
                    name=f"{KH_BASELINE} (comparison)",
                    x=np.asarray(base["spp"])[ok].tolist(),
                    y=be[ok].tolist(),
                    hover=[
                        f"{KH_BASELINE}: N = {n}, |error| {v:.4g}" for n, v in zip(np.asarray(base["spp"])[ok], be[ok])
                    ],
                )
            )
        err = np.asarray(c["error"], float)
        ok = err > 0
        spp = np.asarray(c["spp"])
        if finite:
            b_, bl = np.asarray(c["bound"], float), np.asarray(c["bound_lower"], float)
            if np.any(bl < b_ * (1 - 1e-9)):
                series.append(
                    dict(
                        type="band",
                        label=lab,
                        x=spp.tolist(),
                        lo=bl.tolist(),
                        hi=b_.tolist(),
                        legend=False,
                        name=f"{lab}: V_HK·D* bracket",
                    )
                )
            series.append(
                dict(
                    type="line",
                    label=lab,
                    dash="dash",
                    marker=False,
                    legend=False,
                    name=f"{lab}: V_HK·D*",
                    x=spp.tolist(),
                    y=b_.tolist(),
                    hover=[f"<b>{_e(lab)}</b>: N = {n}, bound V_HK·D* {v:.4g}" for n, v in zip(spp, b_)],
                )
            )
        series.append(
            dict(
                type="line",
                label=lab,
                legend=True,
                name=lab,
                x=spp[ok].tolist(),
                y=err[ok].tolist(),
                hover=[
                    f"<b>{_e(lab)}</b>: N = {n}, |error| {v:.4g} (geometric mean over seeds)"
                    + (f"<br>bound {bv:.4g}" if finite else "")
                    for n, v, bv in zip(spp[ok], err[ok], np.asarray(c["bound"], float)[ok])
                ],
            )
        )
        panels.append(
            dict(
                title=lab,
                xlog=True,
                xbase=2,
                ylog=True,
                xticks=xs,
                yrange=yrange,
                series=series,
                note=None if finite else "bound: not applicable",
            )
        )
    grey = f"; grey: {KH_BASELINE}" if base is not None else ""
    if finite:
        title = f"{scene}: |error| (solid) ≤ V_HK·D* (dashed), V_HK = {variation:.4g}{grey}" + (
            "; band: D* bracketed" if dims and int(dims) > 2 else ""
        )
    else:
        title = f"{scene}: V_HK = ∞, Koksma–Hlawka bound not applicable (errors only){grey}"
    return dict(
        id=f"kh-{_slug(scene)}",
        title=title,
        panels=panels,
        columns=min(KH_COLUMNS, max(1, len(panels))),
        sharex=True,
        sharey=True,
        xlabel="N (points per pixel)",
        ylabel="|error| of pixel 0 (geometric mean over seeds)",
        legend_title="sampler",
    )


def kh_plot(path: Path, scene: str, curves: list[dict], labels, variation: float, dims) -> Path:
    """:func:`kh_spec` drawn with matplotlib to ``path`` (what ``samplerbench figures`` writes)."""
    from .. import plots

    return plots.draw(kh_spec(scene, curves, labels, variation, dims), path, labels=labels)


def _holds_table(kh) -> str:
    rows = []
    for (scene, lab), g in kh.groupby(["integrand", "sampler"], sort=True):
        h = g["holds"]
        applicable = h.map(lambda v: v is True or v is False)
        n_app = int(applicable.sum())
        if n_app:
            held = int((h[applicable] == True).sum())  # noqa: E712 - object column of bools
            ratio = (g["abs_error"] / g["bound"])[applicable]
            verdict = "holds" if held == n_app else f"VIOLATED in {n_app - held}"
            cls = "good" if held == n_app else "bad"
            cells = (
                f'<td class="num">{held} / {n_app}</td><td class="num">{_fmt(ratio.max())}</td>'
                f'<td class="num">{_fmt(ratio.median())}</td>'
            )
        else:
            bound = g["bound"].astype(float)
            verdict, cls = (
                ("not applicable (V_HK = ∞)", "none")
                if np.isinf(bound).all()
                else ("not applicable (V_HK unknown)", "none")
            )
            cells = '<td class="num">—</td><td class="num">—</td><td class="num">—</td>'
        method = "; ".join(sorted(set(map(str, g["discrepancy_method"]))))
        rows.append(
            f'<tr><td>{_e(scene)}</td><td>{_e(lab)}</td><td class="num">{len(g)}</td>{cells}'
            f'<td class="verdict v-{cls}">{_e(verdict)}</td><td>{_e(method)}</td></tr>'
        )
    return (
        '<table class="stats"><thead><tr><th>integrand</th><th>sampler</th><th>point sets</th>'
        "<th>|error| ≤ bound</th><th>max |error| / bound</th><th>median |error| / bound</th>"
        "<th>Koksma–Hlawka</th><th>D*</th></tr></thead>"
        f"<tbody>{''.join(rows)}</tbody></table>"
        '<p class="caption">One point set per render: pixel 0\'s N points. The inequality is a theorem, '
        'so "VIOLATED" would mean a wrong variation, discrepancy or integral. A ratio far below 1 is the '
        "usual looseness of the worst-case bound (and of the delta-cover discrepancy bound above 2D).</p>"
    )


#: The theory each sampler class is shown with, beside :func:`samplers.facts`'s declared range.
def _theory_text(sampler: str, params: dict, kind: str, dims: int) -> str:
    if sampler in ("random", "fixed"):
        return "−1 (Monte Carlo)"
    if sampler == "stratified":
        if dims == 2:
            return "−2 smooth / −1.5 discontinuous (jittered in 2D, Mitchell 1996)"
        return "between −2 and −1 (jittered per dimension pair; Mitchell's rates are 2D)"
    if sampler == "halton" and params.get("randomization", "owen") != "none":
        return (
            "−2 smooth (scrambled Halton is not a base-2 net: Owen 2017), −1.5 to −1 with a discontinuity"
            if kind == "smooth"
            else "−1.5 to −1 with a discontinuity"
        )
    if sampler in ("sobol", "zsobol", "pmj02"):
        return (
            "≤ −2.5 measured, N⁻³ log^(d−1) N asymptotically at powers of two (Owen-scrambled nets, Owen 1997)"
            if kind == "smooth"
            else "−1.5 to −1.33 with a discontinuity (He & Wang 2015)"
        )
    if sampler == "halton_fixed" or (sampler == "halton" and params.get("randomization") == "none"):
        return (
            f"|error| = O((log N)^{dims} / N): squared error −2 up to logs (unrandomized Halton, Koksma–Hlawka)"
            if kind == "smooth"
            else "no guarantee: V_HK = ∞"
        )
    return "see the declared range"


def _rates_table(builder, facts: dict) -> str:
    from harness.stats.convergence import shares_sequence

    conv = builder.conv
    if conv is None or not len(conv) or "metric" not in conv.columns:
        return "<p>No convergence fits.</p>"
    metric = next((m for m in RATE_METRICS if (conv["metric"] == m).any()), None)
    if metric is None:
        return "<p>No MSE fits in convergence.csv.</p>"
    rows = []
    sel = conv[(conv["metric"] == metric) & conv["scene"].isin(list(facts))]
    for _, c in sel.sort_values(["scene", "label"]).iterrows():
        f = facts.get(c["scene"], {})
        kind = str(f.get("kind", "other"))
        try:
            params = (
                json.loads(c["sampler_params"]) if isinstance(c["sampler_params"], str) and c["sampler_params"] else {}
            )
        except ValueError:
            params = {}
        declared, deterministic = declared_rate(str(c["sampler"]), params, kind)
        lo, hi = to_float(c.get("slope_lo")), to_float(c.get("slope_hi"))
        point = deterministic and math.isfinite(to_float(c.get("slope"))) and not math.isfinite(lo)
        if point:  # one point set per N, no seed distribution: the slope itself is judged
            lo = hi = to_float(c.get("slope"))
        verdict, cls, (a_lo, a_hi) = rate_verdict(
            declared,
            int(f.get("dims") or 0),
            lo,
            hi,
            to_float(c.get("spp_min")),
            to_float(c.get("spp_max")),
            deterministic,
        )
        if verdict == "no expectation" and declared is not None and shares_sequence(str(c["sampler"])):
            verdict = "no interval (shared sequence)"  # see harness.stats.convergence: seeds under-cover
        if declared is None or not math.isfinite(a_lo):
            rng = "—"
        else:
            rng = (
                _fmt(declared.steepest, "+.2f")
                if declared.steepest == declared.slowest
                else f"[{_fmt(declared.steepest, '+.2f')}, {_fmt(declared.slowest, '+.2f')}]"
            )
            rng += f" (accepted [{_fmt(a_lo, '+.2f')}, {_fmt(a_hi, '+.2f')}])"
        if point:
            ci = f"{_fmt(c.get('slope'), '+.2f')} (deterministic: no interval)"
        else:
            ci = (
                f"{_fmt(c.get('slope'), '+.2f')} [{_fmt(lo, '+.2f')}, {_fmt(hi, '+.2f')}]"
                if math.isfinite(to_float(c.get("slope")))
                else "—"
            )
        rows.append(
            f"<tr><td>{_e(c['scene'])}</td><td>{_e(kind)}</td><td>{_e(c['label'])}</td>"
            f'<td class="num">{ci}</td><td class="num">{rng}</td>'
            f"<td>{_e(_theory_text(str(c['sampler']), params, kind, int(f.get('dims') or 0)))}</td>"
            f'<td class="verdict v-{cls}">{_e(verdict)}</td></tr>'
        )
    return (
        '<table class="stats"><thead><tr><th>integrand</th><th>kind</th><th>sampler</th>'
        f"<th>fitted {metric} slope [95% CI]</th><th>declared range</th><th>theory</th><th>verdict</th>"
        f"</tr></thead><tbody>{''.join(rows)}</tbody></table>"
        f'<p class="caption">Slopes of log {metric} against log N (convergence.csv: quasi-Gamma GLM, '
        "cluster-robust 95 % intervals over the seeds; a deterministic sampler's one slope is judged as "
        "it is); the declared range is what the sampler states for the integrand's class "
        "(<code>samplers.facts(...).mse_rate</code>). The verdict accepts that range widened by "
        f"{RATE_TOLERANCE:g} on each side (asymptotic rates over a short N range); a declared N⁻³ "
        f"down to {OWEN_SLOW_END:g} in 2D, flatter in d dimensions by the log<sup>d−1</sup> N factor of "
        "Owen (1997) over the fitted range; a deterministic set on a smooth integrand down to the "
        "slope of the squared Koksma–Hlawka rate ((log N)<sup>d</sup>/N)<sup>2</sup> over that range; "
        "a sampler that stratifies dimension pairs matched at random (stratified, pmj02, zsobol: "
        "the declared range's <code>dims</code> is 2) above 2D from its declared steep end to the "
        "Monte Carlo rate −1 of the terms that span two pairs. Measured error rates of these verdicts on correct samplers: "
        "docs/METHODS.md, section 6.</p>"
    )
