"""headline.csv, its numbers, and a report on a partial run folder."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest

from harness.report import build_report, headline as hl, load_run


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from test_report_helpers import make_run

    d = make_run(tmp_path_factory.mktemp("run"))
    build_report(d)
    return d


def test_seed_ratio_is_the_ratio_of_means_with_a_welch_interval():
    from scipy import stats

    s, r = np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0, 6.0, 9.0])
    ratio, lo, hi, se = hl.seed_ratio(s, r)
    assert ratio == pytest.approx(2.0 / 6.0)
    # delta method by hand: var log mean = s^2 / (n m^2); Welch-Satterthwaite df
    vs, vr = 1.0 / (3 * 4.0), (14.0 / 3) / (4 * 36.0)
    df = (vs + vr) ** 2 / (vs**2 / 2 + vr**2 / 3)
    t = stats.t.ppf(0.975, df)
    assert se == pytest.approx(np.sqrt(vs + vr))
    assert lo == pytest.approx(ratio * np.exp(-t * se)) and hi == pytest.approx(ratio * np.exp(t * se))
    assert np.isnan(hl.seed_ratio(s[:1], r)[1])  # one seed: a ratio, no interval
    assert np.isnan(hl.seed_ratio(-s, r)[0])  # non-positive mean: no ratio


def test_equal_error_speedup_inverts_randoms_rate():
    rng = np.random.default_rng(0)
    # MSE ~ 1/N (slope -1): a sampler with a quarter of the error is reached by random at 4x the samples
    sp, lo, hi = hl.speedup_interval(0.25, 0.2, 0.3125, -1.0, float("nan"), float("nan"), rng)
    assert sp == pytest.approx(4.0)
    assert lo == pytest.approx(3.2, rel=0.05) and hi == pytest.approx(5.0, rel=0.05)
    # slope -2: half the rate's worth of samples, sqrt of the error ratio
    assert hl.speedup_interval(0.25, 0.2, 0.3, -2.0, -2.1, -1.9, rng)[0] == pytest.approx(2.0)
    assert np.isnan(hl.speedup_interval(0.25, 0.2, 0.3, 0.1, 0.0, 0.2, rng)[0])  # random not converging


def test_time_model_recovers_a_line():
    spp = np.array([1, 2, 4, 8, 16, 32, 64], float)
    assert hl.time_model(spp, 0.05 + 0.01 * spp) == pytest.approx((0.05, 0.01))
    assert hl.time_model(np.array([10.0]), np.array([2.0])) == pytest.approx((0.0, 0.2))


def _headline(run_dir):
    # "n/a" is a verdict here, not a missing value
    return pd.read_csv(run_dir / "headline.csv", keep_default_na=False, na_values=[""])


def test_headline_csv_columns_and_verdicts(run_dir):
    df = _headline(run_dir)
    need = [
        "scene",
        "renderer",
        "sampler",
        "spp",
        "mse_ratio_vs_random",
        "ratio_lo",
        "ratio_hi",
        "equal_error_speedup",
        "equal_time_speedup",
        "rank",
    ]
    assert list(df.columns[1:11]) == need and df["version"].eq(hl.VERSION).all()
    assert len(df) == 2 * 3  # 2 renderers x 3 samplers at the top spp
    assert (df["spp"] == 64).all()
    rnd = df[df["sampler"] == "random"]
    assert (rnd["mse_ratio_vs_random"] == 1).all() and (rnd["vs_random"] == "n/a").all()
    st = df[df["sampler"] == "stratified"]
    # the toy integrand (one edge): jittered MSE ~ N^-1.5 against N^-1, so ~1/8 at 64 spp
    assert (st["ratio_hi"] < 1).all() and (st["vs_random"] == "better").all()
    assert ((st["mse_ratio_vs_random"] > 1 / 40) & (st["mse_ratio_vs_random"] < 1 / 2)).all()
    assert (st["equal_error_speedup"] > 2).all() and (st["rank"] == 1).all()
    # the toy timings are all 0.01 s: equal time = random's time at the equal-error spp / 0.01 s
    assert np.allclose(st["equal_time_speedup"], st["equal_error_speedup"], rtol=1e-6)
    fixed = df[df["sampler"] == "fixed"]
    assert fixed["artifact_flag"].all()


def test_conclusion_names_the_winner_and_the_flagged(run_dir):
    df = _headline(run_dir)
    text = hl.conclusion("toy-edge", df)
    assert text.startswith("toy-edge: stratified reaches random's 64-spp error with ")
    # fixed (one sequence in every pixel) is always flagged; the toy's unstudentized test on a
    # step edge may flag another sampler's top-spp seed too (make_run computes the flags without
    # the reference's sigma), so fixed must be named among those that leave structured error
    import re

    assert re.search(r"\bfixed(, [a-z-]+)* leaves? structured error", text), text
    html = (run_dir / "index.html").read_text()
    assert html.index('id="headline"') < html.index('id="summary"')
    assert "stratified reaches random" in html


def test_partial_run_folder_says_what_is_missing(run_dir, tmp_path):
    part = tmp_path / "partial"
    shutil.copytree(run_dir, part)
    res = pd.read_csv(part / "results.csv")
    # rows missing: stratified on toy_b at 16 spp (renders left on disk)
    gone = (res["sampler"] == "stratified") & (res["renderer"] == "toy_b") & (res["spp"] == 16)
    res = res[~gone]
    # a render missing, and one replaced after its metrics were computed
    lost = res.index[
        (res["sampler"] == "random") & (res["renderer"] == "toy_a") & (res["spp"] == 64) & (res["seed"] == 0)
    ][0]
    (part / res.loc[lost, "exr"]).unlink()
    changed = res.index[
        (res["sampler"] == "fixed") & (res["renderer"] == "toy_a") & (res["spp"] == 64) & (res["seed"] == 0)
    ][0]
    from harness.report.missing import _sha256

    res["exr_sha256"] = [_sha256(part / p) if (part / p).exists() else "" for p in res["exr"]]
    shutil.copy(part / res.loc[lost - 1, "exr"], part / res.loc[changed, "exr"])
    res.to_csv(part / "results.csv", index=False)
    # a reference missing
    (part / "references" / "toy-edge" / "toy_b.exr").unlink()
    (part / "references" / "toy-edge" / "toy_b.var.exr").unlink()
    index = build_report(part)
    html = index.read_text()
    assert "This run folder is incomplete" in html and "section-failed" not in html
    assert "toy-edge · toy_b · stratified: 3 of the config&#x27;s renders have no row" in html
    assert "rendered, metrics not computed" in html
    assert "toy-edge · toy_a · random: 1 EXR file(s) listed in results.csv are gone" in html
    assert "toy-edge · toy_a · fixed: 1 EXR file(s) changed since their metrics" in html
    assert "toy-edge · toy_b: no reference image" in html
    # neither the lost nor the replaced render is shown; no figure of toy_b's reference
    assert "img-toy-edge-toy_a-random-64.png" not in html and "img-toy-edge-toy_a-fixed-64.png" not in html
    assert not (part / "report" / "ref-toy-edge-toy_b.png").exists()
    assert (part / "headline.csv").exists()
    # a later complete rebuild clears the notice: no stale statement either
    shutil.rmtree(part)
    shutil.copytree(run_dir, part)
    assert "This run folder is incomplete" not in build_report(part).read_text()


def test_report_on_rows_only_builds(run_dir, tmp_path):
    # no renders and no references at all: the tables' numbers, and what is missing
    part = tmp_path / "bare"
    part.mkdir()
    for f in ("results.csv", "convergence.csv", "config.yaml", "machine.json"):
        shutil.copy(run_dir / f, part / f)
    html = build_report(part).read_text()
    assert "section-failed" not in html and "This run folder is incomplete" in html
    assert (part / "headline.csv").exists()
    assert len(load_run(part).results) == len(pd.read_csv(part / "headline.csv")) * 9


def test_conclusion_without_a_baseline_or_a_ratio():
    # a run without random (or without any ratio) still gets a sentence, not "scene: ."
    cols = dict(
        renderer="r",
        spp=16,
        equal_error_speedup=np.nan,
        equal_time_speedup=np.nan,
        vs_random="n/a",
        artifact_flag=False,
    )
    no_random = pd.DataFrame([dict(sampler="sobol", **cols), dict(sampler="halton", **cols)])
    assert hl.conclusion("s", no_random) == "s: no random renders, so no sampler is compared with it."
    no_ratio = pd.DataFrame([dict(sampler="random", **cols), dict(sampler="sobol", **cols)])
    assert hl.conclusion("s", no_ratio) == "s: no sampler has a measured ratio to random at 16 spp."


def test_conclusion_prefers_a_significant_winner():
    # a seed-independent sampler with a larger point speed-up but no interval does not
    # displace the significantly better one, and is not called "within the noise"
    base = dict(renderer="r", spp=64, artifact_flag=False)
    rows = pd.DataFrame(
        [
            dict(sampler="random", equal_error_speedup=1.0, equal_time_speedup=1.0, vs_random="n/a", **base),
            dict(sampler="halton_fixed", equal_error_speedup=30.0, equal_time_speedup=30.0, vs_random="n/a", **base),
            dict(sampler="sobol", equal_error_speedup=9.0, equal_time_speedup=6.0, vs_random="better", **base),
        ]
    )
    assert hl.conclusion("s", rows).startswith(
        "s: sobol reaches random's 64-spp error with 9× fewer samples (6× less time)"
    )
    alone = rows[rows["sampler"] != "sobol"]
    assert "no interval: its error does not change with the seed" in hl.conclusion("s", alone)


def test_expected_jobs_pair_integrands_with_the_analytic_renderer_only():
    # the planner renders integrands on analytic and the other scenes elsewhere
    # (harness.renderers.analytic.renders_scene): a mixed config such as ci.yaml expects
    # no cornell-box/analytic or gaussian-2d/embree renders, so the report must not list them
    from harness.report.missing import expected_jobs

    config = {
        "scenes": [{"label": "cornell-box", "integrand": None}, {"label": "gaussian-2d", "integrand": "gaussian-2d"}],
        "renderers": [
            {"name": "embree", "label": "embree"},
            {"name": "analytic", "label": "analytic"},
            {"name": "mitsuba", "label": "mitsuba-xml"},
        ],
        "samplers": [
            {"name": "random", "label": "random"},
            {"name": "sobol", "label": "sobol", "renderers": ["analytic"]},
        ],
        "spp": [4, 16],
        "seeds": [0],
    }
    pairs = {(sc, r, lab) for sc, r, lab, _, _ in expected_jobs(config)}
    assert pairs == {
        ("cornell-box", "embree", "random"),
        ("cornell-box", "mitsuba-xml", "random"),
        ("gaussian-2d", "analytic", "random"),
        ("gaussian-2d", "analytic", "sobol"),
    }
    assert len(expected_jobs(config)) == 4 * 2


def _hl_rows(cells):
    """Headline rows ``(renderer, sampler, vs_random, speed-up)`` at 64 spp, one scene."""
    out = []
    for r, lab, vs, sp in cells:
        ratio = 1.0 / sp
        lo, hi = {"better": (ratio * 0.7, ratio * 1.4), "no better": (ratio * 0.5, 1.2), "n/a": (1.0, 1.0)}[vs]
        out.append(
            dict(
                scene="s",
                renderer=r,
                sampler=lab,
                spp=64,
                mse_ratio_vs_random=ratio,
                ratio_lo=lo,
                ratio_hi=hi,
                equal_error_speedup=sp,
                speedup_lo=np.nan,
                speedup_hi=np.nan,
                equal_time_speedup=sp,
                vs_random=vs,
                artifact_flag=False,
                rank=1,
            )
        )
    return pd.DataFrame(out)


def test_one_test_sets_the_sentence_and_the_heat_map_italics():
    # ci.yaml's cornell-box: halton-owen better on embree, where Mitsuba renders random only;
    # the sentence called it "within the noise" (it asked for "better" on every renderer of
    # the scene) while its cell was upright
    rows = _hl_rows(
        [
            ("embree", "random", "n/a", 1.0),
            ("embree", "halton-owen", "better", 4.8),
            ("embree", "stratified", "better", 4.3),
            ("mitsuba", "random", "n/a", 1.0),
        ]
    )
    text = hl.conclusion("s", rows)
    assert text.startswith("s: halton-owen reaches random's 64-spp error with 4.8× fewer samples")
    html = hl.heatmap_html(rows, ["s"], ["embree", "mitsuba"], ["random", "halton-owen", "stratified"])
    assert html.count('class="ns"') == 0
    # the same sampler within the noise on a second renderer: quoted where it is better, named where not
    two = pd.concat([rows[rows["sampler"] != "stratified"], _hl_rows([("mitsuba", "halton-owen", "no better", 2.0)])])
    text = hl.conclusion("s", two)
    assert "4.8× fewer samples (4.8× less time) on embree; within the noise on mitsuba" in text
    html = hl.heatmap_html(two, ["s"], ["embree", "mitsuba"], ["random", "halton-owen", "stratified"])
    assert html.count('class="ns"') == 1
    # nothing better anywhere: every non-baseline cell italic, and the sentence says so
    none = _hl_rows([("embree", "random", "n/a", 1.0), ("embree", "halton-owen", "no better", 2.0)])
    assert "no sampler is clearly better than random" in hl.conclusion("s", none)
    assert hl.heatmap_html(none, ["s"], ["embree"], ["random", "halton-owen"]).count('class="ns"') == 1


def test_headline_verdict_is_the_rows_ratio_interval(run_dir):
    assert hl.ratio_verdict(0.2, 0.9) == "better" and hl.ratio_verdict(1.1, 3.0) == "worse"
    assert hl.ratio_verdict(0.5, 1.5) == "no better" and hl.ratio_verdict(np.nan, np.nan) == "n/a"
    df = _headline(run_dir)
    for _, r in df[df["sampler"] != "random"].iterrows():
        assert r["vs_random"] == hl.ratio_verdict(r["ratio_lo"], r["ratio_hi"])
    # fixed shares one sequence in every pixel: no seed interval, so no verdict (METHODS sec. 1)
    fixed = df[df["sampler"] == "fixed"]
    assert fixed["ratio_lo"].isna().all() and (fixed["vs_random"] == "n/a").all()


def test_headline_csv_without_the_page(run_dir, tmp_path):
    # `samplerbench run --no-report` still writes headline.csv (harness.commands.run)
    from harness.report import write_headline_csv

    part = tmp_path / "tables"
    part.mkdir()
    for f in ("results.csv", "convergence.csv", "config.yaml", "machine.json"):
        shutil.copy(run_dir / f, part / f)
    out = write_headline_csv(part)
    assert out == part / "headline.csv" and not (part / "index.html").exists()
    pd.testing.assert_frame_equal(_headline(part), _headline(run_dir))


def test_busy_machine_is_stated_under_the_heat_map(run_dir, tmp_path):
    # equal-time speed-ups divide render seconds: a run started while other processes used
    # more than half the cores (machine.json's busy_cores, harness.machine.busy_warning) says so
    import json

    for name, busy, shown in (("busy", 1.6, True), ("quiet", 0.4, False)):
        part = tmp_path / name
        part.mkdir()
        for f in ("results.csv", "convergence.csv", "config.yaml"):
            shutil.copy(run_dir / f, part / f)
        machine = json.loads((run_dir / "machine.json").read_text())
        machine.update(cores=2, busy_cores=busy)
        (part / "machine.json").write_text(json.dumps(machine))
        html = build_report(part).read_text()
        assert ("machine was busy when this run started (1.6 of 2 cores in use by other processes)" in html) is shown
