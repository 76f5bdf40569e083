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

from harness.values import to_float

SECTION_ID = "integrands"
TITLE = "Integrands with known answers"
#: Convergence metric whose fitted slope is shown (the MSE: the analytic reference is exact).
RATE_METRICS = ("mse", "mse_corrected")
#: Most integrands drawn per kind (finite / infinite variation): one figure each.
MAX_FIGURES = 3


def _e(x) -> str:
    return html.escape(str(x), quote=True)


_num = to_float


def _fmt(v, spec=".3g") -> str:
    f = _num(v)
    if math.isinf(f):
        return "∞"
    if not math.isfinite(f):
        return "—"
    return format(f, spec).replace("-", "−")


def _slug(*parts) -> str:
    return "-".join(re.sub(r"[^A-Za-z0-9_.]+", "_", str(p)) for p in parts)


def page_entries(builder) -> tuple:
    """``((id, title, fn),)`` when the run has analytic renders, else ``()`` (the builder's hook)."""
    res = builder.res
    if "renderer_name" not in res.columns or not (res["renderer_name"] == "analytic").any():
        return ()
    return ((SECTION_ID, TITLE, lambda: section(builder)),)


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


def section(builder) -> str:
    from harness.integrands import koksma_hlawka as khmod
    from harness.integrands import parse_variation

    run_dir = builder.run.run_dir
    kh = khmod.read(run_dir)
    if kh is None:
        khmod.write(run_dir)
        kh = khmod.read(run_dir)
    facts = _facts_of_run(run_dir)
    if kh is None or not len(kh):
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
        path = builder.out / f"kh-{_slug(scene)}.svg"
        method = ", ".join(sorted(set(map(str, sub["discrepancy_method"]))))
        builder._figure(kh_plot, path, scene, curves, labels, v, facts[scene].get("dims"))
        if math.isfinite(v):
            cap = (f"{_e(scene)} (V<sub>HK</sub> = {_fmt(v)}): |error| of pixel 0's estimate (solid; "
                   f"geometric mean over seeds) and the Koksma–Hlawka bound V<sub>HK</sub>·D* of the very "
                   f"point set that pixel used (dashed; D*: {_e(method)}).")
        else:
            cap = (f"{_e(scene)}: infinite Hardy–Krause variation, so the bound is not applicable (∞): "
                   f"only the errors (geometric mean over seeds of pixel 0's |error|) are drawn. QMC still "
                   f"converges here, which the inequality neither promises nor forbids.")
        figs.append(f'<figure class="conv" id="kh-{_slug(scene)}"><img src="{builder.rel(path)}" '
                    f'alt="{_e(scene)} Koksma-Hlawka"><figcaption>{cap}</figcaption></figure>')
    if figs:
        parts.append(f'<div class="figrow">{"".join(figs)}</div>')
    parts.append(_holds_table(kh))
    parts.append(_rates_table(builder, facts))
    return "\n".join(parts)


def _intro() -> str:
    return ('<p>The <code>analytic</code> renderer integrates functions on [0,1]<sup>d</sup> whose '
            'integrals are known exactly: each pixel is an independent estimate (the sampler\'s mean of '
            'f over dimensions 0…d−1 at that pixel), the reference is the exact value with zero variance, '
            'so the image MSE is the estimator\'s mean squared error. The Koksma–Hlawka inequality '
            '|error| ≤ V<sub>HK</sub>(f)·D*(P) holds for every point set P when the Hardy–Krause variation '
            'is finite; <a href="koksma_hlawka.csv"><code>koksma_hlawka.csv</code></a> checks it on the point set of pixel 0 of every render '
            '(D* exact in 2D up to 4096 points, a delta-cover upper bound above, named in its '
            '<code>discrepancy_method</code> column).</p>')


def _facts_table(facts: dict) -> str:
    rows = []
    for scene, f in sorted(facts.items()):
        rows.append(f"<tr><td>{_e(scene)}</td><td class=\"num\">{_e(f.get('dims'))}</td>"
                    f"<td>{_e(f.get('kind'))}</td><td class=\"num\">{_fmt(f.get('integral'), '.10g')}</td>"
                    f"<td class=\"num\">{_fmt(_variation(f.get('variation_hk')), '.6g')}</td>"
                    f"<td>{_e(f.get('description', ''))}</td>"
                    f"<td>{_e(f.get('integral_note', ''))}; V<sub>HK</sub>: {_e(f.get('variation_note', ''))}</td></tr>")
    return ('<table class="stats"><thead><tr><th>integrand</th><th>d</th><th>kind</th><th>integral</th>'
            '<th>V<sub>HK</sub></th><th>definition</th><th>how the numbers are known</th></tr></thead>'
            f'<tbody>{"".join(rows)}</tbody></table>')


def _variation(v):
    from harness.integrands import parse_variation

    try:
        return parse_variation(v)
    except (TypeError, ValueError):
        return math.nan


def _curves(sub) -> list[dict]:
    out = []
    for lab, g in sub.groupby("sampler", sort=True):
        by = g.groupby("spp")
        err = by["abs_error"].apply(lambda s: float(np.exp(np.mean(np.log(np.maximum(s.to_numpy(float), 1e-300))))))
        bound = by["bound"].mean()
        out.append({"label": str(lab), "spp": [int(x) for x in err.index], "error": err.to_numpy(float).tolist(),
                    "bound": bound.to_numpy(float).tolist()})
    return out


def kh_plot(path: Path, scene: str, curves: list[dict], labels, variation: float, dims) -> Path:
    """|error| (solid) and V_HK·D* (dashed) against N per sampler, log–log."""
    from . import plots

    fig = plots._figure()
    ax = fig.add_subplot(1, 1, 1)
    xs = set()
    for c in curves:
        col = plots.color_for(labels, c["label"]) if c["label"] in labels else None
        spp = np.asarray(c["spp"], float)
        err = np.asarray(c["error"], float)
        ok = err > 0
        ax.loglog(spp[ok], err[ok], "-o", color=col, ms=3, lw=1.2, label=c["label"], base=2)
        b = np.asarray(c["bound"], float)
        if np.isfinite(b).any():
            ax.loglog(spp, b, "--", color=col, lw=1.0, base=2)
        xs.update(c["spp"])
    ax.set_yscale("log", base=10)
    ax.set_xlabel("N (points per pixel)")
    ax.set_ylabel("|error| of pixel 0")
    if math.isfinite(variation):
        ax.set_title(f"{scene}: |error| (solid) ≤ V_HK·D* (dashed), V_HK = {variation:.4g}", fontsize=9)
    else:
        ax.set_title(f"{scene}: V_HK = ∞, Koksma–Hlawka bound not applicable", fontsize=9)
    plots._log_axes(ax, sorted(xs))
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return plots._save(fig, path)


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
            cells = (f"<td class=\"num\">{held} / {n_app}</td><td class=\"num\">{_fmt(ratio.max())}</td>"
                     f"<td class=\"num\">{_fmt(ratio.median())}</td>")
        else:
            bound = g["bound"].astype(float)
            verdict, cls = ("not applicable (V_HK = ∞)", "none") if np.isinf(bound).all() else \
                ("not applicable (V_HK unknown)", "none")
            cells = "<td class=\"num\">—</td><td class=\"num\">—</td><td class=\"num\">—</td>"
        method = "; ".join(sorted(set(map(str, g["discrepancy_method"]))))
        rows.append(f"<tr><td>{_e(scene)}</td><td>{_e(lab)}</td><td class=\"num\">{len(g)}</td>{cells}"
                    f"<td class=\"verdict v-{cls}\">{_e(verdict)}</td><td>{_e(method)}</td></tr>")
    return ('<table class="stats"><thead><tr><th>integrand</th><th>sampler</th><th>point sets</th>'
            '<th>|error| ≤ bound</th><th>max |error| / bound</th><th>median |error| / bound</th>'
            '<th>Koksma–Hlawka</th><th>D*</th></tr></thead>'
            f'<tbody>{"".join(rows)}</tbody></table>'
            '<p class="caption">One point set per render: pixel 0\'s N points. The inequality is a theorem, '
            'so "VIOLATED" would mean a wrong variation, discrepancy or integral. A ratio far below 1 is the '
            'usual looseness of the worst-case bound (and of the delta-cover discrepancy bound above 2D).</p>')


#: The theory each sampler class is shown with, beside :func:`samplers.facts`'s declared range.
def _theory_text(sampler: str, params: dict, kind: str, dims: int) -> str:
    if sampler in ("random", "fixed"):
        return "−1 (Monte Carlo)"
    if sampler == "stratified":
        if dims == 2:
            return "−2 smooth / −1.5 discontinuous (jittered in 2D, Mitchell 1996)"
        return "between −2 and −1 (jittered per dimension pair; Mitchell's rates are 2D)"
    if sampler in ("sobol", "zsobol", "pmj02") or (sampler == "halton" and params.get("randomization", "owen") == "owen"):
        return ("≤ −2.5 measured, N⁻³ log^(d−1) N asymptotically at powers of two (Owen-scrambled nets, Owen 1997)"
                if kind == "smooth" else "−1.5 to −1.33 with a discontinuity (He & Wang 2015)")
    if sampler == "halton_fixed" or (sampler == "halton" and params.get("randomization") == "none"):
        return (f"|error| = O((log N)^{dims} / N): squared error −2 up to logs (unrandomized Halton, "
                "Koksma–Hlawka)" if kind == "smooth" else "no guarantee: V_HK = ∞")
    return "see the declared range"


#: Slack on each side of a theory range for the verdict: the rates are asymptotic and the
#: fits span N = 4..4096, where log factors and the first levels bend the slope (measured on
#: configs/integrands.yaml: random/fixed within 0.12 of -1, jittered within 0.06 of -2/-1.5).
RATE_TOLERANCE = 0.15
#: Owen (1997): variance N^-3 log^(d-1) N.  The issue's "<= -2.5 at powers of two" is the
#: slow end in 2D; in d dimensions the log factor flattens a fit over [N1, N2] by
#: (d-1) (ln ln N2 - ln ln N1) / (ln N2 - ln N1) (0.26 per dimension over 4..4096).
OWEN_SLOW_END = -2.5


def owen_slow_end(dims: int, n1: float, n2: float) -> float:
    """Slowest accepted MSE slope of an Owen-scrambled net on a smooth integrand."""
    return max(OWEN_SLOW_END, -3.0 + (dims - 1) * log_flattening(n1, n2))


def log_flattening(n1: float, n2: float) -> float:
    """``(ln ln N2 - ln ln N1) / (ln N2 - ln N1)``: the slope a factor ``log N`` adds to a log-log fit."""
    if not (n1 > 1 and n2 > n1):
        return 0.0
    return (math.log(math.log(n2)) - math.log(math.log(n1))) / (math.log(n2) - math.log(n1))


def acceptance_range(declared, sampler: str, dims: int, n1: float = 4, n2: float = 4096,
                     deterministic: bool = False) -> tuple[float, float]:
    """The slope range the verdict accepts: the declared MSE range, made finite-N honest.

    * a declared N^-3 (Owen-scrambled nets, smooth) accepts down to :func:`owen_slow_end`
      (no further tolerance: that end is already the finite-N allowance);
    * a deterministic set on a smooth integrand (declared -2: Koksma–Hlawka with
      |error| = O((log N)^d / N)) down to ``-2 + 2 d`` :func:`log_flattening` -- the
      squared bound's slope over the fitted range (-0.97 in 2D over 4..4096: a weak check,
      as the theory is);
    * ``stratified`` above 2D: [-2, -1] (it jitters dimension pairs; Mitchell's rates are 2D);
    * otherwise :data:`RATE_TOLERANCE` on both sides.
    """
    lo, hi = declared.steepest - RATE_TOLERANCE, declared.slowest + RATE_TOLERANCE
    if declared.slowest <= -3.0:
        hi = owen_slow_end(dims, n1, n2)
    if deterministic and declared.slowest == -2.0:
        hi = max(hi, -2.0 + 2 * dims * log_flattening(n1, n2))
    if sampler == "stratified" and dims > 2:
        lo, hi = min(lo, -2.0 - RATE_TOLERANCE), -1.0 + RATE_TOLERANCE
    return lo, hi


def _rates_table(builder, facts: dict) -> str:
    import samplers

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
            params = json.loads(c["sampler_params"]) if isinstance(c["sampler_params"], str) and c["sampler_params"] else {}
        except ValueError:
            params = {}
        declared, deterministic = None, False
        if kind in ("smooth", "discontinuous"):
            try:
                sf = samplers.facts(str(c["sampler"]), params)
                declared, deterministic = sf.mse_rate(kind), not sf.randomized
            except Exception:  # noqa: BLE001 - a sampler without facts: no declared range
                declared = None
        lo, hi = _num(c.get("slope_lo")), _num(c.get("slope_hi"))
        if declared is None or not (math.isfinite(lo) and math.isfinite(hi)):
            rng, verdict, cls = "—", "no expectation", "none"
        else:
            rng = (_fmt(declared.steepest, "+.2f") if declared.steepest == declared.slowest
                   else f"[{_fmt(declared.steepest, '+.2f')}, {_fmt(declared.slowest, '+.2f')}]")
            a_lo, a_hi = acceptance_range(declared, str(c["sampler"]), int(f.get("dims") or 0),
                                          _num(c.get("spp_min")), _num(c.get("spp_max")), deterministic)
            rng += f" (accepted [{_fmt(a_lo, '+.2f')}, {_fmt(a_hi, '+.2f')}])"
            if hi < a_lo:
                verdict, cls = "faster than expected", "fast"
            elif lo > a_hi:
                verdict, cls = "slower than expected", "bad"
            else:
                verdict, cls = "as expected", "good"
        ci = (f"{_fmt(c.get('slope'), '+.2f')} [{_fmt(lo, '+.2f')}, {_fmt(hi, '+.2f')}]"
              if math.isfinite(_num(c.get("slope"))) else "—")
        rows.append(f"<tr><td>{_e(c['scene'])}</td><td>{_e(kind)}</td><td>{_e(c['label'])}</td>"
                    f"<td class=\"num\">{ci}</td><td class=\"num\">{rng}</td>"
                    f"<td>{_e(_theory_text(str(c['sampler']), params, kind, int(f.get('dims') or 0)))}</td>"
                    f"<td class=\"verdict v-{cls}\">{_e(verdict)}</td></tr>")
    return ('<table class="stats"><thead><tr><th>integrand</th><th>kind</th><th>sampler</th>'
            f'<th>fitted {metric} slope [95% CI]</th><th>declared range</th><th>theory</th><th>verdict</th>'
            f'</tr></thead><tbody>{"".join(rows)}</tbody></table>'
            f'<p class="caption">Slopes of log {metric} against log N (convergence.csv, seed-bootstrap '
            'intervals); the declared range is what the sampler states for the integrand\'s class '
            '(<code>samplers.facts(...).mse_rate</code>). The verdict accepts that range widened by '
            f'{RATE_TOLERANCE:g} on each side (asymptotic rates over a short N range); a declared N⁻³ '
            f'down to {OWEN_SLOW_END:g} in 2D, flatter in d dimensions by the log<sup>d−1</sup> N factor of '
            'Owen (1997) over the fitted range; a deterministic set on a smooth integrand down to the '
            'slope of the squared Koksma–Hlawka rate ((log N)<sup>d</sup>/N)<sup>2</sup> over that range; '
            'jittered sampling above 2D in [−2, −1] (it stratifies dimension pairs). Samplers that stratify dimension pairs (stratified, pmj02) need '
            'not reach their 2D rates on 4D integrands: a "slower" verdict there is a finding about the '
            'construction, not noise.</p>')
