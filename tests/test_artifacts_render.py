"""Artifact flags and convergence verdicts on real renders of the in-repo tracer.

``soft-shadow`` is the seed's scene for this: a penumbra whose visibility integral
is where a sequence shared by all pixels (``fixed``, ``halton_fixed``) turns noise
into structure.  Independent sampling must not be flagged; the shared sequences must.
"""

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("embreex")

from harness.metrics import Reference, compute_row  # noqa: E402


@pytest.fixture(scope="module")
def tracer():
    from harness.renderers import get_renderer
    from harness.scenes import load_scene

    return get_renderer("embree", threads=2), load_scene("soft-shadow", resolution=(32, 32))


@pytest.fixture(scope="module")
def reference(tracer):
    r, scene = tracer
    # 8 independent batches of 64 spp (512 spp): its variance is known per pixel, and
    # at the spp tested here it is < 2 % of the renders' MSE
    return Reference.from_batches([r.render(scene, "random", {}, 64, 10_000 + b) for b in range(8)], spp=64)


def test_independent_sampling_is_not_flagged(tracer, reference):
    # 16 independent renders; the family false-positive rate is <= 0.5 % per render
    # (Bonferroni over five level-0.001 tests), so even one flag here (P <= 8 %) would
    # be a finding -- and the seeds are fixed, so this is deterministic.
    r, scene = tracer
    rows = [
        compute_row(r.render(scene, "random", {}, spp, seed), reference, seed=seed)
        for spp in (1, 4)
        for seed in range(8)
    ]
    assert not any(row["artifact_flag"] for row in rows), [row["artifact_metrics"] for row in rows]
    assert all(row["reference_noise_share"] < 0.05 for row in rows)


@pytest.mark.parametrize("sampler", ["fixed", "halton_fixed"])
def test_shared_sequences_are_flagged_at_low_spp(tracer, reference, sampler):
    # one sequence in every pixel: neighbouring pixels integrate nearly the same
    # function with the same points, so their errors agree (measured on the studentized
    # field, seed 3: lag-1 correlation 0.18-0.9, randomization Moran z 13-60; under
    # independence both are ~0 with s.d. ~1/32 and ~1)
    r, scene = tracer
    for spp in (1, 4):
        row = compute_row(r.render(scene, sampler, {}, spp, 3), reference, seed=0)
        assert row["artifact_flag"], (sampler, spp)
        assert "autocorr_lag1" in row["artifact_metrics"] and "moran_i" in row["artifact_metrics"]
        assert row["autocorr_lag1"] > 0.1 and row["moran_z"] > 10


def test_blue_noise_error_of_zsobol_is_not_an_artifact(tracer, reference):
    # ZSobol orders pixels along a Morton curve so that neighbours get complementary
    # samples: at 1 spp its error is blue noise (negative neighbour correlation, little
    # low-frequency power; Ahmed & Wonka 2020).  The one-sided tests must not flag it,
    # while the null-standardised Moran z shows the anti-correlation (measured -3..-4).
    r, scene = tracer
    for seed in range(4):
        row = compute_row(r.render(scene, "zsobol", {}, 1, seed), reference, seed=0)
        assert not row["artifact_flag"]
        assert row["moran_z_null"] < -2.0 and row["autocorr_lag1"] < 0 and row["lowfreq_ratio"] < 1.0


def test_convergence_verdicts_on_soft_shadow(tracer, reference):
    # independent sampling: corrected MSE slope -1 within its interval ("as expected"),
    # curve not flagged; the shared sequences' curves carry the artifact flag; 8 seeds,
    # the fewest with an interval
    r, scene = tracer
    rows = []
    for sampler in ("random", "fixed", "halton_fixed"):
        for spp in (2, 4, 8, 16):
            for seed in range(8):
                row = compute_row(r.render(scene, sampler, {}, spp, seed), reference, seed=seed)
                rows.append(
                    dict(
                        scene="soft-shadow",
                        renderer="embree",
                        sampler=sampler,
                        sampler_params="",
                        spp=spp,
                        seed=seed,
                        **row,
                    )
                )
    from harness.stats.convergence import fit_curves

    out = fit_curves(pd.DataFrame(rows), metrics=("mse_corrected",), fit_range=(2, None)).set_index("sampler")
    assert out.loc["random", "verdict"] == "as expected"
    assert out.loc["random", "slope_lo"] <= -1.0 <= out.loc["random", "slope_hi"]
    assert not out.loc["random", "artifact_flag"]
    assert out.loc["fixed", "artifact_flag"] and out.loc["halton_fixed", "artifact_flag"]
    assert np.isfinite(out.loc["halton_fixed", "slope"]) and np.isnan(out.loc["halton_fixed", "slope_lo"])
    # one sequence in every pixel: no seed interval and no comparison (harness.stats.convergence)
    assert out.loc["fixed", "verdict"] == "no interval (shared sequence)" and out.loc["fixed", "vs_random"] == "n/a"
