"""Simulated convergence studies that behave like renders, to measure the fits' error rates.

``python -m harness.studies.convergence_sim`` prints the coverage table quoted in
``docs/METHODS.md``; ``tests/test_convergence_sim.py`` runs a smaller version.

What is simulated.  An 8 x 8 "image" whose pixel ``p`` integrates, over a sample point
``u`` in ``[0, 1)^4`` (two pixel-position dimensions, two light-sampling dimensions),

    f_p(u) = A_p [u0 < t_p] + B_p [u0 + u1 < s_p] + C_p u1^2 + (0.3 / a_p) [u2 < a_p] (0.5 + u3)

-- two visibility edges (one axis-aligned, one diagonal), a smooth shading term and a
small bright light that a sample hits with probability ``a_p`` in 1-5 %: each pixel's
error is heavy-tailed and skewed, as a render's near a light's edge.  Its integral is
known in closed form.  Each seed draws one sequence of :data:`N_MAX` points per pixel
and every spp level is a *prefix* of it (nested sweeps), so a seed's levels are
correlated.  Four kinds of sampler:

``independent``
    iid uniform points (``random``).
``stratified``
    each dimension an independently Owen-scrambled van der Corput sequence: stratified
    in every 1D projection at every power-of-two prefix (progressive jittering; pairs
    of dimensions randomly matched, as a padded stratified sampler does).
``scrambled-net``
    Owen-scrambled Sobol' points in 4D, a (t, m, 4)-net at every power-of-two prefix
    (``sobol``), independently scrambled per pixel and seed.
``fixed-sequence``
    one iid sequence per seed reused in every pixel (``fixed``): pixels' errors are
    correlated, so a seed's image-mean error has a heavier tail.  ``fit_curves`` gives
    ``fixed`` no interval for that reason; :func:`coverage` with ``as_sampler="random"``
    measures the interval it would have had.

The estimand.  The fit estimates the exponent of the power law closest to the
*expected* MSE curve in the GLM's own sense; its true value is the same fit applied to
the expected MSE at each level, estimated from :data:`TRUTH_SEEDS` independent seeds
(its Monte Carlo error, < 0.01 in slope, is far below the intervals' widths).

References
----------
.. [1] A. B. Owen, "Randomly permuted (t,m,s)-nets and (t,s)-sequences", in
   *Monte Carlo and Quasi-Monte Carlo Methods in Scientific Computing*, Springer,
   1995 (nested uniform scrambling).
"""

from __future__ import annotations

import math

import numpy as np

N_MAX = 64
M_BITS = 6
LEVELS = (1, 2, 4, 8, 16, 32, 64)
SIDE = 8
DIMS = 4
KINDS = ("independent", "stratified", "scrambled-net", "fixed-sequence")
TRUTH_SEEDS = 2000


def _pixel_params():
    yy, xx = (np.mgrid[0:SIDE, 0:SIDE] + 0.5) / SIDE
    yy, xx = yy.ravel(), xx.ravel()
    return dict(
        A=0.5 + 0.5 * yy,
        t=0.15 + 0.7 * xx,
        B=0.4 * (1 - xx),
        s=0.4 + 1.2 * yy,
        C=0.3 + 0.2 * xx * yy,
        a=0.01 + 0.04 * xx * (1 - yy) + 0.01 * yy,
    )


PARAMS = _pixel_params()


def _tri(s):
    return np.where(s <= 1, s**2 / 2, 1 - (2 - s) ** 2 / 2)


def integrals() -> np.ndarray:
    """Exact per-pixel integrals (P,)."""
    p = PARAMS
    return p["A"] * p["t"] + p["B"] * _tri(p["s"]) + p["C"] / 3 + 0.3


def integrand(u: np.ndarray) -> np.ndarray:
    """f_p(u) for points u (..., P, N, 4) -> (..., P, N)."""
    p = {k: v[:, None] for k, v in PARAMS.items()}
    return (
        p["A"] * (u[..., 0] < p["t"])
        + p["B"] * (u[..., 0] + u[..., 1] < p["s"])
        + p["C"] * u[..., 1] ** 2
        + (0.3 / p["a"]) * (u[..., 2] < p["a"]) * (0.5 + u[..., 3])
    )


def _owen(ints: np.ndarray, R: int, rng) -> np.ndarray:
    """Nested uniform scrambles of M_BITS-bit integers ``ints`` (N,): R independent copies (R, N).

    The flip of digit j depends on the original point's j preceding digits (one random
    bit per node of the binary tree), which is Owen's scrambling in base 2.
    """
    out = np.broadcast_to(ints, (R, ints.size)).copy()
    for j in range(M_BITS):
        prefix = ints >> (M_BITS - j)
        flips = rng.integers(0, 2, size=(R, 1 << j), dtype=np.int64)
        out ^= flips[:, prefix] << (M_BITS - 1 - j)
    return out


_VDC = np.array([int(f"{k:0{M_BITS}b}"[::-1], 2) for k in range(N_MAX)], dtype=np.int64)


def _sobol_ints() -> np.ndarray:
    from scipy.stats import qmc

    pts = qmc.Sobol(d=DIMS, scramble=False).random(N_MAX)
    return np.rint(pts * N_MAX).astype(np.int64)  # (N, 4), exact: m-bit digits


def points(kind: str, n_seeds: int, rng) -> np.ndarray:
    """Sample points (S, P, N_MAX, 4) of ``n_seeds`` seeds of a sampler kind."""
    P = SIDE * SIDE
    if kind == "independent":
        return rng.random((n_seeds, P, N_MAX, DIMS))
    if kind == "fixed-sequence":
        u = rng.random((n_seeds, 1, N_MAX, DIMS))
        return np.broadcast_to(u, (n_seeds, P, N_MAX, DIMS))
    R = n_seeds * P
    cols = []
    base = _sobol_ints() if kind == "scrambled-net" else None
    if kind not in ("stratified", "scrambled-net"):
        raise ValueError(f"unknown kind {kind!r}; allowed: {', '.join(KINDS)}")
    for d in range(DIMS):
        ints = _VDC if kind == "stratified" else base[:, d]
        cols.append((_owen(ints, R, rng) + rng.random((R, N_MAX))) / N_MAX)
    return np.stack(cols, axis=-1).reshape(n_seeds, P, N_MAX, DIMS)


def level_mse(kind: str, n_seeds: int, rng, chunk: int = 250) -> np.ndarray:
    """Per-seed image MSE at every level of :data:`LEVELS`: (S, L)."""
    I = integrals()
    idx = np.array(LEVELS) - 1
    out = []
    for start in range(0, n_seeds, chunk):
        k = min(chunk, n_seeds - start)
        f = integrand(points(kind, k, rng))
        means = np.cumsum(f, axis=-1)[..., idx] / np.array(LEVELS)  # (k, P, L)
        out.append(((means - I[None, :, None]) ** 2).mean(axis=1))
    return np.concatenate(out)


def _table(kind, y, seeds_offset=0, sampler=None):
    import pandas as pd

    S, L = y.shape
    return pd.DataFrame(
        {
            "scene": "sim",
            "renderer": "numpy",
            "sampler": sampler or _SAMPLER[kind],
            "sampler_params": "",
            "spp": np.tile(LEVELS, S),
            "seed": np.repeat(np.arange(S) + seeds_offset, L),
            "mse": y.ravel(),
        }
    )


_SAMPLER = {"independent": "random", "stratified": "stratified", "scrambled-net": "sobol", "fixed-sequence": "fixed"}


def true_fit(kind: str, rng, fit_range=(None, None), n_seeds: int = TRUTH_SEEDS):
    """Pseudo-true slope of the expected MSE curve over the fit range, and E[MSE] (L,)."""
    from harness.stats.convergence import GLMFit, fit_range_levels

    y = level_mse(kind, n_seeds, rng)
    mean = y.mean(axis=0)
    lv = fit_range_levels([float(v) for v in LEVELS], *fit_range)
    sel = np.isin(LEVELS, lv)
    x = np.log(np.array(LEVELS, dtype=float)[sel])
    x = x - x.mean()
    fit = GLMFit(mean[sel], np.column_stack([np.ones_like(x), x]), np.zeros(sel.sum()))
    return float(fit.params[1]), mean


def coverage(
    kind: str, trials: int = 400, n_seeds: int = 8, seed: int = 0, fit_range=(None, None), as_sampler: str | None = None
) -> dict:
    """Coverage of the slope's 95 % interval and verdict rates over simulated studies.

    ``as_sampler`` labels the simulated rows with another sampler name: the
    fixed-sequence kind labelled ``random`` measures the interval that
    :func:`harness.stats.convergence.fit_curves` withholds from ``fixed`` (shared sequence).

    Returns
    -------
    dict
        ``kind, trials, seeds, true_slope, coverage, mean_width, curved`` (share called
        "inconclusive (curved)": the curvature test's rejection rate, on a curve that is
        only as curved as the kind's expected MSE curve) and ``fail_low`` /
        ``fail_high`` (intervals entirely below / above the truth).
    """
    from harness.stats.convergence import fit_curves

    rng = np.random.default_rng([seed, KINDS.index(kind)])
    truth, _ = true_fit(kind, rng, fit_range)
    y = level_mse(kind, trials * n_seeds, rng)
    cover = low = high = curved = 0
    widths = []
    for t in range(trials):
        tab = _table(kind, y[t * n_seeds : (t + 1) * n_seeds], sampler=as_sampler)
        r = fit_curves(tab, metrics=("mse",), fit_range=fit_range).iloc[0]
        cover += r.slope_lo <= truth <= r.slope_hi
        low += r.slope_hi < truth
        high += r.slope_lo > truth
        curved += r.curvature_p < 0.01
        widths.append(r.slope_hi - r.slope_lo)
    return dict(
        kind=kind,
        trials=trials,
        seeds=n_seeds,
        true_slope=truth,
        coverage=cover / trials,
        mean_width=float(np.mean(widths)),
        curved=curved / trials,
        fail_low=low / trials,
        fail_high=high / trials,
    )


def family_rates(families: int = 40, size: int = 11, n_seeds: int = 8, seed: int = 0, odd_bias: float = 0.5) -> dict:
    """Run-level rates of the rate verdicts: families of ``size`` curves fitted together.

    Each family is one simulated run: ``size`` independent-sampler curves labelled
    ``random`` (theory: slope -1) on as many scenes, fitted by one
    :func:`harness.stats.convergence.fit_curves` call, so the Holm correction of its rate
    verdicts spans them as it spans a real run's curves of one metric.  A second set of
    families gives one curve a bias: ``odd_bias`` times the expected 64-spp MSE added to
    every level (a squared bias, as a biased estimator leaves), so its expected curve
    flattens off -1; the share of those curves called off their theory is the power.

    Returns
    -------
    dict
        ``per_curve`` (share of null curves with p < 0.05 alone), ``family_raw`` (share of
        null families with any such curve), ``family_holm`` (share with any verdict other
        than "as expected" after Holm), ``power_holm`` / ``power_raw`` (share of the odd
        curves called off their theory).
    """
    import pandas as pd

    from harness.stats.convergence import fit_curves

    rng = np.random.default_rng([seed, 99])
    bias = odd_bias * float(true_fit("independent", rng, n_seeds=400)[1][-1])
    raw = fam_raw = fam_holm = 0
    hit = hit_raw = 0
    for f in range(families):
        for odd in (False, True):
            tabs = []
            for c in range(size):
                y = level_mse("independent", n_seeds, rng) + (bias if odd and c == 0 else 0.0)
                tab = _table("independent", y, sampler="random")
                tab["scene"] = f"sim{c}"
                tabs.append(tab)
            out = fit_curves(pd.concat(tabs, ignore_index=True), metrics=("mse",)).set_index("scene")
            off = out["verdict"].isin(["slower than expected", "faster than expected"])
            p_raw = out["rate_p"] < 0.05
            if odd:
                hit += bool(off["sim0"])
                hit_raw += bool(p_raw["sim0"])
            else:
                raw += int(p_raw.sum())
                fam_raw += bool(p_raw.any())
                fam_holm += bool(off.any())
    return dict(
        families=families,
        size=size,
        seeds=n_seeds,
        per_curve=raw / (families * size),
        family_raw=fam_raw / families,
        family_holm=fam_holm / families,
        power_raw=hit_raw / families,
        power_holm=hit / families,
        odd_bias=odd_bias,
    )


def ratio_coverage(kind: str, trials: int = 200, n_seeds: int = 8, seed: int = 0) -> dict:
    """Coverage of ``mse_ratio_vs_random`` and ``slope_diff_vs_random`` intervals."""
    import pandas as pd

    from harness.stats.convergence import GLMFit, fit_curves, fit_range_levels

    rng = np.random.default_rng([seed, 10 + KINDS.index(kind)])
    yk = level_mse(kind, TRUTH_SEEDS, rng).mean(axis=0)
    yr = level_mse("independent", TRUTH_SEEDS, rng).mean(axis=0)
    lv = fit_range_levels([float(v) for v in LEVELS])
    sel = np.isin(LEVELS, lv)
    x = np.log(np.array(LEVELS, dtype=float)[sel])
    x = x - x.mean()
    d = np.r_[np.ones(sel.sum()), np.zeros(sel.sum())]
    X = np.column_stack([np.ones(2 * x.size), np.r_[x, x], d, d * np.r_[x, x]])
    f = GLMFit(np.r_[yk[sel], yr[sel]], X, np.zeros(2 * x.size))
    true_ratio = math.exp(f.params[2] + f.params[3] * x[-1])
    true_diff = float(f.params[3])
    a = level_mse(kind, trials * n_seeds, rng)
    b = level_mse("independent", trials * n_seeds, rng)
    c_ratio = c_diff = better = 0
    for t in range(trials):
        tab = pd.concat(
            [
                _table(kind, a[t * n_seeds : (t + 1) * n_seeds]),
                _table("independent", b[t * n_seeds : (t + 1) * n_seeds], seeds_offset=100),
            ]
        )
        r = fit_curves(tab, metrics=("mse",)).set_index("sampler").loc[_SAMPLER[kind]]
        c_ratio += r.ratio_lo <= true_ratio <= r.ratio_hi
        c_diff += r.diff_lo <= true_diff <= r.diff_hi
        better += r.vs_random == "better"
    return dict(
        kind=kind,
        trials=trials,
        true_ratio=true_ratio,
        true_diff=true_diff,
        ratio_coverage=c_ratio / trials,
        diff_coverage=c_diff / trials,
        better=better / trials,
    )


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m harness.studies.convergence_sim", description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=400)
    ap.add_argument("--seeds", type=int, default=8)
    args = ap.parse_args(argv)
    print(f"slope intervals, {args.seeds} seeds, {args.trials} simulated studies per kind, fit spp 4-64")
    print("| kind | true slope | coverage | mean width | 'curved' | below | above |")
    print("|---|---|---|---|---|---|---|")
    for kind in KINDS:
        # fixed-sequence: fit_curves gives `fixed` no interval; measure the one it withholds
        r = coverage(
            kind, trials=args.trials, n_seeds=args.seeds, as_sampler="random" if kind == "fixed-sequence" else None
        )
        print(
            f"| {kind} | {r['true_slope']:+.3f} | {r['coverage']:.3f} | {r['mean_width']:.3f} | "
            f"{r['curved']:.3f} | {r['fail_low']:.3f} | {r['fail_high']:.3f} |",
            flush=True,
        )
    print()
    print("comparison with random (ratio at 64 spp, slope difference)")
    print("| kind | true ratio | ratio coverage | true diff | diff coverage | called better |")
    print("|---|---|---|---|---|---|")
    for kind in KINDS[1:-1]:  # fixed-sequence: no comparison (shared sequence)
        r = ratio_coverage(kind, trials=max(args.trials // 2, 1), n_seeds=args.seeds)
        print(
            f"| {kind} | {r['true_ratio']:.3f} | {r['ratio_coverage']:.3f} | {r['true_diff']:+.3f} | "
            f"{r['diff_coverage']:.3f} | {r['better']:.3f} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
