"""The report's headline: each sampler against ``random`` at the top spp, in one table.

For every (scene, renderer, sampler) at the highest spp level of the curve:

* ``mse_ratio_vs_random`` (``ratio_lo``, ``ratio_hi``: 95 % interval) -- the
  sampler's MSE over random's.  Taken from ``convergence.csv`` when the fitter wrote
  it (its joint fit of both curves, :mod:`harness.stats.convergence`); otherwise computed
  here from the seeds (``ratio_source = "seeds"``): the ratio of the seed means at the
  top spp, with a delta-method interval on the log ratio and Welch-Satterthwaite
  degrees of freedom (the seed is the unit of replication; with 3-4 seeds a bootstrap
  of the seeds has too few distinct resamples to give an interval).
* ``equal_error_speedup`` -- how many times more samples random needs to reach this
  sampler's error: random's fitted MSE curve ``MSE = a N^b`` reaches ``ratio * MSE_r(N)``
  at ``N * ratio^(1/b)``, so the speed-up is ``ratio^(1/b)``.  ``b`` is random's fitted
  MSE slope from convergence.csv (``speedup_basis = "fit"``); with a single spp level
  there is no fit and the closed form of independent sampling, ``b = -1`` (MSE =
  sigma^2 / N exactly), is used (``"theory"``).  The interval propagates the ratio's
  interval and the slope's by Monte Carlo (normal on the log ratio and on ``b``).
* ``equal_time_speedup`` -- the same in render seconds: random's measured render time
  (a least-squares line ``t = c0 + c1 N`` through its median seconds per level, so the
  fixed cost per render is not scaled) at the equal-error spp, over this sampler's
  median render seconds at the top spp.  The interval carries the error's uncertainty
  only (the timings are one measurement each).
* ``vs_random`` -- ``better`` / ``worse`` when the 95 % interval of the ratio in the
  same row (``ratio_lo``, ``ratio_hi``) lies below / above 1, ``no better`` when it
  holds 1, ``n/a`` for random itself, for samplers without a seed interval (seed-
  independent ones; ``fixed``, which reuses one sequence in every pixel and whose
  interval would under-cover, docs/METHODS.md) and where there is no interval.  This one
  verdict decides the heat map's italics and the conclusion sentence, so the page never
  calls a sampler better in words while its cell says "within the noise" or the reverse.
  convergence.csv's own ``vs_random`` (which also counts a significant slope
  difference) is kept as ``vs_random_fit``.
* ``artifact_flag``, and ``rank`` (1 = largest equal-time speed-up in its scene and
  renderer).
"""

from __future__ import annotations

import math

import numpy as np

#: headline.csv's columns, in order (the specified list first, then the extras).
COLUMNS = (
    "scene",
    "renderer",
    "sampler",
    "spp",
    "mse_ratio_vs_random",
    "ratio_lo",
    "ratio_hi",
    "equal_error_speedup",
    "equal_time_speedup",
    "rank",
    "speedup_lo",
    "speedup_hi",
    "time_speedup_lo",
    "time_speedup_hi",
    "vs_random",
    "vs_random_fit",
    "artifact_flag",
    "metric",
    "n_seeds",
    "render_seconds",
    "random_slope",
    "ratio_source",
    "speedup_basis",
    "extrapolated",
    "note",
    "blur_ratio_vs_random",
    "blur_ratio_lo",
    "blur_ratio_hi",
    "blur_sigma",
    "lowfreq_error_share",
    "lowfreq_error_share_white",
)
#: the second view, "error you see": the blurred error's MSE ratio to random
#: (harness.metrics.perceptual), from convergence.csv's curve of this metric or the seeds
BLUR_METRIC = "blur_mse_corrected"
VERSION = 1
CONFIDENCE = 0.95
N_DRAWS = 4000
BASELINE = "random"
#: results.csv's columns the table reads (besides the metric's own)
_USED_COLUMNS = (
    "scene",
    "renderer",
    "label",
    "sampler",
    "spp",
    "seed",
    "render_seconds",
    "artifact_flag",
    "blur_mse",
    "blur_sigma",
    "lowfreq_error_share",
    "lowfreq_error_share_white",
)


def _num(v) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return math.nan
    return f


def _mse_column(metric: str) -> str:
    from harness.stats.convergence import METRICS

    return METRICS[metric]["column"] if metric in METRICS else metric


def _mse_power(metric: str) -> float:
    """Convergence slopes of ``metric`` times this are MSE slopes (RMSE falls at half the rate)."""
    return 2.0 if metric.startswith("rmse") else 1.0


def seed_ratio(s: np.ndarray, r: np.ndarray, confidence: float = CONFIDENCE):
    """Ratio of means ``mean(s) / mean(r)`` and its interval (delta method on the log).

    ``Var log(mean x) ~ var(x) / (n mean(x)^2)``; the two samples are independent
    (different samplers' renders), so the variances add, and the t quantile takes
    Welch-Satterthwaite degrees of freedom.

    Returns ``(ratio, lo, hi, se_log)``; ``lo``/``hi``/``se_log`` are NaN with fewer
    than 2 seeds on a side, all NaN when a mean is not positive.
    """
    from scipy.special import stdtrit  # Student t quantile; scipy.stats' import alone costs ~0.5 s

    s, r = np.asarray(s, float), np.asarray(r, float)
    s, r = s[np.isfinite(s)], r[np.isfinite(r)]
    if not (s.size and r.size) or s.mean() <= 0 or r.mean() <= 0:
        return (math.nan,) * 4
    ratio = float(s.mean() / r.mean())
    if min(s.size, r.size) < 2:
        return ratio, math.nan, math.nan, math.nan
    vs, vr = s.var(ddof=1) / (s.size * s.mean() ** 2), r.var(ddof=1) / (r.size * r.mean() ** 2)
    se = math.sqrt(vs + vr)
    if se == 0:
        return ratio, ratio, ratio, 0.0
    terms = [v**2 / (n - 1) for v, n in ((vs, s.size), (vr, r.size)) if v > 0]
    df = (vs + vr) ** 2 / sum(terms)
    t = float(stdtrit(df, 0.5 + confidence / 2))
    return ratio, ratio * math.exp(-t * se), ratio * math.exp(t * se), se


def ratio_verdict(lo, hi) -> str:
    """The headline's one test: the ratio's 95 % interval against 1.

    ``better`` when it lies below 1, ``worse`` above, ``no better`` when it holds 1,
    ``n/a`` without an interval.
    """
    lo, hi = _num(lo), _num(hi)
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "n/a"
    return "better" if hi < 1 else "worse" if lo > 1 else "no better"


def speedup_interval(ratio, ratio_lo, ratio_hi, slope, slope_lo, slope_hi, rng, confidence=CONFIDENCE):
    """``ratio^(1/slope)`` and its interval, propagating both intervals by Monte Carlo.

    ``slope`` is random's MSE slope (negative).  The log ratio and the slope are drawn
    from normals whose 95 % ranges are the given intervals (a missing interval: that
    term held fixed); draws with a non-negative slope (random not converging) are
    dropped.
    """
    if not (np.isfinite(ratio) and ratio > 0 and np.isfinite(slope) and slope < 0):
        return (math.nan,) * 3
    point = ratio ** (1.0 / slope)
    z = 1.959963984540054
    se_r = (
        (math.log(ratio_hi) - math.log(ratio_lo)) / (2 * z)
        if np.isfinite(ratio_lo) and np.isfinite(ratio_hi) and ratio_lo > 0
        else math.nan
    )
    se_b = (slope_hi - slope_lo) / (2 * z) if np.isfinite(slope_lo) and np.isfinite(slope_hi) else 0.0
    if not np.isfinite(se_r):
        return point, math.nan, math.nan
    lr = math.log(ratio) + se_r * rng.standard_normal(N_DRAWS)
    b = slope + se_b * rng.standard_normal(N_DRAWS)
    ok = b < 0
    if ok.mean() < 0.9:
        return point, math.nan, math.nan
    draws = np.exp(lr[ok] / b[ok])
    a = (1 - confidence) / 2
    lo, hi = np.percentile(draws, [100 * a, 100 * (1 - a)])
    return point, float(lo), float(hi)


def time_model(spp: np.ndarray, seconds: np.ndarray):
    """``t(N) = c0 + c1 N`` through (spp, median seconds); ``c0 >= 0``, ``c1 > 0``.

    A render has a fixed cost (scene setup, kernel launch) beside the per-sample one;
    scaling the top level's time alone would overstate what a few extra samples cost.
    One level (or a fit with a negative slope or intercept): proportional to N.
    """
    spp, seconds = np.asarray(spp, float), np.asarray(seconds, float)
    ok = np.isfinite(seconds) & (seconds > 0)
    spp, seconds = spp[ok], seconds[ok]
    if not spp.size:
        return None
    top = int(np.argmax(spp))
    prop = (0.0, float(seconds[top] / spp[top]))
    if np.unique(spp).size < 2:
        return prop
    c1, c0 = np.polyfit(spp, seconds, 1)
    if c1 <= 0:
        return prop
    if c0 < 0:
        c1, c0 = float(np.sum(spp * seconds) / np.sum(spp * spp)), 0.0
    return float(c0), float(c1)


def primary_metric(results, convergence) -> str | None:
    """The headline's metric: the first of :data:`METRIC_PREFERENCE` with MSE units."""
    from .data import METRIC_PREFERENCE

    have = set(convergence["metric"]) if "metric" in convergence.columns else set()
    for m in METRIC_PREFERENCE:
        if m.startswith("rmse"):
            continue
        if _mse_column(m) in results.columns and (m in have or not have):
            return m
    return None


def headline_table(run):
    """One row per (scene, renderer, sampler label) with :data:`COLUMNS` (a DataFrame)."""
    import pandas as pd

    from harness.stats.convergence import is_deterministic, shares_sequence

    res, conv = run.results, run.convergence
    metric = primary_metric(res, conv)
    if metric is None or not len(res):
        return pd.DataFrame(columns=list(COLUMNS))
    col = _mse_column(metric)
    # only the columns read here, and each curve's rows grouped once: a boolean mask over
    # all of results.csv's columns per cell was most of the headline's time
    res = res[[c for c in dict.fromkeys((*_USED_COLUMNS, col)) if c in res.columns]]
    rng = np.random.default_rng(0)
    rows = []
    cells = {}  # (scene, renderer, label, spp) -> rows (in results.csv's order)
    curves, no_curve = _curves(conv, (metric, BLUR_METRIC)), conv.iloc[:0]
    sampler_of: dict = {}
    for (scene, renderer), g in res.groupby(["scene", "renderer"], sort=False):
        by_label = dict(iter(g.groupby("label", sort=False)))
        base = by_label.get(BASELINE, g.iloc[:0])
        if not len(base):
            base = g[g["sampler"] == BASELINE]
        for label, sub in by_label.items():
            for n, rows_n in sub.groupby("spp", sort=False):
                cells[(scene, renderer, label, n)] = rows_n
        rb = curves.get((scene, renderer, metric, BASELINE), no_curve)
        slope = _num(rb["slope"].iloc[0]) if len(rb) else math.nan
        slope_lo = _num(rb["slope_lo"].iloc[0]) if len(rb) else math.nan
        slope_hi = _num(rb["slope_hi"].iloc[0]) if len(rb) else math.nan
        basis = "fit"
        if not (np.isfinite(slope) and slope < 0):
            slope, slope_lo, slope_hi, basis = -1.0, math.nan, math.nan, "theory"
        tmodel = None
        if len(base) and "render_seconds" in base.columns:
            med = base.groupby("spp")["render_seconds"].median()
            tmodel = time_model(med.index.to_numpy(), med.to_numpy())
        for label in dict.fromkeys(g["label"]):
            sub = by_label[label]
            n = int(sub["spp"].max())
            top = sub[sub["spp"] == n]
            rtop = base[base["spp"] == n] if len(base) else base
            crow = curves.get((scene, renderer, metric, label), no_curve)
            c = crow.iloc[0] if len(crow) else {}
            notes = []
            row = dict(
                scene=scene,
                renderer=renderer,
                sampler=label,
                spp=n,
                metric=metric,
                n_seeds=int(top["seed"].nunique()),
                random_slope=slope,
                speedup_basis=basis,
            )
            secs = top["render_seconds"].median() if "render_seconds" in top.columns else math.nan
            row["render_seconds"] = _num(secs)
            flag = c.get("artifact_flag") if len(crow) else None
            if flag is None or (isinstance(flag, float) and math.isnan(flag)):
                flag = bool(top["artifact_flag"].any()) if "artifact_flag" in top.columns else False
            row["artifact_flag"] = bool(flag)
            if label == BASELINE:
                row.update(
                    mse_ratio_vs_random=1.0,
                    ratio_lo=1.0,
                    ratio_hi=1.0,
                    equal_error_speedup=1.0,
                    speedup_lo=1.0,
                    speedup_hi=1.0,
                    equal_time_speedup=1.0,
                    time_speedup_lo=1.0,
                    time_speedup_hi=1.0,
                    vs_random="n/a",
                    vs_random_fit="n/a",
                    ratio_source="baseline",
                    extrapolated=False,
                    note="",
                )
                rows.append(row)
                continue
            if not len(rtop):
                row.update(
                    ratio_source="none",
                    vs_random="n/a",
                    extrapolated=False,
                    note=f"no {BASELINE} renders at {n} spp to compare with",
                )
                rows.append(row)
                continue
            ratio = _num(c.get("mse_ratio_vs_random")) if len(crow) else math.nan
            if np.isfinite(ratio):
                lo, hi = _num(c.get("ratio_lo")), _num(c.get("ratio_hi"))
                source = "convergence.csv"
            else:
                ratio, lo, hi, _ = seed_ratio(top[col].to_numpy(float), rtop[col].to_numpy(float))
                source = "seeds"
                if not np.isfinite(ratio):
                    notes.append(f"non-positive mean {metric}: no ratio")
                elif not np.isfinite(lo):
                    notes.append("fewer than 2 seeds: no interval")
            fit_vs = c.get("vs_random") if len(crow) and "vs_random" in crow.columns else None
            if len(crow) and not isinstance(fit_vs, str):
                fit_vs = "n/a"  # the fitter's own "n/a" (pandas reads it as NaN)
            if label not in sampler_of:
                sampler_of[label] = run.sampler_of(label)
            name, params = sampler_of[label]
            if is_deterministic(name, params):
                lo = hi = math.nan
                notes.append("seed-independent sampler: its error is a fixed bias, not a mean over seeds")
            elif shares_sequence(name):
                lo = hi = math.nan
                notes.append(
                    "one sequence shared by every pixel: a seed interval would under-cover "
                    "(docs/METHODS.md), so none is given"
                )
            vs = ratio_verdict(lo, hi)
            if isinstance(fit_vs, str) and fit_vs != vs and fit_vs != "n/a":
                notes.append(f"convergence.csv's comparison (ratio or slope difference) says {fit_vs!r}")
            sp, sp_lo, sp_hi = speedup_interval(ratio, lo, hi, slope, slope_lo, slope_hi, rng)
            levels = sorted(set(base["spp"]))
            extrap = bool(np.isfinite(sp) and (n * sp > max(levels) * 1.0001 or n * sp < min(levels) * 0.9999))
            tt = [math.nan] * 3
            if tmodel is not None and np.isfinite(secs) and secs > 0:
                c0, c1 = tmodel
                tt = [(c0 + c1 * n * v) / secs if np.isfinite(v) else math.nan for v in (sp, sp_lo, sp_hi)]
            row.update(
                mse_ratio_vs_random=ratio,
                ratio_lo=lo,
                ratio_hi=hi,
                equal_error_speedup=sp,
                speedup_lo=sp_lo,
                speedup_hi=sp_hi,
                equal_time_speedup=tt[0],
                time_speedup_lo=tt[1],
                time_speedup_hi=tt[2],
                vs_random=vs,
                vs_random_fit=fit_vs or "",
                ratio_source=source,
                extrapolated=extrap,
                note="; ".join(notes),
            )
            rows.append(row)
    for row in rows:
        row.update(_blur_view(res, conv, row, cells, curves))
    df = pd.DataFrame(rows, columns=list(COLUMNS))
    key = df["equal_time_speedup"].astype(float)
    df["rank"] = key.groupby([df["scene"], df["renderer"]]).rank(ascending=False, method="min").astype("Int64")
    return df


def _curves(conv, metrics) -> dict:
    """convergence.csv's rows of ``metrics`` grouped by (scene, renderer, metric, label), in file order."""
    if not len(conv):
        return {}
    conv = conv[conv["metric"].isin(metrics)]
    return dict(iter(conv.groupby(["scene", "renderer", "metric", "label"], sort=False)))


def _blur_view(res, conv, row, cells, curves) -> dict:
    """The "error you see" columns of one headline row (NaN where the run has no blur columns).

    ``cells`` and ``curves``: ``res``'s rows grouped by (scene, renderer, label, spp) and
    :func:`_curves` of ``conv``, as :func:`headline_table` has them.
    """
    out = dict.fromkeys(
        (
            "blur_ratio_vs_random",
            "blur_ratio_lo",
            "blur_ratio_hi",
            "blur_sigma",
            "lowfreq_error_share",
            "lowfreq_error_share_white",
        ),
        math.nan,
    )
    if "blur_mse" not in res.columns:
        return out
    top = cells.get((row["scene"], row["renderer"], row["sampler"], row["spp"]), res.iloc[:0])
    base = cells.get((row["scene"], row["renderer"], BASELINE, row["spp"]), res.iloc[:0])
    for k in ("blur_sigma", "lowfreq_error_share", "lowfreq_error_share_white"):
        # the mean over seeds: the share is a ratio per image, and the white-noise value is
        # the ratio of expected powers, which the mean approaches (the median does not)
        if k in top.columns and len(top):
            out[k] = float(top[k].astype(float).mean())
    if row["sampler"] == BASELINE:
        out.update(blur_ratio_vs_random=1.0, blur_ratio_lo=1.0, blur_ratio_hi=1.0)
        return out
    c = curves.get((row["scene"], row["renderer"], BLUR_METRIC, row["sampler"]), conv.iloc[:0])
    ratio = _num(c["mse_ratio_vs_random"].iloc[0]) if len(c) else math.nan
    if np.isfinite(ratio):
        lo, hi = _num(c["ratio_lo"].iloc[0]), _num(c["ratio_hi"].iloc[0])
    elif len(top) and len(base):
        ratio, lo, hi, _ = seed_ratio(top["blur_mse"].to_numpy(float), base["blur_mse"].to_numpy(float))
    else:
        return out
    if not np.isfinite(row.get("ratio_lo", math.nan)) and row.get("ratio_source") not in (None, "none"):
        lo = hi = math.nan  # no seed interval for this sampler (as for the MSE ratio)
    out.update(blur_ratio_vs_random=ratio, blur_ratio_lo=lo, blur_ratio_hi=hi)
    return out


def write_headline(run, table=None):
    """Write ``headline.csv`` (schema ``version`` first) atomically; return the table."""
    from harness import store

    table = headline_table(run) if table is None else table
    out = table.copy()
    out.insert(0, "version", VERSION)
    store.write_csv_atomic(run.run_dir / "headline.csv", out)
    return table


# -- words -------------------------------------------------------------------------
def times(v) -> str:
    """``9.13 -> '9.1×'``, ``12.4 -> '12×'``, ``0.48 -> '0.48×'``."""
    if not np.isfinite(v):
        return "—"
    return f"{v:.0f}×" if v >= 9.95 else f"{v:.2g}×"


def _less(v, noun) -> str:
    """'6× less time' / '1.3× more time' (a speed-up below 1 costs more)."""
    if not np.isfinite(v):
        return f"{noun} not measured"
    if v >= 1:
        return f"{times(v)} less {noun}"
    return f"{times(1 / v)} more {noun}"


def conclusion(scene: str, rows) -> str:
    """One plain-language sentence on ``scene`` from its headline rows (all renderers).

    Reads only the rows' ``vs_random`` (:func:`ratio_verdict`, the test that also sets
    the heat map's italics).  The best sampler is the one with the largest equal-time
    speed-up (geometric mean over its renderers) among those called ``better`` on at
    least one renderer and ``worse`` on none; its speed-ups are quoted on the renderers
    where it is ``better``, and the others are named "within the noise".  A sampler
    without a renderer of random to compare with is not counted there.  Without such a
    sampler the sentence says none is clearly better.  Samplers called ``worse`` are
    named, and flagged ones as leaving structured error.
    """
    others = rows[rows["sampler"] != BASELINE]
    if not len(others):
        return f"{scene}: only {BASELINE} was run; nothing to compare."
    if not (rows["sampler"] == BASELINE).any():
        return f"{scene}: no {BASELINE} renders, so no sampler is compared with it."
    spp = int(rows["spp"].max())
    multi = rows["renderer"].nunique() > 1
    gm = others.groupby("sampler", sort=False)["equal_time_speedup"].apply(
        lambda s: float(np.exp(np.log(s.astype(float)).mean())) if (s > 0).all() else math.nan
    )
    parts = []
    by = dict(list(others.groupby("sampler", sort=False)))
    sig = [s for s, g in by.items() if (g["vs_random"] == "better").any() and not (g["vs_random"] == "worse").any()]
    pool = gm[gm.index.isin(sig)].dropna() if sig else gm.dropna()
    best = pool.idxmax() if len(pool) else None
    if best is not None:
        b = by[best]
        where = (lambda r: f" on {r}") if multi else (lambda r: "")
        if best in sig:
            good = b[b["vs_random"] == "better"]
            per = [
                f"{times(r['equal_error_speedup'])} fewer samples ({_less(r['equal_time_speedup'], 'time')})"
                f"{where(r['renderer'])}"
                for _, r in good.iterrows()
            ]
            text = f"{best} reaches {BASELINE}'s {spp}-spp error with " + ", ".join(per)
            rest = [str(r) for r in b.loc[b["vs_random"] != "better", "renderer"]]
            if rest:
                text += f"; within the noise on {', '.join(rest)}"
            parts.append(text)
        else:
            why = (
                "no interval: its error does not change with the seed"
                if (b["vs_random"] == "n/a").all()
                else "within the noise"
            )
            parts.append(
                f"no sampler is clearly better than {BASELINE} at {spp} spp "
                f"(largest speed-up: {best}, {' / '.join(times(v) for v in b['equal_error_speedup'])} "
                f"fewer samples, {why})"
            )
    worse = [s for s, g in by.items() if (g["vs_random"] == "worse").any()]
    if worse:
        parts.append(f"{', '.join(worse)} {'is' if len(worse) == 1 else 'are'} worse than {BASELINE}")
    flagged = [s for s, g in by.items() if g["artifact_flag"].astype(bool).any()]
    if flagged:
        parts.append(f"{', '.join(flagged)} {'leaves' if len(flagged) == 1 else 'leave'} structured error")
    if not parts:
        return f"{scene}: no sampler has a measured ratio to {BASELINE} at {spp} spp."
    return f"{scene}: " + "; ".join(parts) + "."


def is_significant(row) -> bool:
    """Whether a heat-map cell is set upright: the same ``vs_random`` the sentence reads."""
    return row["sampler"] == BASELINE or row["vs_random"] in ("better", "worse")


# -- HTML ----------------------------------------------------------------------------
#: The heat map's colour scale: log2 of the MSE ratio, blue (lower error than random)
#: through white to red, saturating at 16x either way.  Five anchors of ColorBrewer's
#: RdBu, interpolated here: a cell colour needs no matplotlib.
_ANCHORS = ((-4, (33, 102, 172)), (-2, (103, 169, 207)), (0, (247, 247, 247)), (2, (239, 138, 98)), (4, (178, 24, 43)))
LOG2_RANGE = 4.0


def cell_colour(ratio: float) -> tuple[str, str]:
    """Background and text colour of a heat-map cell for an MSE ratio."""
    if not (np.isfinite(ratio) and ratio > 0):
        return "", ""
    t = float(np.clip(math.log2(ratio), -LOG2_RANGE, LOG2_RANGE))
    for (x0, c0), (x1, c1) in zip(_ANCHORS, _ANCHORS[1:]):
        if t <= x1:
            f = (t - x0) / (x1 - x0)
            rgb = tuple(round(a + f * (b - a)) for a, b in zip(c0, c1))
            break
    fg = "#fff" if abs(t) > 2.6 else "#1b1f24"
    return "#%02x%02x%02x" % rgb, fg


def _e(x) -> str:
    import html

    return html.escape(str(x), quote=True)


def _ci(lo, hi) -> str:
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "no interval"
    return f"[{lo:.3g}, {hi:.3g}]"


def heatmap_html(table, scenes, renderers, labels, view=None, quantity="mse") -> str:
    """Scenes x samplers per renderer, coloured by log ratio, annotated with speed-ups.

    ``view``: ``{(scene, renderer, label): (viewer key, item)}``; a cell with one opens
    that render in the image viewer.  ``quantity="blur"``: the second view, "error you
    see" -- coloured and labelled by the blurred error's MSE ratio to random
    (``blur_ratio_vs_random``), with the error's low-frequency share in the tooltip.
    """
    if quantity == "blur":
        return _blur_heatmap_html(table, scenes, renderers, labels, view or {})
    view = view or {}
    out = []
    for r in renderers:
        t = table[table["renderer"] == r]
        if not len(t):
            continue
        # the baseline first: every other column is read against it
        cols = sorted((lab for lab in labels if lab in set(t["sampler"])), key=lambda lab: lab != BASELINE)
        head = "".join(f"<th>{_e(lab)}</th>" for lab in cols)
        body = []
        for sc in scenes:
            ts = t[t["scene"] == sc]
            if not len(ts):
                continue
            cells = []
            for lab in cols:
                row = ts[ts["sampler"] == lab]
                if not len(row):
                    cells.append('<td class="na">—</td>')
                    continue
                x = row.iloc[0]
                ratio = float(x["mse_ratio_vs_random"])
                bg, fg = cell_colour(ratio)
                sig = is_significant(x)
                flag = ' <span title="structured error (artifact flag)">⚑</span>' if x["artifact_flag"] else ""
                tip = (
                    f"{lab} on {sc} ({r}) at {int(x['spp'])} spp: MSE ratio to {BASELINE} {ratio:.3g} "
                    f"{_ci(x['ratio_lo'], x['ratio_hi'])}; equal-error speed-up {times(x['equal_error_speedup'])} "
                    f"{_ci(x['speedup_lo'], x['speedup_hi'])}; equal-time speed-up "
                    f"{times(x['equal_time_speedup'])}; vs {BASELINE}: {x['vs_random']}; rank {x['rank']}"
                )
                v = view.get((sc, r, lab))
                attrs = f' data-view="{_e(v[0])}" data-item="{_e(v[1])}"' if v else ""
                cls = "" if sig else ' class="ns"'
                style = f' style="background:{bg};color:{fg}"' if bg else ""
                cells.append(
                    f'<td{cls}{style}{attrs} title="{_e(tip)}" data-ratio="{ratio:.6g}">'
                    f"<b>{times(x['equal_error_speedup'])}</b>{flag}<br>"
                    f"<span>{times(x['equal_time_speedup'])} t</span></td>"
                )
            body.append(f'<tr><th class="rowhead">{_e(sc)}</th>{"".join(cells)}</tr>')
        out.append(
            f'<table class="hm" data-renderer="{_e(r)}"><caption>{_e(r)}</caption>'
            f"<thead><tr><th></th>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"
        )
    stops = "".join(f'<span class="sw" style="background:{cell_colour(2.0**k)[0]}"></span>' for k in range(-4, 5, 2))
    legend = (
        f'<div class="hm-legend">colour: MSE ratio to {BASELINE}, 1/16 {stops} 16 · '
        f"<b>big</b>: equal-error speed-up (× fewer samples than {BASELINE} for its error) · "
        f"small: equal-time speed-up (t) · <i>italic</i>: not significantly different from {BASELINE} (the "
        f"ratio's 95 % interval holds 1, or the sampler has no seed interval) · "
        f"⚑ structured error · click a cell for its image</div>"
    )
    return f'<div class="hm-row">{"".join(out)}</div>{legend}'


def _blur_heatmap_html(table, scenes, renderers, labels, view) -> str:
    if (
        "blur_ratio_vs_random" not in table.columns
        or not np.isfinite(table["blur_ratio_vs_random"].astype(float)).any()
    ):
        return ""
    out = []
    for r in renderers:
        t = table[table["renderer"] == r]
        if not len(t):
            continue
        cols = sorted((lab for lab in labels if lab in set(t["sampler"])), key=lambda lab: lab != BASELINE)
        head = "".join(f"<th>{_e(lab)}</th>" for lab in cols)
        body = []
        for sc in scenes:
            ts = t[t["scene"] == sc]
            if not len(ts):
                continue
            cells = []
            for lab in cols:
                row = ts[ts["sampler"] == lab]
                if not len(row):
                    cells.append('<td class="na">—</td>')
                    continue
                x = row.iloc[0]
                ratio = float(x["blur_ratio_vs_random"])
                mse_ratio = float(x["mse_ratio_vs_random"])
                bg, fg = cell_colour(ratio)
                lo, hi = float(x["blur_ratio_lo"]), float(x["blur_ratio_hi"])
                sig = np.isfinite(lo) and np.isfinite(hi) and (hi < 1 or lo > 1)
                tip = (
                    f"{lab} on {sc} ({r}) at {int(x['spp'])} spp: blurred-error MSE ratio to {BASELINE} "
                    f"{ratio:.3g} {_ci(lo, hi)} (Gaussian sigma {float(x['blur_sigma']):g} px); MSE ratio "
                    f"{mse_ratio:.3g}; error power below the blur's half-amplitude frequency "
                    f"{float(x['lowfreq_error_share']):.3g} (independent pixels: "
                    f"{float(x['lowfreq_error_share_white']):.3g})"
                )
                v = view.get((sc, r, lab))
                attrs = f' data-view="{_e(v[0])}" data-item="{_e(v[1])}"' if v else ""
                cls = "" if sig else ' class="ns"'
                style = f' style="background:{bg};color:{fg}"' if bg else ""
                rmse = math.sqrt(ratio) if np.isfinite(ratio) and ratio > 0 else math.nan
                cells.append(
                    f'<td{cls}{style}{attrs} title="{_e(tip)}" data-ratio="{ratio:.6g}">'
                    f"<b>{times(rmse)}</b><br><span>MSE {times(math.sqrt(mse_ratio)) if mse_ratio > 0 else '—'}"
                    f"</span></td>"
                )
            body.append(f'<tr><th class="rowhead">{_e(sc)}</th>{"".join(cells)}</tr>')
        out.append(
            f'<table class="hm hm-blur" data-renderer="{_e(r)}"><caption>{_e(r)}: error you see'
            f"</caption><thead><tr><th></th>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"
        )
    if not out:
        return ""
    sigma = float(np.nanmedian(table["blur_sigma"].astype(float))) if "blur_sigma" in table.columns else math.nan
    legend = (
        f'<div class="hm-legend">error you see: colour and <b>big</b> number: the RMSE of the error '
        f"image after a Gaussian blur of sigma {sigma:g} px, as a ratio to {BASELINE}'s (the blurred "
        f"MSE ratio's square root; corrected for the reference's noise) · small: the same ratio of the "
        f"plain RMSE · <i>italic</i>: the blurred MSE ratio's 95 % interval holds 1 · same MSE with a "
        f"smaller blurred error = error pushed to high frequencies (blue noise)</div>"
    )
    return f'<div class="hm-row">{"".join(out)}</div>{legend}'
