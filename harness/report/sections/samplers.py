"""Samplers: the run's point sets, and a low- against a high-discrepancy set.

Per sampler: dimensions 0-1 of all N samples of pixel 0, dimensions 10-11 of the same
samples (deep in the path, where radical inverses in large prime bases correlate unless
randomized) and dimension 0 across neighbouring pixels (a sequence reused in every pixel
collapses onto the diagonal), with star and L2-star discrepancies.  The point sets and
discrepancies are computed in the builder's pool.
"""

from __future__ import annotations

import json

import numpy as np

from ..fmt import SUB, e, fmt, slug

ID = "samplers"
TITLE = "Samplers"
FIRST = True  # its tasks go to the pool first: the workers compute while the other sections build
MAX_VIEW_SPP = 1024  # points drawn in one pixel's scatter
LAG_BLOCK = 16  # pixels per side of the block whose neighbours are paired
LAG_SAMPLES = 8  # sample indices paired per pixel
HIGH_DIMS = (10, 11)  # a pair deep in the path (bounce dims): where Halton's large primes correlate
DISCREPANCY_N = 256  # points of the low/high-discrepancy pair
DIGITS = 5  # decimals of the points in the page (1e-5 of the unit square: below a pixel)


def image_width(b) -> int:
    if "width" in b.res.columns:
        return int(b.res["width"].iloc[0])
    for scene in b.scenes:
        for r in b.renderers:
            ref, _ = b.reference(scene, r)
            if ref is not None:
                return int(ref.shape[1])
    row = b.res.iloc[0]
    p = b.image_path(row["scene"], row["renderer"], row["label"], row["spp"], row["seed"])
    return int(b.exr(p).shape[1]) if p else LAG_BLOCK


def quiet_create(name: str, seed: int, spp: int, params: dict, width: int | None = None):
    """``samplers.create`` without its quality warnings (e.g. Sobol' at a non-power-of-two
    spp): the run warned about them already; the report only draws the points.  ``width``:
    the image width (and height) a sampler indexed by pixel position takes (zsobol, a
    dithered sampler), injected as the renderers do."""
    import warnings

    import samplers

    if width is not None:
        params = samplers.with_image_size(name, params, width, width)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return samplers.create(name, seed=seed, spp=spp, **params)


def sampler_points(s, spp: int, width: int, block: int) -> tuple[np.ndarray, np.ndarray]:
    """The sampler view's two point sets.

    Returns
    -------
    pixel : array (spp, 2)
        dims (0, 1) of samples ``0 .. spp-1`` of pixel 0.
    neighbours : array (k * block * (block - 1), 2)
        ``(u_0 at pixel (x, y), u_0 at pixel (x + 1, y))`` of samples ``0 .. k-1``
        (``k = min(spp, LAG_SAMPLES)``) over the ``block x block`` pixels at the image's
        top-left corner (flat id ``y * width + x``).
    """
    idx = np.arange(spp, dtype=np.uint32)
    pts = np.asarray(s.sample_2d(np.zeros(spp, np.uint32), idx, 0), dtype=np.float64)
    k = min(spp, LAG_SAMPLES)
    yy, xx = np.mgrid[0:block, 0:block]
    pix = np.repeat((yy * width + xx).astype(np.uint32).ravel(), k)
    index = np.tile(np.arange(k, dtype=np.uint32), block * block)
    u = np.asarray(s.sample(pix, index, 0), dtype=np.float64).reshape(block, block, k)
    lag = np.stack([u[:, :-1].ravel(), u[:, 1:].ravel()], axis=1)
    return pts, lag


def discrepancies(points: np.ndarray) -> dict:
    """Star (exact, up to 4096 points) and L2-star discrepancy of 2D points.

    References
    ----------
    .. [1] T. T. Warnock, "Computational investigations of low-discrepancy point sets",
       1972 (closed form of the L2-star discrepancy), via :mod:`samplers.analysis`.
    """
    from samplers import analysis

    return {
        "L2*": float(analysis.l2_star_discrepancy(points)),
        "D*": float(analysis.star_discrepancy(points)) if len(points) <= 4096 else None,
    }


def _points(p: np.ndarray) -> tuple[list, list]:
    r = np.round(np.asarray(p, float), DIGITS)
    return r[:, 0].tolist(), r[:, 1].tolist()


def _square(title, xlabel, ylabel, pts, label, disc=None) -> dict:
    x, y = _points(pts)
    sub = ", ".join(f"{k} = {v:.4g}" for k, v in (disc or {}).items() if v is not None)
    return dict(
        title=title + (f"<br>{sub}" if sub else ""),
        xlabel=xlabel,
        ylabel=ylabel,
        square=True,
        xrange=[0, 1],
        yrange=[0, 1],
        xticks=[0, 0.5, 1],
        yticks=[0, 0.5, 1],
        series=[dict(type="points", label=label, name=label, legend=False, x=x, y=y, small=True, n=len(x))],
    )


def sampler_view(lab: str, name: str, params: dict, seed: int, spp: int, width: int, block: int):
    """One sampler's scatter spec and its discrepancy table row (a pool task)."""
    s = quiet_create(name, seed, spp, params, width)
    pts, lag = sampler_points(s, spp, width, block)
    high = np.asarray(
        s.sample_2d(np.zeros(spp, np.uint32), np.arange(spp, dtype=np.uint32), HIGH_DIMS[0]), dtype=np.float64
    )
    d_pix, d_lag, d_high = discrepancies(pts), discrepancies(lag), discrepancies(high)
    h0, h1 = HIGH_DIMS
    panels = [
        _square(f"pixel 0, dims (0,1), N={spp}", "u₀", "u₁", pts, lab, d_pix),
        _square(
            f"pixel 0, dims ({h0},{h1}), N={spp}", f"u{h0}".translate(SUB), f"u{h1}".translate(SUB), high, lab, d_high
        ),
        _square(
            f"dim 0, samples 0–{min(spp, LAG_SAMPLES) - 1}, {block}×{block} px:<br>pixel x vs. x+1",
            "u₀ at pixel x",
            "u₀ at pixel x+1",
            lag,
            lab,
            d_lag,
        ),
    ]
    spec = dict(
        id=f"sampler-{slug(lab)}", title=lab, panels=panels, columns=3, legend=False, _class="small", _caption=""
    )
    row = (
        f"<tr><td>{e(lab)}</td><td><code>{e(name)}</code> {e(json.dumps(params) if params else '')}"
        f'</td><td class="num">{fmt(d_pix.get("D*"), ".4g")}</td>'
        f'<td class="num">{fmt(d_pix.get("L2*"), ".4g")}</td>'
        f'<td class="num">{fmt(d_high.get("D*"), ".4g")}</td>'
        f'<td class="num">{fmt(d_high.get("L2*"), ".4g")}</td>'
        f'<td class="num">{fmt(d_lag.get("D*"), ".4g")}</td>'
        f'<td class="num">{fmt(d_lag.get("L2*"), ".4g")}</td></tr>'
    )
    return row, [spec]


def discrepancy_pair_view(seed: int):
    """The lecture's first slide: a low- and a high-discrepancy set of equal N (a pool task).

    Low: the first N points of the 2D Halton sequence (bases 2, 3, unrandomized, dims
    0-1 of the shared ``halton_fixed`` sampler); high: N independent uniform points
    (``random``, same pixel).  Their exact star discrepancies are in the titles.
    """
    import samplers
    from samplers import analysis

    n = DISCREPANCY_N
    idx = np.arange(n, dtype=np.uint32)
    pix = np.zeros(n, np.uint32)
    low = np.asarray(samplers.create("halton_fixed", seed=seed, spp=n).sample_2d(pix, idx, 0), np.float64)
    high = np.asarray(samplers.create("random", seed=seed, spp=n).sample_2d(pix, idx, 0), np.float64)
    d_low, d_high = float(analysis.star_discrepancy(low)), float(analysis.star_discrepancy(high))
    panels = [
        _square(f"low discrepancy (Halton, bases 2 and 3)<br>N = {n}, D* = {d_low:.4f}", "", "", low, None),
        _square(f"high discrepancy (independent uniform)<br>N = {n}, D* = {d_high:.4f}", "", "", high, None),
    ]
    spec = dict(
        id="discrepancy-pair",
        title="low and high discrepancy",
        panels=panels,
        columns=2,
        legend=False,
        _class="small",
        _caption="",
    )
    html = (
        f'<div class="figrow">{{{{plot:discrepancy-pair}}}}<p class="caption">{n} points each. The star '
        f"discrepancy D* is the largest difference, over boxes [0, x) × [0, y), between the share of points "
        f"inside and the box's area: {d_low:.4f} for the Halton points against {d_high:.4f} for independent "
        f"ones ({d_high / d_low:.1f}× higher). Independent points cluster and leave gaps; the Koksma–Hlawka "
        f"inequality bounds the integration error by D* times the integrand's variation.</p></div>"
    )
    return html, [spec]


def build(b) -> str:
    spp = min(max(b.spps), MAX_VIEW_SPP) if b.spps else 64
    width = image_width(b)
    block = min(LAG_BLOCK, width)
    figs, rows = [], []
    for lab in b.labels:
        name, params = b.run.sampler_of(lab)
        try:
            quiet_create(name, b.seed0, spp, params, width)
        except (ValueError, KeyError) as exc:  # a sampler registered only in the run's process
            b.notes.append(f"sampler view: {lab}: {exc}")
            b.plot_missing(f"point sets of {lab}", f"sampler {name!r} cannot be created here: {exc}")
            continue
        rows.append(b.task(sampler_view, lab, name, params, b.seed0, spp, width, block))
        figs.append(f"{{{{plot:sampler-{slug(lab)}}}}}")
    table = (
        '<table class="stats"><thead><tr><th>label</th><th>sampler</th>'
        f"<th>D* dims 0,1 ({spp} pts)</th><th>L2* dims 0,1</th>"
        f"<th>D* dims {HIGH_DIMS[0]},{HIGH_DIMS[1]}</th><th>L2* dims {HIGH_DIMS[0]},{HIGH_DIMS[1]}</th>"
        f"<th>D* neighbours</th><th>L2* neighbours</th>"
        f"</tr></thead><tbody>{''.join(rows)}</tbody></table>"
    )
    notes = "".join(f'<p class="warn">{e(n)}</p>' for n in b.notes if n.startswith("sampler view"))
    pair = b.task(discrepancy_pair_view, b.seed0)
    return (
        f"<h3>Low and high discrepancy</h3>{pair}"
        f"<h3>The run's samplers</h3>"
        '<p class="caption">Left: the first two dimensions (position inside the pixel) of all N '
        f"samples of pixel 0. Middle: dimensions {HIGH_DIMS[0]} and {HIGH_DIMS[1]} of the same samples, "
        "deep in the path, where radical inverses in large prime bases correlate unless randomized. "
        "Right: dimension 0 of the first samples in horizontally neighbouring "
        "pixels — a sequence reused in every pixel collapses onto the diagonal (the correlation the "
        '"fixed random sequence" shows as structured error). D*: star discrepancy, L2*: L2-star '
        "discrepancy (Warnock); lower is more uniform.</p>"
        f'{table}<div class="figrow">{"".join(figs)}</div>{notes}'
    )
