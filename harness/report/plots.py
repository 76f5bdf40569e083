"""Matplotlib figures of the report (SVG, paper-ready: labelled log-log axes, legends).

matplotlib is imported inside the functions (``Figure`` objects, no pyplot state), so
importing :mod:`harness.report` stays cheap.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

# One colour per sampler label, the same in every figure; one line style per renderer.
_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf", "#393b79", "#637939"]
_STYLES = {0: ("-", "o"), 1: ("--", "s"), 2: (":", "^"), 3: ("-.", "D")}


def color_for(labels: list[str], label: str) -> str:
    return _COLORS[labels.index(label) % len(_COLORS)]


def style_for(renderers: list[str], renderer: str) -> tuple[str, str]:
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
    m = v / 10.0 ** e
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


def convergence_plot(path: Path, scene: str, metric: str, curves: list[dict], labels, renderers,
                     floors: dict[str, float]) -> Path:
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
        ax.errorbar(x[ok], y[ok], yerr=np.clip(err, 0, None), color=col, ls=ls, marker=mk, ms=4,
                    lw=1.4, capsize=2.5)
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
            ax.annotate(f"∝ {lab}", (xs[-1], ys[-1]), fontsize=8, color="0.4",
                        xytext=(3, 0), textcoords="offset points", va="center")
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
        ax.annotate(f"reference noise ({', '.join(rs)})", (0.99, f), xycoords=("axes fraction", "data"),
                    fontsize=7.5, va="top" if below else "bottom", ha="right", color="0.25")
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
    ax.legend(handles, names, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.9,
              title="sampler  slope (" + " / ".join(used) + ")", title_fontsize=7, borderaxespad=0)
    return _save(fig, path, spines_in_layout=False)


def level_plot(path: Path, scene: str, metric: str, spp: int, curves: list[dict], labels, renderers,
               floors: dict[str, float]) -> Path:
    """Error of each sampler at one spp level (runs with a single level have no curves).

    ``curves`` as for :func:`convergence_plot` (one point each).
    """
    fig = _figure(7.4, 3.6)
    ax = fig.add_subplot()
    used = [r for r in renderers if any(c["renderer"] == r for c in curves)]
    width = 0.6 / max(len(used), 1)
    for c in curves:
        i = labels.index(c["label"])
        j = used.index(c["renderer"])
        x = i - 0.3 + width * (j + 0.5)
        y, lo, hi = float(c["mean"][0]), float(c["lo"][0]), float(c["hi"][0])
        if not (np.isfinite(y) and y > 0):
            continue
        _, mk = style_for(renderers, c["renderer"])
        ax.errorbar([x], [y], yerr=[[max(y - lo, 0)], [max(hi - y, 0)]], color=color_for(labels, c["label"]),
                    marker=mk, ms=6, capsize=3, ls="none")
    for r, f in floors.items():
        if f is not None and np.isfinite(f) and f > 0:
            ax.axhline(f, color="k", lw=1.0, ls=style_for(renderers, r)[0], alpha=0.6)
            ax.annotate(f"reference noise ({r})", (0.99, f), xycoords=("axes fraction", "data"), fontsize=7.5,
                        va="bottom", ha="right", color="0.25")
    ax.set_yscale("log")
    _log_axes(ax, None)
    ax.set_xticks(range(len(labels)), labels, rotation=20, ha="right", fontsize=8)
    ax.set_xlim(-0.6, len(labels) - 0.4)
    ax.set_ylabel(metric.replace("_", " "))
    marks = ", ".join(f"{style_for(renderers, r)[1]} {r}" for r in used)
    ax.set_title(f"{scene}: {metric} at N = {spp} (markers: {marks})", fontsize=10)
    ax.grid(True, axis="y", alpha=0.3)
    return _save(fig, path)


def spectrum_plot(path: Path, title: str, spectra: list[dict], labels) -> Path:
    """Radially averaged power spectra of the error image, one line per sampler.

    ``spectra``: ``label, freq, power``.  White (unstructured) error is flat.
    """
    fig = _figure(5.0, 3.2)
    ax = fig.add_subplot()
    for s in spectra:
        f, p = np.asarray(s["freq"], float), np.asarray(s["power"], float)
        ok = (f > 0) & np.isfinite(p) & (p > 0)
        ax.plot(f[ok], p[ok], color=color_for(labels, s["label"]), lw=1.3, label=s["label"])
    ax.set_yscale("log")
    _log_axes(ax, None)
    ax.set_xlabel("radial frequency (cycles / pixel)")
    ax.set_ylabel("error power")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, framealpha=0.85)
    return _save(fig, path, spines_in_layout=False)


def null_plot(path: Path, title: str, entries: list[dict], labels) -> Path:
    """Each artifact statistic (one panel) per sampler (one row) against its null.

    ``entries``: ``label`` and ``stats`` {name: {observed, null (array), threshold,
    flag, direction}}.  The box spans the null's quartiles, whiskers its 1st-99th
    percentiles, the tick is the flag threshold, the dot the observed value.
    """
    names = list(entries[0]["stats"]) if entries else []
    fig = _figure(2.3 * max(len(names), 1) + 1.2, 0.9 + 0.34 * max(len(entries), 1))
    # the panels share the rows by equal limits and ticks, not sharey: a shared axis
    # measures every sibling's tick labels when it places its own label
    axs = np.atleast_1d(fig.subplots(1, max(len(names), 1)))
    ys = np.arange(len(entries))
    nan = np.nan
    for ax, name in zip(axs, names):
        # one artist per kind of mark and panel (NaN-separated polylines, one collection of
        # boxes), not one per sampler: the figure's drawing and layout walk every artist,
        # and with ~12 per row they were most of the report's artifact section
        whisk, box_xy, med, thr, obs = [], [], [], [], []
        for y, e in zip(ys, entries):
            st = e["stats"][name]
            null = np.asarray(st["null"], float)
            null = null[np.isfinite(null)]
            if null.size:
                q1, q25, q50, q75, q99 = np.percentile(null, [1, 25, 50, 75, 99])
                whisk += [(q1, y), (q99, y), (nan, nan)]
                box_xy.append((q25, y - 0.25, q75 - q25, 0.5))
                med += [(q50, y - 0.25), (q50, y + 0.25), (nan, nan)]
            thr += [(st["threshold"], y - 0.38), (st["threshold"], y + 0.38), (nan, nan)]
            obs.append((st["observed"], y, bool(st["flag"]), e["label"]))
        if whisk:
            ax.plot(*np.array(whisk).T, color="0.6", lw=1.0, zorder=1)
            ax.add_collection(_rects(box_xy))
            ax.plot(*np.array(med).T, color="0.4", lw=1.0, zorder=2)
        ax.plot(*np.array(thr).T, color="k", lw=1.2, zorder=2)
        for flag in (False, True):
            pts = [o for o in obs if o[2] == flag]
            if pts:
                ax.scatter([o[0] for o in pts], [o[1] for o in pts], marker="X" if flag else "o",
                           s=(7 if flag else 5) ** 2, zorder=3, linewidths=1.0 if flag else 0,
                           c=["#d62728" if flag else color_for(labels, o[3]) for o in pts],
                           edgecolors="k" if flag else "none")
        arrow = "low = structured" if st["direction"] < 0 else "high = structured"
        ax.set_title(f"{name.replace('_', ' ')}\n({arrow})", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, axis="x", alpha=0.3)
        if name in ("peak_score", "lowfreq_ratio"):
            from matplotlib import ticker

            ax.set_xscale("symlog")
            # symlog's default LogFormatterSciNotation writes mathtext ($10^{1}$), whose
            # parsing was most of the text cost of these figures; same labels in Unicode
            ax.xaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: _symlog_label(v)))
    axs[0].set_yticks(ys, [e["label"] for e in entries], fontsize=8)
    for ax in axs:
        ax.set_ylim(len(entries) - 0.5, -0.5)
    for ax in axs[1:]:
        ax.set_yticks(ys)
        ax.tick_params(labelleft=False)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def _rects(xywh):
    """The null boxes of one panel as one collection (same look as one Rectangle each)."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    return PatchCollection([Rectangle((x, y), w, h) for x, y, w, h in xywh], facecolor="0.85",
                           edgecolor="0.45", lw=0.8, zorder=1)


def sampler_scatter(path: Path, label: str, panels: list[dict]) -> Path:
    """Unit squares of 2D point sets side by side (the sampler view).

    ``panels``: ``points`` (n, 2), ``title``, ``xlabel``, ``ylabel``, ``disc`` {name: value}.
    """
    fig = _figure(2.9 * len(panels) + 0.3, 3.7)
    axs = np.atleast_1d(fig.subplots(1, len(panels)))
    for ax, pn in zip(axs, panels):
        p = pn["points"]
        ax.scatter(p[:, 0], p[:, 1], s=float(np.clip(60.0 / np.sqrt(max(len(p), 1)), 0.6, 8.0)), c="k", lw=0)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_aspect("equal")
        ax.set_xticks([0, 0.5, 1])
        ax.set_yticks([0, 0.5, 1])
        ax.tick_params(labelsize=7)
        sub = ", ".join(f"{k} = {v:.4g}" for k, v in pn["disc"].items() if v is not None)
        ax.set_title(f"{pn['title']}\n{sub}", fontsize=7.5)
        ax.set_xlabel(pn["xlabel"], fontsize=8)
        ax.set_ylabel(pn["ylabel"], fontsize=8)
    fig.suptitle(label, fontsize=10)
    return _save(fig, path, spines_in_layout=False)


def efficiency_plot(path: Path, scene: str, metric: str, curves: list[dict], labels, renderers) -> Path:
    """Log-log error against render seconds for one scene, both renderers.

    ``curves``: ``renderer, label, seconds, error, spp`` (one point per spp level).
    """
    fig = _figure(7.4, 4.2)
    ax = fig.add_subplot()
    from matplotlib.lines import Line2D

    drawn, used = [], []
    for c in curves:
        ls, mk = style_for(renderers, c["renderer"])
        x, y = np.asarray(c["seconds"], float), np.asarray(c["error"], float)
        order = np.argsort(np.asarray(c["spp"], float))
        ax.plot(x[order], y[order], color=color_for(labels, c["label"]), ls=ls, marker=mk, ms=4, lw=1.4)
        if c["label"] not in drawn:
            drawn.append(c["label"])
        if c["renderer"] not in used:
            used.append(c["renderer"])
    ax.set_xscale("log")
    ax.set_yscale("log")
    _log_axes(ax, None)
    from matplotlib import ticker

    ax.xaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    ax.set_xlabel("render seconds (median over seeds)")
    ax.set_ylabel(metric.replace("_", " "))
    ax.set_title(f"{scene}: {metric} vs. render time", fontsize=10)
    ax.grid(True, which="major", alpha=0.3)
    handles = [Line2D([], [], color=color_for(labels, lab), lw=2) for lab in labels if lab in drawn]
    names = [lab for lab in labels if lab in drawn]
    if len(used) > 1:
        for r in used:
            ls, mk = style_for(renderers, r)
            handles.append(Line2D([], [], color="0.3", ls=ls, marker=mk, ms=4))
            names.append(f"renderer: {r}")
    ax.legend(handles, names, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.9,
              borderaxespad=0)
    return _save(fig, path, spines_in_layout=False)


def lecture_panel(path: Path, title: str, columns: list[dict], scale: float) -> Path:
    """The seed lecture's comparison: crops side by side (top), their error maps (bottom).

    ``columns``: ``label``, ``crop`` (sRGB uint8, one exposure for all), ``error`` (signed
    luminance error of the same crop), ``rmse`` (of the whole image).  One error colour
    scale (``scale``) for all, so the maps compare.
    """
    n = len(columns)
    fig = _figure(2.35 * n + 0.9, 5.2)
    axs = fig.subplots(2, n, squeeze=False)
    im = None
    for j, c in enumerate(columns):
        a, b = axs[0, j], axs[1, j]
        a.imshow(c["crop"], interpolation="nearest")
        a.set_title(c["label"], fontsize=9)
        im = b.imshow(c["error"], cmap="RdBu_r", vmin=-scale, vmax=scale, interpolation="nearest")
        b.set_title(f"RMSE {c['rmse']:.3g}" if c.get("rmse") is not None else "", fontsize=8.5)
        for ax in (a, b):
            ax.set_xticks([])
            ax.set_yticks([])
    if im is not None:
        cb = fig.colorbar(im, ax=axs[1, :].tolist(), shrink=0.85, pad=0.01)
        cb.ax.tick_params(labelsize=7)
        cb.set_label("signed luminance error", fontsize=7.5)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def discrepancy_pair(path: Path, panels: list[dict]) -> Path:
    """Point sets of equal N side by side with their star discrepancy (the lecture's first slide).

    ``panels``: ``points`` (n, 2), ``title``, ``dstar``.
    """
    fig = _figure(2.9 * len(panels) + 0.2, 3.3)
    axs = np.atleast_1d(fig.subplots(1, len(panels)))
    for ax, pn in zip(axs, panels):
        p = pn["points"]
        ax.scatter(p[:, 0], p[:, 1], s=6, c="k", lw=0)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_aspect("equal")
        ax.set_xticks([0, 0.5, 1])
        ax.set_yticks([0, 0.5, 1])
        ax.tick_params(labelsize=7)
        ax.set_title(f"{pn['title']}\nN = {len(p)}, D* = {pn['dstar']:.4f}", fontsize=8.5)
    return _save(fig, path)
