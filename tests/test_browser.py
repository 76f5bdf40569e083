"""The report as a browser shows it: headless Chromium from file://, via the DevTools pipe."""

from __future__ import annotations

import struct
from pathlib import Path

import pandas as pd
import pytest

from harness.report import build_report
from harness.report.browser import check_page, find_chromium

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        find_chromium() is None, reason="chromium not installed (apt-get install chromium); CI installs it"
    ),
]


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


@pytest.mark.slow
def test_report_loads_cleanly_in_chromium(tmp_path):
    from test_report_helpers import make_run

    run = make_run(tmp_path / "run")
    index = build_report(run)
    shot = tmp_path / "report.png"
    page = check_page(index, shot, selectors=["table.summary tbody tr.curve", "img", ".section-failed"])
    assert page.counts[".section-failed"] == 0
    assert page.errors == []
    assert page.broken_images == []
    n_img = page.counts["img"]
    assert n_img > 0 and len(page.images) == n_img
    assert all(im["width"] > 0 and im["height"] > 0 for im in page.images)
    # the summary table has one row per curve
    assert page.counts["table.summary tbody tr.curve"] == len(pd.read_csv(run / "convergence.csv"))
    w, h = _png_size(shot)
    assert w == 1400 and h > 1000  # full page, not just the viewport's top


def test_check_page_sees_broken_pages(tmp_path):
    # the check must be able to fail: a missing image, a console error and an exception
    (tmp_path / "ok.png").write_bytes(_tiny_png())
    (tmp_path / "bad.html").write_text(
        '<!doctype html><title>bad</title><img src="ok.png"><img src="missing.png">'
        '<script>console.error("boom"); undefinedFunction();</script>'
    )
    page = check_page(tmp_path / "bad.html")
    assert page.broken_images == ["missing.png"]
    assert [im["ok"] for im in page.images] == [True, False]
    text = "\n".join(page.errors)
    assert "boom" in text and "undefinedFunction" in text and "missing.png" in text


def _tiny_png() -> bytes:
    import io

    import numpy as np
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.zeros((1, 1, 3), np.uint8)).save(buf, format="PNG")
    return buf.getvalue()
