"""``scenes.csv``, the printed summary and the offline page of ``samplerbench scenes``.

The page (``index.html``) is one self-contained file: inline CSS, no script, images by
relative links (``images/<key>/embree.png`` ...), so the folder can be opened from disk
or moved as a whole.
"""

from __future__ import annotations

import html
import math
from collections import Counter
from pathlib import Path

from harness import store

from .runner import COLUMNS


def write_csv(path: Path, rows: list[dict]) -> Path:
    import pandas as pd

    extra = sorted({k for r in rows for k in r} - set(COLUMNS))
    df = pd.DataFrame(rows, columns=COLUMNS + extra)
    return store.write_csv_atomic(path, df)


def _num(v) -> float | None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(x) else x


def _ratio(x: float | None) -> str:
    return "-" if x is None else f"{x:.4f}"


def summary(rows: list[dict], skipped: int = 0) -> list[str]:
    """The printed table: counts by outcome, refusals by plugin, the checks' tallies."""
    n = len(rows)
    status = Counter(r.get("status") for r in rows)
    lines = [
        f"{n} XML scenes" + (f" ({skipped} included-only or empty files skipped)" if skipped else ""),
        f"  rendered on both renderers  {status.get('rendered', 0)}",
        f"  rendered on one renderer    {status.get('partial', 0)}",
        f"  refused with one line       {status.get('refused', 0)}",
        f"  timeout                     {status.get('timeout', 0)}",
        f"  error (a bug)               {status.get('error', 0)}",
    ]
    refused = Counter(r.get("plugin") or "(no plugin named)" for r in rows if r.get("status") == "refused")
    if refused:
        lines.append("refused, by the plugin that stopped them:")
        lines += [f"  {k:<28s}{v}" for k, v in refused.most_common()]
    conv = [r for r in rows if _num(r.get("conversion_rel_rmse")) is not None]
    if conv:
        ok = sum(bool(r.get("conversion_ok")) for r in conv)
        approx = sum(bool(r.get("approximated")) for r in conv)
        lines.append(
            f"conversion check (relative RMSE <= 1e-4): {ok}/{len(conv)} "
            f"({approx} with approximated shapes swapped for the check)"
        )
    ag = [r for r in rows if _num(r.get("z4_share")) is not None]
    if ag:
        spp = sorted({int(_num(r.get("agreement_spp")) or 0) for r in ag})
        lines.append(
            f"embree vs Mitsuba (original file), {'/'.join(map(str, spp))} spp: "
            f"means within 1 % {sum(bool(r.get('means_ok')) for r in ag)}/{len(ag)}, "
            f"means and >= 97 % |z| < 4 {sum(bool(r.get('agreement_ok')) for r in ag)}/{len(ag)}"
        )
    for name in ("embree", "mitsuba", "xml"):
        rt = [r for r in rows if r.get(f"rendertest_{name}") in ("pass", "fail")]
        if rt:
            passed = [r["scene"] for r in rt if r[f"rendertest_{name}"] == "pass"]
            what = {
                "embree": "embree",
                "mitsuba": "Mitsuba, converted",
                "xml": "Mitsuba on the file itself: the control",
            }[name]
            lines.append(
                f"Mitsuba's render test against the committed references ({what}): {len(passed)}/{len(rt)} pass"
            )
    return lines


def scene_lines(rows: list[dict]) -> list[str]:
    """One line per scene that rendered: its figures."""
    out = []
    for r in rows:
        if r.get("status") not in ("rendered", "partial"):
            continue
        conv = _num(r.get("conversion_rel_rmse"))
        z4 = _num(r.get("z4_share"))
        ratios = [_num(r.get(f"mean_ratio_{c}")) for c in "rgb"]
        parts = [
            f"conv {conv:.1e}" if conv is not None else "conv -",
            ("means " + "/".join(f"{x:.3f}" if x is not None else "-" for x in ratios)) if z4 is not None else "",
            f"z4 {z4:.3f}" if z4 is not None else "",
            f"rendertest {r.get('rendertest_embree')}" if r.get("rendertest_embree") else "",
            f"[{r['approximated']}]" if r.get("approximated") else "",
        ]
        out.append(f"  {r['scene']}: " + "  ".join(p for p in parts if p))
    return out


_CSS = """body{font:14px system-ui,sans-serif;margin:1.5em;color:#222}
table{border-collapse:collapse}td,th{border-bottom:1px solid #ddd;padding:4px 8px;vertical-align:top;text-align:left}
th{position:sticky;top:0;background:#f6f6f6}img{width:96px;height:96px;image-rendering:pixelated;background:#000}
.refused{color:#a00}.ok{color:#070}.fail{color:#a00}.small{font-size:12px;color:#555;max-width:36em}
td{overflow-wrap:anywhere}td:first-child{max-width:16em}details ul{margin:2px 0;padding-left:1.2em}
pre{background:#f6f6f6;padding:8px}"""


def _notes(text: str) -> str:
    """The loader's warnings, folded: each message once with its count (file:line left out)."""
    import re

    counts = Counter(re.sub(r"^\S+?:\d+: ", "", part.strip()) for part in text.split("; ") if part.strip())
    items = "".join(f"<li>{html.escape(m)}{f' (x{n})' if n > 1 else ''}</li>" for m, n in counts.items())
    return f"<details><summary>{sum(counts.values())} conversion notes</summary><ul>{items}</ul></details>"


def _img(row: dict, key: str, out: Path) -> str:
    rel = row.get(f"img_{key}")
    if isinstance(rel, str) and rel and (out / rel).exists():
        return f'<img src="{html.escape(rel)}" alt="{key}">'
    return '<span class="small">-</span>'


def _verdict(v) -> str:
    if v is True or v == "True" or v == "pass":
        return '<span class="ok">pass</span>'
    if v is False or v == "False" or v == "fail":
        return '<span class="fail">fail</span>'
    return html.escape(str(v)) if v not in (None, "") else "-"


def write_page(out: Path, rows: list[dict], lines: list[str]) -> Path:
    """``OUT/index.html``: the summary, then per scene its thumbnails and figures."""
    out = Path(out)
    spp = sorted({int(_num(r.get("agreement_spp")) or 0) for r in rows if _num(r.get("agreement_spp"))})
    check = sorted({int(_num(r.get("conversion_spp")) or 0) for r in rows if _num(r.get("conversion_spp"))})
    caption = (
        "<p class='small'>embree: its reference of the converted scene"
        f"{' (' + '/'.join(map(str, spp)) + ' spp)' if spp else ''}; Mitsuba: its render of the "
        f"converted scene in the conversion check{' (' + '/'.join(map(str, check)) + ' spp)' if check else ''};"
        " original XML: Mitsuba's reference of the file itself; reference: the folder's committed "
        "reference (refs/). One exposure per row.</p>"
    )
    body = [
        f"<h1>samplerbench scenes</h1><pre>{html.escape(chr(10).join(lines))}</pre>",
        caption,
        (
            "<table><tr><th>scene</th><th>embree</th><th>Mitsuba</th><th>original XML</th>"
            "<th>reference</th><th>outcome</th></tr>"
        ),
    ]
    for r in rows:
        conv = _num(r.get("conversion_rel_rmse"))
        z4 = _num(r.get("z4_share"))
        facts = [f"<b>{html.escape(str(r.get('status')))}</b>"]
        if r.get("reason"):
            facts.append(f'<span class="refused">{html.escape(str(r["reason"]))}</span>')
        if conv is not None:
            facts.append(f"conversion relative RMSE {conv:.2e} {_verdict(r.get('conversion_ok'))}")
        if r.get("approximated"):
            facts.append(f"approximated: {html.escape(str(r['approximated']))}")
        if r.get("notes"):
            facts.append(_notes(str(r["notes"])))
        if z4 is not None:
            # "-": a channel whose ratio is undefined (0 in both images), as the printed rows
            ratios = "/".join(_ratio(_num(r.get(f"mean_ratio_{c}"))) for c in "rgb")
            facts.append(
                f"embree/Mitsuba means {ratios}, |z| &lt; 4: {z4:.1%} "
                f"({int(_num(r.get('agreement_spp')) or 0)} spp) {_verdict(r.get('agreement_ok'))}"
            )
        for name in ("embree", "mitsuba", "xml"):
            if r.get(f"rendertest_{name}"):
                facts.append(
                    f"render test ({name}) vs {html.escape(str(r.get('refs')))}: "
                    f"{_verdict(r.get(f'rendertest_{name}'))}"
                )
        body.append(
            f"<tr><td>{html.escape(str(r.get('scene')))}</td><td>{_img(r, 'embree', out)}</td>"
            f"<td>{_img(r, 'mitsuba', out)}</td><td>{_img(r, 'xml', out)}</td>"
            f"<td>{_img(r, 'ref', out)}</td><td class='small'>{'<br>'.join(facts)}</td></tr>"
        )
    body.append("</table>")
    page = (
        f"<!doctype html><html><head><meta charset='utf-8'><title>samplerbench scenes</title>"
        f"<style>{_CSS}</style></head><body>{''.join(body)}</body></html>"
    )
    return store.write_text_atomic(out / "index.html", page)
