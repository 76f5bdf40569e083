"""The ``metrics:`` config key: which optional row metrics a run computes, at which spp levels."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from harness import ConfigError
from harness.cli import main
from harness.config import parse_config_text
from harness.metrics import Reference, compute_row
from harness.metrics.error import skipped_note

BASE = """experiment: levels
resolution: 16
cache: {cache}
scenes: [soft-shadow]
renderers: [embree]
samplers: [random, stratified]
spp: [1, 4]
seeds: 2
reference: {{spp: 64, batches: 4}}
executor: {{kind: local, workers: 1}}
"""


def _cfg(extra: str = "", cache="cache"):
    return parse_config_text(BASE.format(cache=cache) + extra, "levels.yaml")


def test_default_is_flip_at_the_top_level_and_ssim_everywhere():
    m = _cfg().metrics
    assert (m.flip, m.ssim, m.curves) == ("top", "all", None)
    assert m.computed(1, 4) == ("ssim",)
    assert m.computed(4, 4) == ("flip", "ssim")


def test_bare_list_is_the_curves_shorthand():
    assert _cfg("metrics: [mse, relmse]\n").metrics.curves == ["mse", "relmse"]
    m = _cfg("metrics: {curves: [mse], flip: all, ssim: off}\n").metrics
    assert (m.curves, m.flip, m.ssim) == (["mse"], "all", "off")
    assert m.computed(1, 4) == ("flip",)


@pytest.mark.parametrize(
    "extra, key, words",
    [
        ("metrics: {flip: sometimes}\n", "metrics.flip", ["unknown value 'sometimes'", "top, all, off"]),
        ("metrics: {flp: all}\n", "metrics.flp", ["unknown key 'flp'", "did you mean 'flip'", "flip"]),
        ("metrics: {curves: [msee]}\n", "metrics.curves[0]", ["unknown metric 'msee'", "mse_corrected"]),
        ("metrics: [flip]\n", "metrics[0]", ["'flip' curve needs flip at every spp level", "metrics.flip: all"]),
        ("metrics: {curves: [dssim], ssim: top}\n", "metrics.curves[0]", ["needs ssim", "metrics.ssim: all"]),
    ],
)
def test_bad_metrics_key_is_one_line_naming_key_and_allowed(extra, key, words):
    with pytest.raises(ConfigError) as e:
        _cfg(extra)
    text = str(e.value)
    assert "\n" not in text and key in text and "levels.yaml:" in text
    for w in words:
        assert w in text


def test_bad_metrics_key_exits_2_before_anything_renders(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_text(BASE.format(cache=tmp_path / "cache") + "metrics: {flip: every}\n")
    assert main(["run", str(p), "--out", str(tmp_path / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "metrics.flip" in err[0] and "top, all, off" in err[0]
    assert not (tmp_path / "run").exists() and not (tmp_path / "cache").exists()


def test_compute_row_leaves_out_what_it_is_told_and_says_so(rng):
    ref = rng.uniform(0.2, 1.0, (16, 16, 3)).astype(np.float32)
    img = (ref + rng.normal(0, 0.05, ref.shape)).astype(np.float32)
    reference = Reference(ref, np.full_like(ref, 1e-4), spp=16, batches=4)
    full = compute_row(img, reference)
    none = compute_row(img, reference, compute=())
    assert full["metrics_skipped"] == "" and math.isfinite(full["flip"]) and math.isfinite(full["ssim"])
    assert none["metrics_skipped"] == "ssim+flip" and math.isnan(none["flip"]) and math.isnan(none["ssim"])
    # the other columns do not depend on the choice (same inputs, same code)
    same = {k for k in full if k not in ("flip", "ssim", "metrics_skipped")}
    assert all(json.dumps(full[k]) == json.dumps(none[k]) for k in same)
    with pytest.raises(ValueError, match="allowed: ssim, flip"):
        compute_row(img, reference, compute=("flop",))


def test_skipped_note_names_the_levels():
    df = pd.DataFrame({"spp": [1, 4, 16, 16], "metrics_skipped": ["flip", "flip", "", ""]})
    assert skipped_note(df) == ("FLIP was computed at spp 16 only (not at 1, 4: the config's metrics.flip).")
    assert skipped_note(df.assign(metrics_skipped="ssim+flip")).startswith("SSIM was not computed")
    assert skipped_note(df.assign(metrics_skipped="")) is None
    assert skipped_note(df.drop(columns="metrics_skipped")) is None  # rows of older runs


def test_run_computes_flip_at_the_top_level_and_the_report_says_where_not(tmp_path):
    p = tmp_path / "levels.yaml"
    p.write_text(BASE.format(cache=tmp_path / "cache"))
    out = tmp_path / "run"
    assert main(["run", str(p), "--out", str(out), "--quiet"]) == 0
    res = pd.read_csv(out / "results.csv")
    top = res["spp"] == 4
    assert res.loc[top, "flip"].notna().all() and res.loc[~top, "flip"].isna().all()
    assert res["ssim"].notna().all()
    assert (res.loc[~top, "metrics_skipped"] == "flip").all()
    page = (out / "index.html").read_text()
    assert "FLIP was computed at spp 4 only (not at 1: the config&#x27;s metrics.flip)." in page
