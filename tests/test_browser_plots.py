"""The report's plots in a real browser: Playwright drives the system Chromium from file://.

Hovering a convergence point must show its value and interval (checked against
results.csv, computed here independently), a click on a legend entry must hide that
sampler in every plot of the section and nowhere else, and the page must not try to
reach the network (every non-file:// request is blocked and recorded).
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest
from browser_setup import ARGS, CHROMIUM, MARKS, playwright

from harness.report import build_report

pytestmark = MARKS


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    from test_report_helpers import make_run

    run = make_run(tmp_path_factory.mktemp("run"))
    index = build_report(run)
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        ctx = browser.new_context(viewport={"width": 1400, "height": 900})
        blocked, local = [], []

        def route(r):  # the page may read its own folder only
            if r.request.url.startswith("file://"):
                local.append(r.request.url)
                r.continue_()
            else:
                blocked.append(r.request.url)
                r.abort()

        ctx.route("**/*", route)
        pg = ctx.new_page()
        errors = []
        pg.on("pageerror", lambda e: errors.append(str(e)))
        pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        pg.goto(index.resolve().as_uri())
        pg.wait_for_function("typeof SBP !== 'undefined' && SBP !== null && SBP.pending() === 0", timeout=60000)
        pg.errors, pg.run_dir, pg.blocked, pg.local = errors, run, blocked, local
        yield pg
        browser.close()


def _expected(run_dir, renderer, label, spp):
    """Geometric mean over seeds and the 95 % t interval of it, from results.csv (mse)."""
    from scipy import stats

    res = pd.read_csv(run_dir / "results.csv")
    sel = res[(res["renderer"] == renderer) & (res["sampler"] == label) & (res["spp"] == spp)]
    lg = np.log(sel["mse"].to_numpy(float))
    n = len(lg)
    half = stats.t.ppf(0.975, n - 1) * lg.std(ddof=1) / np.sqrt(n)
    return np.exp(lg.mean()), np.exp(lg.mean() - half), np.exp(lg.mean() + half), sorted(sel.index + 2)


def test_hover_shows_the_value_and_its_interval(page):
    pid = "conv-toy_edge-mse"
    page.locator(f'div.plot[data-plot="{pid}"]').scroll_into_view_if_needed()
    # the pixel of random's toy_a point at N = 16, from plotly's own axis transforms
    xy = page.evaluate(
        """([pid]) => {
        const gd = document.querySelector(`div.plot[data-plot="${pid}"]`);
        const k = gd.data.findIndex(t => t.meta && t.meta.label === "random" && t.meta.renderer === "toy_a"
                                         && t.mode !== "lines");
        const t = gd.data[k], i = t.x.indexOf(16), fl = gd._fullLayout, r = gd.getBoundingClientRect();
        return [r.left + fl.xaxis._offset + fl.xaxis.l2p(Math.log10(t.x[i])),
                r.top + fl.yaxis._offset + fl.yaxis.l2p(Math.log10(t.y[i]))];
    }""",
        [pid],
    )
    page.mouse.move(xy[0], xy[1])
    page.wait_for_selector(".hoverlayer .hovertext", timeout=5000)
    text = page.text_content(".hoverlayer .hovertext")
    # the tooltip names the point it shows (the nearest one: another renderer's may coincide)
    m = re.match(r"(\S+) · (\S+) · N = (\d+)", text)
    assert m, text
    label, renderer, spp = m.group(1), m.group(2), int(m.group(3))
    assert spp == 16 and label in ("random", "fixed", "stratified"), text
    mean, lo, hi, lines = _expected(page.run_dir, renderer, label, spp)
    got = re.search(r"mse ([0-9.e+-]+) \(geometric mean of 3 seeds\)", text)
    ci = re.search(r"95 % interval of the geometric mean: \[([0-9.e+-]+), ([0-9.e+-]+)\]", text)
    assert got and ci, text
    # the tooltip prints 4 significant digits: agreement to half a unit of the 4th
    assert float(got.group(1)) == pytest.approx(mean, rel=5e-4)
    assert float(ci.group(1)) == pytest.approx(lo, rel=5e-4) and float(ci.group(2)) == pytest.approx(hi, rel=5e-4)
    rows = re.search(r"results\.csv lines ([0-9–, ]+)", text).group(1)
    want = []
    for part in rows.split(", "):
        a, _, b = part.partition("–")
        want += list(range(int(a), int(b or a) + 1))
    assert want == lines, text
    assert "slope " in text and "convergence.csv line" in text
    assert page.errors == []


def _section_state(page, section):
    return page.evaluate(
        """([sec]) => Array.from(document.querySelectorAll(`div.plot[data-section="${sec}"]`))
        .map(gd => ({id: gd.dataset.plot,
                     traces: gd._fullData.filter(t => t.meta && t.meta.label != null)
                                .map(t => [t.meta.label, t.visible === true]),
                     drawn: gd.querySelectorAll(".scatterlayer .trace").length}))""",
        [section],
    )


def test_legend_click_hides_a_sampler_in_every_plot_of_the_section(page):
    before = _section_state(page, "convergence")
    other = _section_state(page, "artifacts")
    assert len(before) == 3 and all(any(lab == "stratified" for lab, _ in p["traces"]) for p in before)
    pid = "conv-toy_edge-mse"
    entry = page.locator(f'div.plot[data-plot="{pid}"] g.legend g.traces').filter(has_text="stratified").first
    entry.scroll_into_view_if_needed()
    entry.click()
    page.wait_for_timeout(300)
    after = _section_state(page, "convergence")
    for b, a in zip(before, after):
        assert all(not vis for lab, vis in a["traces"] if lab == "stratified"), a["id"]
        assert all(vis for lab, vis in a["traces"] if lab != "stratified"), a["id"]
        n_strat = sum(1 for lab, _ in b["traces"] if lab == "stratified")
        assert a["drawn"] == b["drawn"] - n_strat, a["id"]  # its lines are gone from the drawing
    assert _section_state(page, "artifacts") == other  # another section keeps it
    entry.click()  # and a second click brings it back
    page.wait_for_timeout(300)
    assert _section_state(page, "convergence") == before
    assert page.errors == []


def test_no_network_request(page):
    assert page.local and any(u.endswith(".min.js") for u in page.local)  # plotly.js from the run folder
    assert page.blocked == []
    # the check can fail: a request the page made would be recorded (and blocked)
    page.evaluate("fetch('https://example.invalid/x').catch(() => 0)")
    page.wait_for_timeout(300)
    assert page.blocked == ["https://example.invalid/x"]
