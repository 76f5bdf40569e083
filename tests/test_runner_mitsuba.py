"""The runner with both renderers: Mitsuba jobs, per-renderer references, agreement rows."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from harness import store
from harness.cli import main
from harness.images import read_exr

CFG = """experiment: both
resolution: 16
cache: {cache}
scenes: [soft-shadow]
renderers: [embree, {{name: mitsuba, variant: llvm_ad_rgb}}]
samplers:
  - random
  - {{name: halton, params: {{randomization: owen}}}}
  - {{name: "mitsuba:independent", renderers: [mitsuba]}}
spp: [1, 4]
seeds: 1
reference: {{spp: 1024, batches: 8}}
"""


@pytest.mark.slow
@pytest.mark.mitsuba
def test_both_renderers_and_reference_agreement(tmp_path):
    import importlib.util

    # find_spec, not importorskip: importing mitsuba here would load drjit before the
    # renderer points it at a working libLLVM (harness.llvm)
    if importlib.util.find_spec("mitsuba") is None:
        pytest.skip("mitsuba is not installed")
    cfg = tmp_path / "both.yaml"
    cfg.write_text(CFG.format(cache=tmp_path / "cache"))
    out = tmp_path / "run"
    # 2 workers: the pool with Mitsuba jobs scheduled one at a time beside embree jobs
    assert main(["run", str(cfg), "--out", str(out), "--no-report", "--quiet", "--workers", "2"]) == 0
    df = pd.read_csv(out / "results.csv")
    # embree: 2 shared samplers; mitsuba: 2 shared + 1 native; x 2 spp x 1 seed
    assert len(df) == (2 + 3) * 2
    assert set(df[df["renderer"] == "embree"]["label"]) == {"random", "halton-owen"}
    assert "mitsuba-independent" in set(df[df["renderer"] == "mitsuba"]["label"])
    # each renderer is measured against its own reference
    assert (df["reference_renderer"] == df["renderer"]).all()
    for r in ("embree", "mitsuba"):
        meta = json.loads((out / "references" / "soft-shadow" / f"{r}.json").read_text())
        assert store.sha256_file(out / "references" / "soft-shadow" / f"{r}.exr") == meta["mean_sha256"]
        px, md = read_exr(out / "references" / "soft-shadow" / f"{r}.exr")
        assert md["renderer"] == r and px.shape == (16, 16, 3)
    agree = pd.read_csv(out / "reference_agreement.csv")
    assert len(agree) == 1 and agree["version"].iloc[0] == store.VERSION
    row = agree.iloc[0]
    assert (row["renderer_a"], row["renderer_b"]) == ("embree", "mitsuba")
    # Both renderers compute the same expectation (the closed-form and
    # Z-test checks): image means agree to the references' noise (1024 spp, 768 values:
    # relative standard error ~ 1e-3; 1% is > 5 sigma) and the per-pixel Welch t-test
    # rejects at about its level alpha = 1% (binomial 5-sigma bound on 768 tests: 4.6%).
    for c in "rgb":
        assert abs(row[f"mean_ratio_{c}"] - 1) < 0.01
    assert row["reject_fraction"] < 0.01 + 5 * np.sqrt(0.01 * 0.99 / 768)
