"""Convergence fits: error against samples per pixel, with honest intervals.

For each curve -- one (scene, renderer, sampler, sampler_params, metric) -- we fit
``log(error) = intercept + slope * log(spp)`` by least squares over the spp levels
and compare the slope with the range the theory allows for that sampler.

What is fitted.  ``slope`` is always the exponent of the *named metric itself*:

* ``mse``, ``mse_corrected``, ``relmse``: a squared error; at each level the
  values are averaged over seeds (an estimate of the *expected* squared error,
  which is what the theory speaks of).  Independent sampling: slope -1.
* ``rmse``, ``rmse_corrected``: the root of that seed-average (so RMSE is
  ``sqrt(E[MSE])``, not a mean of roots).  Independent sampling: slope -1/2.
* ``flip``, ``dssim`` (= 1 - SSIM): averaged over seeds; no theory gives their
  rate, so their verdict is ``"no expectation"``.

Intervals.  The 95 % interval is a percentile bootstrap of the whole fit.  The
resampling units are seeds (paired across levels when every level has the same
seeds, since a seed's renders at different spp can share samples) and, inside
each seed, the image tiles recorded in the row's ``tiles`` column (also paired
across levels).  With one seed this is the tile bootstrap; with few seeds the
tile layer keeps the interval from collapsing onto the 2-3 distinct seed
resamples, which under-cover badly.  ``tests/test_convergence.py`` measures the
coverage on synthetic curves with a known slope.  The interval covers sampling
noise, not lack of fit: a bent curve shows up as a low ``r2`` and, when the top
levels stop falling, as ``bias_floor``.

Verdicts (``verdict``): ``"as expected"`` when the interval overlaps the
expected range, ``"faster than expected"`` / ``"slower than expected"`` when it
lies entirely below / above it (slopes are negative: below is steeper),
``"bias floor"`` when it is slower *and* over the upper half of the levels
the error all but stopped falling (RMSE slope above -1/8, see
:data:`FLOOR_RMSE_SLOPE`: bias, a noisy reference, or a deterministic
sequence), ``"pre-asymptotic"`` when the interval over all levels misses the
range but the fit over the upper half of the levels bends toward it (its
point estimate is nearer the range) and its interval
(``slope_top_lo``..``slope_top_hi``) reaches it, ``"no expectation"`` and
``"insufficient data"``.

Why "pre-asymptotic".  The theory's rates are asymptotic, and at a few spp the
*estimate* of the expected error is biased low when the per-pixel error is
heavy-tailed: ``log`` of a mean that a handful of rare, large errors dominate
(the directly seen light's edge pixels in the Cornell box at 32^2 carry 70-90 %
of the squared error from 10 of 3072 values) falls short of the log of its
expectation most of the time, by more at low spp than at high spp.  The fit
then comes out flatter than -1 for independent sampling, with an interval that
(being a resampling of the same few outliers) does not cover that bias.  The
upper half of the levels, where the error is closer to Gaussian, recovers the
rate; such a curve is not a sampler that converges slower.

References
----------
.. [1] A. B. Owen, *Monte Carlo theory, methods and examples*, 2013, ch. 2 and
   10 (MC rate; stratification variance ``O(N^(-1-2/d))``).
.. [2] D. P. Mitchell, "Consequences of stratified sampling in graphics",
   SIGGRAPH 1996 (jittered pixel integrals: variance ``N^-1.5`` with edges,
   ``N^-2`` when smooth).
.. [3] A. B. Owen, "Scrambled net variance for integrals of smooth functions",
   Annals of Statistics 25(4), 1541-1562, 1997 (``Var = O(N^-3 log^(d-1) N)``).
.. [4] Z. He and X. Wang, "On the convergence rate of randomized quasi-Monte
   Carlo for discontinuous functions", SIAM J. Numer. Anal. 53(5), 2015.
.. [5] P. L'Ecuyer and C. Lemieux, "Recent advances in randomized quasi-Monte
   Carlo methods", in *Modeling Uncertainty*, Kluwer, 2002 (random shifts,
   digit permutations, rank-1 lattices).
.. [6] H. Niederreiter, *Random Number Generation and Quasi-Monte Carlo
   Methods*, SIAM, 1992 (Koksma-Hlawka inequality, Halton discrepancy).
.. [7] B. Efron and R. Tibshirani, *An Introduction to the Bootstrap*, Chapman &
   Hall, 1993 (percentile intervals; resampling the independent units).
.. [8] R. Cranley and T. N. L. Patterson, "Randomization of number theoretic
   methods for multiple integration", SIAM J. Numer. Anal. 13(6), 1976.
.. [9] E. Braaten and G. Weller, "An improved low-discrepancy sequence for
   multidimensional quasi-Monte Carlo integration", J. Comput. Phys. 33, 1979.
.. [10] A. B. Owen, "A randomized Halton algorithm in R", arXiv:1706.02808, 2017.
.. [11] I. H. Sloan and S. Joe, *Lattice Methods for Multiple Integration*,
   Oxford, 1994; A. Keller, "Stratification by rank-1 lattices", MCQMC 2002.
.. [12] T. Kollig and A. Keller, "Efficient multidimensional sampling", CGF
   21(3), 2002; A. Kensler, "Correlated multi-jittered sampling", Pixar TM
   13-01, 2013; W. Jarosz, A. Enayet, A. Kensler, C. Kilpatrick, P. Christensen,
   "Orthogonal array sampling for Monte Carlo rendering", CGF 38(4), 2019.
.. [13] B. Burley, "Practical hash-based Owen scrambling", JCGT 9(4), 2020;
   A. G. M. Ahmed and P. Wonka, "Screen-space blue-noise diffusion of Monte Carlo
   sampling error via hierarchical ordering of pixels", ACM TOG 39(6), 2020;
   P. Christensen, A. Kensler, C. Kilpatrick, "Progressive multi-jittered sample
   sequences", CGF 37(4), 2018.
"""
from __future__ import annotations

import json
import math

import numpy as np

from harness import values

#: Metrics the fitter knows: the row column it reads, how seeds combine, the
#: power of RMSE it is (None: no theory), and the tile key for the bootstrap.
METRICS = {
    "mse": dict(column="mse", order=2, transform="mean", tile="mse"),
    "mse_corrected": dict(column="mse_corrected", order=2, transform="mean", tile="mse_corrected"),
    "relmse": dict(column="relmse", order=2, transform="mean", tile="relmse"),
    "rmse": dict(column="mse", order=1, transform="sqrt", tile="mse"),
    "rmse_corrected": dict(column="mse_corrected", order=1, transform="sqrt", tile="mse_corrected"),
    "flip": dict(column="flip", order=None, transform="mean", tile=None),
    "dssim": dict(column="ssim", order=None, transform="one_minus", tile=None),
}
#: "Bias floor": over the upper half of the levels the error falls slower than
#: RMSE ~ spp^-1/8 (point estimate; its interval reaching spp^-1/4), a quarter of the
#: slowest rate of any unbiased sampler.
FLOOR_RMSE_SLOPE = -0.125
DEFAULT_METRICS = ("mse_corrected", "rmse_corrected", "relmse", "mse")
N_BOOT = 2000
CONFIDENCE = 0.95
CURVE_COLUMNS = ("scene", "renderer", "label", "sampler", "sampler_params", "metric", "slope", "slope_lo",
                 "slope_hi", "intercept", "r2", "expected_lo", "expected_hi", "verdict", "artifact_flag",
                 "artifact_levels", "bias_floor", "slope_top", "slope_top_lo", "slope_top_hi", "n_levels", "n_seeds",
                 "spp_min", "spp_max", "ci_method", "reference_noise_levels", "citation", "note")

_MC = "Monte Carlo: RMSE = sigma N^-1/2 (Owen 2013, ch. 2)"
_STRAT = ("stratified/jittered: variance N^-1.5 (edges) to N^-2 (smooth) in 2D, "
          "towards N^-1 in high dimension (Mitchell 1996; Owen 2013, sec. 10.4)")

#: RMSE exponent ranges (steepest, slowest) and their citations of Mitsuba's native
#: samplers; the shared samplers declare theirs (``samplers.facts(name, params)``).
_NATIVE_RMSE_RANGES = {
    "mitsuba:independent": (-0.5, -0.5, _MC),
    "mitsuba:stratified": (-1.0, -0.5, _STRAT),
    "mitsuba:multijitter": (-1.0, -0.5, _STRAT + "; correlated multi-jittered (Kensler 2013)"),
    "mitsuba:orthogonal": (-1.0, -0.5, _STRAT + "; orthogonal array sampling (Jarosz et al. 2019)"),
    "mitsuba:ldsampler": (-1.0, -0.5, _STRAT + "; scrambled (0,2)-sequence padded per dimension pair "
                          "(Kollig & Keller 2002)"),
}


def _shared_facts(sampler: str, params):
    """``samplers.facts`` of a shared sampler, or None (native, unknown, bad params)."""
    import samplers

    try:
        return samplers.facts(sampler, _params_dict(params))
    except samplers.SamplerError:
        return None


_params_dict = values.sampler_params   # the one sampler_params parser (harness.values)


def expected_range(sampler: str, params=None, metric: str = "mse_corrected"):
    """Slope range the theory expects for ``metric`` of ``sampler``.

    Parameters
    ----------
    sampler : str
        Sampler name (``samplers.names()`` or ``mitsuba:<plugin>``).
    params : dict or JSON str, optional
        Sampler parameters (e.g. ``halton``'s ``randomization``; the sampler's own
        defaults apply).
    metric : str
        One of :data:`METRICS`.

    Returns
    -------
    lo, hi : float
        Steepest and slowest expected slope of ``log(metric)`` vs ``log(spp)``
        (``nan`` when no theory applies).  Squared-error metrics get twice the
        RMSE exponents.
    citation : str

    References
    ----------
    .. [1] see the module docstring.
    """
    if metric not in METRICS:
        raise ValueError(f"unknown metric {metric!r}; allowed: {', '.join(METRICS)}")
    order = METRICS[metric]["order"]
    if order is None:
        return float("nan"), float("nan"), f"no convergence-rate theory for {metric}"
    if sampler in _NATIVE_RMSE_RANGES:
        lo, hi, cite = _NATIVE_RMSE_RANGES[sampler]
    else:
        f = _shared_facts(sampler, params)
        rate = f.mse_rate("rendering") if f is not None else None
        if rate is None:
            return float("nan"), float("nan"), f"no expectation for sampler {sampler!r} {_params_dict(params)}"
        lo, hi, cite = rate.steepest / 2, rate.slowest / 2, rate.citation
    return lo * order, hi * order, cite


def _transform(name, q):
    with np.errstate(invalid="ignore", divide="ignore"):
        if name == "sqrt":
            return np.where(q > 0, np.sqrt(np.maximum(q, 0)), np.nan)
        if name == "one_minus":
            return 1.0 - q
        return q


def _ols(x, Y):
    """Slopes, intercepts of rows of Y (..., L) against x (L,), NaN-propagating."""
    xc = x - x.mean()
    sxx = (xc ** 2).sum()
    with np.errstate(invalid="ignore"):
        ym = Y.mean(axis=-1, keepdims=True)
        slope = ((Y - ym) * xc).sum(axis=-1) / sxx
        inter = ym[..., 0] - slope * x.mean()
    return slope, inter


def _log(a):
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(a > 0, np.log(np.where(a > 0, a, 1.0)), np.nan)


as_bool = values.as_bool   # the one flag parser (harness.values)


class _Group:
    """One curve's rows split by spp level, with the tiles JSON parsed once.

    :func:`fit_curves` fits several metrics of the same rows; the level split, the
    seed order and the per-row tile values do not depend on the metric.
    """

    def __init__(self, sub):
        self.sub = sub
        spp = sub["spp"].to_numpy()
        self.levels = np.array(sorted(np.unique(spp)), dtype=np.float64)
        self.rows = [sub[spp == s] for s in self.levels]
        self.seeds = [tuple(sorted(r["seed"].unique())) for r in self.rows]
        # rows of each level in seed order (what the paired bootstrap aligns)
        self.order = [np.argsort(r["seed"].to_numpy(), kind="stable") for r in self.rows]
        self._tiles = None

    def column(self, li, col):
        return self.rows[li][col].astype(float).to_numpy()

    def tiles(self, li, key):
        """Per-row (values, npix) of tile ``key`` at level ``li`` (row order), or None."""
        if key is None or "tiles" not in self.sub.columns:
            return None
        if self._tiles is None:
            self._tiles = []
            for r in self.rows:
                per = []
                for v in r["tiles"]:
                    try:
                        per.append(json.loads(v) if isinstance(v, str) and v else None)
                    except ValueError:
                        per.append(None)
                self._tiles.append(per)
        out = []
        for t in self._tiles[li]:
            try:
                out.append((np.asarray(t[key], dtype=np.float64), np.asarray(t["npix"], dtype=np.float64)))
            except (KeyError, TypeError):
                return None
        return out


def _tile_bootstrap(groups, tile_draw, seed_draws, n_boot):
    """Seed-and-tile bootstrap means of every level: (n_boot, L).

    ``groups[l]`` is ``(vals, w)`` (S_l, T) in seed order, ``seed_draws[l]`` the
    resampled seed rows (n_boot, S_l), ``tile_draw`` the tile indices (n_boot, S, T)
    shared by all levels (paired).  A resample's level value is the mean over its
    drawn seeds of the npix-weighted tile mean of the drawn tiles.  Instead of
    gathering (n_boot, S, T) values per level, the tile draws become counts
    ``C[b, s, t]`` and every level's sums come from one matrix product
    ``C @ (vals * w).T`` -- the same resamples, summed in another order.
    """
    B, S, T = tile_draw.shape
    flat = (np.arange(B * S)[:, None] * T + tile_draw.reshape(B * S, T)).ravel()
    C = np.bincount(flat, minlength=B * S * T).reshape(B * S, T).astype(np.float64)
    num_cols = np.concatenate([(v * w).T for v, w in groups], axis=1)    # (T, sum S_l)
    den_cols = np.concatenate([w.T for v, w in groups], axis=1)
    num = (C @ num_cols).reshape(B, S, -1)
    den = (C @ den_cols).reshape(B, S, -1)
    Yb = np.empty((B, len(groups)))
    off = 0
    for li, ((v, _), sd) in enumerate(zip(groups, seed_draws)):
        Sl = v.shape[0]
        n_d = sd.shape[1]
        # row s of the resample is seed sd[b, s] with the tile draw of slot s
        cols = off + sd                                               # (B, n_d)
        nb = np.take_along_axis(num[:, :n_d, :], cols[:, :, None], axis=2)[..., 0]
        db = np.take_along_axis(den[:, :n_d, :], cols[:, :, None], axis=2)[..., 0]
        Yb[:, li] = (nb / db).mean(-1)
        off += Sl
    return Yb


def is_deterministic(sampler: str, params=None) -> bool:
    """Whether a sampler's renders do not change with the seed (its declared ``randomized``)."""
    f = _shared_facts(sampler, params)
    return f is not None and not f.randomized


def _fit_one(sub, metric, rng, n_boot, deterministic=False, group=None):
    spec = METRICS[metric]
    col = spec["column"]
    grp = group if group is not None else _Group(sub)
    levels = grp.levels
    L = levels.size
    x = np.log(levels)
    notes = []
    seeds_by_level = grp.seeds
    n_seeds = int(min(len(s) for s in seeds_by_level)) if L else 0
    # point estimate from the rows' own values
    q = np.array([grp.column(li, col).mean() for li in range(L)])
    g = _transform(spec["transform"], q)
    y = _log(g)
    res = dict(n_levels=int(L), n_seeds=n_seeds, spp_min=float(levels.min()) if L else math.nan,
               spp_max=float(levels.max()) if L else math.nan)
    nan = float("nan")
    res.update(slope=nan, slope_lo=nan, slope_hi=nan, intercept=nan, r2=nan, slope_top=nan,
               slope_top_lo=nan, slope_top_hi=nan, ci_method="none")
    ok = np.isfinite(y)
    if (~ok).any():
        notes.append(f"levels {', '.join(str(int(v)) for v in levels[~ok])} dropped: "
                     f"non-positive {metric} (reference noise exceeds the error?)")
    if ok.sum() < 2:
        res["note"] = "; ".join(notes + ["fewer than 2 usable spp levels"])
        return res
    xk, yk = x[ok], y[ok]
    slope, inter = _ols(xk, yk)
    pred = inter + slope * xk
    ss_tot = ((yk - yk.mean()) ** 2).sum()
    r2 = 1.0 - ((yk - pred) ** 2).sum() / ss_tot if ss_tot > 0 else 1.0
    res.update(slope=float(slope), intercept=float(inter), r2=float(r2))
    lv_ok = levels[ok]
    top = np.arange(lv_ok.size) >= lv_ok.size // 2     # upper half (>= 2 levels when >= 3)

    # ---- bootstrap --------------------------------------------------------
    idx_ok = np.flatnonzero(ok)
    n_rows = [len(grp.rows[li]) for li in idx_ok]
    tiles = []
    have_tiles = True
    for li in idx_ok:
        per = grp.tiles(li, spec["tile"])
        if per is None:
            have_tiles = False
            break
        tiles.append(per)
    if have_tiles:
        T = tiles[0][0][0].size
        have_tiles = all(t[0].size == T for per in tiles for t in per)
    paired = len(set(seeds_by_level[i] for i in idx_ok)) == 1
    Yb = np.empty((n_boot, lv_ok.size))
    if have_tiles:
        res["ci_method"] = ("bootstrap seeds x tiles" if n_seeds > 1 else "bootstrap tiles")
        # the draws (and their order) are those of the per-level gather this replaced
        tile_draw = rng.integers(0, T, size=(n_boot, max(n_rows), T))
        shared = rng.integers(0, n_rows[0], size=(n_boot, n_rows[0])) if paired else None
        groups, draws = [], []
        for k, (li, per) in enumerate(zip(idx_ok, tiles)):
            vals = np.stack([t[0] for t in per])          # (S_l, T)
            w = np.stack([t[1] for t in per])
            if paired:
                # same seed order at every level: align rows by seed
                vals, w = vals[grp.order[li]], w[grp.order[li]]
                sd = shared
            else:
                sd = rng.integers(0, n_rows[k], size=(n_boot, n_rows[k]))
            groups.append((vals, w))
            draws.append(sd)
        Yb[:] = _tile_bootstrap(groups, tile_draw, draws, n_boot)
    elif n_seeds > 1 and not deterministic:
        res["ci_method"] = "bootstrap seeds"
        shared = rng.integers(0, n_rows[0], size=(n_boot, n_rows[0])) if paired else None
        for k, li in enumerate(idx_ok):
            vals = grp.column(li, col)[grp.order[li]]
            sd = shared if paired else rng.integers(0, n_rows[k], size=(n_boot, n_rows[k]))
            Yb[:, k] = vals[sd].mean(-1)
        if n_seeds < 5:
            notes.append(f"only {n_seeds} seeds and no tiles: the interval under-covers")
    else:
        Yb[:] = np.nan
        notes.append("one seed (or a seed-independent sampler) and no tile values: no interval")
    if res["ci_method"] != "none":
        yb = _log(_transform(spec["transform"], Yb))
        sb, _ = _ols(xk, yb)
        bad = ~np.isfinite(sb)
        if bad.mean() > 0.05:
            notes.append(f"{bad.mean():.0%} of bootstrap fits had a non-positive level; interval is unreliable")
        a = (1 - CONFIDENCE) / 2
        if (~bad).sum() >= 10:
            lo, hi = np.nanpercentile(sb, [100 * a, 100 * (1 - a)])
            res.update(slope_lo=float(lo), slope_hi=float(hi))
        if top.sum() >= 2 and lv_ok.size >= 3:
            st, _ = _ols(xk[top], yb[:, top])
            s_top, _ = _ols(xk[top], yk[top])
            res["slope_top"] = float(s_top)
            res["top_spp_min"] = float(lv_ok[top].min())
            if np.isfinite(st).sum() >= 10:
                top_lo, top_hi = np.nanpercentile(st, [100 * a, 100 * (1 - a)])
                res.update(slope_top_lo=float(top_lo), slope_top_hi=float(top_hi))
    res["note"] = "; ".join(notes)
    return res


def _verdict(res, lo, hi):
    if res["n_levels"] < 2 or not np.isfinite(res["slope"]):
        return "insufficient data"
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "no expectation"
    s_lo, s_hi = res["slope_lo"], res["slope_hi"]
    if not (np.isfinite(s_lo) and np.isfinite(s_hi)):
        s_lo = s_hi = res["slope"]                 # no interval: judge the point estimate
    if s_lo <= hi and s_hi >= lo:
        return "as expected"
    if s_lo > hi and res.get("bias_floor"):
        return "bias floor"
    # the upper half of the levels bends toward the range and its interval reaches it
    t_lo, t_hi = res.get("slope_top_lo", math.nan), res.get("slope_top_hi", math.nan)
    def miss(v):
        return max(lo - v, v - hi, 0.0)
    if (np.isfinite(t_lo) and np.isfinite(t_hi) and t_lo <= hi and t_hi >= lo
            and miss(res["slope_top"]) < miss(res["slope"])):
        return "pre-asymptotic"
    return "faster than expected" if s_hi < lo else "slower than expected"


def fit_curves(results, metrics=DEFAULT_METRICS, n_boot: int = N_BOOT, seed: int = 0):
    """Fit every convergence curve of a results table.

    Parameters
    ----------
    results : pandas.DataFrame
        Results rows (one per render) with at least ``scene, renderer, sampler,
        spp, seed`` and the metric columns; ``label`` (the config's name of a
        sampler configuration), ``sampler_params``, ``tiles``, ``artifact_flag``
        and ``reference_noise_flag`` are used when present.
    metrics : sequence of str
        Keys of :data:`METRICS`; those whose column is missing are skipped.
    n_boot : int
        Bootstrap resamples (2000: the 2.5/97.5 percentiles move by < 0.01 in
        slope between reruns with other seeds on the tests' curves).
    seed : int
        Bootstrap seed (fixed: the table is reproducible).

    Returns
    -------
    pandas.DataFrame
        One row per (scene, renderer, label, sampler, sampler_params, metric)
        with :data:`CURVE_COLUMNS`.

    References
    ----------
    .. [1] Efron & Tibshirani (1993); see the module docstring for the theory.
    """
    import pandas as pd

    df = results.copy()
    if "sampler_params" not in df.columns:
        df["sampler_params"] = ""
    df["sampler_params"] = df["sampler_params"].map(
        lambda p: json.dumps(p, sort_keys=True) if isinstance(p, dict) else ("" if p is None or (isinstance(p, float) and math.isnan(p)) else str(p)))
    for k in ("scene", "renderer", "sampler", "spp", "seed"):
        if k not in df.columns:
            raise ValueError(f"results table lacks column {k!r}")
    unknown = [m for m in metrics if m not in METRICS]
    if unknown:
        raise ValueError(f"unknown metric(s) {unknown}; allowed: {', '.join(METRICS)}")
    if "label" not in df.columns:
        # the config's name for a sampler; without one the sampler name stands in
        df["label"] = df["sampler"]
    df["label"] = df["label"].fillna(df["sampler"]).astype(str)
    keys = ["scene", "renderer", "label", "sampler", "sampler_params"]
    out = []
    for key, sub in df.groupby(keys, sort=True, dropna=False):
        # one render per (spp, seed): a re-run's later row replaces the earlier one
        sub = sub.drop_duplicates(["spp", "seed"], keep="last").sort_values(["spp", "seed"])
        art_levels = []
        if "artifact_flag" in sub.columns:
            for s, g in sub.groupby("spp"):
                if as_bool(g["artifact_flag"]).mean() > 0.5:
                    art_levels.append(int(s))
        group = _Group(sub)
        ref_levels = []
        if "reference_noise_flag" in sub.columns:
            for s, g in sub.groupby("spp"):
                if as_bool(g["reference_noise_flag"]).mean() > 0.5:
                    ref_levels.append(int(s))
        for i, metric in enumerate(metrics):
            if METRICS[metric]["column"] not in sub.columns:
                continue
            rng = np.random.default_rng([seed, i])
            det = is_deterministic(key[3], key[4])
            res = _fit_one(sub, metric, rng, n_boot, deterministic=det, group=group)
            lo, hi, cite = expected_range(key[3], key[4], metric)
            order = METRICS[metric]["order"]
            res["bias_floor"] = bool(order is not None and np.isfinite(res["slope_top"])
                                     and res["slope_top"] > FLOOR_RMSE_SLOPE * order
                                     and res["slope_top_hi"] > 2 * FLOOR_RMSE_SLOPE * order)
            verdict = _verdict(res, lo, hi)
            note = res.pop("note", "")
            top_spp = res.pop("top_spp_min", math.nan)
            if ref_levels:
                note = "; ".join(filter(None, [note, "reference noise > 25% of the MSE at spp "
                                                + ",".join(map(str, ref_levels))]))
            if verdict == "pre-asymptotic":
                note = "; ".join(filter(None, [note, f"the fit over all levels misses the theory's range; "
                                                f"over spp >= {top_spp:g} it is within it (rates are asymptotic)"]))
            if det and res["n_seeds"] > 1:
                note = "; ".join(filter(None, [note, "seed-independent sampler: interval from tiles only"]))
            out.append(dict(zip(keys, key), metric=metric, **res, expected_lo=lo, expected_hi=hi,
                            verdict=verdict, artifact_flag=bool(art_levels),
                            artifact_levels=",".join(map(str, art_levels)),
                            reference_noise_levels=",".join(map(str, ref_levels)),
                            citation=cite, note=note))
    table = pd.DataFrame(out, columns=list(CURVE_COLUMNS)) if out else pd.DataFrame(columns=list(CURVE_COLUMNS))
    return table
