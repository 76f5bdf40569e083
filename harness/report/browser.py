"""Open a report in headless Chromium and check it as a user would see it.

Chromium is driven through the DevTools protocol over ``--remote-debugging-pipe``
(file descriptors 3 and 4, NUL-terminated JSON messages), so no websocket library and
no network port are needed.  The check collects console errors, uncaught exceptions and
failed resource loads, verifies that every ``<img>`` decoded, counts elements matching a
CSS selector, and saves a full-page screenshot.

References
----------
Chrome DevTools Protocol, https://chromedevtools.github.io/devtools-protocol/
(domains Target, Page, Runtime, Log, Emulation).
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--disable-dev-shm-usage",
    "--hide-scrollbars",
    "--remote-debugging-pipe",
]


def find_chromium() -> str | None:
    """Path of a Chromium/Chrome executable, or None (``SAMPLERBENCH_CHROMIUM`` wins)."""
    env = os.environ.get("SAMPLERBENCH_CHROMIUM")
    if env:
        return env if shutil.which(env) or os.path.exists(env) else None
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    return None


@dataclass
class PageCheck:
    """What the browser saw on one page."""

    url: str
    errors: list[str] = field(default_factory=list)  # console errors, exceptions, failed loads
    images: list[dict] = field(default_factory=list)  # {src, ok, width, height}
    counts: dict[str, int] = field(default_factory=dict)  # selector -> number of matches
    title: str = ""
    screenshot: Path | None = None

    @property
    def broken_images(self) -> list[str]:
        return [im["src"] for im in self.images if not im["ok"]]


class _Pipe:
    """DevTools protocol client over Chromium's debugging pipe."""

    def __init__(self, proc, wfd, rfd, timeout):
        self.proc, self.wfd, self.rfd, self.timeout = proc, wfd, rfd, timeout
        self.next_id = 0
        self.buf = b""
        self.events: list[dict] = []

    def _read_message(self, deadline) -> dict:
        while b"\0" not in self.buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("no answer from Chromium over the DevTools pipe")
            ready, _, _ = select.select([self.rfd], [], [], left)
            if ready:
                chunk = os.read(self.rfd, 1 << 20)
                if not chunk:
                    raise RuntimeError(f"Chromium closed the DevTools pipe (exit {self.proc.poll()})")
                self.buf += chunk
        msg, self.buf = self.buf.split(b"\0", 1)
        return json.loads(msg)

    def send(self, method, params=None, session=None) -> dict:
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self.wfd, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + self.timeout
        while True:
            reply = self._read_message(deadline)
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"DevTools {method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def wait_event(self, method, session=None) -> dict:
        deadline = time.monotonic() + self.timeout
        for i, ev in enumerate(self.events):
            if ev.get("method") == method and (session is None or ev.get("sessionId") == session):
                return self.events[i]
        while True:
            ev = self._read_message(deadline)
            self.events.append(ev)
            if ev.get("method") == method and (session is None or ev.get("sessionId") == session):
                return ev

    def drain(self, seconds):
        deadline = time.monotonic() + seconds
        try:
            while True:
                self.events.append(self._read_message(deadline))
        except TimeoutError:
            pass


def _high_fd(fd: int) -> int:
    """Duplicate ``fd`` above 10 so that dup2 onto 3 and 4 in the child cannot clobber it."""
    new = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
    os.close(fd)
    return new


def check_page(
    html_path, screenshot=None, *, selectors=(), width=1400, height=2400, full_page=True, timeout=60.0, chromium=None
) -> PageCheck:
    """Load ``html_path`` from ``file://`` in headless Chromium and report what happened.

    Parameters
    ----------
    html_path : path
        The page to open.
    screenshot : path, optional
        Where to save a PNG screenshot, ``width`` wide: the whole page, or with
        ``full_page=False`` the top ``height`` pixels (the viewport).
    selectors : iterable of str
        CSS selectors to count (``document.querySelectorAll(sel).length``).
    timeout : float
        Seconds to wait for each protocol answer and for the load event.
    chromium : str, optional
        Executable; default :func:`find_chromium`.
    """
    exe = chromium or find_chromium()
    if exe is None:
        raise FileNotFoundError("chromium not found (install Debian's 'chromium' package)")
    url = Path(html_path).resolve().as_uri()
    profile = tempfile.mkdtemp(prefix="samplerbench-chromium-")
    to_child_r, to_child_w = os.pipe()
    from_child_r, from_child_w = os.pipe()
    to_child_r, from_child_w = _high_fd(to_child_r), _high_fd(from_child_w)

    def _child_fds():  # runs in the child before exec; close_fds happens after it
        os.dup2(to_child_r, 3)
        os.dup2(from_child_w, 4)

    proc = subprocess.Popen(
        [exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}", "about:blank"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        preexec_fn=_child_fds,
        close_fds=False,
    )  # only inheritable fds (3, 4) survive exec
    os.close(to_child_r)
    os.close(from_child_w)
    result = PageCheck(url=url)
    pipe = _Pipe(proc, to_child_w, from_child_r, timeout)
    try:
        target = pipe.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        sess = pipe.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Page", "Runtime", "Log"):
            pipe.send(f"{domain}.enable", session=sess)
        pipe.send(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
            session=sess,
        )
        pipe.events.clear()
        pipe.send("Page.navigate", {"url": url}, session=sess)
        pipe.wait_event("Page.loadEventFired", session=sess)
        pipe.drain(0.3)  # late console messages
        # lazy images below the viewport load when scrolled to; load them all, as a reader
        # scrolling through would, so that every image is checked
        eager = (
            "Promise.all(Array.from(document.images).map(i => { i.loading = 'eager';"
            " return i.complete ? null : new Promise(r => { i.onload = i.onerror = r; }); }))"
            ".then(() => true)"
        )
        pipe.send("Runtime.evaluate", {"expression": eager, "awaitPromise": True}, session=sess)
        # the report's plots (report.js's SBP) are drawn after the load, one per idle frame
        plots = (
            "new Promise(r => { const t = () => (typeof SBP === 'undefined' || SBP === null || "
            "SBP.pending() === 0) ? r(true) : setTimeout(t, 50); t(); })"
        )
        pipe.send("Runtime.evaluate", {"expression": plots, "awaitPromise": True}, session=sess)
        pipe.drain(0.2)
        probe = (
            "JSON.stringify({title: document.title,"
            " images: Array.from(document.images).map(i => ({src: i.getAttribute('src'),"
            "  ok: i.complete && i.naturalWidth > 0, width: i.naturalWidth, height: i.naturalHeight})),"
            f" counts: Object.fromEntries({json.dumps(list(selectors))}.map("
            "  s => [s, document.querySelectorAll(s).length]))})"
        )
        value = pipe.send("Runtime.evaluate", {"expression": probe, "returnByValue": True}, session=sess)["result"][
            "value"
        ]
        page = json.loads(value)
        result.title, result.images, result.counts = page["title"], page["images"], page["counts"]
        for ev in pipe.events:
            method, p = ev.get("method"), ev.get("params", {})
            if method == "Runtime.exceptionThrown":
                d = p.get("exceptionDetails", {})
                result.errors.append("exception: " + d.get("exception", {}).get("description", d.get("text", "")))
            elif method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                args = " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", []))
                result.errors.append(f"console.{p['type']}: {args}")
            elif method == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                e = p["entry"]
                result.errors.append(f"{e.get('source', 'log')}: {e.get('text', '')} {e.get('url', '')}".strip())
        if screenshot is not None:
            metrics = pipe.send("Page.getLayoutMetrics", session=sess)
            size = metrics.get("cssContentSize") or metrics["contentSize"]
            full_h = int(min(max(size["height"], 1), 16000)) if full_page else height
            pipe.send(
                "Emulation.setDeviceMetricsOverride",
                {"width": width, "height": full_h, "deviceScaleFactor": 1, "mobile": False},
                session=sess,
            )
            shot = pipe.send(
                "Page.captureScreenshot", {"format": "png", "captureBeyondViewport": full_page}, session=sess
            )
            screenshot = Path(screenshot)
            screenshot.parent.mkdir(parents=True, exist_ok=True)
            screenshot.write_bytes(base64.b64decode(shot["data"]))
            result.screenshot = screenshot
        try:
            pipe.send("Browser.close")
        except (RuntimeError, TimeoutError, OSError):
            pass
    finally:
        os.close(to_child_w)
        os.close(from_child_r)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        shutil.rmtree(profile, ignore_errors=True)
    return result


def main(argv=None) -> int:
    """``python -m harness.report.browser INDEX.html [--screenshot PNG] [--viewport]``.

    Prints what the browser saw; exits 1 on console errors or broken images.
    (docs/report-screenshot.png is ``--viewport --size 1400x900`` of the report of
    ``samplerbench run configs/quick.yaml``.)
    """
    import argparse

    ap = argparse.ArgumentParser(prog="python -m harness.report.browser", description=main.__doc__.splitlines()[0])
    ap.add_argument("index")
    ap.add_argument("--screenshot", metavar="PNG")
    ap.add_argument("--viewport", action="store_true", help="screenshot the top of the page only (--size)")
    ap.add_argument(
        "--size",
        default="1400x2400",
        metavar="WxH",
        help="window size in CSS pixels (default 1400x2400; the README's screenshot: 1400x900)",
    )
    args = ap.parse_args(argv)
    w, _, h = args.size.partition("x")
    page = check_page(args.index, args.screenshot, full_page=not args.viewport, width=int(w), height=int(h))
    print(f"{page.url}: {len(page.images)} images, {len(page.broken_images)} broken, {len(page.errors)} errors")
    for e in page.errors:
        print(f"  error: {e}")
    for s in page.broken_images:
        print(f"  broken image: {s}")
    if page.screenshot:
        print(f"screenshot: {page.screenshot}")
    return 1 if page.errors or page.broken_images else 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
