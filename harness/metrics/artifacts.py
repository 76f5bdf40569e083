"""Structured-artifact statistics of an error image, calibrated against a null.

Monte Carlo noise from independent sampling is spatially white: the error of one
pixel says nothing about its neighbour's.  Samplers that share points between
pixels (``fixed``: one random sequence in every pixel; ``halton_fixed``; a global
low-discrepancy sequence with a poor pixel mapping) trade that independence for
lower per-pixel error and leave *structure*: blotches, bands, periodic patterns.
This module measures that structure on the luminance error image
``e = Y(render) - Y(reference)`` with five statistics:

``spectral_flatness``
    geometric / arithmetic mean of the periodogram (Wiener entropy).  White noise
    gives ``exp(-gamma) ~ 0.56`` (periodogram ordinates are exponential);
    concentrated power lowers it.  Structured when *low*.
``lowfreq_ratio``
    share of power below ``LOWFREQ_CUTOFF`` cycles/pixel divided by the share of
    frequency ordinates there: 1 for white noise, > 1 for blotchy (red) error,
    < 1 for blue-noise error (which is desirable, so only *high* is flagged).
``autocorr_lag1``
    the larger of the horizontal and vertical lag-1 autocorrelation
    coefficients; directional, so it catches stripes aligned with one axis.
``moran_i`` / ``moran_z``
    Moran's I with rook (4-neighbour) weights, pooled over both axes, and its
    z-score under the randomization assumption (Cliff & Ord 1981).  That z
    assumes exchangeable pixels, so heteroscedastic error inflates it; it is
    reported for comparison with the literature, while the flag uses the null
    below (``moran_z_null`` is I standardised by that null).
``peak_score``
    the largest periodogram ordinate divided by the mean of its frequency ring
    (Fisher's g within rings): a smooth spectrum, red or blue, keeps a ring's
    ordinates alike, while a periodic pattern of period T puts its power into a
    few ordinates at multiples of ``1/T``.  White noise gives about
    ``ln(K) + 0.58`` for K ordinates; a ring of M ordinates bounds it by M.

Studentization.  A render's error variance follows the scene (zero in flat shadow,
large at a light's edge), so on the raw error a few pixels hold most of every
second-order statistic (at 32^2 the Cornell box's 10 light-edge pixels carry 70-90 % of
``sum e^2`` at low spp).  :func:`artifact_stats` therefore works on the *studentized*
field ``z = e / sigma`` when given ``sigma``, the per-pixel standard deviation of an
independent-sampling render's error.  :func:`harness.metrics.error.compute_row` takes it
from the reference: its batches are independent (``random``-sampler) renders of the
same scene and renderer, and their between-batch variance is that of one pixel at any
spp up to a constant factor, which no statistic here depends on.  Each pixel then
counts about equally.

Calibration.  Each statistic is compared with its distribution under a null that
destroys spatial structure but keeps the values: a Monte Carlo test with
``n_null = 999`` resamples, p-value ``(1 + #{null as or more extreme}) / (n + 1)``,
exact whatever the noise in the resampled quantiles (Barnard 1963; Besag & Clifford
1989).  The five p-values of an image are Holm-adjusted (:func:`holm_adjust`, equal to statsmodels');
the image's ``artifact_p`` is the smallest adjusted one and ``artifact_flag`` is
``artifact_p <= IMAGE_ALPHA`` (0.005: family-wise level 0.5 % per image).  Across the
images of a convergence curve, :func:`harness.stats.convergence.artifact_summary` applies
Benjamini-Hochberg to the ``artifact_p`` of its images.

Which null.  Two are implemented:

``"shuffle"`` (default)
    permute the pixels of the (studentized) field -- only those whose independent-
    sampling variance is positive: a pixel that no sample varies (a constant
    background, the inside of an umbra) keeps its place.  It keeps every value, so it keeps
    the error's skew exactly: at a few spp a pixel's error is a rare large positive
    value or a small negative one, and two large values can be neighbours by chance,
    which a symmetric null does not reproduce.  Permutation is exact when the pixels
    are exchangeable -- true for an independent field of identically distributed
    values (the synthetic Bernoulli field of the tests) and, after studentization,
    close for independent sampling of a scene.  Without ``sigma`` (no reference
    variance) the raw error is shuffled, which over-flags heteroscedastic but
    independent noise: ``tests/test_artifacts.py`` measures both.
``"signflip"``
    multiply each pixel by an independent random sign: exact for *symmetric*
    per-pixel errors, and wrong under skew (independent Bernoulli(0.03) fields are
    flagged in ~5 % instead of <= 0.5 %); kept for comparison.

The rates measured on real renders (``python -m harness.studies.artifact_rates``)
are in docs/METHODS.md.

References
----------
.. [1] P. A. P. Moran, "Notes on continuous stochastic phenomena",
   Biometrika 37(1/2), 17-23, 1950.
.. [2] A. D. Cliff and J. K. Ord, *Spatial Processes: Models & Applications*,
   Pion, 1981 (moments of Moran's I under randomization).
.. [3] J. Besag and P. Clifford, "Generalized Monte Carlo significance tests",
   Biometrika 76(4), 633-642, 1989; "Sequential Monte Carlo p-values",
   Biometrika 78(2), 301-304, 1991.
.. [4] G. A. Barnard, discussion of "The spectral analysis of point processes",
   JRSS B 25, 294, 1963 (Monte Carlo tests).
.. [5] N. S. Jayant and P. Noll, *Digital Coding of Waveforms*, Prentice-Hall,
   1984 (spectral flatness measure).
.. [6] P. J. Brockwell and R. A. Davis, *Time Series: Theory and Methods*, 2nd
   ed., Springer, 1991, sec. 10.3 (periodogram ordinates are asymptotically
   independent exponentials).
.. [7] R. A. Fisher, "Tests of significance in harmonic analysis", Proc. R. Soc.
   A 125, 54-59, 1929 (peak periodogram ordinate as a test for periodicity).
"""

from __future__ import annotations

import numpy as np
import scipy.fft

from harness.stats.multitest import holm_adjust

#: Low-frequency cut-off of ``lowfreq_ratio`` in cycles/pixel: a quarter of the
#: axis Nyquist frequency, i.e. structure at scales above ~8 pixels.
LOWFREQ_CUTOFF = 0.125
#: Rings with fewer independent ordinates than this are left out of the peak
#: score (the lowest few rings): a ring of M ordinates bounds max/mean by M.
PEAK_MIN_RING = 8
#: Monte Carlo test: 999 resamples give p-values down to 0.001 (see module doc).
N_NULL = 999
#: Family-wise level of an image's flag (Holm over the five statistics): with 999
#: resamples a statistic must beat every one of them (p = 0.001, Holm-adjusted 0.005).
IMAGE_ALPHA = 0.005
#: Per-statistic level of the smallest p-value under Holm (kept for plots' thresholds).
ALPHA = 1.0 / (N_NULL + 1)
STATISTICS = ("spectral_flatness", "lowfreq_ratio", "autocorr_lag1", "moran_i", "peak_score")
#: +1: large values are structured; -1: small values are.
DIRECTION = {"spectral_flatness": -1, "lowfreq_ratio": +1, "autocorr_lag1": +1, "moran_i": +1, "peak_score": +1}
NULLS = ("shuffle", "signflip")
#: the null the metric rows use (and the report redraws)
DEFAULT_NULL = "shuffle"
#: A pixel's variance is floored at this share of the image's mean variance: only far
#: enough to keep the division finite.  Pixels whose independent-sampling variance is
#: tiny but real (on checker-plane the check interiors, lit by next-event estimation
#: alone: 1e-7..1e-5 of the mean) are studentized by their own variance, so the error a
#: shared light-sample sequence puts coherently on all of them keeps its weight; at a
#: floor of 1 % they sat at the floor and ``fixed`` was flagged in 84 % of checker-plane
#: renders (1e-4: 93 %, 1e-6/1e-8: 97-98 %, same level).  A pixel whose reference
#: batches agreed by chance gets a large value, which the permutation null carries
#: along: it costs power, not level.
SIGMA_FLOOR_SHARE = 1e-8
#: ... and at this share of the median variance of its 3x3 neighbourhood: a pixel whose
#: reference batches all missed a rare light path (an estimate far below its neighbours')
#: cannot hold most of the field (seen on soft-shadow with an 8 x 64-spp reference: one
#: penumbra pixel made the lag-1 statistics of ``halton_fixed`` ~0), while a region of
#: genuinely low variance (a check interior next to its edge) keeps its own.
LOCAL_FLOOR_SHARE = 0.01

#: One FFT thread: the runner runs metrics of many renders in parallel processes,
#: where extra threads only contend for the same cores.
_FFT_WORKERS = 1


def _as_field(err) -> np.ndarray:
    e = np.asarray(err, dtype=np.float64)
    if e.ndim == 3 and e.shape[2] == 3:
        from ._color import luminance

        e = luminance(e)
    if e.ndim != 2:
        raise ValueError(f"expected an (H, W) error image or (H, W, 3) RGB error, got {e.shape}")
    if min(e.shape) < 4:
        raise ValueError(f"error image {e.shape} is too small for spatial statistics (need >= 4x4)")
    e = np.where(np.isfinite(e), e, 0.0)
    return e


def error_image(render, reference) -> np.ndarray:
    """The signed luminance error image ``Y(render - reference)`` (H, W).

    The one definition the metric rows, the artifact statistics and the report's error
    maps share.  A non-finite channel counts as zero error in that channel, as in the
    squared-error metrics (the pixel is counted in ``nonfinite_pixels`` instead).
    ``render`` may be an :class:`harness.images.Image` or an array; ``reference`` a
    :class:`harness.metrics.Reference` or an array.
    """
    from ._color import luminance

    x = np.asarray(getattr(render, "pixels", render), dtype=np.float64)
    ref = reference.mean if hasattr(reference, "var_of_mean") else reference
    d = x - np.asarray(ref, dtype=np.float64)
    return luminance(np.where(np.isfinite(d), d, 0.0))


def periodogram(err, demean: bool = False) -> np.ndarray:
    """Full 2D periodogram ``|DFT(e)|^2 / N`` of an (H, W) field.

    With this normalisation Parseval's theorem reads ``mean(P) == mean(e**2)``.

    References
    ----------
    .. [1] Brockwell & Davis (1991), sec. 10.1.
    """
    e = _as_field(err)
    if demean:
        e = e - e.mean()
    F = scipy.fft.fft2(e, workers=_FFT_WORKERS)
    return (F.real**2 + F.imag**2) / e.size


class _Layout:
    """Which ``rfft2`` ordinates are independent, their rings and frequency bands.

    A real field's DFT is Hermitian, ``F(-k) = conj F(k)``: the half plane of
    ``rfft2`` still holds the pairs ``(0, +-fy)`` and ``(W/2, +-fy)`` twice.  Keeping
    each pair once (and dropping DC, which the demeaning zeroes) leaves ``K ~ N/2``
    ordinates that are asymptotically independent exponentials for white noise.
    The batch statistics never gather them: they zero the duplicates in place
    (``dup_rows``) and correct the log-mean for the zeros.
    """

    _cache: dict = {}

    def __new__(cls, H: int, W: int):
        key = (H, W)
        if key in cls._cache:
            return cls._cache[key]
        self = super().__new__(cls)
        Wr = W // 2 + 1
        fy = np.fft.fftfreq(H)[:, None] * np.ones((1, Wr))
        fx = np.fft.rfftfreq(W)[None, :] * np.ones((H, 1))
        keep = np.ones((H, Wr), dtype=bool)
        self.dup_rows = slice(H // 2 + 1, H)  # negative fy of columns 0 and W/2
        self.dup_cols = [0] + ([Wr - 1] if W % 2 == 0 and Wr > 1 else [])
        for c in self.dup_cols:
            keep[self.dup_rows, c] = False
        keep[0, 0] = False  # DC
        self.shape = (H, W)
        self.keep = keep
        self.n_keep = int(keep.sum())
        self.n_zero = keep.size - self.n_keep
        r_full = np.hypot(fx, fy)
        # low band: |f| < cut-off, inside a small corner block of rows/columns
        low = keep & (r_full < LOWFREQ_CUTOFF)
        ry = int(np.ceil(LOWFREQ_CUTOFF * H)) + 1
        rx = min(Wr, int(np.ceil(LOWFREQ_CUTOFF * W)) + 1)
        rows = np.r_[0 : min(ry, H), max(H - ry, min(ry, H)) : H]
        self.low_rows = np.unique(rows)
        self.low_cols = slice(0, rx)
        self.low_block = low[self.low_rows][:, self.low_cols].astype(np.float32)
        assert self.low_block.sum() == low.sum()
        self.n_low = int(low.sum())
        self.low_share = self.n_low / self.n_keep
        self.n_high = self.n_keep - self.n_low
        # rings for the radially averaged spectrum (one field at a time)
        r = r_full[keep]
        self.delta = 1.0 / min(H, W)
        ring = np.rint(r / self.delta).astype(np.int64)
        order = np.argsort(ring, kind="stable")
        self.index_sorted = np.flatnonzero(keep.ravel())[order]
        ring_sorted = ring[order]
        starts = np.flatnonzero(np.r_[True, ring_sorted[1:] != ring_sorted[:-1]])
        self.ring_starts = starts
        self.ring_ids = ring_sorted[starts]
        self.ring_counts = np.diff(np.r_[starts, ring_sorted.size])
        # ring means of a whole batch by one sparse product; peak ordinates are
        # those of rings with enough ordinates for a stable mean
        import scipy.sparse

        ring_pos = np.searchsorted(self.ring_ids, ring)
        flat_keep = np.flatnonzero(keep.ravel())
        self.ring_matrix = scipy.sparse.csr_matrix(
            ((1.0 / self.ring_counts[ring_pos]).astype(np.float32), (flat_keep, ring_pos)),
            shape=(keep.size, self.ring_ids.size),
        )
        self.ring_map = np.zeros(keep.size, dtype=np.intp)
        self.ring_map[flat_keep] = ring_pos
        ok = np.zeros(keep.size, dtype=bool)
        ok[flat_keep] = self.ring_counts[ring_pos] >= PEAK_MIN_RING
        self.peak_ok = ok
        cls._cache[key] = self
        return self


def radial_spectrum(err):
    """Radially averaged power spectrum of the (demeaned) error field.

    Returns
    -------
    freq : array (K,)
        ring centres in cycles/pixel, ``k / min(H, W)`` for ``k = 1 .. min(H, W)/2``.
    power : array (K,)
        mean periodogram over the ring's independent ordinates.  For white noise
        of variance s^2 every ring has expectation s^2 and relative standard
        deviation ``1 / sqrt(M)``.
    counts : int array (K,)
        ``M``, the number of independent ordinates averaged in each ring.
    """
    e = _as_field(err)
    lay = _Layout(*e.shape)
    P = _ordinates(e[None], lay)[0].astype(np.float64)
    sums = np.add.reduceat(P, lay.ring_starts)
    means = sums / lay.ring_counts
    kmax = min(e.shape) // 2
    sel = (lay.ring_ids >= 1) & (lay.ring_ids <= kmax)
    return lay.ring_ids[sel] * lay.delta, means[sel], lay.ring_counts[sel]


def error_spectrum(err):
    """``(freq, power)``: :func:`radial_spectrum` without the counts (for plots)."""
    f, p, _ = radial_spectrum(err)
    return f, p


def _power(E: np.ndarray, lay: _Layout) -> np.ndarray:
    """Half-plane periodogram (n, H, W//2+1) of a batch, duplicates and DC set to 0."""
    H, W = lay.shape
    F = scipy.fft.rfft2(E, workers=_FFT_WORKERS)
    P = np.abs(F)
    P *= P
    P = P.astype(np.float32, copy=False)
    P *= np.float32(1.0 / (H * W))
    for c in lay.dup_cols:
        P[:, lay.dup_rows, c] = 0.0
    P[:, 0, 0] = 0.0
    return P


def _ordinates(E: np.ndarray, lay: _Layout) -> np.ndarray:
    """Independent periodogram ordinates (ring order) of a batch of fields (n, H, W)."""
    P = _power(E, lay).reshape(E.shape[0], -1)
    return P[:, lay.index_sorted]


#: the statistics that need the periodogram (one FFT per resample); the others are
#: neighbour products
SPECTRAL = ("spectral_flatness", "lowfreq_ratio", "peak_score")


def _batch_stats(E: np.ndarray, lay: _Layout, spectral: bool = True) -> dict:
    """The five statistics for each field of a batch (n, H, W); fields demeaned here.

    ``spectral=False`` leaves out the :data:`SPECTRAL` ones (and the FFT).

    float32 arithmetic with numpy's pairwise sums: the statistics are ratios of
    sums of O(N) positive terms, accurate to ~1e-6 relative, far below their
    sampling spread.
    """
    E = E - E.mean(axis=(1, 2), keepdims=True, dtype=np.float64).astype(E.dtype)
    out = _spectral_stats(E, lay) if spectral else {}
    ss = np.maximum(np.einsum("nij,nij->n", E, E).astype(np.float64), 1e-300)
    n = E.shape[1] * E.shape[2]
    hx = np.einsum("nij,nij->n", E[:, :, 1:], E[:, :, :-1]).astype(np.float64)
    hy = np.einsum("nij,nij->n", E[:, 1:, :], E[:, :-1, :]).astype(np.float64)
    npx = E.shape[1] * (E.shape[2] - 1)
    npy = (E.shape[1] - 1) * E.shape[2]
    rx = (hx / npx) / (ss / n)
    ry = (hy / npy) / (ss / n)
    out["autocorr_lag1"] = np.maximum(rx, ry)
    out["moran_i"] = n * (hx + hy) / ((npx + npy) * ss)
    out = {k: out[k] for k in STATISTICS if k in out}
    empty = ss <= 1e-290  # a constant field has no structure to measure
    if empty.any():
        for v in out.values():
            v[empty] = np.nan
    return out


def _spectral_stats(E: np.ndarray, lay: _Layout) -> dict:
    P = _power(E, lay)
    tiny = np.float32(1e-30)
    total = np.maximum(P.sum(axis=(1, 2), dtype=np.float64), 1e-300)
    mean_p = total / lay.n_keep
    logsum = np.log(P + tiny).sum(axis=(1, 2), dtype=np.float64) - lay.n_zero * np.log(tiny)
    flat = np.exp(logsum / lay.n_keep) / mean_p
    blk = P[:, lay.low_rows, lay.low_cols] * lay.low_block
    low_sum = blk.sum(axis=(1, 2), dtype=np.float64)
    low = low_sum / total / lay.low_share if lay.n_low else np.full(total.shape, np.nan)
    # Fisher's g within each ring: a smooth (red or blue) spectrum keeps each
    # ring's ordinates alike, a periodic pattern makes one ordinate dominate
    Pf = P.reshape(P.shape[0], -1)
    ring_mean = np.asarray((lay.ring_matrix.T @ Pf.T).T, dtype=np.float32)
    denom = np.take(ring_mean, lay.ring_map, axis=1)
    np.maximum(denom, tiny, out=denom)
    ratio = np.divide(Pf, denom, out=denom)
    ratio[:, ~lay.peak_ok] = 0.0
    # no ring is large enough in tiny images: no peak score
    peak = ratio.max(axis=1).astype(np.float64) if lay.peak_ok.any() else np.full(total.shape, np.nan)
    return {"spectral_flatness": flat, "lowfreq_ratio": low, "peak_score": peak}


def moran(err) -> dict:
    """Moran's I with rook weights and its moments under randomization.

    Returns
    -------
    dict
        ``I``, ``expected`` (``-1/(N-1)``), ``variance`` (randomization variance,
        which includes the sample kurtosis ``b2``) and ``z``
        ``= (I - expected) / sqrt(variance)``; for iid noise ``z`` is
        approximately standard normal.

    References
    ----------
    .. [1] Moran (1950); Cliff & Ord (1981), eqs. 1.35-1.38.
    """
    e = _as_field(err)
    H, W = e.shape
    N = float(H * W)
    z = e - e.mean()
    m2 = (z**2).sum()
    if m2 <= 0:
        nan = float("nan")
        return {"I": nan, "expected": -1.0 / (N - 1.0), "variance": nan, "z": nan}
    pairs = (z[:, 1:] * z[:, :-1]).sum() + (z[1:, :] * z[:-1, :]).sum()
    n_pairs = H * (W - 1) + (H - 1) * W
    S0 = 2.0 * n_pairs  # ordered neighbour pairs, w_ij = 1
    I = N / S0 * 2.0 * pairs / m2
    S1 = 2.0 * S0  # 1/2 sum (w_ij + w_ji)^2 = 1/2 * 4 * S0
    deg = np.full((H, W), 4.0)
    deg[0, :] -= 1
    deg[-1, :] -= 1
    deg[:, 0] -= 1
    deg[:, -1] -= 1
    S2 = (4.0 * deg**2).sum()  # sum_i (w_i. + w_.i)^2
    b2 = N * (z**4).sum() / m2**2
    EI = -1.0 / (N - 1.0)
    num = N * ((N * N - 3 * N + 3) * S1 - N * S2 + 3 * S0**2) - b2 * ((N * N - N) * S1 - 2 * N * S2 + 6 * S0**2)
    var = num / ((N - 1) * (N - 2) * (N - 3) * S0**2) - EI**2
    return {"I": float(I), "expected": EI, "variance": float(var), "z": float((I - EI) / np.sqrt(var))}


def moran_z(err) -> tuple[float, float]:
    """``(I, z)`` of :func:`moran`."""
    m = moran(err)
    return m["I"], m["z"]


#: Size of the first batch of resamples; the sequential test may stop after it.
FIRST_BATCH = 64


def _njit(fn):
    import numba

    try:
        return numba.njit(cache=True, nogil=True, boundscheck=False)(fn)
    except RuntimeError:  # no writable cache location: compile per process
        return numba.njit(nogil=True, boundscheck=False)(fn)


def _shuffle_rows_impl(base, idx, values, seeds, out):
    # Fisher-Yates shuffle of ``values`` into the ``idx`` positions of a copy of ``base``,
    # one row per seed.  Hand-written because numpy's Generator.permuted spent ~70 % of
    # the statistics' time; the stream is SplitMix64 (Steele, Lea & Flood 2014) and a
    # bounded draw in [0, i] is (x * (i + 1)) >> 32 for the stream's top 32 bits x
    # (Lemire 2019, without the rejection step: a draw's probabilities differ from
    # 1/(i+1) by < (i+1)/2^32, 1.5e-5 at 256^2, far below a Monte Carlo p-value's
    # resolution of 1e-3; half the cost of a 53-bit float draw).
    m = seeds.shape[0]
    k = values.shape[0]
    every = k == base.shape[0]  # every pixel active: shuffle the output row in place
    buf = np.empty(k, dtype=values.dtype)
    for r in range(m):
        if every:
            buf = out[r]
            buf[:] = values
        else:
            out[r, :] = base
            buf[:] = values
        state = np.uint64(seeds[r])
        for i in range(k - 1, 0, -1):
            state += np.uint64(0x9E3779B97F4A7C15)
            z = state
            z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
            z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
            z = z ^ (z >> np.uint64(31))
            j = np.int64(((z >> np.uint64(32)) * np.uint64(i + 1)) >> np.uint64(32))
            t = buf[i]
            buf[i] = buf[j]
            buf[j] = t
        if not every:
            for q in range(k):
                out[r, idx[q]] = buf[q]


_SHUFFLE = []


def _shuffle_rows(e32: np.ndarray, idx: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """Copies of the flat field ``e32`` with the pixels ``idx`` permuted, one per seed."""
    if not _SHUFFLE:
        _SHUFFLE.append(_njit(_shuffle_rows_impl))
    out = np.empty((seeds.size, e32.size), dtype=np.float32)
    _SHUFFLE[0](e32, idx, e32[idx], seeds, out)
    return out


def _null_batches(e: np.ndarray, n: int, rng: np.random.Generator, null: str, active=None):
    # resample r is a function of (seed, r) alone (its shuffle seed is drawn up front),
    # so the sequential test sees a prefix of the full test's resamples and both reach
    # the same flags, whatever the batch sizes; batches double from FIRST_BATCH so that
    # a test stopping early draws few past its stopping point
    N = e.size
    cap = max(1, (1 << 23) // N)
    e32 = e.astype(np.float32)
    idx = None if active is None or active.all() else np.flatnonzero(active.ravel())
    if null != "signflip":
        seeds = rng.integers(0, 2**63, size=n, dtype=np.int64).astype(np.uint64)
        idx = np.arange(N, dtype=np.intp) if idx is None else idx
    done = 0
    while done < n:
        m = min(FIRST_BATCH if done == 0 else done, cap, n - done)
        if null == "signflip":
            bits = np.unpackbits(np.frombuffer(rng.bytes((m * N + 7) // 8), dtype=np.uint8))[: m * N]
            # bit 1 -> multiply by -1: done as a flip of the float32 sign bit, which is
            # bit-identical to the multiplication (also for 0 and -0) and ~3x cheaper
            out = bits.astype(np.uint32)
            out <<= 31
            out = out.reshape(m, *e.shape)
            out ^= e32.view(np.uint32)
            yield out.view(np.float32)
        else:
            # pixels that no independent sample varies keep their place; the others
            # are permuted among themselves
            yield _shuffle_rows(e32.ravel(), idx, seeds[done : done + m]).reshape(m, *e.shape)
        done += m


def studentize(err, sigma):
    """``(err / sigma, active)``: the studentized field and the pixels with variance.

    ``sigma^2`` is floored at :data:`LOCAL_FLOOR_SHARE` of the median of its 3x3
    neighbourhood and at :data:`SIGMA_FLOOR_SHARE` of its mean over the pixels where it
    is positive; ``active`` marks those pixels (all of them when ``sigma`` is None or
    zero everywhere, which leaves the field unchanged).
    """
    e = _as_field(err)
    every = np.ones(e.shape, dtype=bool)
    if sigma is None:
        return e, every
    s2 = np.asarray(sigma, dtype=np.float64) ** 2
    if s2.shape != e.shape:
        raise ValueError(f"sigma shape {s2.shape} != error image shape {e.shape}")
    s2 = np.where(np.isfinite(s2), s2, 0.0)
    active = s2 > 0
    if not active.any():
        return e, every
    from scipy import ndimage

    m = float(s2[active].mean())
    floor = np.maximum(LOCAL_FLOOR_SHARE * ndimage.median_filter(s2, size=3, mode="nearest"), SIGMA_FLOOR_SHARE * m)
    return e / np.sqrt(np.maximum(s2, floor)), active


#: What a flagged image is: "structured" (positive neighbour correlation, patterns) or
#: "blue noise" (negative neighbour correlation: Moran's I < 0); "none" when not flagged.
ARTIFACT_KINDS = ("none", "structured", "blue noise")


#: One-sided level of "neighbours anti-correlated" (Moran's I in its null's lower tail).
BLUE_ALPHA = 0.05


def artifact_kind(flagged, moran_p_blue: float, lowfreq_ratio: float = 0.0) -> str:
    """:data:`ARTIFACT_KINDS` of an image from its flagged statistics (a list of names),
    the lower-tail Monte Carlo p-value of Moran's I (``moran_i_p_blue``) and the
    low-frequency ratio.

    Blue noise: flagged by the spectral flatness alone (its power sits at high
    frequencies, so the spectrum is uneven), with neighbours anti-correlated (Moran's I in
    the lowest :data:`BLUE_ALPHA` of its null) and less low-frequency power than white
    noise (``lowfreq_ratio < 1``).  Every pattern the flags are meant for has positive
    neighbour correlation (blotches, bands, a shared sequence) or a periodic peak
    (``peak_score``), and stays "structured"; so does a flatness flag without significant
    anti-correlation (e.g. a wrong null's false flag).  Measured error rates of the split:
    docs/METHODS.md, section 3.
    """
    names = list(flagged or [])
    if not names:
        return "none"
    blue = (
        set(names) == {"spectral_flatness"}
        and np.isfinite(moran_p_blue)
        and moran_p_blue <= BLUE_ALPHA
        and np.isfinite(lowfreq_ratio)
        and lowfreq_ratio < 1
    )
    return "blue noise" if blue else "structured"


def artifact_stats(
    err,
    seed: int = 0,
    n_null: int = N_NULL,
    null: str = DEFAULT_NULL,
    keep_null: bool = True,
    sequential: bool | None = None,
    spectrum: bool | None = None,
    sigma=None,
) -> dict:
    """Artifact statistics of an error image, each with its null and flag.

    Parameters
    ----------
    err : array (H, W) or (H, W, 3)
        The error image, ``render - reference``; RGB is reduced to luminance.
        Non-finite pixels count as zero error.
    seed : int
        Seed of the null's resampling; fixed so that a flag is reproducible.
    n_null : int
        Number of null resamples (999: p-values down to 0.001).
    null : {"shuffle", "signflip"}
        How resamples destroy spatial structure (see module docstring).
    keep_null : bool
        Include the null samples (float32 arrays) for "statistic vs null" plots.
    sequential : bool, optional
        Stop drawing resamples once every statistic has been matched or exceeded
        by at least one of them: from then on none can reach p = 1/(n+1), so the
        flags are exactly those of the full test (Besag & Clifford 1991's sequential
        Monte Carlo test with h = 1).  Clean error images usually stop after the
        first 64 resamples; their p-values are then those of the resamples drawn
        (``n_null_drawn``), still valid Monte Carlo p-values.  The spectral statistics
        (:data:`SPECTRAL`, one FFT per resample) are dropped as soon as all of them
        have been matched, so a field flagged by the neighbour statistics alone pays
        the FFT only for its first resamples; their p-values count the resamples they
        were computed on.  Default: on unless ``keep_null``.
    spectrum : bool, optional
        Include the radially averaged error ``spectrum`` (for the report's plots).
        Default: with ``keep_null`` (a results row needs neither).
    sigma : array (H, W), optional
        Per-pixel standard deviation of an independent-sampling error (any constant
        factor); the statistics are computed on ``err / sigma`` (:func:`studentize`).

    Returns
    -------
    dict
        ``spectral_flatness, lowfreq_ratio, autocorr_lag1, moran_i, moran_z,
        peak_score`` (observed values on the studentized field; ``moran_z`` under the
        randomization assumption, ``moran_z_null`` standardised by the resampling null);
        ``<stat>_threshold`` (the null's 99.9th percentile, 0.1th for flatness),
        ``<stat>_p`` (Monte Carlo p-value, in the structured direction),
        ``<stat>_p_holm`` and ``<stat>_flag`` (Holm-adjusted p <= ``IMAGE_ALPHA``);
        ``artifact_p`` (the smallest Holm-adjusted p), ``artifact_kind`` (none |
        structured | blue noise: :func:`artifact_kind`), ``artifact_flag`` (structured),
        ``blue_noise_flag``,
        ``artifact_metrics`` (the flagged names joined by ``+``, "" if none),
        ``family_alpha`` (``IMAGE_ALPHA``), ``studentized``, ``null``, ``n_null``,
        ``n_null_drawn``, ``spectrum`` ``(freq, power)`` if ``spectrum`` and, if
        ``keep_null``, ``null_samples`` {stat: array (n_null,)}.

    References
    ----------
    .. [1] Besag & Clifford (1989); Moran (1950); Cliff & Ord (1981); S. Holm, "A
       simple sequentially rejective multiple test procedure", Scand. J. Statist. 6,
       65-70, 1979.
    """
    if null not in NULLS:
        raise ValueError(f"unknown null {null!r}; allowed: {', '.join(NULLS)}")
    if n_null < 1:
        raise ValueError("n_null must be >= 1")
    e, active = studentize(err, sigma)
    e = e - e.mean()
    lay = _Layout(*e.shape)
    obs = {k: float(v[0]) for k, v in _batch_stats(e[None].astype(np.float32), lay).items()}
    rng = np.random.default_rng(seed)
    parts = {k: [] for k in STATISTICS}
    if sequential is None:
        sequential = not keep_null
    reached = {k: not np.isfinite(obs[k]) for k in STATISTICS}
    for batch in _null_batches(e, n_null, rng, null, active):
        # once every spectral statistic has met a resample at least as extreme, none of
        # them can be flagged: the sequential test drops them (and the FFT) from then on
        spectral = not sequential or not parts["moran_i"] or not all(reached[k] for k in SPECTRAL)
        for k, v in _batch_stats(batch, lay, spectral=spectral).items():
            parts[k].append(v)
            if not reached[k]:
                reached[k] = bool(np.any(DIRECTION[k] * v >= DIRECTION[k] * obs[k]))
        if sequential and all(reached.values()):
            break
    nulls = {k: np.concatenate(v) for k, v in parts.items()}
    n_drawn = int(nulls["moran_i"].size)
    out: dict = dict(obs)
    out["moran_z"] = moran_z(e)[1]
    # the same I standardised by its resampling null: unlike the randomization
    # z it is not inflated by heteroscedastic error
    sd = float(nulls["moran_i"].std())
    out["moran_z_null"] = float((obs["moran_i"] - nulls["moran_i"].mean()) / sd) if sd > 0 else float("nan")
    ps = []
    for k in STATISTICS:
        d = DIRECTION[k]
        sample = nulls[k]
        # exceedances in the structured direction; ties count against the flag
        p = (
            (1.0 + np.count_nonzero(d * sample >= d * obs[k])) / (sample.size + 1.0)
            if np.isfinite(obs[k])
            else float("nan")
        )
        out[f"{k}_threshold"] = float(np.quantile(sample, 1.0 - ALPHA if d > 0 else ALPHA))
        out[f"{k}_p"] = float(p)
        ps.append(p)
    ps = np.array(ps)
    ok = np.isfinite(ps)
    holm = np.full(ps.shape, np.nan)
    if ok.any():
        holm[ok] = holm_adjust(ps[ok])
    flagged = []
    for k, q in zip(STATISTICS, holm):
        flag = bool(np.isfinite(q) and q <= IMAGE_ALPHA + 1e-12)
        out[f"{k}_p_holm"] = float(q)
        out[f"{k}_flag"] = flag
        if flag:
            flagged.append(k)
    out["artifact_p"] = float(np.nanmin(holm)) if ok.any() else float("nan")
    # structured or blue: a flagged field whose neighbours are anti-correlated (Moran's I
    # < 0) is blue-noise error (the error pushed to high frequencies, which makes the
    # spectrum uneven too), not a pattern; only structured error is the artifact flag
    m_null = nulls["moran_i"]
    out["moran_i_p_blue"] = (
        float((1.0 + np.count_nonzero(m_null <= obs["moran_i"])) / (m_null.size + 1.0))
        if np.isfinite(obs["moran_i"])
        else float("nan")
    )
    out["artifact_kind"] = artifact_kind(flagged, out["moran_i_p_blue"], obs["lowfreq_ratio"])
    out["artifact_flag"] = out["artifact_kind"] == "structured"
    out["blue_noise_flag"] = out["artifact_kind"] == "blue noise"
    out["artifact_metrics"] = "+".join(flagged)
    out["family_alpha"] = IMAGE_ALPHA
    out["studentized"] = sigma is not None
    out["null"] = null
    out["n_null"] = int(n_null)
    out["n_null_drawn"] = n_drawn
    if keep_null if spectrum is None else spectrum:
        out["spectrum"] = error_spectrum(e)
    if keep_null:
        out["null_samples"] = {k: v.astype(np.float32) for k, v in nulls.items()}
    return out
