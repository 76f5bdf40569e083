"""What a progressive Mitsuba job charges each level: the seconds of a render of its own.

Provenance: the model is the one the function documents, ``t = F + c m`` per
``mi.render`` pass; on passes that follow it exactly the fit must return it (Theil-Sen
is exact on collinear points), and a level's charge is the passes a render at its spp
makes (``ceil(n / lanes_spp)``) times F plus c n plus the once-per-render set-up.
"""

from __future__ import annotations

import pytest

from harness.renderers.level_time import level_seconds

LEVELS = [1, 2, 4, 8, 16, 32, 64]


def _passes(levels, f, c, lanes=10**9):
    bounds = sorted({*range(0, levels[-1], lanes), *levels[:-1]})
    ends = bounds[1:] + [levels[-1]]
    return [(e - b, f + c * (e - b)) for b, e in zip(bounds, ends)]


def test_exact_passes_give_the_standalone_model():
    f, c, setup = 0.004, 0.0002, 0.001
    passes = _passes(LEVELS, f, c)
    total = setup + sum(t for _, t in passes)
    got = level_seconds(passes, LEVELS, 10**9, setup, total)
    assert got == pytest.approx([setup + f + c * n for n in LEVELS])
    # the top level is charged one pass's fixed cost, not the job's seven
    assert got[-1] < total - 5 * f


def test_a_level_above_the_lane_limit_is_charged_its_passes():
    f, c = 0.003, 0.0001
    passes = _passes(LEVELS, f, c, lanes=16)  # 32 and 64 spp need 2 and 4 passes
    got = level_seconds(passes, LEVELS, 16, 0.0, 1.0)
    assert got[-1] == pytest.approx(4 * f + 64 * c)
    assert got[-2] == pytest.approx(2 * f + 32 * c)


def test_one_slow_pass_does_not_bias_the_fit():
    # the first pass compiling its kernels: one outlier among seven passes
    f, c = 0.004, 0.0002
    passes = _passes(LEVELS, f, c)
    passes[0] = (passes[0][0], passes[0][1] + 0.5)
    got = level_seconds(passes, LEVELS, 10**9, 0.0, 1.0)
    assert got[-1] == pytest.approx(f + 64 * c, rel=0.05)


def test_without_two_pass_sizes_levels_share_the_job():
    # levels 1 and 2 are two passes of one sample: F and c cannot be told apart
    got = level_seconds([(1, 0.01), (1, 0.011)], [1, 2], 10**9, 0.0, 0.03)
    assert got == pytest.approx([0.015, 0.03])


def test_a_negative_slope_is_noise_on_the_fixed_part():
    # small films: every pass costs about the same, and noise can tilt the fit downwards;
    # the charge is then one pass's median per pass, never the job's share
    passes = list(zip([1, 1, 2, 4, 8, 16, 32], [0.05, 0.049, 0.048, 0.05, 0.047, 0.046, 0.045]))
    got = level_seconds(passes, LEVELS, 10**9, 0.0, 0.335)
    assert got == pytest.approx([0.048] * len(LEVELS))
