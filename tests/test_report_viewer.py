"""The report in a real browser: Playwright drives the system Chromium from file://.

Clicking an image-grid cell must open the viewer, keys and buttons must change what
it shows (the canvas pixels, not only a label), the split slider must move the split,
and the summary table's filter and sort must act on its rows.
"""

from __future__ import annotations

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
        pg = browser.new_page(viewport={"width": 1400, "height": 900})
        errors = []
        pg.on("pageerror", lambda e: errors.append(str(e)))
        pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        pg.goto(index.resolve().as_uri())
        pg.errors, pg.run_dir = errors, run
        yield pg
        browser.close()


def _canvas(pg, sel="#sbv-a") -> str:
    return pg.eval_on_selector(sel, "c => c.toDataURL()")


def test_headline_is_the_first_screen(page):
    first = page.eval_on_selector("main > section", "s => s.id")
    assert first == "headline"
    box = page.locator("#headline table.hm").first.bounding_box()
    assert box is not None and box["y"] + box["height"] <= 900  # the heat map is on the first screen
    assert page.locator("#headline .concl li").count() == 1  # one conclusion per scene (one scene)
    assert page.errors == []


def test_clicking_a_cell_opens_the_viewer_and_keys_flip(page):
    cell = page.locator("#images img[data-view]").first
    label = cell.get_attribute("data-item")
    cell.click()
    page.wait_for_selector("#sbv:not([hidden])")
    page.wait_for_function("document.getElementById('sbv-a').width > 0")
    assert page.text_content("#sbv-name").startswith(label)
    before = _canvas(page)
    page.keyboard.press("ArrowRight")
    name = page.text_content("#sbv-name")
    assert not name.startswith(label)
    after = _canvas(page)
    assert after != before  # another sampler's pixels, not just another title
    page.keyboard.press("r")
    assert page.text_content("#sbv-name").startswith("reference")
    page.keyboard.press("ArrowLeft")  # back from the reference to the last sampler
    page.click("#sbv-err")  # the button toggles the signed error map
    assert page.get_attribute("#sbv-err", "aria-pressed") == "true"
    assert _canvas(page) != after
    page.click("#sbv-err")
    assert page.get_attribute("#sbv-err", "aria-pressed") == "false"
    assert page.errors == []


def test_exposure_zoom_and_split(page):
    if page.locator("#sbv").is_hidden():
        page.locator("#images img[data-view]").first.click()
        page.wait_for_selector("#sbv:not([hidden])")
    before = _canvas(page)
    page.fill("#sbv-ev", "2")  # range input: Playwright sets it and fires input
    assert "+2 EV" in page.text_content("#sbv-evtext")
    assert _canvas(page) != before
    z = int(page.get_attribute("#sbv-stage", "data-zoom"))
    page.keyboard.press("+")
    assert int(page.get_attribute("#sbv-stage", "data-zoom")) == 2 * z
    page.check("#sbv-splitbox")
    assert page.locator("#sbv-b").is_visible()
    clip0 = page.eval_on_selector("#sbv-b", "c => c.style.clipPath")
    line0 = page.eval_on_selector("#sbv-line", "d => d.getBoundingClientRect().left")
    page.fill("#sbv-split", "20")
    clip1 = page.eval_on_selector("#sbv-b", "c => c.style.clipPath")
    line1 = page.eval_on_selector("#sbv-line", "d => d.getBoundingClientRect().left")
    assert clip1 != clip0 and line1 < line0  # the split line moved left
    page.keyboard.press("Escape")
    assert page.locator("#sbv").is_hidden()
    assert page.errors == []


def test_heatmap_cell_opens_its_render(page):
    cell = page.locator("#headline td[data-view]").first
    item = cell.get_attribute("data-item")
    cell.click()
    page.wait_for_selector("#sbv:not([hidden])")
    assert page.text_content("#sbv-name").startswith(item)
    page.keyboard.press("Escape")


def test_summary_filters_and_sorts(page):
    conv = pd.read_csv(page.run_dir / "convergence.csv")
    visible = "Array.from(document.querySelectorAll('table.summary tbody tr')).filter(r => !r.hidden)"
    default = page.get_attribute("table.summary", "data-default-metric")
    n = page.evaluate(f"{visible}.length")
    assert n == (conv["metric"] == default).sum()  # one primary metric by default
    page.select_option("#summary-filters select[name=metric]", "")
    assert page.evaluate(f"{visible}.length") == len(conv)
    page.select_option("#summary-filters select[name=sampler]", "fixed")
    assert set(page.evaluate(f"{visible}.map(r => r.dataset.sampler)")) == {"fixed"}
    page.select_option("#summary-filters select[name=sampler]", "")
    page.click("table.summary thead th:nth-child(5)")  # the slope column
    slopes = page.evaluate(f"{visible}.map(r => parseFloat(r.cells[4].dataset.v))")
    assert slopes == sorted(slopes)
    page.click("table.summary thead th:nth-child(5)")
    slopes = page.evaluate(f"{visible}.map(r => parseFloat(r.cells[4].dataset.v))")
    assert slopes == sorted(slopes, reverse=True)
    assert page.errors == []
