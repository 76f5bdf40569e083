"""Run the survey: scenes in worker processes, a timeout each, rows cached by file hash.

Each scene runs in its own ``python -m harness.survey.worker`` process (at most
``workers`` at a time), killed at the scene's timeout, so a hang inside a renderer
becomes a ``timeout`` row and the command goes on.  A finished row is cached under
``OUT/.cache/<key>.json`` with its thumbnails in ``OUT/images/<key>/``; the key hashes
the scene file and every file it names (:func:`harness.survey.files.content_sha256`),
the settings, and the code that computes the row (scene loader, renderers, samplers,
this package), so a rerun recomputes exactly the scenes whose inputs changed.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from harness import store

from .checks import Settings

#: seconds a scene's row may take at 16^2, 4 spp (no references): about ten renders, each
#: well inside the 60 s a load and render must take, most of it Mitsuba compiling its
#: kernels; more samples add time at :data:`SAMPLES_PER_SECOND`, a rate every renderer
#: beats on two loaded cores
BASE_TIMEOUT = 180.0
SAMPLES_PER_SECOND = 50_000
#: columns of scenes.csv, in order (a row has those it measured)
COLUMNS = [
    "scene",
    "status",
    "reason",
    "plugin",
    "embree",
    "mitsuba",
    "mitsuba_xml",
    "approximated",
    "notes",
    "conversion_rel_rmse",
    "conversion_spp",
    "conversion_ok",
    "approximation_rel_rmse",
    "mean_ratio_r",
    "mean_ratio_g",
    "mean_ratio_b",
    "z4_share",
    "agreement_spp",
    "means_ok",
    "agreement_ok",
    "refs",
    "rendertest_embree",
    "rendertest_embree_share",
    "rendertest_mitsuba",
    "rendertest_mitsuba_share",
    "rendertest_xml",
    "rendertest_xml_share",
    "seconds",
    "sha256",
    "file",
    "img_embree",
    "img_mitsuba",
    "img_xml",
    "img_ref",
]


def samples(s: Settings, refs: bool | None = None) -> int:
    """Camera samples one scene's row takes: 3 conversion-check renders, 2 references and,
    with ``refs``, the render tests' 3 renders of :data:`rendertest.SAMPLE_BUDGET`."""
    from .rendertest import SAMPLE_BUDGET

    n = s.size * s.size * (3 * s.check_spp + 2 * s.spp)
    return n + (3 * SAMPLE_BUDGET if (s.refs if refs is None else refs) else 0)


def default_timeout(s: Settings, refs: bool = False) -> float:
    """180 s at 16^2 and 4 spp, plus the samples beyond those at :data:`SAMPLES_PER_SECOND`."""
    extra = max(0, samples(s, refs) - samples(Settings(refs=False)))
    return BASE_TIMEOUT + extra / SAMPLES_PER_SECOND


def code_hash() -> str:
    """The code a row depends on: the renderers' fingerprints (scene loader, samplers,
    renderers) and the modules that measure a row."""
    from harness.run.plan import code_fingerprint

    h = hashlib.sha256()
    for r in ("embree", "mitsuba"):
        h.update(code_fingerprint(r).encode())
    here = Path(__file__).parent
    # the modules that compute a row (not the runner, page or inventory around them)
    for f in [
        here / "checks.py",
        here / "rendertest.py",
        here / "worker.py",
        here.parent / "metrics" / "agreement.py",
        here.parent / "metrics" / "reference.py",
    ]:
        h.update(f.name.encode() + (store.sha256_file(f) or "").encode())
    return h.hexdigest()


def row_key(content_sha: str, settings: Settings, code: str) -> str:
    blob = json.dumps(
        {"v": store.VERSION, "scene": content_sha, "settings": settings.to_dict(), "code": code}, sort_keys=True
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


class Survey:
    """The scenes of one command: ``run()`` fills ``rows`` (one per scene, in order)."""

    def __init__(
        self,
        scenes,
        roots,
        out: Path,
        settings: Settings,
        workers: int = 1,
        timeout: float | None = None,
        progress: bool = True,
        use_cache: bool = True,
    ):
        from .files import content_sha256

        self.out = Path(out)
        self.settings = settings
        self.workers = max(1, int(workers))
        self.timeout = float(timeout) if timeout else None
        self.progress = progress
        self.use_cache = use_cache
        code = code_hash()
        self.items = []
        # names relative to the folder above every root (``scenes/cbox/cbox.xml``,
        # ``tests/scenes/...`` when both folders are named)
        scenes = [Path(f) for f in scenes]
        parents = [Path(roots.get(f, f.parent)).parent for f in scenes]
        base = Path(os.path.commonpath([str(p) for p in parents])) if parents else Path("/")
        for f in scenes:
            sha = content_sha256(f)
            try:
                name = f.relative_to(base).as_posix()
            except ValueError:
                name = f.name
            from .rendertest import reference_files

            refs = settings.refs and reference_files(f) is not None
            self.items.append(
                {
                    "path": f,
                    "name": name,
                    "sha256": sha,
                    "key": row_key(sha, settings, code),
                    "timeout": self.timeout or default_timeout(settings, refs),
                }
            )
        self.rows: list[dict] = [None] * len(self.items)
        self.cached = 0

    def cache_path(self, key: str) -> Path:
        return self.out / ".cache" / f"{key}.json"

    def run(self) -> list[dict]:
        todo = []
        for i, it in enumerate(self.items):
            row = store.read_json(self.cache_path(it["key"])) if self.use_cache else None
            if row is not None:
                self.rows[i] = self._finish(it, row)
                self.cached += 1
            else:
                todo.append(i)
        with _Progress(len(self.items), self.cached, enabled=self.progress) as bar:
            self._run_workers(todo, bar)
        return self.rows

    def _finish(self, it: dict, row: dict) -> dict:
        row = dict(row)
        row.update(scene=it["name"], file=str(it["path"]), sha256=it["sha256"])
        for k in [k for k in row if k.startswith("img_") and row[k]]:
            row[k] = f"images/{it['key']}/{Path(row[k]).name}"
        return row

    def _run_workers(self, todo: list[int], bar) -> None:
        running: dict[int, tuple] = {}
        tmp = Path(tempfile.mkdtemp(prefix=".survey-", dir=self.out))
        queue = list(todo)
        try:
            while queue or running:
                while queue and len(running) < self.workers:
                    i = queue.pop(0)
                    running[i] = self._start(i, tmp)
                    bar.describe(self.items[i]["name"])
                time.sleep(0.05)
                for i in list(running):
                    proc, out, t0 = running[i]
                    elapsed = time.monotonic() - t0
                    limit = self.items[i]["timeout"]
                    if proc.poll() is None and elapsed < limit:
                        continue
                    if proc.poll() is None:
                        _kill(proc)
                        row = {"status": "timeout", "plugin": "", "reason": f"no result within {limit:.0f} s (killed)"}
                    else:
                        row = store.read_json(out)
                        if row is None:
                            err = (proc.stderr.read() if proc.stderr else b"").decode(errors="replace")
                            last = [ln for ln in err.strip().splitlines() if ln.strip()][-1:] or ["no output"]
                            row = {
                                "status": "error",
                                "plugin": "",
                                "reason": f"worker exited with {proc.returncode}: {last[0][:300]}",
                            }
                    if proc.stderr:
                        proc.stderr.close()
                    del running[i]
                    it = self.items[i]
                    if row.get("status") not in ("timeout", "error"):
                        store.write_json_atomic(self.cache_path(it["key"]), row, fsync=False)
                    self.rows[i] = self._finish(it, row)
                    bar.advance()
        finally:
            for proc, _, _ in running.values():
                _kill(proc)
            for f in tmp.glob("*"):
                f.unlink()
            tmp.rmdir()

    def _start(self, i: int, tmp: Path):
        it = self.items[i]
        job = tmp / f"{i}.job.json"
        out = tmp / f"{i}.row.json"
        image_dir = self.out / "images" / it["key"]
        job.write_text(
            json.dumps(
                {
                    "path": str(it["path"]),
                    "settings": self.settings.to_dict(),
                    "image_dir": str(image_dir),
                    "out": str(out),
                }
            )
        )
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        proc = subprocess.Popen(
            [sys.executable, "-m", "harness.survey.worker", str(job)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            env=env,
            start_new_session=True,
        )
        return proc, out, time.monotonic()


def _kill(proc) -> None:
    import signal

    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    proc.wait()


class _Progress:
    """A rich progress bar on a terminal (stderr), silent otherwise."""

    def __init__(self, total: int, done: int, enabled: bool):
        self.total, self.done, self.enabled = total, done, enabled
        self._p = None

    def __enter__(self):
        if self.enabled and sys.stderr.isatty():
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
            )

            self._p = Progress(
                TextColumn("scenes"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("{task.description}"),
                transient=True,
            )
            self._p.__enter__()
            self._task = self._p.add_task("", total=self.total, completed=self.done)
        return self

    def describe(self, text: str) -> None:
        if self._p is not None:
            self._p.update(self._task, description=text)

    def advance(self) -> None:
        if self._p is not None:
            self._p.advance(self._task)

    def __exit__(self, *exc):
        if self._p is not None:
            self._p.__exit__(*exc)
        return False
