"""The convergence-rate regression check (harness.check, `samplerbench baseline|check`)."""
from __future__ import annotations

import json

import pandas as pd
import pytest

from harness import cli
from harness.check import (DEFAULT_TOLERANCE, MARK_BETTER, MARK_FLAG, MARK_INCOMPARABLE, MARK_MISSING,
                           MARK_NEW, MARK_SAME, MARK_WORSE, BaselineError, compare, format_table, load_baseline)

VERSIONS = {"samplerbench": "0.1.0", "renderers": {"embree": "4.4", "mitsuba": "3.9.1"}}


def curve(slope, lo=None, hi=None, flag=False, sampler="stratified", renderer="embree", metric="mse"):
    return {"scene": "cornell-box", "renderer": renderer, "sampler": sampler, "metric": metric,
            "slope": slope, "slope_lo": slope - 0.05 if lo is None else lo,
            "slope_hi": slope + 0.05 if hi is None else hi, "artifact_flag": flag}


def baseline(*curves, versions=VERSIONS):
    return {"version": 1, "kind": "samplerbench-baseline", "versions": versions, "curves": list(curves)}


def marks(comps):
    return {c.key[2]: c.mark for c in comps}


def test_unchanged_run_passes():
    # identical curves: nothing can differ, every mark is "unchanged"
    b = baseline(curve(-1.5), curve(-1.0, sampler="random"))
    comps = compare(b, [curve(-1.5), curve(-1.0, sampler="random")], VERSIONS)
    assert [c.mark for c in comps] == [MARK_SAME, MARK_SAME]
    assert not any(c.failed for c in comps)


def test_worse_needs_tolerance_and_ci():
    b = baseline(curve(-1.5))
    # 0.3 worse and the CI [-1.25, -1.15] excludes -1.5: a regression
    assert compare(b, [curve(-1.2)], VERSIONS)[0].mark == MARK_WORSE
    # 0.3 worse but the CI reaches back to the baseline: seed noise, not a regression
    assert compare(b, [curve(-1.2, lo=-1.6, hi=-0.8)], VERSIONS)[0].mark == MARK_SAME
    # the run's CI excludes the baseline point but overlaps the baseline's own CI: the two
    # estimates are compatible (asv's overlap rule), not a regression
    wide = baseline(curve(-1.46, lo=-1.63, hi=-1.23))
    assert compare(wide, [curve(-1.24, lo=-1.43, hi=-1.08)], VERSIONS)[0].mark == MARK_SAME
    assert compare(wide, [curve(-1.0, lo=-1.15, hi=-0.85)], VERSIONS)[0].mark == MARK_WORSE
    # within the tolerance, however tight the CI: not a regression
    small = DEFAULT_TOLERANCE - 0.05
    assert compare(b, [curve(-1.5 + small, lo=-1.5 + small - 0.01, hi=-1.5 + small + 0.01)],
                   VERSIONS)[0].mark == MARK_SAME
    # faster convergence is reported, never a failure
    c = compare(b, [curve(-1.9)], VERSIONS)[0]
    assert c.mark == MARK_BETTER and not c.failed


def test_new_flag_missing_new_and_incomparable():
    b = baseline(curve(-1.0, sampler="fixed"), curve(-1.5), curve(-2.0, sampler="halton"))
    run = [curve(-1.0, sampler="fixed", flag=True), curve(-1.5), curve(-1.0, sampler="random")]
    m = marks(compare(b, run, VERSIONS))
    assert m == {"fixed": MARK_FLAG, "stratified": MARK_SAME, "halton": MARK_MISSING, "random": MARK_NEW}
    # a flag the baseline already had is not new
    b2 = baseline(curve(-1.0, sampler="fixed", flag=True))
    assert compare(b2, [curve(-1.0, sampler="fixed", flag=True)], VERSIONS)[0].mark == MARK_SAME
    # another renderer version: not comparable (and not a failure), even if the slope is worse
    other = {"samplerbench": "0.1.0", "renderers": {"embree": "4.5", "mitsuba": "3.9.1"}}
    comps = compare(baseline(curve(-1.5)), [curve(-0.5)], other)
    assert comps[0].mark == MARK_INCOMPARABLE and not comps[0].failed
    assert "WARNING: 1 curves were not compared" in format_table(comps, DEFAULT_TOLERANCE)
    # the other renderer's curves stay comparable
    c = compare(baseline(curve(-1.5, renderer="mitsuba")), [curve(-0.5, renderer="mitsuba")], other)[0]
    assert c.mark == MARK_WORSE


def test_curves_without_slopes():
    # a single spp level fits no slope: comparable to nothing, not a failure; but a slope
    # the baseline had and the run lost is missing
    none = dict(curve(-1.0), slope=None, slope_lo=None, slope_hi=None)
    assert compare(baseline(none), [none], VERSIONS)[0].mark == MARK_SAME
    assert compare(baseline(curve(-1.0)), [none], VERSIONS)[0].mark == MARK_MISSING
    assert compare(baseline(none), [curve(-1.0)], VERSIONS)[0].mark == MARK_NEW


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


@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    from test_report_helpers import make_run

    return make_run(tmp_path_factory.mktemp("toy"), renderers=("toy_a",), sampler_list=("random", "stratified"))


def test_cli_baseline_then_check(toy_run, tmp_path, capsys):
    b = tmp_path / "base.json"
    assert cli.main(["baseline", str(toy_run), "-o", str(b)]) == 0
    doc = json.loads(b.read_text())
    conv = pd.read_csv(toy_run / "convergence.csv")
    assert doc["version"] == 1 and len(doc["curves"]) == len(conv)  # one entry per curve
    assert doc["versions"]["renderers"] == {"toy_a": "toy-1"}
    assert cli.main(["check", str(toy_run), "--baseline", str(b)]) == 0
    assert "OK: no regression" in capsys.readouterr().out

    # a baseline 0.5 steeper (CI moved along): the run's stratified MSE curve is now worse
    # with disjoint intervals, so check must fail and say which curve
    doc2 = json.loads(b.read_text())
    for c in doc2["curves"]:
        if c["sampler"] == "stratified" and c["metric"] == "mse":
            for k in ("slope", "slope_lo", "slope_hi"):
                c[k] -= 0.5
    b.write_text(json.dumps(doc2))
    assert cli.main(["check", str(toy_run), "--baseline", str(b)]) == 1
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if "stratified/mse" in ln)
    assert line.startswith("+") and "FAILED" in out

    # a baseline curve the run lacks: missing, fails
    doc2["curves"].append(dict(doc2["curves"][0], sampler="halton"))
    b.write_text(json.dumps(doc2))
    assert cli.main(["check", str(toy_run), "--baseline", str(b), "--tolerance", "1.0"]) == 1
    assert any(ln.startswith("x") and "halton" in ln for ln in capsys.readouterr().out.splitlines())


def test_cli_user_errors_exit_2(toy_run, tmp_path, capsys):
    assert cli.main(["check", str(toy_run), "--baseline", str(tmp_path / "nope.json")]) == 2
    assert cli.main(["baseline", str(tmp_path / "no-run"), "-o", str(tmp_path / "b.json")]) == 2
    err = capsys.readouterr().err
    assert "baseline file not found" in err and "no such run folder" in err
