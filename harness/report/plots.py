"""Matplotlib figures: the report's plot specs drawn for papers and slides, and the compare page.

A *plot spec* is the data of one plot, as the report's sections make it
(:meth:`harness.report.builder.ReportBuilder.plot`), JSON-able::

    {"id", "title", "kind": "xy" | "null", "columns", "sharex", "sharey", "xlabel", "ylabel",
     "legend_title", "renderers_used",
     "panels": [{"title", "xlabel", "ylabel", "xlog", "xbase", "ylog", "xticks", "xticklabels",
                 "yticks", "yticklabels", "xrange", "yrange", "square", "note",
                 "series": [{"type": "line" | "points" | "band" | "guide" | "hline" | "null",
                             "label" (sampler: colour, legend group), "renderer" (line style, marker),
                             "name", "legend", "x", "y", "lo", "hi", "hover", ...}]}]}

The page draws the same specs with plotly.js (``report.js``); :func:`draw` draws them
with matplotlib for ``samplerbench figures``.  Colours (:data:`PALETTE`) follow the
config's sampler order, the same in the page and in every figure.

matplotlib is imported inside the functions (``Figure`` objects, no pyplot state), so
importing :mod:`harness.report` stays cheap.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

#: One colour per sampler label (the config's order), the same in every figure and in the
#: page: Okabe & Ito's colour-blind-safe set (2008, without its yellow, too light on white),
#: then Paul Tol's "muted" colours for runs with more samplers.
PALETTE = [
    "#0072B2",
    "#D55E00",
    "#009E73",
    "#E69F00",
    "#CC79A7",
    "#56B4E9",
    "#000000",
    "#882255",
    "#44AA99",
    "#999933",
    "#332288",
    "#AA4499",
]
_COLORS = PALETTE
GREY = "#9a9a9a"
FLAG_COLOR = "#d62728"
#: One line style and marker per renderer (the config's order).
_STYLES = {0: ("-", "o"), 1: ("--", "s"), 2: (":", "^"), 3: ("-.", "D")}


def color_for(labels: list[str], label: str) -> str:
    if label not in labels:
        return "#000000"
    return _COLORS[labels.index(label) % len(_COLORS)]


def style_for(renderers: list[str], renderer: str) -> tuple[str, str]:
    if renderer not in renderers:
        return _STYLES[0]
    return _STYLES[renderers.index(renderer) % len(_STYLES)]


_SUP = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
# Plain text everywhere: mathtext parsing dominated the report's build time, and SVG text
# kept as text (not glyph paths) stays small and selectable.
_RC = {"svg.fonttype": "none", "axes.formatter.use_mathtext": False, "svg.hashsalt": "samplerbench"}


def pow10_label(v: float) -> str:
    """``1000 -> '10³'``, ``0.005 -> '5×10⁻³'`` (Unicode superscripts, no mathtext)."""
    if not np.isfinite(v) or v <= 0:
        return ""
    e = int(np.floor(np.log10(v) + 1e-9))
    m = v / 10.0**e
    exp = str(e).translate(_SUP)
    return f"10{exp}" if abs(m - 1) < 1e-6 else f"{m:.2g}×10{exp}"


def _symlog_label(v: float) -> str:
    """Tick label of a symlog axis: ``0``, ``10¹``, ``−10²`` (decades, as matplotlib labels them)."""
    if v == 0:
        return "0"
    return ("−" if v < 0 else "") + pow10_label(abs(v))


def _log_axes(ax, xticks) -> None:
    """log2 x axis labelled with the spp levels; log10 y axis with 10ⁿ labels."""
    from matplotlib import ticker

    if xticks:
        ax.xaxis.set_major_locator(ticker.FixedLocator(xticks))
        ax.xaxis.set_major_formatter(ticker.FixedFormatter([f"{int(x)}" for x in xticks]))
        ax.xaxis.set_minor_locator(ticker.NullLocator())
    ax.yaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: pow10_label(v)))
    lo, hi = ax.get_ylim()
    if hi / max(lo, 1e-300) < 10:  # less than a decade: label the 2x and 5x minor ticks too

        def minor(v, _):
            m = v / 10.0 ** np.floor(np.log10(v) + 1e-9) if v > 0 else 0
            return pow10_label(v) if min(abs(m - 2), abs(m - 5)) < 1e-6 else ""

        ax.yaxis.set_minor_formatter(ticker.FuncFormatter(minor))
    else:
        ax.yaxis.set_minor_formatter(ticker.NullFormatter())


def _figure(w=6.4, h=4.2, layout: str | None = "constrained"):
    import matplotlib
    from matplotlib.figure import Figure

    matplotlib.rcParams.update(_RC)
    fig = Figure(figsize=(w, h), layout=layout)
    return fig


def _save(fig, path: Path, spines_in_layout: bool = True) -> Path:
    """Write ``fig``; ``spines_in_layout=False`` leaves the spines out of constrained layout.

    A spine's extent asks its axis to update every tick (~5 % of a build's figure time);
    where the tick labels already bound the margins the layout, and so the file, is the
    same (checked byte for byte on the convergence, efficiency, spectrum and scatter
    figures; not on the artifact-null and lecture figures, which keep them).
    """
    if not spines_in_layout:
        for ax in fig.axes:
            for sp in ax.spines.values():
                sp.set_in_layout(False)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format=path.suffix.lstrip("."), metadata={"Date": None} if path.suffix == ".svg" else None)
    return path


def metric_exponent_scale(metric: str) -> float:
    """Rate of ``metric`` relative to MSE: RMSE-like metrics fall at half the MSE rate."""
    return 0.5 if metric.startswith("rmse") else 1.0


def convergence_plot(
    path: Path, scene: str, metric: str, curves: list[dict], labels, renderers, floors: dict[str, float]
) -> Path:
    """Log-log error against samples per pixel for one scene, both renderers.

    Parameters
    ----------
    curves : list of dict
        ``renderer, label, spp (array), mean, lo, hi`` (error bars across seeds),
        optionally ``slope, slope_lo, slope_hi``.
    floors : dict renderer -> float
        The reference-noise floor of ``metric`` (what the reference's own variance
        contributes); drawn as a horizontal line.
    """
    fig = _figure(7.4, 4.2)
    ax = fig.add_subplot()
    all_spp, all_y, first = [], [], []
    slopes: dict = {}
    drawn: dict = {}
    for c in curves:
        ls, mk = style_for(renderers, c["renderer"])
        col = color_for(labels, c["label"])
        x, y = np.asarray(c["spp"], float), np.asarray(c["mean"], float)
        ok = np.isfinite(y) & (y > 0)
        if not ok.any():
            continue
        lo = np.clip(np.asarray(c["lo"], float), y * 1e-3, None)
        hi = np.asarray(c["hi"], float)
        err = np.vstack([y - lo, hi - y])[:, ok]
        ax.errorbar(x[ok], y[ok], yerr=np.clip(err, 0, None), color=col, ls=ls, marker=mk, ms=4, lw=1.4, capsize=2.5)
        if c.get("slope") is not None and np.isfinite(c["slope"]):
            slopes.setdefault(c["label"], {})[c["renderer"]] = c["slope"]
        drawn.setdefault(c["label"], set()).add(c["renderer"])
        all_spp.extend(x[ok])
        all_y.extend(y[ok])
        first.append(y[ok][0])
    if all_spp:
        x0, x1 = min(all_spp), max(all_spp)
        xs = np.array([x0, x1])
        # guides start just above the highest curve's first point, so they never hide data
        y0 = 1.6 * max(first)
        k = metric_exponent_scale(metric)
        guides = ((1.0, "N⁻¹"), (2.0, "N⁻²")) if k == 1 else ((0.5, "N⁻¹ᐟ²"), (1.0, "N⁻¹"))
        for e, lab in guides:
            ys = y0 * (xs / x0) ** (-e)
            ax.plot(xs, ys, color="0.55", lw=0.9, ls=(0, (4, 3)), zorder=0)
            ax.annotate(
                f"∝ {lab}",
                (xs[-1], ys[-1]),
                fontsize=8,
                color="0.4",
                xytext=(3, 0),
                textcoords="offset points",
                va="center",
            )
    # one line per distinct floor: renderers whose references are equally noisy share it
    shown: list[list] = []
    for r, f in floors.items():
        if f is None or not np.isfinite(f) or f <= 0:
            continue
        for g in shown:
            if abs(np.log(f / g[0])) < np.log(1.25):
                g[1].append(r)
                break
        else:
            shown.append([f, [r]])
    shown.sort(key=lambda g: g[0])
    for i, (f, rs) in enumerate(shown):
        ls, _ = style_for(renderers, rs[0])
        ax.axhline(f, color="k", lw=1.0, ls=ls, alpha=0.6)
        # a floor within 2x of the next one up has its label under the line: no overlap
        below = i + 1 < len(shown) and shown[i + 1][0] < 2 * f
        ax.annotate(
            f"reference noise ({', '.join(rs)})",
            (0.99, f),
            xycoords=("axes fraction", "data"),
            fontsize=7.5,
            va="top" if below else "bottom",
            ha="right",
            color="0.25",
        )
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    _log_axes(ax, sorted(set(all_spp)))
    ax.set_xlabel("samples per pixel N")
    ax.set_ylabel(metric.replace("_", " ").upper() if len(metric) <= 6 else metric.replace("_", " "))
    ax.set_title(f"{scene}: {metric} vs. spp", fontsize=10)
    ax.grid(True, which="major", alpha=0.3)
    from matplotlib.lines import Line2D

    used = [r for r in renderers if any(r in d for d in drawn.values())]
    handles, names = [], []
    for lab in labels:
        if lab not in drawn:
            continue
        handles.append(Line2D([], [], color=color_for(labels, lab), lw=2))
        sl = slopes.get(lab, {})
        names.append(f"{lab}  " + " / ".join(f"{sl[r]:+.2f}" if r in sl else "—" for r in used if r in drawn[lab]))
    if len(used) > 1:  # line styles tell the renderers apart
        for r in used:
            ls, mk = style_for(renderers, r)
            handles.append(Line2D([], [], color="0.3", ls=ls, marker=mk, ms=4))
            names.append(f"renderer: {r}")
    ax.legend(
        handles,
        names,
        fontsize=7,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        framealpha=0.9,
        title="sampler  slope (" + " / ".join(used) + ")",
        title_fontsize=7,
        borderaxespad=0,
    )
    return _save(fig, path, spines_in_layout=False)


# -- plot specs drawn with matplotlib (samplerbench figures) ---------------------------------
#: Figure styles: widths (inches) of a one- and a two-column figure, type sizes (points).
STYLES = {
    "paper": dict(one=3.3, two=6.9, font=8.0, small=7.0, title=9.0, lw=1.0, ms=3.0, height=2.3, titles=False),
    "slides": dict(one=6.4, two=12.0, font=14.0, small=12.0, title=16.0, lw=2.0, ms=6.0, height=4.2, titles=True),
}
#: rcParams of the figures: fonts embedded as TrueType (PDF) and glyph outlines (SVG),
#: no creation dates and a fixed SVG id salt, so the same data give the same bytes.
FIGURE_RC = {
    "pdf.fonttype": 42,
    "ps.fonttype": 42,
    "svg.fonttype": "path",
    "svg.hashsalt": "samplerbench",
    "axes.formatter.use_mathtext": False,
    "font.family": "DejaVu Sans",
    "path.simplify": False,
}


def plain(text) -> str:
    """A spec's text without the page's markup (``<br>`` becomes a new line)."""
    import re

    return re.sub(r"<[^>]+>", "", str(text or "").replace("<br>", "\n"))


def is_wide(spec: dict) -> bool:
    """Two-column figure: more than one panel (small multiples, the null test, point sets)."""
    return len(spec.get("panels") or []) > 1


def figure_size(spec: dict, style: str = "paper") -> tuple[float, float]:
    st = STYLES[style]
    panels = spec.get("panels") or [{}]
    if not is_wide(spec):
        h = st["height"] + (0.55 if spec.get("legend", True) else 0.0) * st["font"] / 8
        return st["one"], round(h, 2)
    ncol = int(spec.get("columns") or len(panels))
    nrow = -(-len(panels) // ncol)
    w = st["two"]
    if spec.get("kind") == "null":
        rows = max(len(p.get("yticklabels") or []) for p in panels)
        return w, round(0.9 * st["font"] / 8 + 0.16 * rows * st["font"] / 8 + 0.5, 2)
    pw = w / ncol
    square = all(p.get("square") for p in panels)
    ph = pw * (1.05 if square else 0.72) + 0.25 * st["font"] / 8
    return w, round(ph * nrow + 0.3, 2)


def _apply_axes(ax, panel: dict, st: dict) -> None:
    from matplotlib import ticker

    if panel.get("xlog"):
        ax.set_xscale("log", base=panel.get("xbase") or 10)
    if panel.get("ylog"):
        ax.set_yscale("log")
    if panel.get("xrange"):
        ax.set_xlim(*panel["xrange"])
    if panel.get("yrange"):
        ax.set_ylim(*panel["yrange"])
    if panel.get("xticks"):
        ax.xaxis.set_major_locator(ticker.FixedLocator(panel["xticks"]))
        labels = panel.get("xticklabels") or [f"{x:g}" for x in panel["xticks"]]
        ax.xaxis.set_major_formatter(ticker.FixedFormatter(labels))
        ax.xaxis.set_minor_locator(ticker.NullLocator())
    elif panel.get("xlog"):
        ax.xaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(ticker.NullFormatter())
    if panel.get("yticks") is not None and panel.get("yticklabels"):
        ax.set_yticks(panel["yticks"], panel["yticklabels"])
    elif panel.get("yticks"):
        ax.yaxis.set_major_locator(ticker.FixedLocator(panel["yticks"]))
    if panel.get("ylog"):
        ax.yaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: pow10_label(v)))
        ax.yaxis.set_minor_formatter(ticker.NullFormatter())
    if panel.get("square"):
        ax.set_aspect("equal")
    if panel.get("xticklabels") and len(panel["xticklabels"]) > 3:
        for t in ax.get_xticklabels():
            t.set_rotation(20)
            t.set_ha("right")
    ax.tick_params(labelsize=st["small"])
    ax.grid(True, which="major", alpha=0.3, lw=0.5)


def _draw_null(ax, s: dict, color: str, st: dict) -> None:
    from matplotlib.patches import Rectangle

    y = s["y"]
    if s.get("q"):
        q1, q25, q50, q75, q99 = s["q"]
        ax.plot([q1, q99], [y, y], color="0.6", lw=st["lw"], zorder=1)
        ax.add_patch(
            Rectangle((q25, y - 0.25), q75 - q25, 0.5, facecolor="0.88", edgecolor="0.45", lw=st["lw"] * 0.8, zorder=1)
        )
        ax.plot([q50, q50], [y - 0.25, y + 0.25], color="0.4", lw=st["lw"], zorder=2)
    ax.plot([s["threshold"]] * 2, [y - 0.38, y + 0.38], color="k", lw=st["lw"] * 1.2, zorder=2)
    if s.get("flag"):
        ax.scatter(
            [s["observed"]],
            [y],
            marker="X",
            s=(st["ms"] * 2.2) ** 2,
            c=FLAG_COLOR,
            edgecolors="k",
            linewidths=0.6,
            zorder=3,
        )
    else:
        ax.scatter([s["observed"]], [y], marker="o", s=(st["ms"] * 1.6) ** 2, c=color, linewidths=0, zorder=3)


def _draw_series(ax, s: dict, labels, renderers, st: dict, xr) -> None:
    t = s.get("type", "line")
    color = GREY if s.get("grey") else color_for(labels, s.get("label"))
    ls, mk = style_for(renderers, s.get("renderer"))
    if s.get("dash") == "dash":
        ls = "--"
    if t == "null":
        _draw_null(ax, s, color, st)
        return
    if t == "hline":
        ax.axhline(s["y"], color="k", lw=st["lw"], ls=ls, alpha=0.6)
        # at the left end: the guides' labels sit at the right one
        ax.annotate(
            plain(s.get("text")),
            (0.01, s["y"]),
            xycoords=("axes fraction", "data"),
            fontsize=st["small"],
            va="top" if s.get("below") else "bottom",
            ha="left",
            color="0.25",
        )
        return
    x, y = np.asarray(s.get("x", []), float), np.asarray(s.get("y", []), float)
    if t == "guide":
        ax.plot(x, y, color="0.55", lw=st["lw"] * 0.8, ls=(0, (4, 3)), zorder=0)
        ax.annotate(
            plain(s.get("text")),
            (x[-1], y[-1]),
            fontsize=st["small"],
            color="0.4",
            xytext=(2, 0),
            textcoords="offset points",
            va="center",
        )
        return
    if t == "band":
        ax.fill_between(x, np.asarray(s["lo"], float), np.asarray(s["hi"], float), color=color, alpha=0.15, lw=0)
        return
    if t == "points" and s.get("small"):
        n = max(len(x), 1)
        ax.scatter(x, y, s=float(np.clip(40.0 / math.sqrt(n), 0.4, 6.0)) * (st["ms"] / 3) ** 2, c=color, lw=0)
        return
    marker = mk if s.get("marker", True) else None
    line = ls if t == "line" else "none"
    if s.get("lo") is not None and s.get("hi") is not None:
        lo, hi = np.asarray(s["lo"], float), np.asarray(s["hi"], float)
        ax.errorbar(
            x,
            y,
            yerr=np.clip(np.vstack([y - lo, hi - y]), 0, None),
            color=color,
            ls=line,
            marker=marker,
            ms=st["ms"],
            lw=st["lw"],
            capsize=st["ms"] * 0.7,
            elinewidth=st["lw"] * 0.8,
        )
    else:
        ax.plot(x, y, color=color, ls=line, marker=marker, ms=st["ms"], lw=st["lw"])


def draw(
    spec: dict, path: Path, labels, renderers=None, style: str = "paper", fmt: str | None = None, dpi: int = 300
) -> Path:
    """Draw one plot spec with matplotlib into ``path`` (format from ``fmt`` or the suffix).

    ``labels``/``renderers``: the run's order (colours and line styles).  Same spec, same
    bytes: no dates in the metadata, a fixed SVG salt, fonts embedded.
    """
    import matplotlib
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    st = STYLES[style]
    renderers = list(renderers or spec.get("renderers_used") or [])
    panels = spec.get("panels") or []
    w, h = figure_size(spec, style)
    with matplotlib.rc_context(
        {
            **FIGURE_RC,
            "font.size": st["font"],
            "axes.titlesize": st["font"],
            "axes.labelsize": st["font"],
            "legend.fontsize": st["small"],
        }
    ):
        fig = Figure(figsize=(w, h), layout="constrained")
        ncol = int(spec.get("columns") or 1) if is_wide(spec) else 1
        nrow = max(1, -(-len(panels) // ncol))
        axes = fig.subplots(nrow, ncol, squeeze=False, sharex=bool(spec.get("sharex")), sharey=bool(spec.get("sharey")))
        drawn_labels: dict = {}
        used = []
        for k, ax in enumerate(axes.flat):
            if k >= len(panels):
                ax.set_visible(False)
                continue
            panel = panels[k]
            for s in panel.get("series", []):
                _draw_series(ax, s, labels, renderers, st, panel.get("xrange"))
                if s.get("legend") and s.get("label") is not None:
                    drawn_labels.setdefault(s["label"], plain(s.get("name") or s["label"]))
                if s.get("renderer") and s.get("type") in ("line", "points") and s["renderer"] not in used:
                    used.append(s["renderer"])
            _apply_axes(ax, panel, st)
            if panel.get("title") and (len(panels) > 1 or st["titles"]):
                ax.set_title(plain(panel["title"]), fontsize=st["font"])
            if panel.get("xlabel") and (not spec.get("sharex") or k >= len(panels) - ncol):
                ax.set_xlabel(plain(panel["xlabel"]))
            if panel.get("ylabel") and (not spec.get("sharey") or k % ncol == 0):
                ax.set_ylabel(plain(panel["ylabel"]))
            if panel.get("note"):
                ax.text(
                    0.97,
                    0.95,
                    plain(panel["note"]),
                    transform=ax.transAxes,
                    ha="right",
                    va="top",
                    fontsize=st["small"],
                    color="0.35",
                )
            if spec.get("kind") == "null" and k > 0:
                ax.tick_params(labelleft=False)
            if spec.get("sharex") and k + ncol >= len(panels):  # no panel below: it labels its x axis
                ax.tick_params(labelbottom=True)
        if spec.get("xlabel") and len(panels) > 1:
            fig.supxlabel(plain(spec["xlabel"]), fontsize=st["font"])
        if spec.get("ylabel") and len(panels) > 1:
            fig.supylabel(plain(spec["ylabel"]), fontsize=st["font"])
        if st["titles"] and spec.get("title"):
            fig.suptitle(plain(spec["title"]), fontsize=st["title"])
        if len(panels) == 1 and spec.get("legend", True) and drawn_labels:
            handles = [Line2D([], [], color=color_for(labels, lab), lw=st["lw"] * 1.6) for lab in drawn_labels]
            names = list(drawn_labels.values())
            if len(used) > 1:
                for r in used:
                    ls, mk = style_for(renderers, r)
                    handles.append(Line2D([], [], color="0.3", ls=ls, marker=mk, ms=st["ms"], lw=st["lw"]))
                    names.append(r)
            ncol = min(2 if st is STYLES["paper"] else 3, len(names))
            fig.legend(
                handles,
                names,
                loc="outside lower center",
                ncol=ncol,
                frameon=False,
                title=plain(spec.get("legend_title")) or None,
                title_fontsize=st["small"],
                fontsize=st["small"],
                handlelength=1.8,
                columnspacing=1.0,
            )
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fmt = fmt or path.suffix.lstrip(".")
        meta = {"svg": {"Date": None}, "pdf": {"CreationDate": None, "ModDate": None}, "png": {"Software": None}}.get(
            fmt
        )
        fig.savefig(path, format=fmt, metadata=meta, dpi=dpi)
    return path
