"""Shared set-up of the Playwright browser tests: the system Chromium, its flags, the marks.

Chromium is found as the report's own screenshot tool finds it
(:func:`harness.report.browser.find_chromium`).  Under ``SAMPLERBENCH_REQUIRE_BROWSER=1``
(CI) a missing Playwright fails the importing test module instead of skipping it.
"""

from __future__ import annotations

import os
import shutil

import pytest

from harness.report.browser import find_chromium

CHROMIUM = find_chromium() or "/usr/bin/chromium"
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]

if os.environ.get("SAMPLERBENCH_REQUIRE_BROWSER") == "1":  # CI: a missing Playwright fails, never skips
    import playwright.sync_api as playwright
else:
    playwright = pytest.importorskip("playwright.sync_api", reason="playwright is in the test extras")

MARKS = [
    pytest.mark.browser,
    pytest.mark.slow,
    pytest.mark.skipif(
        shutil.which(CHROMIUM) is None and not os.path.exists(CHROMIUM),
        reason="chromium not installed (CI installs it)",
    ),
]
