"""Assembling the HTML report of one run (see :func:`harness.report.build_report`).

The page is its sections (:mod:`harness.report.sections`, one module each, registered
once in page order); this module holds what they share: the run's data looked up once,
the renders and references read once, pool tasks, plots and the page itself.

Plots are not images: a section hands :meth:`ReportBuilder.plot` the plot's data (a
spec, :mod:`harness.report.plots`), the page carries every spec inline as JSON and
``report.js`` draws them with plotly.js (shipped inside the ``plotly`` wheel, copied
into the run folder), so the page stays offline.  The same specs are written to
``report/plots.json``, which ``samplerbench figures`` draws with matplotlib.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import re
import shutil
import string
from pathlib import Path

import numpy as np

from harness.atomic import write_text

from . import fmt
from .data import Run

_HERE = Path(__file__).parent
REPORT_SUBDIR = "report"
PLOTS_JSON = "plots.json"
FIGURES_DIR = "figures"  # samplerbench figures writes RUN/figures/ (harness.report.figures)
TEX_NAME = "figures.tex"


def plotly_js_path() -> Path:
    """The ``plotly.min.js`` inside the installed ``plotly`` wheel (found without importing plotly)."""
    import importlib.util

    from harness import UserError

    spec = importlib.util.find_spec("plotly")
    if spec is None or not spec.submodule_search_locations:
        raise UserError("the report needs the plotly package (pip install plotly): its plotly.min.js draws the plots")
    p = Path(list(spec.submodule_search_locations)[0]) / "package_data" / "plotly.min.js"
    if not p.is_file():
        raise UserError(f"{p}: plotly.min.js missing from the plotly package; reinstall plotly")
    return p


def plotly_version() -> str:
    from importlib.metadata import version

    return version("plotly")


def json_clean(obj):
    """``obj`` with NaN and infinities as None (JSON null: a gap in a plotted line) and numpy
    scalars as Python numbers."""
    if isinstance(obj, dict):
        return {k: json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_clean(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    return obj


class ReportBuilder:
    """Writes the figures and index.html of one :class:`~harness.report.data.Run`.

    ``submit`` (optional, ``concurrent.futures.Executor.submit``'s signature): a
    section's slow computations (the artifact view's resampling test, the sampler
    view's point sets and discrepancies) run in that pool while this process prepares
    the rest; the page is written when all of them are done.  Without it they run
    here, one after the other.
    """

    def __init__(self, run: Run, submit=None):
        self.run = run
        self._submit = submit
        self._tasks: list = []  # (section id, placeholder, future)
        self._sid = None
        self.res = run.results
        self.conv = run.convergence
        self.out = run.run_dir / REPORT_SUBDIR
        # the config's order (results.csv is sorted by file name)
        self.labels = fmt.config_order(run.labels, run.config.get("samplers"))
        self.renderers = fmt.config_order(run.renderers, run.config.get("renderers"))
        self.scenes = fmt.config_order(run.scenes, run.config.get("scenes"))
        self.spps = run.spps
        self.seed0 = int(self.res["seed"].min()) if len(self.res) else 0
        self._exr_cache: dict[Path, np.ndarray] = {}
        self.notes: list[str] = []
        self.view: dict = {}  # (scene, renderer, label, spp) -> (viewer file, item)
        self.missing = None
        self.plots: dict = {}  # plot id -> spec, in page order
        self.missing_plots: list = []  # (section id, what, why)
        self.page_order: list = []  # the page's section ids (build() sets it)
        self._figs: dict = {}  # plot id -> its <figure> (tasks' plots, placed by {{plot:ID}})
        # the rows of each curve and each render, looked up once: boolean masks over
        # results.csv per lookup were ~10 % of a build (thousands of lookups)
        self._by_label: dict = {}
        self._by_sampler: dict = {}
        self._by_pair = None
        self._curves = None
        self._paths: dict = {}
        res = self.res
        if len(res) and {"scene", "renderer", "label", "sampler"} <= set(res.columns):
            self._by_label = {k: g for k, g in res.groupby(["scene", "renderer", "label"], sort=False)}
            self._by_sampler = {k: g for k, g in res.groupby(["scene", "renderer", "sampler"], sort=False)}
        self._exr: dict = {}
        if len(res) and "exr" in res.columns and not {"path", "image"} & set(res.columns):
            keys = zip(res["scene"], res["renderer"], res["label"], res["spp"].astype(int), res["seed"].astype(int))
            self._exr = {k: v for k, v in zip(keys, res["exr"]) if isinstance(v, str)}

    # -- files --------------------------------------------------------------
    def rel(self, path: Path) -> str:
        """Relative URL of a file of the run folder, as used in index.html."""
        return Path(os.path.relpath(path, self.run.run_dir)).as_posix()

    def exr(self, path: Path) -> np.ndarray:
        from harness.images import read_exr

        if path not in self._exr_cache:
            self._exr_cache[path] = read_exr(path)[0]
        return self._exr_cache[path]

    def image_path(self, scene, renderer, label, spp, seed) -> Path | None:
        """A render's EXR, or None when it is missing or changed since its metrics (not shown)."""
        key = (scene, renderer, label, int(spp), int(seed))
        if key not in self._paths:
            rel = self._exr.get(key)
            p = self.run.run_dir / rel if rel else None
            # the row's file, as RunFolder.image_path finds it first; otherwise its other spellings
            self._paths[key] = (
                p if p is not None and p.exists() else self.run.image_path(scene, renderer, label, spp, seed)
            )
        p = self._paths[key]
        if p is None or (self.missing is not None and self.rel(p) in self.missing.bad_renders):
            return None
        return p

    def reference(self, scene, renderer):
        mean_p, var_p = self.run.reference_paths(scene, renderer)
        mean = self.exr(mean_p) if mean_p else None
        var = self.exr(var_p) if var_p else None
        return mean, var

    def subset(self, scene, renderer, label):
        """results.csv's rows of one curve (by label; by registry sampler name as a fallback)."""
        sel = self._by_label.get((scene, renderer, label))
        if sel is None:  # convergence.csv may name the registry sampler, not the label
            sel = self._by_sampler.get((scene, renderer, label))
        return sel if sel is not None else self.res.iloc[:0]

    def curve_row(self, scene, renderer, label, metric):
        """``(convergence.csv row as a dict, its file line)`` of one curve, or ``(None, None)``."""
        if self._curves is None:
            c = self.conv
            self._curves = {}
            if len(c) and {"scene", "renderer", "label", "metric"} <= set(c.columns):
                for i, row in zip(c.index, c.to_dict("records")):
                    self._curves.setdefault(
                        (row["scene"], row["renderer"], row["label"], row["metric"]), (row, int(i) + 2)
                    )
        return self._curves.get((scene, renderer, label, metric), (None, None))

    def rows_of(self, scene, renderer):
        """results.csv's rows of one (scene, renderer)."""
        if self._by_pair is None:
            res = self.res
            self._by_pair = (
                {k: g for k, g in res.groupby(["scene", "renderer"], sort=False)}
                if len(res) and {"scene", "renderer"} <= set(res.columns)
                else {}
            )
        return self._by_pair.get((scene, renderer), self.res.iloc[:0])

    def metrics_to_plot(self) -> list[str]:
        from .data import METRIC_PREFERENCE

        have = [m for m in dict.fromkeys(self.conv["metric"]) if m in self.res.columns] if "metric" in self.conv else []
        return sorted(
            have, key=lambda m: (METRIC_PREFERENCE.index(m) if m in METRIC_PREFERENCE else len(METRIC_PREFERENCE), m)
        )

    # -- plots ----------------------------------------------------------------
    def plot(self, spec: dict, caption: str = "", cls: str = "conv", page_note: str = "") -> str:
        """Register a plot spec of the current section; returns its ``<figure>`` HTML.

        ``caption`` goes with the spec (``samplerbench figures`` writes it into figures.tex);
        ``page_note`` is for the page only (how to hover, hide).
        """
        from .plots import plain

        spec = dict(spec, section=self._sid)
        if caption:
            spec["caption"] = plain(caption)
        pid = spec["id"]
        self.plots[pid] = spec
        return (
            f'<figure class="{cls}" id="{fmt.e(pid)}"><div class="plot" data-plot="{fmt.e(pid)}" '
            f'data-section="{fmt.e(self._sid)}" role="img" aria-label="{fmt.e(spec.get("title", pid))}"></div>'
            + (
                f"<figcaption>{caption}{' ' + page_note if page_note else ''}</figcaption>"
                if caption or page_note
                else ""
            )
            + "</figure>"
        )

    def plot_missing(self, what: str, why: str) -> None:
        """Say that a plot of the current section is not drawn, and why (shown in the page)."""
        self.missing_plots.append((self._sid, what, why))

    def colors(self) -> dict:
        from .plots import color_for

        return {lab: color_for(self.labels, lab) for lab in self.labels}

    # -- build ----------------------------------------------------------------
    def build(self) -> Path:
        from .sections import build_order, page_sections

        if self.out.exists():
            shutil.rmtree(self.out)  # the report folder is ours; stale files must not linger
        self.out.mkdir(parents=True)
        from .missing import find_missing

        self.missing = find_missing(self.run)
        page = page_sections(self)
        self.page_order = [s.ID for s in page]
        content = {s.ID: self._section(s) for s in build_order(page)}
        sections = self._finish_tasks([(s.ID, s.TITLE, content[s.ID]) for s in page])
        sections = [(sid, title, self._missing_plots_html(sid) + body) for sid, title, body in sections]
        nav = " · ".join(f'<a href="#{sid}">{fmt.e(title)}</a>' for sid, title, _ in sections)
        body = "\n".join(
            f'<section id="{sid}"><h2>{fmt.e(title)}</h2>\n{fmt.lazy(content)}</section>'
            for sid, title, content in sections
        )
        js = self.out / f"plotly-{plotly_version()}.min.js"
        shutil.copyfile(plotly_js_path(), js)
        plots = json_clean({"colors": self.colors(), "renderers": self.renderers, "plots": self.plots})
        write_text(self.out / PLOTS_JSON, json.dumps(plots, separators=(",", ":"), allow_nan=False), fsync=False)
        template = string.Template((_HERE / "template.html").read_text())
        from .viewer import colormap_lut

        name = self.run.config.get("experiment") or self.run.config.get("name") or self.run.run_dir.parent.name
        page = template.substitute(
            title=fmt.e(f"samplerbench · {name} · {self.run.run_dir.name}"),
            css=(_HERE / "style.css").read_text(),
            header=self.header_html(name),
            nav=nav,
            body=body,
            lut=fmt.e(json.dumps(colormap_lut(), separators=(",", ":"))),
            plotly=self.rel(js),
            # inline JSON: '</' cannot end the script element early
            plots=json.dumps(plots, separators=(",", ":"), allow_nan=False).replace("</", "<\\/"),
            script=(_HERE / "report.js").read_text(),
            footer=fmt.e(
                f"generated {_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M UTC} "
                f"by samplerbench {self.run.versions()['samplerbench']}"
            ),
        )
        index = self.run.run_dir / "index.html"
        write_text(index, page, fsync=False)
        return index

    def _section(self, section) -> str:
        """One section's HTML; a failing section becomes a visible note, not a lost report.

        The report runs at the end of ``samplerbench run``, after the CSVs are written: a
        bug in one section must not hide the others.  The failure is also warned about
        (and the tests assert that no section failed).
        """
        self._sid = section.ID
        try:
            return section.build(self)
        except Exception as exc:  # noqa: BLE001 - reported in the page and as a warning
            return self._failed(section.ID, exc)

    @staticmethod
    def _failed(sid, exc) -> str:
        import warnings

        warnings.warn(f"report section {sid!r} failed: {type(exc).__name__}: {exc}", stacklevel=3)
        return f'<p class="warn section-failed">This section failed: {fmt.e(type(exc).__name__)}: {fmt.e(exc)}</p>'

    def task(self, fn, *args) -> str:
        """``fn(*args)`` (module-level; returns ``(html, [plot specs])``): now, or in the pool.

        Returns the HTML (its plots registered with the current section), or a
        placeholder that :meth:`_finish_tasks` replaces with it.
        """
        if self._submit is None:
            html_text, specs = fn(*args)
            return self._place(html_text, specs, self._sid)
        token = f"\x00task-{len(self._tasks)}\x00"
        self._tasks.append((self._sid, token, self._submit(fn, *args)))
        # keep the page order of the plots: reserve the ids' slots when the result comes
        return token

    def _place(self, html_text: str, specs, sid) -> str:
        """Register a task's plots with its section; its HTML (or the section's) names
        where each goes as ``{{plot:ID}}``, filled in by :meth:`_finish_tasks`."""
        sid_before, self._sid = self._sid, sid
        try:
            for s in specs or []:
                self._figs[s["id"]] = self.plot(s, s.pop("_caption", ""), s.pop("_class", "conv"))
        finally:
            self._sid = sid_before
        return html_text

    def _finish_tasks(self, sections):
        """Wait for the pool's tasks; put their HTML in place, fail the sections of failed ones."""
        results, failed = {}, {}
        for sid, token, fut in self._tasks:
            try:
                html_text, specs = fut.result()
                results[token] = self._place(html_text, specs, sid)
            except Exception as exc:  # noqa: BLE001 - the section shows it, as when drawn here
                failed.setdefault(sid, exc)
        self._tasks.clear()
        # plots in page order (a pool's results arrive in task order)
        order = {sid: i for i, (sid, _, _) in enumerate(sections)}
        self.plots = dict(sorted(self.plots.items(), key=lambda kv: order.get(kv[1]["section"], len(order))))
        out = []
        for sid, title, content in sections:
            if sid in failed:
                content = self._failed(sid, failed[sid])
                self.plots = {k: v for k, v in self.plots.items() if v["section"] != sid}
            elif "\x00task-" in content:
                content = re.sub("\x00task-[0-9]+\x00", lambda m: results.get(m.group(0), ""), content)
            content = re.sub(r"\{\{plot:([^}]+)\}\}", lambda m: self._figs.get(m.group(1), ""), content)
            out.append((sid, title, content))
        return out

    def _missing_plots_html(self, sid) -> str:
        items = [(what, why) for s, what, why in self.missing_plots if s == sid]
        if not items:
            return ""
        lis = "".join(f"<li><b>{fmt.e(what)}</b>: {fmt.e(why)}</li>" for what, why in items)
        return (
            f'<div class="missing-report missing-plots"><b>Plots not drawn</b> (the run folder lacks '
            f"their data):<ul>{lis}</ul></div>"
        )

    def header_html(self, name) -> str:
        v = self.run.versions()
        rv = ", ".join(f"{fmt.e(k)} {fmt.e(x or '?')}" for k, x in v["renderers"].items())
        links = [
            f'<a href="{p}">{p}</a>'
            for p in ("results.csv", "convergence.csv", "reference_agreement.csv", "config.yaml", "machine.json")
            if (self.run.run_dir / p).exists()
        ]

        tex = self.run.run_dir / FIGURES_DIR / TEX_NAME
        if tex.is_file():
            links.append(f'<a href="{FIGURES_DIR}/">paper figures</a> (<a href="{self.rel(tex)}">{TEX_NAME}</a>)')
        m = self.run.machine or {}
        git = m.get("git")
        commit = m.get("git_commit") or m.get("commit") or (git.get("commit") if isinstance(git, dict) else git)
        facts = [
            f"<b>{fmt.e(name)}</b> run <code>{fmt.e(self.run.run_dir.name)}</code>",
            f"{len(self.res)} renders, {len(self.conv)} curves",
            f"scenes: {fmt.e(', '.join(self.scenes))}",
            f"renderers: {rv}",
            f"samplerbench {fmt.e(v['samplerbench'])}",
        ]
        if commit:
            facts.append(f"commit <code>{fmt.e(str(commit)[:12])}</code>")
        ref = self.run.config.get("reference") if isinstance(self.run.config.get("reference"), dict) else {}
        if ref.get("spp"):
            facts.append(
                f"references: {fmt.e(ref['spp'])} spp"
                + (f" in {fmt.e(ref['batches'])} batches" if ref.get("batches") else "")
            )
        desc = self.run.config.get("description")
        head = f'<p class="desc">{fmt.e(desc)}</p>' if desc else ""
        return head + "<p>" + " · ".join(facts) + "</p><p>files: " + " · ".join(links) + "</p>"
