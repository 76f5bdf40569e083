"""Cross-renderer agreement: the runner's test of two converged references (reference_agreement.csv).

One test only: the runner's per-pixel Welch t with the Šidák-corrected global p-value
(:func:`harness.metrics.agreement.reference_agreement`); the report shows it and does not
recompute another.
"""

from __future__ import annotations

import numpy as np

from ..fmt import e, fmt, num, verdict_class

ID = "agreement"
TITLE = "Cross-renderer agreement"


def build(b) -> str:
    """The runner's reference agreement test (reference_agreement.csv), one row per pair.

    One test only: the runner's per-pixel Welch t with the Šidák-corrected global
    p-value (:func:`harness.metrics.agreement.reference_agreement`); the report shows it and
    does not recompute another.
    """
    import pandas as pd

    path = b.run.run_dir / "reference_agreement.csv"
    if not path.exists():
        return (
            "<p>Needs references of the same scene from two renderers "
            "(<code>reference_agreement.csv</code>, written by <code>samplerbench run</code>).</p>"
        )
    df = pd.read_csv(path)
    xml_labels = xml_source_renderers(b.run.config)
    rows = []
    for _, r in df.iterrows():
        alpha = num(r.get("alpha"))
        p = num(r.get("sidak_global_p"))
        verdict = ("agree" if p >= alpha else "differ") if np.isfinite(p) and np.isfinite(alpha) else "—"
        ratios = " / ".join(fmt((num(r.get(f"mean_ratio_{c}")) - 1.0) * 100, "+.3f") for c in "rgb")
        rows.append(
            f'<tr class="agree"><td>{e(r["scene"])}</td>'
            f"<td>{_renderer_cell(r['renderer_a'], xml_labels)} vs. "
            f"{_renderer_cell(r['renderer_b'], xml_labels)}</td>"
            f'<td class="num">{ratios} %</td>'
            f'<td class="num">{fmt(r.get("rel_rmse"), ".3g")}</td>'
            f'<td class="num">{fmt(num(r.get("reject_fraction")) * 100, ".2f")} %</td>'
            f'<td class="num">{fmt(num(r.get("z4_share")) * 100, ".1f")} %</td>'
            f'<td class="num">{fmt(r.get("t_abs_mean"), ".3f")}</td>'
            f'<td class="num">{fmt(p, ".3g")}</td>'
            f'<td class="verdict v-{verdict_class(verdict)}">{e(verdict)}</td></tr>'
        )
    if not rows:
        return "<p>No pair of references to compare.</p>"
    alpha = num(df["alpha"].iloc[0]) if "alpha" in df.columns else float("nan")
    return (
        '<table class="stats"><thead><tr><th>scene</th><th>renderers</th>'
        "<th>Δ mean radiance (r / g / b)</th><th>relative RMSE between</th>"
        f"<th>pixel-channels with p &lt; {fmt(alpha, 'g')}</th><th>pixels with |t| &lt; 4</th>"
        "<th>mean |t|</th>"
        "<th>Šidák global p</th><th>verdict</th></tr></thead><tbody>"
        f"{''.join(rows)}</tbody></table>"
        '<p class="caption">The runner\'s test of the two converged references '
        "(reference_agreement.csv): per pixel and channel t = (a − b) / √(var<sub>a</sub> + "
        "var<sub>b</sub>) from each reference's batch-means variance of the mean, with "
        "Welch–Satterthwaite degrees of freedom (few batches: Student's t, not a normal law). "
        "When both renderers compute the same image the share of pixel-channels below the level "
        "is about the level itself; the Šidák-corrected global p-value of the smallest per-pixel "
        'p decides the verdict ("differ" when below the level). The references use each '
        "renderer's own independent sampler, so their noise is independent. Pixels with |t| &lt; 4: "
        "all three channels (the scene features' bar: at least 97 %, with channel means within 1 %).</p>"
        f"{_xml_source_note(xml_labels)}"
    )


def xml_source_renderers(config: dict | None) -> set[str]:
    """Labels of the run's Mitsuba renderers that render XML scenes from the file itself
    (``options: {scene_source: xml}``; :class:`harness.renderers.mitsuba.MitsubaRenderer`)."""
    out = set()
    for r in (config or {}).get("renderers") or []:
        if isinstance(r, dict) and (r.get("options") or {}).get("scene_source") == "xml":
            out.add(r.get("label") or r.get("name"))
    return out


def _renderer_cell(label: str, xml_labels: set[str]) -> str:
    extra = " (original XML)" if label in xml_labels else ""
    return f"{e(label)}{extra}"


def _xml_source_note(xml_labels: set[str]) -> str:
    if not xml_labels:
        return ""
    names = ", ".join(f"<code>{e(x)}</code>" for x in sorted(xml_labels))
    return (
        '<p class="caption">Original XML: ' + names + " is Mitsuba rendering each XML scene from the "
        "file itself (Mitsuba's own parser, plugins, textures and emitters; only the film size, the box "
        "filter and the sampler are the harness's), not the scene converted into the common spec. "
        "Its rows against the other renderers test the conversion; against Mitsuba on the converted "
        "scene, with the same reference seeds, both trace the same paths, so any difference is the "
        "conversion's alone (relative RMSE near float rounding when it is exact).</p>"
    )
