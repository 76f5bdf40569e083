"""Artifact flags on real renders (harness.studies.artifact_rates), at a CI size.

The full-size figures (510 ``random`` renders, 20 ``fixed`` renders per cell, the three
built-in scenes, 1-16 spp, 32^2) come from ``python -m harness.studies.artifact_rates``
and are quoted in docs/METHODS.md: random 5/510 flagged, fixed 99-100 % per scene,
halton_fixed 15/15.  This test runs the same code on a subset (1, 4 and 16 spp; 8 random
and 6 fixed seeds per cell) so that a loss of level or power shows in CI:

* random: 72 renders (measured 1 flagged); at the study's 1.0 % the expected count is
  0.7 and more than 2 has probability ~3 %; at the 5 % that an un-studentized or rank-scored field gave
  on the Cornell box (measured while choosing the method) it would be ~4.
* fixed: at least 5 of 6 per cell (measured 6/6 everywhere; at a >= 90 % per level, P(<= 4 of 6)
  <= 11 % for the worst cell and ~0 for the 100 % cells; the old 1 %-floored
  studentization gave 75-90 % on checker-plane).  halton_fixed: every render.

Renders and null draws are seeded: the outcome is deterministic.
"""

import pytest

pytest.importorskip("embreex")


@pytest.mark.slow
def test_flag_rates_on_real_renders():
    from harness.studies.artifact_rates import SCENES, measure

    rows = measure(levels=(1, 4, 16), random_seeds=8, fixed_seeds=6, threads=2)
    assert {r["scene"] for r in rows} == set(SCENES)
    rnd = [r for r in rows if r["sampler"] == "random"]
    assert sum(r["renders"] for r in rnd) == 72
    assert sum(r["flagged"] for r in rnd) <= 2, rnd
    for r in rows:
        if r["sampler"] == "fixed":
            assert r["flagged"] >= 5, r
        elif r["sampler"] == "halton_fixed":
            assert r["flagged"] == r["renders"], r
