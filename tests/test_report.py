"""The static HTML report (harness.report) on a small real run folder."""
from __future__ import annotations

from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import samplers
from harness import cli
from harness.images import read_exr
from harness.report import build_report, load_run
from harness.report import images as rimg
from harness.report.builder import ReportBuilder, sampler_points


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs = []  # (tag, attribute, value)
        self.rows = []  # attrs of <tr class="curve">

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for k in ("src", "href"):
            if k in a:
                self.refs.append((tag, k, a[k]))
        if tag == "tr" and "curve" in (a.get("class") or "").split():
            self.rows.append(a)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from test_report_helpers import make_run

    d = make_run(tmp_path_factory.mktemp("run"))
    build_report(d)
    return d


def _parse(index: Path) -> _Links:
    p = _Links()
    p.feed(index.read_text())
    return p


def test_report_is_self_contained(run_dir):
    index = run_dir / "index.html"
    links = _parse(index)
    imgs = [v for t, k, v in links.refs if t == "img"]
    # 2 convergence plots (mse, rmse), per renderer: reference + crop, 3 samplers x 3 spp x
    # (render, crop, error map), 2 artifact figures; 3 sampler scatters; 1 colour bar per grid
    assert len(imgs) == 2 + 2 * (2 + 3 * 3 * 3 + 2) + 3 + 2
    for tag, attr, v in links.refs:
        if v.startswith("#"):
            continue
        # offline: relative links only, to files inside the run folder
        assert "://" not in v and not v.startswith("/"), (tag, v)
        target = (run_dir / v).resolve()
        assert target.is_file(), v
        assert run_dir.resolve() in target.parents
    html = index.read_text()
    assert "<script" not in html and "@import" not in html
    assert "section-failed" not in html  # every section built


def test_summary_has_one_row_per_curve(run_dir):
    conv = pd.read_csv(run_dir / "convergence.csv")
    rows = _parse(run_dir / "index.html").rows
    assert len(rows) == len(conv)
    got = {(r["data-renderer"], r["data-sampler"], r["data-metric"]) for r in rows}
    assert got == set(zip(conv["renderer"], conv["sampler"], conv["metric"]))


def test_failing_section_is_shown_not_fatal(run_dir, monkeypatch):
    def boom(self):
        raise RuntimeError("figure bug")

    monkeypatch.setattr(ReportBuilder, "samplers_section", boom)
    with pytest.warns(UserWarning, match="'samplers' failed: RuntimeError: figure bug"):
        index = build_report(run_dir)
    html = index.read_text()
    assert 'class="warn section-failed"' in html and "figure bug" in html
    assert len(_parse(index).rows) == len(pd.read_csv(run_dir / "convergence.csv"))  # the rest is there
    monkeypatch.undo()
    build_report(run_dir)


def test_rebuild_removes_stale_figures(run_dir):
    stale = run_dir / "report" / "convergence-old.svg"
    stale.write_text("<svg/>")
    build_report(run_dir)
    assert not stale.exists()


def test_report_command(run_dir, capsys):
    assert cli.main(["report", str(run_dir), "--no-assemble"]) == 0
    assert capsys.readouterr().out.strip().endswith("index.html")
    assert cli.main(["report", str(run_dir / "nope")]) == 2


def test_noise_floor_is_reference_variance(run_dir):
    # E[(x - ref)^2] = E[(x - mu)^2] + Var[ref]: the floor of MSE is the mean variance of the mean
    b = ReportBuilder(load_run(run_dir))
    var, _ = read_exr(run_dir / "references" / "toy-edge" / "toy_a.var.exr")
    assert b.noise_floor("toy-edge", "toy_a", "mse") == pytest.approx(float(var.mean()), rel=1e-6)
    assert b.noise_floor("toy-edge", "toy_a", "rmse") == pytest.approx(np.sqrt(var.mean()), rel=1e-6)


def test_agreement_section_shows_the_runners_test(tmp_path):
    # one agreement test: the section renders reference_agreement.csv, verdict from its Šidák p
    import pandas as pd

    from harness import store
    from harness.report.data import Run

    rows = [dict(scene="s1", renderer_a="embree", renderer_b="mitsuba", mean_ratio_r=1.001, mean_ratio_g=1.0,
                 mean_ratio_b=0.999, test="welch-t", alpha=0.01, reject_fraction=0.011, t_abs_mean=0.81,
                 sidak_global_p=0.4, rel_rmse=0.02),
            dict(scene="s2", renderer_a="embree", renderer_b="mitsuba", mean_ratio_r=1.05, mean_ratio_g=1.05,
                 mean_ratio_b=1.05, test="welch-t", alpha=0.01, reject_fraction=0.3, t_abs_mean=3.2,
                 sidak_global_p=1e-9, rel_rmse=0.1)]
    store.write_csv_atomic(tmp_path / "reference_agreement.csv", pd.DataFrame(rows))
    run = Run(run_dir=tmp_path, results=pd.DataFrame({"seed": [0]}), convergence=pd.DataFrame())
    b = ReportBuilder.__new__(ReportBuilder)
    b.run = run
    html = b.agreement_section()
    assert html.count('<tr class="agree">') == 2
    s1, s2 = html.split('<tr class="agree">')[1:]
    assert ">agree<" in s1 and "0.4" in s1 and "+0.100" in s1
    assert ">differ<" in s2 and "1e−09" in s2  # _fmt writes a typographic minus
    assert "Welch" in html


def test_crop_window_finds_the_edge():
    img = np.full((64, 64, 3), 0.2, np.float32)
    img[:, 40:] = 0.8  # one vertical edge between columns 39 and 40
    y, x, size = rimg.crop_window(img)
    assert size == 16 and x <= 39 and x + size >= 41


def test_auto_exposure_maps_percentile_to_0_8():
    # constant luminance 0.2 -> log2(0.8 / 0.2) = 2 stops exactly (Y of grey = its value)
    assert rimg.auto_exposure(np.full((8, 8, 3), 0.2)) == pytest.approx(2.0, abs=1e-9)


def test_sampler_view_shows_fixed_sequence_correlation():
    # "fixed" reuses one sequence in every pixel: u_0 of sample 0 is the same in neighbours, so
    # every neighbour pair lies on the diagonal; independent sampling does not
    fixed = samplers.create("fixed", seed=0, spp=16)
    pts, lag = sampler_points(fixed, 16, width=32, block=8)
    assert pts.shape == (16, 2) and lag.shape == (8 * 8 * 7, 2)  # 8 samples x 8 rows x 7 pairs
    assert np.array_equal(lag[:, 0], lag[:, 1])
    rnd = samplers.create("random", seed=0, spp=16)
    _, lag_r = sampler_points(rnd, 16, width=32, block=8)
    assert np.count_nonzero(lag_r[:, 0] == lag_r[:, 1]) == 0


def test_sampler_view_skips_samplers_it_cannot_create(run_dir):
    # a Mitsuba-native sampler (no shared implementation) is listed as a note, not a crash
    run = load_run(run_dir)
    run.results.loc[run.results["label"] == "fixed", "sampler_name"] = "mitsuba:independent"
    b = ReportBuilder(run)
    b.out.mkdir(exist_ok=True)
    html = b.samplers_section()
    assert "sampler view: fixed" in html
    assert html.count("<figure") == 2  # random and stratified still drawn


def test_pow10_tick_labels():
    from harness.report.plots import pow10_label

    # exact decades and 2x/5x mantissas, as printed on the log axes (no mathtext)
    assert pow10_label(1000.0) == "10³"
    assert pow10_label(1e-3) == "10⁻³"
    assert pow10_label(0.005) == "5×10⁻³"
    assert pow10_label(2e5) == "2×10⁵"
    assert pow10_label(0.0) == "" and pow10_label(float("nan")) == ""


def test_artifact_view_reproduces_the_runs_flags(run_dir):
    # the artifact figure recomputes the run's test (same field, seed and resampling), so its
    # flags must be exactly the flags recorded in results.csv
    from harness.metrics import artifacts
    from harness.report.builder import artifact_view

    res = pd.read_csv(run_dir / "results.csv")
    top = res[(res["spp"] == res["spp"].max()) & (res["seed"] == 0) & (res["renderer"] == "toy_a")]
    ref, _ = read_exr(run_dir / "references" / "toy-edge" / "toy_a.exr")
    flags = []
    for _, row in top.iterrows():
        img, _ = read_exr(run_dir / row["exr"])
        view = artifact_view(artifacts.error_image(img, ref), seed=0)
        flags.append(any(v["flag"] for v in view["stats"].values()))
        assert flags[-1] == bool(row["artifact_flag"]), row["sampler"]
    assert any(flags) and not all(flags)  # fixed is flagged, independent sampling is not
