"""samplers.analysis against closed forms and published values."""

from __future__ import annotations

import numpy as np
import pytest

import samplers
from samplers.analysis import elementary_intervals, l2_star_discrepancy, periodogram, periodogram_2d, star_discrepancy


def centered(n):
    return (2 * np.arange(1, n + 1) - 1) / (2 * n)


@pytest.mark.parametrize("n", [1, 4, 10, 100])
def test_1d_centered_points_closed_forms(n):
    # Niederreiter (1992) Thm 2.6: D*_N of {(2i-1)/2N} is 1/(2N), the minimum possible;
    # Warnock's formula in 1-D gives T_N = 1/(sqrt(12) N) for the same points.
    x = centered(n)
    assert star_discrepancy(x) == pytest.approx(1 / (2 * n), rel=1e-12)
    assert l2_star_discrepancy(x) == pytest.approx(1 / (np.sqrt(12) * n), rel=1e-9)


def test_1d_star_discrepancy_formula_random_points(rng):
    # D*_N = 1/(2N) + max_i |x_(i) - (2i-1)/(2N)| (Niederreiter 1992, Thm 2.6)
    x = np.sort(rng.random(57))
    want = 1 / (2 * 57) + np.max(np.abs(x - centered(57)))
    assert star_discrepancy(x) == pytest.approx(want, rel=1e-12)


def test_l2_star_warnock_by_hand(rng):
    # Warnock's formula written out, d = 3
    x = rng.random((40, 3))
    n, d = x.shape
    t2 = (
        3.0**-d
        - 2 ** (1 - d) / n * np.prod(1 - x**2, 1).sum()
        + np.prod(1 - np.maximum(x[:, None], x[None]), 2).sum() / n**2
    )
    assert l2_star_discrepancy(x) == pytest.approx(np.sqrt(t2), rel=1e-10)


def test_l2_star_expectation_for_random_points():
    # E[T_N^2] = (2^-d - 3^-d) / N for N iid uniform points (closed form, e.g. Morokoff &
    # Caflisch 1994).  Mean over 400 fixed-seed sets: the sample mean of T^2 has a relative
    # standard error of ~5%, so 15% is a 3-sigma bound.
    rng = np.random.default_rng(7)
    n, d = 64, 2
    vals = [l2_star_discrepancy(rng.random((n, d))) ** 2 for _ in range(400)]
    assert np.mean(vals) == pytest.approx((2.0**-d - 3.0**-d) / n, rel=0.15)


def test_2d_star_discrepancy_brute_force(rng):
    # exhaustive over the critical grid (closed boxes for the excess, open for the deficit)
    p = rng.random((25, 2))
    p[3] = p[7]  # ties must be handled
    gx = np.append(np.unique(p[:, 0]), 1)
    gy = np.append(np.unique(p[:, 1]), 1)
    best = 0.0
    for a in gx:
        for b in gy:
            best = max(
                best, np.mean((p[:, 0] <= a) & (p[:, 1] <= b)) - a * b, a * b - np.mean((p[:, 0] < a) & (p[:, 1] < b))
            )
    assert star_discrepancy(p) == pytest.approx(best, rel=1e-12)


def test_2d_star_discrepancy_published_hammersley():
    # The N-point Hammersley set {(i/N, phi_2(i))} with N = 2^m: D*_N computed with
    # Dobkin-Eppstein-Mitchell's algorithm lies between the bound 1/N and the classical
    # upper bound (m/3 + 13/9)/N (Niederreiter 1992, Thm 3.5 for base 2 van der Corput).
    for m in (4, 6, 8):
        n = 2**m
        i = np.arange(n)
        vdc = samplers.create("halton_fixed").sample(np.zeros(n, np.uint32), i.astype(np.uint32), 0)
        pts = np.stack([i / n, vdc.astype(np.float64)], 1)
        d = star_discrepancy(pts)
        assert 1 / n <= d <= (m / 3 + 13 / 9) / n


def test_star_discrepancy_halton_beats_random():
    # low-discrepancy vs random at N = 1024: Halton's D* ~ log^2 N / N << random's ~ 1/sqrt N
    n = 1024
    s = samplers.create("halton_fixed")
    ix = np.arange(n, dtype=np.uint32)
    h = s.sample_2d(np.zeros(n, np.uint32), ix, 0)
    r = samplers.create("random").sample_2d(np.zeros(n, np.uint32), ix, 0)
    assert star_discrepancy(h) * 5 < star_discrepancy(r)


def test_star_discrepancy_limits():
    with pytest.raises(ValueError, match="max_n"):
        star_discrepancy(np.random.default_rng(0).random((5000, 2)))
    with pytest.raises(ValueError, match="at most 2"):
        star_discrepancy(np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"\[0, 1\)"):
        l2_star_discrepancy(np.array([[0.5, 1.0]]))


def test_periodogram_random_points_flat(rng):
    # iid uniform points: E|S(f)|^2 / N = 1 at every f != 0, exponentially distributed.
    # S(-f) = conj S(f), so ring 1 has 4 independent values per set; over 200 sets the ring
    # mean has a relative sd <= 1/sqrt(800) = 3.5%, and 20% is > 5 sd.
    acc = 0
    for _ in range(200):
        r, p = periodogram(rng.random((256, 2)), max_freq=8)
        acc = acc + p
    assert np.allclose(acc / 200, 1.0, rtol=0.2)
    assert r.tolist() == list(range(1, 9))


def test_periodogram_dc_and_lattice():
    # DC holds N; a k x k grid of points has zero power at every f != 0 with |fx|,|fy| < k
    # except multiples of k (aliases), where the power is N
    k = 8
    g = (np.arange(k) + 0.5) / k
    pts = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    P = periodogram_2d(pts, max_freq=8)
    assert P[8, 8] == pytest.approx(k * k)
    mask = np.ones_like(P, bool)
    mask[8, 8] = False
    mask[[0, 16], :] = False
    mask[:, [0, 16]] = False
    assert np.abs(P[mask]).max() < 1e-9


def test_periodogram_stratified_low_frequency_power_is_low():
    # jittered sampling suppresses low-frequency power (Cook 1986; Mitchell 1996)
    s = samplers.create("stratified", seed=1, spp=1024)
    uv = s.sample_2d(np.zeros(1024, np.uint32), np.arange(1024, dtype=np.uint32), 0)
    _, p = periodogram(uv, max_freq=8)
    assert p[:4].max() < 0.2


def test_elementary_intervals():
    # Hammersley in base 2 is a (0, m, 2)-net; random points are not
    m = 8
    n = 2**m
    i = np.arange(n)
    vdc = samplers.create("halton_fixed").sample(np.zeros(n, np.uint32), i.astype(np.uint32), 0)
    pts = np.stack([i / n, vdc.astype(np.float64)], 1)
    assert not elementary_intervals(pts, m).any()
    assert elementary_intervals(np.random.default_rng(1).random((n, 2)), m).max() >= 1
    with pytest.raises(ValueError):
        elementary_intervals(pts, -1)
