"""Agreement of two renderers' converged references of one scene.

Two independent references (each the mean of ``B`` batches with a batch-means
variance) of the same scene should agree within their noise when both renderers
compute the same image; :func:`reference_agreement` tests that per pixel and channel.
"""

from __future__ import annotations

from harness import store


def reference_agreement(a, b, scene: str, ra: str, rb: str, alpha: float = 0.01) -> dict:
    """Compare two independent converged references of one scene (one CSV row).

    Per pixel and channel, ``t = (a - b) / sqrt(var_a + var_b)`` with the batch-means
    variances of the two means.  The variances are estimated from few batches, so
    ``t`` follows Student's t with the Welch–Satterthwaite degrees of freedom [2]_
    rather than a normal law (with 4 batches a normal Z-test would reject about four
    times too often).  Reported: the per-channel ratio of image means, the fraction of
    pixel-channels with a two-sided p-value below ``alpha`` (expected: ``alpha`` when
    both renderers compute the same image), the mean ``|t|`` and the Šidák-corrected
    global p-value over all pixel-channels, as in Mitsuba 3's statistical image
    regression tests [1]_, and ``z4_share``, the share of pixels whose three channels
    all have ``|t| < 4`` (the bar for converged images: >= 97 %, with channel
    means within 1 %).  For ``z4_share`` a pixel without variance in either reference
    (an emitter seen directly) gets the variance floor ``(1e-5 * value)^2``: the two
    renderers' float32 arithmetic differs by ~1e-6 relative there.

    References
    ----------
    .. [1] Mitsuba 3, ``src/python/python/testing.py`` (Z-test with Šidák correction);
       Z. Šidák, "Rectangular confidence regions for the means of multivariate normal
       distributions", JASA 62(318), 1967.
    .. [2] B. L. Welch, "The generalization of 'Student's' problem when several
       different population variances are involved", Biometrika 34, 1947.
    """
    import numpy as np
    from scipy.special import stdtr  # Student's t CDF (scipy.stats imports much more)

    ma, va = np.asarray(a.mean, np.float64), np.asarray(a.var_of_mean, np.float64)
    mb, vb = np.asarray(b.mean, np.float64), np.asarray(b.var_of_mean, np.float64)
    v = va + vb
    ok = v > 0
    t = np.zeros_like(ma)
    t[ok] = (ma[ok] - mb[ok]) / np.sqrt(v[ok])
    dfa, dfb = max(a.batches - 1, 1), max(b.batches - 1, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        df = np.where(ok, v**2 / (va**2 / dfa + vb**2 / dfb), 1.0)
    p = 2.0 * stdtr(np.maximum(df, 1.0), -np.abs(t))
    # zero variance on both sides: equal values agree, different ones cannot
    p[~ok] = np.where(ma[~ok] == mb[~ok], 1.0, 0.0)
    pmin = float(p.min()) if p.size else 1.0
    n = p.size
    global_p = float(-np.expm1(n * np.log1p(-pmin))) if pmin < 1 else 1.0
    row = {
        "version": store.VERSION,
        "scene": scene,
        "renderer_a": ra,
        "renderer_b": rb,
        "reference_spp_a": a.spp * a.batches,
        "reference_spp_b": b.spp * b.batches,
        "batches_a": a.batches,
        "batches_b": b.batches,
    }
    for c, name in enumerate("rgb"):
        sa, sb = float(ma[..., c].mean()), float(mb[..., c].mean())
        row[f"mean_ratio_{name}"] = sa / sb if sb != 0 else float("nan")
    row["test"] = "welch-t"
    row["alpha"] = alpha
    row["reject_fraction"] = float((p < alpha).mean())
    row["t_abs_mean"] = float(np.abs(t).mean())
    row["sidak_global_p"] = global_p
    floor = (1e-5 * np.maximum(np.abs(ma), np.abs(mb))) ** 2 + 1e-30
    z = (ma - mb) / np.sqrt(v + floor)
    row["z4_share"] = float((np.abs(z) < 4).all(axis=-1).mean())
    diff = ma - mb
    row["rel_rmse"] = float(np.sqrt((diff**2).mean()) / max(np.abs(mb).mean(), 1e-12))
    return row
