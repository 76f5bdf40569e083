"""The regression check (harness.stats.check, `samplerbench baseline|check`)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from harness import UserError, cli
from harness.stats.check import (
    CHECK_ALPHA,
    MARK_BETTER,
    MARK_FLAG,
    MARK_INCOMPARABLE,
    MARK_MISSING,
    MARK_NEW,
    MARK_SAME,
    MARK_WORSE,
    SCHEMA_VERSION,
    BaselineError,
    compare,
    format_table,
    load_baseline,
)

VERSIONS = {"samplerbench": "0.1.0", "renderers": {"embree": "4.4", "mitsuba": "3.9.1"}}


def curve(
    slope=-1.0,
    half=0.1,
    sampler="stratified",
    renderer="embree",
    metric="mse",
    share=0.0,
    ratio=None,
    n_seeds=8,
    deterministic=False,
):
    c = {
        "scene": "cornell-box",
        "renderer": renderer,
        "sampler": sampler,
        "metric": metric,
        "slope": slope,
        "slope_lo": slope - half,
        "slope_hi": slope + half,
        "n_seeds": n_seeds,
        "artifact_share": share,
        "deterministic": deterministic,
    }
    if ratio is not None:
        c.update(
            mse_ratio_vs_random=ratio,
            ratio_lo=ratio / 1.3,
            ratio_hi=ratio * 1.3,
            slope_diff_vs_random=-0.3,
            diff_lo=-0.45,
            diff_hi=-0.15,
        )
    return c


def level(values, sampler="stratified", spp=16, renderer="embree"):
    return {
        "scene": "cornell-box",
        "renderer": renderer,
        "sampler": sampler,
        "spp": spp,
        "seeds": list(range(len(values))),
        "log_mse": list(map(float, values)),
    }


def baseline(curves, levels, versions=VERSIONS, version=SCHEMA_VERSION):
    return {
        "version": version,
        "kind": "samplerbench-baseline",
        "versions": versions,
        "curves": curves,
        "levels": levels,
    }


def by_test(comps):
    return {(c.key[2], c.test): c.mark for c in comps}


def test_unchanged_run_passes():
    rng = np.random.default_rng(0)
    lv = [level(rng.normal(-5, 0.1, 8))]
    b = baseline([curve(ratio=0.5)], lv)
    comps = compare(b, [curve(ratio=0.5)], lv, VERSIONS)
    assert all(c.mark == MARK_SAME for c in comps) and not any(c.failed for c in comps)
    assert {c.test for c in comps} == {"level", "slope", "ratio", "diff"}
    assert "OK: no regression" in format_table(comps)


def test_constant_factor_loss_fails_through_the_levels():
    # every sample used twice: MSE x2 (log +0.69) at every level, slopes unchanged.  With
    # a per-seed log-MSE s.d. of 0.1 the Welch t is ~14 -- far beyond Holm's threshold
    rng = np.random.default_rng(1)
    a = [level(rng.normal(-5, 0.1, 8), spp=s) for s in (4, 8, 16)]
    r = [level(rng.normal(-5 + np.log(2), 0.1, 8), spp=s) for s in (4, 8, 16)]
    comps = compare(baseline([curve()], a), [curve()], r, VERSIONS)
    marks = [c.mark for c in comps if c.test == "level"]
    assert marks == [MARK_WORSE] * 3 and any(c.failed for c in comps)
    assert "log MSE +0.6" in next(c.note for c in comps if c.test == "level")
    # lower error is reported, not a failure
    comps = compare(baseline([curve()], r), [curve()], a, VERSIONS)
    assert {c.mark for c in comps if c.test == "level"} == {MARK_BETTER} and not any(c.failed for c in comps)


def test_slope_and_ratio_tolerances_come_from_the_intervals():
    lv = []
    # slope 0.3 flatter with half-widths 0.1 (s.e. ~0.042 each): z ~ 5 -> worse
    comps = compare(baseline([curve(-1.5)], lv), [curve(-1.2)], lv, VERSIONS)
    assert by_test(comps)[("stratified", "slope")] == MARK_WORSE
    # the same change with intervals 4x as wide: within the seeds' noise
    comps = compare(baseline([curve(-1.5, half=0.4)], lv), [curve(-1.2, half=0.4)], lv, VERSIONS)
    assert by_test(comps)[("stratified", "slope")] == MARK_SAME
    # the ratio to random rising from 0.3 to 1 (stratified returning random's values)
    comps = compare(baseline([curve(ratio=0.3)], lv), [curve(ratio=1.0)], lv, VERSIONS)
    assert by_test(comps)[("stratified", "ratio")] == MARK_WORSE


def test_new_flag_only_where_the_flag_is_decisive():
    lv = []
    b = baseline([curve(sampler="sobol", share=0.0), curve(sampler="fixed", share=0.4)], lv)
    comps = compare(b, [curve(sampler="sobol", share=1.0), curve(sampler="fixed", share=0.6)], lv, VERSIONS)
    m = by_test(comps)
    assert m[("sobol", "flag")] == MARK_FLAG
    assert ("fixed", "flag") not in m  # 40 % -> 60 %: weak power, not compared


def test_missing_new_incomparable_and_deterministic():
    lv = [level([-5.0] * 8, sampler="halton_fixed")]
    b = baseline([curve(), curve(sampler="halton", ratio=0.5), curve(sampler="halton_fixed", deterministic=True)], lv)
    run = [curve(), curve(sampler="random"), curve(sampler="halton_fixed", deterministic=True)]
    comps = compare(b, run, [level([-5.0 + 1e-3] * 8, sampler="halton_fixed")], VERSIONS)
    m = by_test(comps)
    assert m[("halton", "")] == MARK_MISSING and m[("random", "")] == MARK_NEW
    # a deterministic sampler's level is compared exactly: any change is a change
    assert m[("halton_fixed", "level")] == MARK_WORSE
    # another renderer version: not comparable, not a failure
    other = {"samplerbench": "0.1.0", "renderers": {"embree": "4.5"}}
    comps = compare(baseline([curve(-1.5)], []), [curve(-0.5)], [], other)
    assert comps[0].mark == MARK_INCOMPARABLE and not comps[0].failed and "embree 4.4 -> 4.5" in comps[0].note
    # an older baseline schema: every item "?" with the reason, never a crash
    old = {"version": 1, "kind": "samplerbench-baseline", "versions": VERSIONS, "curves": [curve(-1.5)]}
    comps = compare(old, [curve(-0.5)], [], VERSIONS)
    assert [c.mark for c in comps] == [MARK_INCOMPARABLE] and "schema version 1" in comps[0].note
    assert "WARNING" in format_table(comps) and "OK" in format_table(comps)


def test_seed_only_changes_pass_at_the_family_rate():
    # 200 simulated reseeded checks of 40 level tests (log MSE ~ N(-5, 0.2), 8 vs 8 seeds)
    # and 20 slope tests: under H0 the Holm family rate is <= CHECK_ALPHA = 0.5 %, so at
    # most ~1 of 200 fails; 4 or more has probability < 2 % at 0.5 % (fixed seed)
    rng = np.random.default_rng(3)
    fails = 0
    for _ in range(200):
        a = [level(rng.normal(-5, 0.2, 8), spp=s, sampler=f"s{j}") for j in range(10) for s in (4, 8, 16, 32)]
        r = [level(rng.normal(-5, 0.2, 8), spp=s, sampler=f"s{j}") for j in range(10) for s in (4, 8, 16, 32)]
        se = 0.1 / 2.365
        cb = [curve(-1 + rng.normal(0, se), sampler=f"s{j}") for j in range(20)]
        cr = [curve(-1 + rng.normal(0, se), sampler=f"s{j}") for j in range(20)]
        fails += any(c.failed for c in compare(baseline(cb, a), cr, r, VERSIONS))
    assert fails <= 3, fails


def test_baseline_file_errors(tmp_path):
    with pytest.raises(BaselineError, match="not found"):
        load_baseline(tmp_path / "none.json")
    p = tmp_path / "b.json"
    p.write_text(json.dumps({"version": 99, "kind": "samplerbench-baseline", "curves": []}))
    with pytest.raises(BaselineError, match="schema version 99"):
        load_baseline(p)
    p.write_text("{ not json")
    with pytest.raises(BaselineError, match="not valid JSON"):
        load_baseline(p)
    # an older schema loads (and is reported as not comparable by compare)
    p.write_text(json.dumps({"version": 1, "kind": "samplerbench-baseline", "curves": []}))
    doc = load_baseline(p)
    assert doc["upgraded_from"] == 1 and doc["levels"] == []
    with pytest.raises(UserError, match="alpha"):
        compare(baseline([], []), [], [], VERSIONS, alpha=0)
    assert 0 < CHECK_ALPHA < 0.05


@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    from test_report_helpers import make_run

    return make_run(tmp_path_factory.mktemp("toy"), renderers=("toy_a",), sampler_list=("random", "stratified"))


def test_cli_baseline_then_check(toy_run, tmp_path, capsys):
    import pandas as pd

    b = tmp_path / "base.json"
    assert cli.main(["baseline", str(toy_run), "-o", str(b)]) == 0
    doc = json.loads(b.read_text())
    conv = pd.read_csv(toy_run / "convergence.csv")
    assert doc["version"] == SCHEMA_VERSION and len(doc["curves"]) == len(conv)  # one entry per curve
    assert doc["versions"]["renderers"] == {"toy_a": "toy-1"} and doc["levels"]
    assert cli.main(["check", str(toy_run), "--baseline", str(b)]) == 0
    assert "OK: no regression" in capsys.readouterr().out

    # a baseline whose stratified MSE was a tenth of the run's at every level: the run is worse.
    # With the toy's 3 seeds a level's Welch test on log MSE (df ~ 4) needs |t| > ~8.6 to pass
    # Holm at 0.005 over 6 tests, i.e. |ln ratio| > 8.6 * sqrt(2/3) * sd(log MSE) ~ 1.3-1.9 for
    # the toy's between-seed sd of 0.19-0.27: a 2x change is below the check's power at 3 seeds
    # (it passed or failed with the sampler's values), ln 10 = 2.3 is above it at every level.
    doc2 = json.loads(b.read_text())
    for lv in doc2["levels"]:
        if lv["sampler"] == "stratified":
            lv["log_mse"] = [v - np.log(10) for v in lv["log_mse"]]
    b.write_text(json.dumps(doc2))
    assert cli.main(["check", str(toy_run), "--baseline", str(b)]) == 1
    out = capsys.readouterr().out
    assert any(ln.startswith("+") and "stratified/mse@" in ln for ln in out.splitlines()) and "FAILED" in out

    # a baseline curve the run lacks: missing, fails
    doc2["curves"].append(dict(doc2["curves"][0], sampler="halton"))
    b.write_text(json.dumps(doc2))
    assert cli.main(["check", str(toy_run), "--baseline", str(b)]) == 1
    assert any(ln.startswith("x") and "halton" in ln for ln in capsys.readouterr().out.splitlines())

    # an older baseline schema: "?" with the reason, exit 0, no traceback
    b.write_text(
        json.dumps(
            {"version": 1, "kind": "samplerbench-baseline", "versions": doc["versions"], "curves": doc["curves"]}
        )
    )
    assert cli.main(["check", str(toy_run), "--baseline", str(b)]) == 0
    out = capsys.readouterr().out
    assert "not comparable: baseline schema version 1" in out


def test_cli_user_errors_exit_2(toy_run, tmp_path, capsys):
    assert cli.main(["check", str(toy_run), "--baseline", str(tmp_path / "nope.json")]) == 2
    assert cli.main(["baseline", str(tmp_path / "no-run"), "-o", str(tmp_path / "b.json")]) == 2
    err = capsys.readouterr().err
    assert "baseline file not found" in err and "no such run folder" in err
