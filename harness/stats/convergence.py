"""Convergence fits whose uncertainty comes from the seeds, verdicts that can fail.

For each curve -- one (scene, renderer, label, sampler, sampler_params, metric) -- the
per-seed metric values ``y[s, N]`` of the levels inside the fit range are fitted with a
generalized linear model (quasi-likelihood: Gamma variance ``Var ~ mu^2``, log link)

    E[y | N] = floor + exp(a + b log N)

and ``slope`` is ``b`` in the units of the named metric (squared-error metrics: MSE
exponent, independent sampling -1; RMSE metrics: half of it, -1/2).  ``floor`` is the
reference's own noise, known from its batches (``mse - mse_corrected`` of the rows):
the *measured* MSE is modelled as ``A N^s + floor`` (McCullagh & Nelder 1989 sec. 8),
so a level whose corrected mean is non-positive is part of the fit instead of being
dropped (dropping it would select on the outcome).

Why this model.  The theory speaks of the *expected* error ``E[MSE](N)``.  The GLM's
mean model is exactly that (the log is applied to the mean, not to the noisy
observations, so heavy-tailed per-seed errors do not bias the slope the way
``mean(log y)`` or ``log(mean y)`` at a few seeds do), and its estimating equations are
consistent whatever the true variance function (Wedderburn 1974).  The interval comes
from the seeds: the cluster-robust (sandwich) covariance with one cluster per seed
allows any correlation between a seed's levels -- with nested sweeps a seed's levels
are prefixes of one sample sequence, strongly correlated -- and any distribution of
the per-seed errors (Liang & Zeger 1986).  With G seeds the Wald intervals use
Student t with G - 1 degrees of freedom and the CR1 small-sample factor
(Cameron & Miller 2015), which is what keeps them near 95 % at 8 seeds; the coverage
is measured by :mod:`harness.studies.convergence_sim` (see ``docs/METHODS.md``).  Tiles of
one render are never replicates: pixels share the render's sample sequence.

Verdicts (``verdict``), in this order:

``"too few seeds"``
    a randomized sampler's curve from fewer than :data:`MIN_SEEDS` seeds: cluster
    errors from so few clusters under-cover; the point slope is reported, no interval.
``"insufficient data"``
    fewer than :data:`MIN_LEVELS` spp levels inside the fit range.
``"bias floor"`` / ``"deterministic"``
    samplers whose renders do not change with the seed (``halton_fixed``, ``halton``
    with ``randomization: none``) have no sampling distribution over seeds, so no
    interval: they get their error and the bias-floor test (over the upper half of
    the fit levels the error falls slower than :data:`FLOOR_RMSE_SLOPE` in RMSE
    units: ``"bias floor"``; otherwise ``"deterministic"``).
``"no interval (shared sequence)"``
    samplers that reuse one seed-drawn sequence in every pixel (``fixed``; the sampler
    class declares ``shares_sequence``): a seed's image error then has the tail of a
    *single* pixel's error (whether the one sequence hits a small bright light decides
    the whole image), so a handful of seeds are a handful of heavy-tailed replicates
    and the cluster-robust interval under-covers (0.69 at 8 seeds, 0.87 at 32 in
    :mod:`harness.studies.convergence_sim`; docs/METHODS.md).  The point slope and
    ``top_error`` are reported, no interval, no comparison with random.
``"no expectation"``
    no theory gives a rate (FLIP, 1 - SSIM, unknown samplers).
``"inconclusive (curved)"``
    the quadratic term of ``log N`` in the same model is significant (cluster-robust
    t test at :data:`CURVATURE_ALPHA`): one slope does not describe the curve over
    the fit range, so comparing it with a rate would be meaningless.
``"as expected"`` / ``"slower than expected"`` / ``"faster than expected"``
    the slope's 95 % interval overlaps / lies above / lies below the theory's range,
    and the miss survives Holm's correction over the run's curves of the same metric
    (``rate_p``, ``rate_p_holm``; :func:`_holm_rate_verdicts`): a run tests tens of
    curves, and a per-curve 5 % rule would show a false verdict in most runs.

The fit range is fixed before looking at the data (config key ``fit: {spp_min,
spp_max}``, default spp >= :data:`FIT_SPP_MIN`): the lowest levels, where the rare
large errors of a render are mostly not drawn yet, are left out by rule, not by a
verdict chosen after the fit.

Comparison with ``random`` (``vs_random``).  For every randomized sampler other than
``random``, the same model is fitted to its rows and ``random``'s rows of the same
scene, renderer and metric together, with an indicator of the sampler on the
intercept and the slope (clusters: sampler x seed).  ``mse_ratio_vs_random`` is the
ratio of the two fitted error terms at the top spp of the fit range (for RMSE metrics
the ratio of RMSEs), ``slope_diff_vs_random`` the slope difference, each with its 95 %
interval.  ``better`` only when the ratio's interval lies below 1 or the slope
difference's interval below 0; ``worse`` when the ratio's interval lies above 1 or the
slope difference's above 0; ``no better`` otherwise; ``n/a`` for random itself, shared-sequence samplers,
deterministic samplers and curves without enough seeds.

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
.. [7] R. W. M. Wedderburn, "Quasi-likelihood functions, generalized linear models,
   and the Gauss-Newton method", Biometrika 61(3), 439-447, 1974; P. McCullagh and
   J. A. Nelder, *Generalized Linear Models*, 2nd ed., Chapman & Hall, 1989.
.. [8] K.-Y. Liang and S. L. Zeger, "Longitudinal data analysis using generalized
   linear models", Biometrika 73(1), 13-22, 1986 (sandwich covariance by cluster).
.. [9] A. C. Cameron and D. L. Miller, "A practitioner's guide to cluster-robust
   inference", J. Human Resources 50(2), 317-372, 2015 (few clusters: CR1, t(G-1)).
.. [10] R. Cranley and T. N. L. Patterson, "Randomization of number theoretic
   methods for multiple integration", SIAM J. Numer. Anal. 13(6), 1976.
.. [11] J. Matoušek, "On the L2-discrepancy for anchored boxes", J. Complexity 14,
   527-556, 1998 (random digit permutations of Halton/Faure); E. Braaten and
   G. Weller, J. Comput. Phys. 33, 1979, gave *fixed* (deterministic) permutations.
.. [12] A. B. Owen, "A randomized Halton algorithm in R", arXiv:1706.02808, 2017
   (scrambled Halton: variance near ``N^-2`` on smooth integrands; Halton is not a
   base-2 net, so the ``N^-3`` of scrambled nets does not apply).
.. [13] I. H. Sloan and S. Joe, *Lattice Methods for Multiple Integration*,
   Oxford, 1994; A. Keller, "Stratification by rank-1 lattices", MCQMC 2002.
.. [14] T. Kollig and A. Keller, "Efficient multidimensional sampling", CGF
   21(3), 2002; A. Kensler, "Correlated multi-jittered sampling", Pixar TM
   13-01, 2013; W. Jarosz, A. Enayet, A. Kensler, C. Kilpatrick, P. Christensen,
   "Orthogonal array sampling for Monte Carlo rendering", CGF 38(4), 2019.
.. [15] B. Burley, "Practical hash-based Owen scrambling", JCGT 9(4), 2020;
   A. G. M. Ahmed and P. Wonka, "Screen-space blue-noise diffusion of Monte Carlo
   sampling error via hierarchical ordering of pixels", ACM TOG 39(6), 2020;
   P. Christensen, A. Kensler, C. Kilpatrick, "Progressive multi-jittered sample
   sequences", CGF 37(4), 2018.
.. [16] Y. Benjamini and Y. Hochberg, "Controlling the false discovery rate",
   JRSS B 57(1), 289-300, 1995 (artifact flags across a curve's images).
"""

from __future__ import annotations

import json
import math

import numpy as np

from harness import values

#: Metrics the fitter knows: the row column it reads (the *measured* value), the
#: column whose difference to it is the reference-noise floor (None: no floor), the
#: power of MSE it is (1: squared error, 1/2: RMSE; None: no rate theory) and how the
#: column becomes the metric.
METRICS = {
    "mse": dict(column="mse", floor_from=None, order=2, transform="identity"),
    "mse_corrected": dict(column="mse", floor_from="mse_corrected", order=2, transform="identity"),
    # relMSE is always fitted with its reference-noise floor (rows without
    # relmse_corrected: none); "relmse_corrected" is the same curve under its explicit name
    "relmse": dict(column="relmse", floor_from="relmse_corrected", order=2, transform="identity"),
    "relmse_corrected": dict(column="relmse", floor_from="relmse_corrected", order=2, transform="identity"),
    "rmse": dict(column="mse", floor_from=None, order=1, transform="identity"),
    "rmse_corrected": dict(column="mse", floor_from="mse_corrected", order=1, transform="identity"),
    "flip": dict(column="flip", floor_from=None, order=None, transform="identity"),
    # the error you see: the MSE of the Gaussian-blurred error image with its own
    # reference-noise floor (harness.metrics.perceptual); same rate expectation as the MSE
    "blur_mse_corrected": dict(column="blur_mse", floor_from="blur_mse_corrected", order=2, transform="identity"),
    "blur_rmse_corrected": dict(column="blur_mse", floor_from="blur_mse_corrected", order=1, transform="identity"),
    "dssim": dict(column="ssim", floor_from=None, order=None, transform="one_minus"),
}
#: Squared-error metrics are fitted as MSE; RMSE metrics report half the exponent.
_MSE_POWER = {2: 1.0, 1: 0.5, None: 1.0}
#: "Bias floor": over the upper half of the fit levels the error falls slower than
#: RMSE ~ spp^-1/8, a quarter of the slowest rate of any unbiased sampler.
FLOOR_RMSE_SLOPE = -0.125
DEFAULT_METRICS = ("mse_corrected", "rmse_corrected", "relmse", "mse", "blur_mse_corrected")
CONFIDENCE = 0.95
#: Fewest seeds for an interval (cluster-robust errors need clusters; measured
#: coverage at 8 seeds in docs/METHODS.md).
MIN_SEEDS = 8
#: Fewest spp levels in the fit range (a slope and a tested curvature term).
MIN_LEVELS = 3
#: Default lower end of the fit range (config ``fit.spp_min``).
FIT_SPP_MIN = 4
#: Level of the curvature test ("inconclusive (curved)").
CURVATURE_ALPHA = 0.01
#: Benjamini-Hochberg false-discovery rate across a curve's images (artifact flags).
ARTIFACT_FDR = 0.05
#: Samplers compared with ``random``: the reference sampler of each renderer.
RANDOM_OF = {"mitsuba": "random"}
VERDICTS = (
    "as expected",
    "slower than expected",
    "faster than expected",
    "inconclusive (curved)",
    "bias floor",
    "deterministic",
    "too few seeds",
    "no interval (shared sequence)",
    "no expectation",
    "insufficient data",
)
VS_RANDOM = ("better", "no better", "worse", "n/a")
CURVE_COLUMNS = (
    "scene",
    "renderer",
    "label",
    "sampler",
    "sampler_params",
    "metric",
    "slope",
    "slope_lo",
    "slope_hi",
    "intercept",
    "r2",
    "curvature",
    "curvature_p",
    "expected_lo",
    "expected_hi",
    "verdict",
    "vs_random",
    "mse_ratio_vs_random",
    "ratio_lo",
    "ratio_hi",
    "slope_diff_vs_random",
    "diff_lo",
    "diff_hi",
    "artifact_flag",
    "artifact_levels",
    "artifact_share",
    "bias_floor",
    "slope_top",
    "n_levels",
    "n_seeds",
    "spp_min",
    "spp_max",
    "fit_spp_min",
    "fit_spp_max",
    "top_error",
    "ci_method",
    "reference_noise_levels",
    "rate_p",
    "rate_p_holm",
    "citation",
    "note",
)

_MC = "Monte Carlo: RMSE = sigma N^-1/2 (Owen 2013, ch. 2)"
_STRAT = (
    "stratified/jittered: variance N^-1.5 (edges) to N^-2 (smooth) in 2D, "
    "towards N^-1 in high dimension (Mitchell 1996; Owen 2013, sec. 10.4)"
)

#: RMSE exponent ranges (steepest, slowest) and their citations of Mitsuba's native
#: samplers; the shared samplers declare theirs (``samplers.facts(name, params)``).
_NATIVE_RMSE_RANGES = {
    "mitsuba:independent": (-0.5, -0.5, _MC),
    "mitsuba:stratified": (-1.0, -0.5, _STRAT),
    "mitsuba:multijitter": (-1.0, -0.5, _STRAT + "; correlated multi-jittered (Kensler 2013)"),
    "mitsuba:orthogonal": (-1.0, -0.5, _STRAT + "; orthogonal array sampling (Jarosz et al. 2019)"),
    "mitsuba:ldsampler": (
        -1.0,
        -0.5,
        _STRAT + "; scrambled (0,2)-sequence padded per dimension pair (Kollig & Keller 2002)",
    ),
}


def _shared_facts(sampler: str, params):
    """``samplers.facts`` of a shared sampler, or None (native, unknown, bad params)."""
    import samplers

    try:
        return samplers.facts(sampler, values.sampler_params(params))
    except samplers.SamplerError:
        return None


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
            return float("nan"), float("nan"), f"no expectation for sampler {sampler!r} {values.sampler_params(params)}"
        lo, hi, cite = rate.steepest / 2, rate.slowest / 2, rate.citation
    return lo * order, hi * order, cite


as_bool = values.as_bool  # the one flag parser (harness.values)


# --------------------------------------------------------------------------- the model
def _shifted_log_link(floor: float):
    """statsmodels log link of ``mu - floor``: ``mu = floor + exp(eta)``.

    A subclass of statsmodels' ``Log`` (the Gamma family accepts only its own link
    classes); ``floor = 0`` is the plain log link.  Used by the tests to check
    :class:`GLMFit` against statsmodels' GLM.
    """
    from statsmodels.genmod.families import links

    class ShiftedLog(links.Log):
        def __init__(self, c):
            self.c = float(c)

        def _d(self, p):
            return np.maximum(np.asarray(p, dtype=np.float64) - self.c, 1e-300)

        def __call__(self, p):
            return np.log(self._d(p))

        def inverse(self, z):
            return self.c + np.exp(z)

        def deriv(self, p):
            return 1.0 / self._d(p)

        def deriv2(self, p):
            return -1.0 / self._d(p) ** 2

        def inverse_deriv(self, z):
            return np.exp(z)

        def inverse_deriv2(self, z):
            return np.exp(z)

    return ShiftedLog(floor)


class GLMFit:
    """A cluster-robust quasi-Gamma fit of ``E[y] = floor + exp(X beta)``.

    The same estimator as statsmodels' ``GLM(y, X, family=Gamma(link))`` fitted
    with ``cov_type="cluster"`` (CR1 correction, t with G - 1 degrees of freedom),
    which ``tests/test_convergence.py`` checks to 1e-6.  Written out (iteratively
    reweighted least squares and the sandwich, ~20 lines) because a curve table
    needs a few hundred small fits and statsmodels' general machinery spends ~40 ms
    on each (a quick.yaml table: ~20 s instead of ~0.2 s).

    Parameters
    ----------
    y : array (n,)
        Per-seed metric values (measured, i.e. including the floor).
    X : array (n, k)
        Design matrix (first column ones).
    groups : array (n,)
        Cluster of each row (a seed; sampler x seed for comparisons).
    floor : float
        Known additive floor of the mean.

    Attributes
    ----------
    params, cov : arrays
        Estimates and their CR1 cluster-robust covariance (``cov`` None with one
        cluster).
    df : int
        Degrees of freedom of the t intervals (clusters - 1).

    References
    ----------
    .. [1] McCullagh & Nelder (1989), sec. 2.5 (IRLS); Liang & Zeger (1986);
       Cameron & Miller (2015), sec. VI (CR1 and t(G - 1)).
    """

    def __init__(self, y, X, groups, floor: float = 0.0, maxiter: int = 100, tol: float = 1e-10):
        y = np.asarray(y, dtype=np.float64)
        X = np.asarray(X, dtype=np.float64)
        n, k = X.shape
        if n < k:
            raise ValueError(f"{n} observations for {k} parameters")
        # values divided by their mean size: MSEs of 1e-6 would make tolerances meaningless
        scale = float(np.mean(np.abs(y))) or 1.0
        yy, c = y / scale, floor / scale
        # start: least squares of each row's log excess over the floor (clipped)
        ex = np.maximum(yy - c, 1e-3 * max(1.0 - c, 1e-12))
        beta = np.linalg.lstsq(X, np.log(ex), rcond=None)[0]
        self.converged = False
        for _ in range(maxiter):
            eta = np.clip(X @ beta, -700, 700)
            m = np.exp(eta)  # dmu/deta = mu - floor
            mu = c + m
            w = (m / mu) ** 2  # (dmu/deta)^2 / V(mu), V(mu) = mu^2
            z = eta + (yy - mu) / m
            XtW = X.T * w
            new = np.linalg.solve(XtW @ X, XtW @ z)
            step = np.max(np.abs(new - beta))
            beta = new
            if step < tol:
                self.converged = True
                break
        eta = X @ beta
        m = np.exp(eta)
        mu = c + m
        # bread: the observed information of the quasi-score (what statsmodels uses for
        # a non-canonical link); the expected one where that is not positive definite
        h = (m / mu) ** 2 - (yy - mu) * (m / mu**2 - 2 * m**2 / mu**3)
        H = (X.T * h) @ X
        if np.any(np.linalg.eigvalsh(H) <= 0):
            H = (X.T * (m / mu) ** 2) @ X
        bread = np.linalg.inv(H)
        u = X * ((yy - mu) * m / mu**2)[:, None]  # per-row quasi-score
        labels, g = np.unique(np.asarray(groups), return_inverse=True)
        G = labels.size
        self.n_groups = int(G)
        self.df = G - 1
        if G >= 2:
            U = np.zeros((G, k))
            np.add.at(U, g, u)
            # CR1: G/(G-1) * (n-1)/(n-k), as statsmodels' cluster covariance
            corr = G / (G - 1) * (n - 1) / max(n - k, 1)
            self.cov = corr * bread @ (U.T @ U) @ bread
        else:
            self.cov = None
        beta = beta.copy()
        beta[0] += math.log(scale)
        self.params = beta
        self.converged = self.converged and bool(np.all(np.isfinite(beta)))

    def ci(self, c, level: float = CONFIDENCE):
        """Estimate, t interval and standard error of the contrast ``c @ params``."""
        from scipy import stats

        c = np.asarray(c, dtype=np.float64)
        est = float(c @ self.params)
        if self.cov is None or self.df < 1:
            return est, math.nan, math.nan, math.nan
        se = float(np.sqrt(max(c @ self.cov @ c, 0.0)))
        q = float(stats.t.ppf(0.5 + level / 2, self.df))
        return est, est - q * se, est + q * se, se

    def p_two_sided(self, c) -> float:
        """Two-sided t-test p-value of ``c @ params = 0``."""
        from scipy import stats

        est, _, _, se = self.ci(c)
        if not (se > 0):
            return math.nan
        return float(2 * stats.t.sf(abs(est) / se, self.df))


def _values(sub, spec):
    """Per-row measured values and the curve's floor for a metric spec."""
    y = sub[spec["column"]].astype(float).to_numpy()
    if spec["transform"] == "one_minus":
        y = 1.0 - y
    floor = 0.0
    if spec["floor_from"] and spec["floor_from"] in sub.columns:
        d = (sub[spec["column"]].astype(float) - sub[spec["floor_from"]].astype(float)).to_numpy()
        d = d[np.isfinite(d)]
        # one reference per curve: the floor is the same number in every row
        floor = float(np.median(d)) if d.size else 0.0
    return y, max(floor, 0.0)


def is_deterministic(sampler: str, params=None) -> bool:
    """Whether a sampler's renders do not change with the seed (its declared ``randomized``)."""
    f = _shared_facts(sampler, params)
    return f is not None and not f.randomized


def shares_sequence(sampler: str) -> bool:
    """Whether a shared sampler reuses one sequence in every pixel (its class's ``shares_sequence``)."""
    import samplers

    try:
        cls = samplers.get_class(sampler)
    except samplers.SamplerError:
        return False
    return bool(getattr(cls, "shares_sequence", False))


def config_fit_range(run_dir) -> tuple:
    """``(fit.spp_min, fit.spp_max)`` of a run folder's config.yaml (None: the defaults)."""
    from pathlib import Path

    import yaml

    try:
        cfg = yaml.safe_load((Path(run_dir) / "config.yaml").read_text())
    except (OSError, yaml.YAMLError):
        return (None, None)
    fit = cfg.get("fit") if isinstance(cfg, dict) else None
    if not isinstance(fit, dict):
        return (None, None)
    return (fit.get("spp_min"), fit.get("spp_max"))


def fit_range_levels(levels, spp_min=None, spp_max=None):
    """The levels inside a fit range (``None`` ends: the default / unbounded)."""
    lo = FIT_SPP_MIN if spp_min is None else spp_min
    return [v for v in levels if v >= lo and (spp_max is None or v <= spp_max)]


def _fit_one(sub, metric, *, deterministic: bool, fit_range, min_seeds: int, shared: bool = False):
    """The fit of one curve: a dict of :data:`CURVE_COLUMNS` values (no keys)."""
    spec = METRICS[metric]
    nan = math.nan
    power = _MSE_POWER[spec["order"]]
    all_levels = sorted(float(v) for v in sub["spp"].unique())
    levels = fit_range_levels(all_levels, *fit_range)
    sel = sub[sub["spp"].astype(float).isin(levels)]
    seeds_per_level = [sel.loc[sel["spp"] == v, "seed"].nunique() for v in levels]
    n_seeds = int(min(seeds_per_level)) if levels else 0
    res = dict(
        slope=nan,
        slope_lo=nan,
        slope_hi=nan,
        intercept=nan,
        r2=nan,
        curvature=nan,
        curvature_p=nan,
        slope_top=nan,
        bias_floor=False,
        n_levels=len(levels),
        n_seeds=n_seeds,
        spp_min=all_levels[0] if all_levels else nan,
        spp_max=all_levels[-1] if all_levels else nan,
        fit_spp_min=levels[0] if levels else nan,
        fit_spp_max=levels[-1] if levels else nan,
        top_error=nan,
        ci_method="none",
    )
    notes = []
    if len(levels) < MIN_LEVELS:
        notes.append(f"{len(levels)} spp level(s) in the fit range (need {MIN_LEVELS})")
        return res, notes, None
    y, floor = _values(sel, spec)
    ok = np.isfinite(y)
    if (~ok).any():
        notes.append(f"{int((~ok).sum())} non-finite value(s) left out")
    sel, y = sel[ok], y[ok]
    if deterministic:
        # every seed renders the same image: one seed is the whole information
        first = sel["seed"].min()
        keep = (sel["seed"] == first).to_numpy()
        sel, y = sel[keep], y[keep]
    logn = np.log(sel["spp"].astype(float).to_numpy())
    xbar = float(np.mean(np.log(levels)))
    x = logn - xbar
    X = np.column_stack([np.ones_like(x), x])
    groups = sel["seed"].to_numpy()
    try:
        fit = GLMFit(y, X, groups, floor)
    except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:  # degenerate data
        notes.append(f"fit failed: {exc}")
        return res, notes, None
    if not fit.converged:
        notes.append("fit did not converge")
    slope, lo, hi, _ = fit.ci([0, 1])
    res["slope"] = slope * power
    res["intercept"] = (fit.params[0] - fit.params[1] * xbar) * power
    # descriptive R^2 of the level means' log excess over the floor against the line
    means = np.array([y[logn == math.log(v)].mean() for v in levels]) - floor
    lx = np.log(levels) - xbar
    pos = means > 0
    if pos.sum() >= 2:
        ly = np.log(means[pos])
        pred = fit.params[0] + fit.params[1] * lx[pos]
        ss = ((ly - ly.mean()) ** 2).sum()
        res["r2"] = float(1 - ((ly - pred) ** 2).sum() / ss) if ss > 0 else 1.0
    if (~pos).any():
        notes.append(
            f"levels {', '.join(f'{v:g}' for v in np.asarray(levels)[~pos])} have a non-positive "
            "mean after the reference-noise floor; modelled as A N^s + floor"
        )
    top = float(fit.params[0] + fit.params[1] * lx[-1])
    res["top_error"] = float(np.exp(top * power))
    # upper half of the fit levels: the bias-floor test's slope
    half = levels[len(levels) // 2 :]
    if len(half) >= 2:
        m = np.isin(logn, np.log(half))
        try:
            ft = GLMFit(y[m], X[m], groups[m], floor)
            res["slope_top"] = float(ft.params[1] * power)
        except (ValueError, np.linalg.LinAlgError):
            pass
    res["bias_floor"] = bool(
        np.isfinite(res["slope_top"])
        and spec["order"] is not None
        and res["slope_top"] > FLOOR_RMSE_SLOPE * spec["order"]
    )
    if deterministic:
        res["ci_method"] = "none (deterministic sampler)"
        return res, notes, fit
    if shared:
        res["ci_method"] = "none (one sequence shared by every pixel)"
        return res, notes, fit
    if n_seeds < min_seeds:
        res["ci_method"] = "none (too few seeds)"
        notes.append(f"{n_seeds} seeds: an interval needs >= {min_seeds}")
        return res, notes, fit
    res["ci_method"] = f"quasi-Gamma GLM, log link, cluster-robust by seed (t, {fit.df} df)"
    res["slope_lo"], res["slope_hi"] = lo * power, hi * power
    res["_se"], res["_df"] = fit.ci([0, 1])[3] * power, fit.df
    # curvature: the quadratic term of log N in the same model
    X2 = np.column_stack([X, x**2 - np.mean(lx**2)])
    try:
        f2 = GLMFit(y, X2, groups, floor)
        res["curvature"] = float(f2.params[2] * power)
        res["curvature_p"] = f2.p_two_sided([0, 0, 1])
    except (ValueError, np.linalg.LinAlgError):
        notes.append("curvature term could not be fitted")
    return res, notes, fit


def _verdict(res, lo, hi, *, deterministic: bool, min_seeds: int = MIN_SEEDS, shared: bool = False):
    if res["n_levels"] < MIN_LEVELS or not np.isfinite(res["slope"]):
        return "insufficient data"
    if deterministic:
        return "bias floor" if res["bias_floor"] else "deterministic"
    if shared:
        return "no interval (shared sequence)"
    if res["n_seeds"] < min_seeds:
        return "too few seeds"
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "no expectation"
    if np.isfinite(res["curvature_p"]) and res["curvature_p"] < CURVATURE_ALPHA:
        return "inconclusive (curved)"
    s_lo, s_hi = res["slope_lo"], res["slope_hi"]
    if s_lo <= hi and s_hi >= lo:
        return "as expected"
    return "faster than expected" if s_hi < lo else "slower than expected"


def rate_p(res, lo, hi) -> float:
    """p-value of "the slope lies outside the theory's range ``[lo, hi]``".

    Two-sided-equivalent t test of the distance from the nearer end: ``p < 0.05``
    exactly when the slope's 95 % interval misses the range (the per-curve rule of
    :func:`_verdict`); 1 inside the range, NaN without an interval.
    """
    from scipy import stats

    se, df, s = res.get("_se", math.nan), res.get("_df", 0), res["slope"]
    if not (np.isfinite(se) and se > 0 and df >= 1 and np.isfinite(lo) and np.isfinite(hi)):
        return math.nan
    d = max(s - hi, lo - s)
    if d <= 0:
        return 1.0
    return float(min(1.0, 2 * stats.t.sf(d / se, df)))


def _holm_rate_verdicts(out: list) -> None:
    """Holm over the rate verdicts of one metric's curves (in place).

    A run tests every curve's slope against its theory at 95 %; with the ~15-40
    curves of a run some 5 % misses are expected in every run (ci.yaml's seeds 0-7 of
    random on checker-plane, slope -0.969 [-0.999, -0.939]: its renders' between-seed
    variance, which no reference enters, falls at the same -0.967, so neither the
    reference nor the floor causes it).  "slower/faster than expected" is therefore
    called when the Holm-adjusted p-value (family: the run's curves of one metric with
    a rate verdict) is below ``1 - CONFIDENCE``: at most a 5 % chance that a run with
    all samplers as the theory says shows any such verdict.  A family of one is the
    per-curve rule.
    """
    from harness.stats.multitest import holm_adjust

    by_metric: dict = {}
    for i, row in enumerate(out):
        if np.isfinite(row["rate_p"]) and row["verdict"] in (
            "as expected",
            "slower than expected",
            "faster than expected",
        ):
            by_metric.setdefault(row["metric"], []).append(i)
    for idx in by_metric.values():
        adj = holm_adjust([out[i]["rate_p"] for i in idx])
        for i, a in zip(idx, adj):
            row = out[i]
            row["rate_p_holm"] = float(a)
            if row["verdict"] != "as expected" and a >= 1 - CONFIDENCE:
                row["note"] = "; ".join(
                    x
                    for x in (
                        row["note"],
                        (
                            f"slope outside the theory's range at 95 % for this curve alone (p = {row['rate_p']:.2g}), "
                            f"not after Holm over the run's {len(idx)} {row['metric']} curves "
                            f"(p = {a:.2g})"
                        ),
                    )
                    if x
                )
                row["verdict"] = "as expected"


def _vs_random(sub, rnd, metric, fit_range, min_seeds):
    """Ratio to ``random`` at the top spp and slope difference, with intervals."""
    spec = METRICS[metric]
    power = _MSE_POWER[spec["order"]]
    out = dict(
        mse_ratio_vs_random=math.nan,
        ratio_lo=math.nan,
        ratio_hi=math.nan,
        slope_diff_vs_random=math.nan,
        diff_lo=math.nan,
        diff_hi=math.nan,
    )
    common = sorted(set(map(float, sub["spp"].unique())) & set(map(float, rnd["spp"].unique())))
    levels = fit_range_levels(common, *fit_range)
    if len(levels) < MIN_LEVELS:
        return out, "n/a", "too few common levels with random"
    a = sub[sub["spp"].astype(float).isin(levels)]
    b = rnd[rnd["spp"].astype(float).isin(levels)]
    if min(a["seed"].nunique(), b["seed"].nunique()) < min_seeds:
        return out, "n/a", "too few seeds for the comparison with random"
    ya, fa = _values(a, spec)
    yb, fb = _values(b, spec)
    if abs(fa - fb) > 1e-9 * max(abs(fa), abs(fb), 1e-300):
        return out, "n/a", "random's curve has another reference floor"
    y = np.concatenate([ya, yb])
    ok = np.isfinite(y)
    xbar = float(np.mean(np.log(levels)))
    x = np.log(np.concatenate([a["spp"].astype(float), b["spp"].astype(float)])) - xbar
    d = np.r_[np.ones(len(a)), np.zeros(len(b))]
    X = np.column_stack([np.ones_like(x), x, d, d * x])
    groups = np.r_[[f"s{v}" for v in a["seed"]], [f"r{v}" for v in b["seed"]]]
    try:
        fit = GLMFit(y[ok], X[ok], groups[ok], fa)
    except (ValueError, np.linalg.LinAlgError) as exc:
        return out, "n/a", f"comparison fit failed: {exc}"
    xt = math.log(levels[-1]) - xbar
    r, rlo, rhi, _ = fit.ci([0, 0, 1, xt])
    s, slo, shi, _ = fit.ci([0, 0, 0, 1])
    out.update(
        mse_ratio_vs_random=math.exp(r * power),
        ratio_lo=math.exp(rlo * power),
        ratio_hi=math.exp(rhi * power),
        slope_diff_vs_random=s * power,
        diff_lo=slo * power,
        diff_hi=shi * power,
    )
    if out["ratio_hi"] < 1 or out["diff_hi"] < 0:
        verdict = "better"
    elif out["ratio_lo"] > 1 or out["diff_lo"] > 0:
        verdict = "worse"
    else:
        verdict = "no better"
    return out, verdict, ""


def artifact_summary(sub, fdr: float = ARTIFACT_FDR):
    """Benjamini-Hochberg artifact flags across one curve's images.

    Each row's ``artifact_p`` (its Holm-adjusted smallest p-value, see
    :mod:`harness.metrics.artifacts`) enters one BH procedure at false-discovery rate
    ``fdr``; rows without it fall back to their own ``artifact_flag``.

    Returns
    -------
    levels : list of int
        spp levels where at least half of the images are flagged.
    share : float
        Fraction of the curve's images flagged (the flag's measured rate on this curve).
    """
    if "artifact_p" in sub.columns:
        p = sub["artifact_p"].astype(float).to_numpy()
        if "artifact_kind" in sub.columns:
            # blue-noise images are not structured: they leave the structure family
            p = np.where(sub["artifact_kind"].astype(str).to_numpy() == "blue noise", 1.0, p)
        flagged = np.zeros(len(sub), dtype=bool)
        ok = np.isfinite(p)
        if ok.any():
            from statsmodels.stats.multitest import multipletests

            flagged[ok] = multipletests(p[ok], alpha=fdr, method="fdr_bh")[0]
    elif "artifact_flag" in sub.columns:
        flagged = as_bool(sub["artifact_flag"]).to_numpy()
    else:
        return [], math.nan
    levels = []
    spp = sub["spp"].to_numpy()
    for s in sorted(np.unique(spp)):
        if flagged[spp == s].mean() >= 0.5:
            levels.append(int(s))
    return levels, float(flagged.mean()) if len(flagged) else math.nan


def fit_curves(results, metrics=DEFAULT_METRICS, fit_range=(None, None), min_seeds: int = MIN_SEEDS):
    """Fit every convergence curve of a results table.

    Parameters
    ----------
    results : pandas.DataFrame
        Results rows (one per render) with at least ``scene, renderer, sampler,
        spp, seed`` and the metric columns; ``label`` (the config's name of a
        sampler configuration), ``sampler_params``, ``artifact_p`` /
        ``artifact_flag`` and ``reference_noise_flag`` are used when present.
    metrics : sequence of str
        Keys of :data:`METRICS`; those whose column is missing are skipped.
    fit_range : (spp_min, spp_max)
        Levels fitted (config ``fit:``); ``None`` ends take :data:`FIT_SPP_MIN` and
        no upper bound.
    min_seeds : int
        Fewest seeds for an interval (:data:`MIN_SEEDS`).

    Returns
    -------
    pandas.DataFrame
        One row per (scene, renderer, label, sampler, sampler_params, metric)
        with :data:`CURVE_COLUMNS`.  Deterministic: no resampling.

    References
    ----------
    .. [1] see the module docstring.
    """
    import pandas as pd

    df = results.copy()
    if "sampler_params" not in df.columns:
        df["sampler_params"] = ""
    df["sampler_params"] = df["sampler_params"].map(
        lambda p: (
            json.dumps(p, sort_keys=True)
            if isinstance(p, dict)
            else ("" if p is None or (isinstance(p, float) and math.isnan(p)) else str(p))
        )
    )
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
    fit_range = tuple(fit_range) if fit_range is not None else (None, None)
    keys = ["scene", "renderer", "label", "sampler", "sampler_params"]
    groups = {}
    for key, sub in df.groupby(keys, sort=True, dropna=False):
        # one render per (spp, seed): a re-run's later row replaces the earlier one
        groups[key] = sub.drop_duplicates(["spp", "seed"], keep="last").sort_values(["spp", "seed"])
    out = []
    for key, sub in groups.items():
        art_levels, art_share = artifact_summary(sub)
        ref_levels = []
        if "reference_noise_flag" in sub.columns:
            for s, g in sub.groupby("spp"):
                if as_bool(g["reference_noise_flag"]).mean() > 0.5:
                    ref_levels.append(int(s))
        det = is_deterministic(key[3], key[4])
        shared = not det and shares_sequence(key[3])
        # random's curve of the same scene and renderer (plain `random`, default params)
        rnd = [
            g
            for k, g in groups.items()
            if k[0] == key[0] and k[1] == key[1] and k[3] == "random" and k[4] in ("", "{}")
        ]
        for metric in metrics:
            spec = METRICS[metric]
            if spec["column"] not in sub.columns:
                continue
            res, notes, _ = _fit_one(
                sub, metric, deterministic=det, fit_range=fit_range, min_seeds=min_seeds, shared=shared
            )
            lo, hi, cite = expected_range(key[3], key[4], metric)
            verdict = _verdict(res, lo, hi, deterministic=det, min_seeds=min_seeds, shared=shared)
            cmp = dict(
                mse_ratio_vs_random=math.nan,
                ratio_lo=math.nan,
                ratio_hi=math.nan,
                slope_diff_vs_random=math.nan,
                diff_lo=math.nan,
                diff_hi=math.nan,
            )
            vs = "n/a"
            if key[3] != "random" and not det and not shared and rnd and res["n_seeds"] >= min_seeds:
                cmp, vs, why = _vs_random(sub, rnd[0], metric, fit_range, min_seeds)
                if why:
                    notes.append(why)
            if ref_levels:
                notes.append("reference noise > 25% of the MSE at spp " + ",".join(map(str, ref_levels)))
            if verdict == "inconclusive (curved)":
                notes.append(f"curvature {res['curvature']:+.3f} per (log spp)^2, p = {res['curvature_p']:.2g}")
            p_rate = rate_p(res, lo, hi)
            res.pop("_se", None), res.pop("_df", None)
            out.append(
                dict(
                    zip(keys, key),
                    metric=metric,
                    **res,
                    **cmp,
                    expected_lo=lo,
                    expected_hi=hi,
                    rate_p=p_rate,
                    rate_p_holm=math.nan,
                    verdict=verdict,
                    vs_random=vs,
                    artifact_flag=bool(art_levels),
                    artifact_levels=",".join(map(str, art_levels)),
                    artifact_share=art_share,
                    reference_noise_levels=",".join(map(str, ref_levels)),
                    citation=cite,
                    note="; ".join(notes),
                )
            )
    _holm_rate_verdicts(out)
    if not out:
        return pd.DataFrame(columns=list(CURVE_COLUMNS))
    return pd.DataFrame(out)[list(CURVE_COLUMNS)]
