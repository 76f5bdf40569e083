"""``samplerbench figures`` and the page's plot data on a small real run folder."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pandas as pd
import pytest

from harness import cli
from harness.report import build_report


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from test_report_helpers import make_run

    d = make_run(tmp_path_factory.mktemp("run"), renderers=("toy_a",))
    build_report(d)
    return d


def _pdf_fonts(data: bytes) -> list[tuple[str, bool]]:
    """(BaseFont name, embedded) of every font dictionary of a PDF matplotlib wrote.

    matplotlib writes each object uncompressed at the top level (only content streams
    are deflated), so the font dictionaries are plain text: a Type0/TrueType font is
    embedded when its descriptor names a FontFile2 stream; Type3 fonts are drawn from
    procedures inside the file (embedded by construction).
    """
    text = data.decode("latin-1")
    out = []
    for m in re.finditer(r"/Type /Font\b(.*?)>>", text, re.S):
        d = m.group(1)
        name = re.search(r"/BaseFont /([^\s/]+)", d)
        sub = re.search(r"/Subtype /(\w+)", d)
        if sub and sub.group(1) in ("Type0", "CIDFontType2"):
            continue  # the descendant CIDFont carries the descriptor; checked through FontFile2 below
        out.append((name.group(1) if name else "?", sub.group(1) if sub else "?"))
    descriptors = re.findall(r"/Type /FontDescriptor(.*?)>>", text, re.S)
    embedded = [bool(re.search(r"/FontFile[23]? ", d)) for d in descriptors]
    return out, embedded


@pytest.mark.slow
def test_figures_are_byte_stable_with_fonts_embedded(run_dir, tmp_path, capsys):
    assert cli.main(["figures", str(run_dir)]) == 0
    tex = Path(capsys.readouterr().out.strip().splitlines()[-1])
    assert tex == run_dir / "figures" / "figures.tex"
    specs = json.loads((run_dir / "report" / "plots.json").read_text())["plots"]
    pdfs = sorted((run_dir / "figures").glob("*.pdf"))
    assert [p.stem for p in pdfs] == sorted(specs)  # one figure per plot of the page
    first = {p.name: p.read_bytes() for p in pdfs}
    body = tex.read_text()
    # one figure environment per file; two-column (figure*) for the multi-panel ones
    assert body.count("\\includegraphics") == len(pdfs)
    assert "\\begin{figure*}" in body and "\\begin{figure}" in body
    assert "{\\sbfigdir/conv-toy_edge-mse.pdf}" in body
    # the same data give the same bytes (no dates, fixed ids): a second call rewrites the folder
    # (two plots redrawn: one one-panel, one multi-panel figure)
    assert cli.main(["figures", str(run_dir), "--only", "conv-*-mse", "--only", "null-*"]) == 0
    again = {p.name: p.read_bytes() for p in sorted((run_dir / "figures").glob("*.pdf"))}
    assert set(again) == {"conv-toy_edge-mse.pdf", "null-toy_edge-toy_a.pdf"}
    assert all(again[k] == first[k] for k in again)
    for name, data in first.items():
        assert b"/CreationDate" not in data, name
        fonts, embedded = _pdf_fonts(data)
        assert embedded and all(embedded), (name, fonts)  # every font descriptor has its font file
        assert b"/FontFile2" in data and b"/Subtype /Type3" not in data, name  # TrueType (pdf.fonttype 42)
    if shutil.which("pdffonts"):  # poppler's own listing agrees: every font embedded ('emb' = yes)
        import subprocess

        out = subprocess.run(["pdffonts", str(pdfs[0])], capture_output=True, text=True, check=True).stdout
        rows = out.splitlines()[2:]
        assert rows and all(r.split()[-5] == "yes" for r in rows), out


def test_figure_sizes_are_a_papers_columns(run_dir, tmp_path):
    # paper style: one-panel plots 3.3 in wide, multi-panel 6.9 in (PDF points: 72 per inch)
    from harness.report import plots

    specs = json.loads((run_dir / "report" / "plots.json").read_text())
    labels = list(specs["colors"])
    for pid in ("conv-toy_edge-mse", "null-toy_edge-toy_a"):
        p = plots.draw(specs["plots"][pid], tmp_path / f"{pid}.pdf", labels, style="paper")
        box = re.search(rb"/MediaBox \[\s*0 0 ([0-9.]+) ([0-9.]+)", p.read_bytes())
        want = 3.3 if pid.startswith("conv") else 6.9
        assert float(box.group(1)) == pytest.approx(want * 72, abs=0.5), pid
    # the page's colours are the figures' colours (one palette, the config's sampler order)
    assert specs["colors"] == {lab: plots.PALETTE[i] for i, lab in enumerate(["random", "fixed", "stratified"])}


def test_png_and_svg_formats(run_dir, capsys):
    assert cli.main(["figures", str(run_dir), "--format", "png", "--style", "slides", "--only", "eff-*"]) == 0
    pngs = sorted((run_dir / "figures").glob("*.png"))
    assert len(pngs) == 1 and pngs[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert cli.main(["figures", str(run_dir), "--format", "svg", "--only", "spectrum-*"]) == 0
    assert sorted((run_dir / "figures").glob("*.png")) == []  # the folder is rewritten
    svgs = list((run_dir / "figures").glob("*.svg"))
    assert len(svgs) == 1 and b"<svg" in svgs[0].read_bytes()[:400]
    assert cli.main(["figures", str(run_dir), "--only", "nothing-*"]) == 2  # one line naming the ids
    assert "conv-toy_edge-mse" in capsys.readouterr().err


def test_figures_on_a_folder_that_is_not_a_run(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("not a run")
    assert cli.main(["figures", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(tmp_path) in err, err
    assert not (tmp_path / "figures").exists()
    assert cli.main(["figures", str(tmp_path / "nope")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_page_links_the_figures_when_they_exist(run_dir):
    shutil.rmtree(run_dir / "figures", ignore_errors=True)
    assert 'href="figures/"' not in build_report(run_dir).read_text()
    assert cli.main(["figures", str(run_dir), "--only", "eff-*"]) == 0
    html = build_report(run_dir).read_text()
    assert 'href="figures/"' in html and 'href="figures/figures.tex"' in html


def test_summary_caption_names_the_fit():
    # convergence.csv's slope is the quasi-Gamma GLM's (harness.stats.convergence), not least squares
    from harness.report.sections.summary import SLOPE_CAPTION

    assert "quasi-Gamma GLM" in SLOPE_CAPTION and "least-squares" not in SLOPE_CAPTION


def test_interrupted_run_names_the_plots_it_cannot_draw(tmp_path):
    # an interrupted run: no render_seconds column, one renderer's reference gone, the top-spp
    # renders of one sampler gone; the page builds and says which plots are missing and why
    from test_report_helpers import make_run

    d = make_run(tmp_path / "run")
    res = pd.read_csv(d / "results.csv").drop(columns=["render_seconds", "samples_per_second"])
    res.to_csv(d / "results.csv", index=False)
    (d / "references" / "toy-edge" / "toy_b.exr").unlink()
    (d / "references" / "toy-edge" / "toy_b.var.exr").unlink()
    for p in (d / "renders" / "toy-edge" / "toy_a" / "stratified").glob("spp64-*.exr"):
        p.unlink()
    html = build_report(d).read_text()
    assert "section-failed" not in html
    box = html[html.index('id="missing"') :]
    box = box[: box.index("</div>")]
    assert "plots not drawn" in box
    assert "toy-edge: error against render time" in box and "no render_seconds column" in box
    assert "toy-edge · toy_b: error spectra and artifact null test" in box and "no reference image" in box
    assert "spectra and null test of stratified" in box and "N = 64, seed 0" in box
    conv = html[html.index('<section id="convergence">') : html.index('<section id="images">')]
    assert 'class="missing-report missing-plots"' in conv and "no render_seconds column" in conv
    plots = json.loads((d / "report" / "plots.json").read_text())["plots"]
    assert "eff-toy_edge-mse" not in plots and "null-toy_edge-toy_b" not in plots
    null_a = plots["null-toy_edge-toy_a"]
    assert {s["label"] for s in null_a["panels"][0]["series"]} == {"random", "fixed"}
