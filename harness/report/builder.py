"""Assembling the HTML report of one run (see :func:`harness.report.build_report`)."""
from __future__ import annotations

import datetime as _dt
import html
import json
import os
import re
import shutil
import string
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from harness.atomic import write_text
from harness.images import srgb_encode as srgb
from harness.values import to_float

from . import images as imgs
from . import integrands
from . import plots
from . import viewer
from .data import METRIC_PREFERENCE, Run

_HERE = Path(__file__).parent
MAX_GRID_COLUMNS = 5     # spp columns of the image grid (more would not fit a screen)
MAX_VIEW_SPP = 1024      # points drawn in one pixel's scatter
LAG_BLOCK = 16           # pixels per side of the block whose neighbours are paired
LAG_SAMPLES = 8          # sample indices paired per pixel
HIGH_DIMS = (10, 11)     # a pair deep in the path (bounce dims): where Halton's large primes correlate
REPORT_SUBDIR = "report"
_SUB = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _slug(*parts) -> str:
    return "-".join(re.sub(r"[^A-Za-z0-9_.]+", "_", str(p)) for p in parts)


def _fmt(v, spec=".3g", none="—") -> str:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return none
    if not np.isfinite(f):
        return none
    return format(f, spec).replace("-", "−")


def _interval(lo, hi, spec="+.2f") -> str:
    if not (np.isfinite(_num(lo)) and np.isfinite(_num(hi))):
        return "—"
    return f"[{_fmt(lo, spec)}, {_fmt(hi, spec)}]"


def _alpha_text() -> str:
    from harness.metrics import artifacts

    return f"{artifacts.ALPHA:g} per statistic (Monte Carlo test, {artifacts.N_NULL} resamples)"


def _config_order(values: list, entries) -> list:
    """``values`` in the order the config lists them (by label or name); others after."""
    names = []
    for x in entries if isinstance(entries, list) else []:
        names.append(str(x.get("label") or x.get("name")) if isinstance(x, dict) else str(x))
    return sorted(values, key=lambda v: names.index(v) if v in names else len(names))


def _lazy(html_text: str) -> str:
    """Every ``<img>`` lazy-loaded and decoded off the main thread (the page has hundreds)."""
    return html_text.replace("<img ", '<img loading="lazy" decoding="async" ')


def _text(v) -> str:
    return "" if v is None or (isinstance(v, float) and not np.isfinite(v)) else str(v)


def _verdict_class(verdict: str) -> str:
    v = verdict.lower()
    for key, cls in (("pre-asymptotic", "pre"), ("slower", "bad"), ("fail", "bad"), ("differ", "bad"), ("worse", "bad"),
                     ("faster", "fast"), ("better", "fast"), ("no expectation", "none"), ("expected", "good"),
                     ("agree", "good"), ("pass", "good")):
        if key in v:
            return cls
    return "none"


def _theory(lo, hi) -> str:
    if np.isfinite(_num(lo)) and np.isfinite(_num(hi)) and abs(_num(lo) - _num(hi)) < 1e-12:
        return _fmt(lo, "+.2f")
    return _interval(lo, hi)


def _slope_ci(c) -> str:
    if not np.isfinite(_num(c.get("slope"))):
        return "—"
    ci = _interval(c.get("slope_lo"), c.get("slope_hi"))
    return _fmt(c.get("slope"), "+.2f") + ("" if ci == "—" else f" {ci}")


def _rate(v) -> str:
    f = _num(v)
    if not np.isfinite(f):
        return "—"
    for div, unit in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if f >= div:
            return f"{f / div:.3g} {unit}"
    return f"{f:.3g}"


def _v(v) -> str:
    """A cell's sort key (``data-v``): the number, or empty."""
    f = _num(v)
    return repr(f) if np.isfinite(f) else ""


_num = to_float


#: Cyclic-GC settings while figures are drawn: matplotlib allocates many short-lived
#: cycles, and in a process that also holds Dr.Jit, numba and the run's data every
#: collection walked all of it (quick.yaml in one process: 929 collections, 1.2 s).
FIGURE_GC_THRESHOLD = (50000, 20, 100)


def _figure_gc():
    """Freeze what the process holds now and collect less often; returns an undo."""
    import gc

    old = gc.get_threshold()
    gc.freeze()
    gc.set_threshold(*FIGURE_GC_THRESHOLD)

    def undo():
        gc.set_threshold(*old)
        gc.unfreeze()
    return undo


_GC_SET = []   # this process has the figure settings (a build runs here, or a pool worker)


def _in_worker():
    # a pool worker keeps the settings: it only draws from here on
    if not _GC_SET:
        _figure_gc()
        _GC_SET.append(True)


def _figure_task(fn, *args) -> str:
    """Draw one figure (a :mod:`plots` function writing its file); no HTML of its own."""
    _in_worker()
    fn(*args)
    return ""


class ReportBuilder:
    """Writes the figures and index.html of one :class:`~harness.report.data.Run`.

    ``submit`` (optional, ``concurrent.futures.Executor.submit``'s signature): figures
    (and the sampler view's point sets) are drawn by that pool while this process
    prepares the rest; the page is written when all of them are done.  Matplotlib is
    ~85 % of a build, and the figures are independent.  Without it they are drawn
    here, one after the other.
    """

    def __init__(self, run: Run, submit=None):
        self.run = run
        self._submit = submit
        self._tasks: list = []        # (section id, placeholder, future)
        self._sid = None
        self.res = run.results
        self.conv = run.convergence
        self.out = run.run_dir / REPORT_SUBDIR
        # the config's order (results.csv is sorted by file name)
        self.labels = _config_order(run.labels, run.config.get("samplers"))
        self.renderers = _config_order(run.renderers, run.config.get("renderers"))
        self.scenes = _config_order(run.scenes, run.config.get("scenes"))
        self.spps = run.spps
        self.seed0 = int(self.res["seed"].min()) if len(self.res) else 0
        self._exr_cache: dict[Path, np.ndarray] = {}
        self.notes: list[str] = []
        self.view: dict = {}          # (scene, renderer, label, spp) -> (viewer file, item)
        self.missing = None
        # the rows of each curve and each render, looked up once: boolean masks over
        # results.csv per lookup were ~10 % of a build (thousands of lookups)
        self._by_label: dict = {}
        self._by_sampler: dict = {}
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
            self._paths[key] = p if p is not None and p.exists() else self.run.image_path(scene, renderer, label,
                                                                                           spp, seed)
        p = self._paths[key]
        if p is None or (self.missing is not None and self.rel(p) in self.missing.bad_renders):
            return None
        return p

    def reference(self, scene, renderer):
        mean_p, var_p = self.run.reference_paths(scene, renderer)
        mean = self.exr(mean_p) if mean_p else None
        var = self.exr(var_p) if var_p else None
        return mean, var

    # -- build ----------------------------------------------------------------
    def build(self) -> Path:
        if _GC_SET:
            return self._build()
        undo = _figure_gc()
        _GC_SET.append(True)
        try:
            return self._build()
        finally:
            _GC_SET.clear()
            undo()

    def _build(self) -> Path:
        if self.out.exists():
            shutil.rmtree(self.out)  # the report folder is ours; stale figures must not linger
        self.out.mkdir(parents=True)
        from .missing import find_missing

        self.missing = find_missing(self.run)
        page = [("headline", "Headline", self.headline_section),
                ("summary", "Summary", self.summary_section),
                ("convergence", "Convergence", self.convergence_section),
                ("images", "Images", self.images_section),
                ("artifacts", "Artifacts", self.artifacts_section),
                ("samplers", "Samplers", self.samplers_section),
                ("agreement", "Cross-renderer agreement", self.agreement_section)]
        if self.lecture_samplers():
            page.insert(2, ("lecture", "The lecture's figure", self.lecture_section))
        page += integrands.page_entries(self)  # analytic renders: the Koksma–Hlawka section
        # built longest tasks first (a pool then ends evenly), shown in page order; the
        # headline last: it links its cells to the viewer groups the image grid writes
        order = ("samplers", "artifacts", "convergence", "lecture", "images", "summary", "agreement",
                 "integrands", "headline")
        content = {sid: self._section(sid, fn) for sid, fn in
                   sorted(((sid, fn) for sid, _, fn in page),
                          key=lambda t: order.index(t[0]) if t[0] in order else -1)}
        sections = self._finish_tasks([(sid, title, content[sid]) for sid, title, _ in page])
        nav = " · ".join(f'<a href="#{sid}">{_e(title)}</a>' for sid, title, _ in sections)
        body = "\n".join(f'<section id="{sid}"><h2>{_e(title)}</h2>\n{_lazy(content)}</section>'
                         for sid, title, content in sections)
        template = string.Template((_HERE / "template.html").read_text())
        from .viewer import colormap_lut

        name = self.run.config.get("experiment") or self.run.config.get("name") or self.run.run_dir.parent.name
        page = template.substitute(
            title=_e(f"samplerbench · {name} · {self.run.run_dir.name}"),
            css=(_HERE / "style.css").read_text(),
            header=self.header_html(name),
            nav=nav,
            body=body,
            lut=_e(json.dumps(colormap_lut(), separators=(",", ":"))),
            script=(_HERE / "report.js").read_text(),
            footer=_e(f"generated {_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M UTC} "
                      f"by samplerbench {self.run.versions()['samplerbench']}"),
        )
        index = self.run.run_dir / "index.html"
        write_text(index, page, fsync=False)
        return index

    def _section(self, sid, fn) -> str:
        """One section's HTML; a failing section becomes a visible note, not a lost report.

        The report runs at the end of ``samplerbench run``, after the CSVs are written: a
        bug in one figure must not hide the others.  The failure is also warned about
        (and the tests assert that no section failed).
        """
        self._sid = sid
        try:
            return fn()
        except Exception as exc:  # noqa: BLE001 - reported in the page and as a warning
            return self._failed(sid, exc)

    @staticmethod
    def _failed(sid, exc) -> str:
        import warnings

        warnings.warn(f"report section {sid!r} failed: {type(exc).__name__}: {exc}", stacklevel=3)
        return f'<p class="warn section-failed">This section failed: {_e(type(exc).__name__)}: {_e(exc)}</p>'

    def _task(self, fn, *args) -> str:
        """``fn(*args)`` (module-level, returns an HTML string): now, or in the pool.

        Returns the HTML, or a placeholder that :meth:`_finish_tasks` replaces with it.
        """
        if self._submit is None:
            return fn(*args)
        token = f"\x00task-{len(self._tasks)}\x00"
        self._tasks.append((self._sid, token, self._submit(fn, *args)))
        return token

    def _figure(self, fn, *args) -> None:
        """Draw a figure with a :mod:`plots` function (its path is the first argument)."""
        self._task(_figure_task, fn, *args)

    def _finish_tasks(self, sections):
        """Wait for the pool's tasks; put their HTML in place, fail the sections of failed ones."""
        results, failed = {}, {}
        for sid, token, fut in self._tasks:
            try:
                results[token] = fut.result()
            except Exception as exc:  # noqa: BLE001 - the section shows it, as when drawn here
                failed.setdefault(sid, exc)
        self._tasks.clear()
        out = []
        for sid, title, content in sections:
            if sid in failed:
                content = self._failed(sid, failed[sid])
            elif "\x00task-" in content:
                content = re.sub("\x00task-[0-9]+\x00", lambda m: results[m.group(0)], content)
            out.append((sid, title, content))
        return out

    def header_html(self, name) -> str:
        v = self.run.versions()
        rv = ", ".join(f"{_e(k)} {_e(x or '?')}" for k, x in v["renderers"].items())
        links = [f'<a href="{p}">{p}</a>' for p in ("results.csv", "convergence.csv", "reference_agreement.csv",
                                                    "config.yaml", "machine.json")
                 if (self.run.run_dir / p).exists()]
        m = self.run.machine or {}
        git = m.get("git")
        commit = m.get("git_commit") or m.get("commit") or (git.get("commit") if isinstance(git, dict) else git)
        facts = [f"<b>{_e(name)}</b> run <code>{_e(self.run.run_dir.name)}</code>",
                 f"{len(self.res)} renders, {len(self.conv)} curves",
                 f"scenes: {_e(', '.join(self.scenes))}",
                 f"renderers: {rv}",
                 f"samplerbench {_e(v['samplerbench'])}"]
        if commit:
            facts.append(f"commit <code>{_e(str(commit)[:12])}</code>")
        ref = self.run.config.get("reference") if isinstance(self.run.config.get("reference"), dict) else {}
        if ref.get("spp"):
            facts.append(f"references: {_e(ref['spp'])} spp"
                         + (f" in {_e(ref['batches'])} batches" if ref.get("batches") else ""))
        desc = self.run.config.get("description")
        head = f"<p class=\"desc\">{_e(desc)}</p>" if desc else ""
        return head + "<p>" + " · ".join(facts) + "</p><p>files: " + " · ".join(links) + "</p>"

    # -- headline ---------------------------------------------------------------
    def headline_section(self) -> str:
        """Each sampler against random at the top spp (headline.csv), as a heat map and in words."""
        from . import headline as hl

        table = hl.write_headline(self.run)
        parts = [self.missing_html()]
        if not len(table):
            return "".join(parts) + "<p>No renders with an error metric: nothing to compare.</p>"
        metric = str(table["metric"].iloc[0])
        lines = [f"<li>{_e(hl.conclusion(sc, table[table['scene'] == sc]))}</li>" for sc in self.scenes
                 if (table["scene"] == sc).any()]
        view = {(sc, r, lab): self.view[(sc, r, lab, n)] for (sc, r, lab, n) in
                zip(table["scene"], table["renderer"], table["sampler"], table["spp"])
                if (sc, r, lab, n) in self.view}
        spp = sorted(set(int(n) for n in table["spp"]))
        basis = set(table["speedup_basis"].dropna())
        src = set(table["ratio_source"].dropna()) - {"baseline", "none"}
        parts.append(f'<ul class="concl">{"".join(lines)}</ul>')
        parts.append(hl.heatmap_html(table, self.scenes, self.renderers, self.labels, view))
        seeds = "the seeds' means at that spp (delta-method interval, Welch degrees of freedom)"
        how = ("the fitter's joint fit of both curves (convergence.csv)" if src == {"convergence.csv"} else
               "the fitter's joint fit of both curves (convergence.csv), otherwise " + seeds
               if "convergence.csv" in src else seeds)
        fit = ("random's fitted MSE slope" if basis == {"fit"} else
               "MSE ∝ 1/N, the closed form for independent samples (one spp level: no fit)"
               if basis == {"theory"} else "random's fitted slope, or 1/N where it has no fit")
        parts.append(
            f'<p class="caption">At {"/".join(map(str, spp))} spp, {_e(metric)}: MSE ratio to random from '
            f'{how}; equal-error speed-up = ratio<sup>1/b</sup> with b {fit} (how many times more samples '
            f'random needs for this error; 95 % interval propagates the ratio\'s and the slope\'s); equal-time '
            f'speed-up = random\'s render seconds at that sample count (a line through its measured times) '
            f'over this sampler\'s. Rank 1 = largest equal-time speed-up. One test sets both the sentences '
            f'and the upright cells: the ratio\'s 95 % interval below (better) or above (worse) 1; fixed and '
            f'seed-independent samplers have no seed interval (docs/METHODS.md). All numbers: '
            f'<a href="headline.csv">headline.csv</a>.</p>')
        from harness.machine import busy_warning

        busy = busy_warning(self.run.machine or {})
        if busy:   # equal-time speed-ups are render-time ratios: say when others shared the cores
            parts.append(f'<p class="caption busy"><strong>Timing:</strong> {_e(busy[0].upper() + busy[1:])}.</p>')
        return "".join(parts)

    def missing_html(self) -> str:
        m = self.missing
        if not m:
            return ""
        titles = {"rows": "renders of the config without a results row",
                  "renders": "render files missing or changed", "references": "references missing",
                  "curves": "convergence curves missing"}
        body = "".join(f"<h3>{_e(titles[k])}</h3><ul>{''.join(f'<li>{_e(x)}</li>' for x in v[:20])}"
                       f"{f'<li>… {len(v) - 20} more</li>' if len(v) > 20 else ''}</ul>"
                       for k, v in m.items() if v)
        return (f'<div class="missing-report" id="missing"><b>This run folder is incomplete</b>: the report '
                f'shows what is there; figures and numbers that need what is missing are left out, not taken '
                f'from an earlier build.{body}</div>')

    # -- summary ----------------------------------------------------------------
    def _subset(self, scene, renderer, label):
        sel = self._by_label.get((scene, renderer, label))
        if sel is None:  # convergence.csv may name the registry sampler, not the label
            sel = self._by_sampler.get((scene, renderer, label))
        return sel if sel is not None else self.res.iloc[:0]

    def summary_section(self) -> str:
        head = ("<tr><th>scene</th><th>renderer</th><th>sampler</th><th>metric</th>"
                "<th>slope [95% CI]</th><th>theory</th><th>verdict</th><th>artifacts</th>"
                "<th>RMSE @ N<sub>max</sub></th><th>SSIM @ N<sub>max</sub></th><th>N<sub>max</sub></th>"
                "<th>samples / s</th></tr>")
        rows = []
        prev = None
        for _, c in self.conv.iterrows():
            group = (c["scene"], c["renderer"], c["label"])
            first = group != prev
            prev = group
            sub = self._subset(c["scene"], c["renderer"], c["label"])
            nmax = int(sub["spp"].max()) if len(sub) else None
            top = sub[sub["spp"] == nmax] if nmax else sub
            rmse = top["rmse"].mean() if "rmse" in top else np.nan
            ssim = top["ssim"].mean() if "ssim" in top else np.nan
            sps = sub["samples_per_second"].median() if "samples_per_second" in sub else np.nan
            flags = []
            if bool(c.get("artifact_flag", False)):
                flags.append('<span class="flag">⚑ structured error</span>')
            if "reference_noise_flag" in sub and sub["reference_noise_flag"].any():
                flags.append('<span class="warn">reference noise</span>')
            if "nan_count" in sub and sub["nan_count"].fillna(0).sum() > 0:
                flags.append(f'<span class="warn">{int(sub["nan_count"].sum())} NaN</span>')
            verdict = str(c.get("verdict", ""))
            rows.append(
                f'<tr class="curve{" first" if first else ""}" data-scene="{_e(c["scene"])}" data-renderer="{_e(c["renderer"])}" '
                f'data-sampler="{_e(c["label"])}" data-metric="{_e(c["metric"])}" '
                f'data-verdict="{_e(verdict or "—")}">'
                f'<td>{_e(c["scene"])}</td><td>{_e(c["renderer"])}</td><td>{_e(c["label"])}</td>'
                f'<td>{_e(c["metric"])}</td>'
                f'<td class="num" data-v="{_v(c.get("slope"))}"><a href="#conv-{_slug(c["scene"], c["metric"])}" '
                f'title="convergence plot">{_slope_ci(c)}</a></td>'
                f'<td class="num" title="{_e(_text(c.get("citation")))}" data-v="{_v(c.get("expected_lo"))}">'
                f'{_theory(c.get("expected_lo"), c.get("expected_hi"))}</td>'
                f'<td class="verdict v-{_verdict_class(verdict)}" title="{_e(_text(c.get("note")))}">'
                f'{_e(verdict or "—")}</td>'
                f'<td>{" ".join(flags) or "—"}</td>'
                f'<td class="num" data-v="{_v(rmse)}">{_fmt(rmse, ".3g")}</td>'
                f'<td class="num" data-v="{_v(ssim)}">{_fmt(ssim, ".4f")}</td>'
                f'<td class="num" data-v="{_v(nmax)}">{nmax if nmax else "—"}</td>'
                f'<td class="num" data-v="{_v(sps)}">{_rate(sps)}</td></tr>')
        legend = ("<p class=\"caption\">Slope: least-squares slope of log error against log spp with its "
                  "95% confidence interval across seeds; theory: the rate range the sampler is expected to "
                  "reach for this metric; ⚑: the error image is structured (its statistic lies outside the "
                  "shuffled-pixel null, see <a href=\"#artifacts\">Artifacts</a>). RMSE and SSIM are means "
                  "over seeds at the highest spp; samples/s is the median over the curve's renders.</p>")
        from harness.metrics.error import skipped_note
        note = skipped_note(self.res)      # metrics the config computed at some levels only
        if note:
            legend += f'<p class="caption" id="metrics-skipped">{_e(note)}</p>'
        metrics = self.metrics_to_plot()
        default = metrics[0] if metrics else ""
        return (f'<div id="summary-filters"></div>'
                f'<table class="summary" data-default-metric="{_e(default)}"><thead>{head}</thead>'
                f'<tbody>{"".join(rows)}</tbody></table>'
                + legend + '<p class="caption">Click a column to sort; the filters above choose '
                f'the rows (by default one metric, {_e(default)}; the others through the metric filter).</p>')

    # -- convergence --------------------------------------------------------------
    def metrics_to_plot(self) -> list[str]:
        have = [m for m in dict.fromkeys(self.conv["metric"]) if m in self.res.columns] \
            if "metric" in self.conv else []
        return sorted(have, key=lambda m: (METRIC_PREFERENCE.index(m) if m in METRIC_PREFERENCE
                                           else len(METRIC_PREFERENCE), m))

    #: metric -> (measured column, corrected column): their difference is the reference's noise
    _FLOOR_COLUMNS = {"mse": ("mse", "mse_corrected"), "mse_corrected": ("mse", "mse_corrected"),
                      "rmse": ("mse", "mse_corrected"), "rmse_corrected": ("mse", "mse_corrected"),
                      "relmse": ("relmse", "relmse_corrected"), "relmse_corrected": ("relmse", "relmse_corrected")}

    def noise_floor(self, scene, renderer, metric) -> float | None:
        """The part of ``metric`` the reference's own noise contributes (a line on the plot).

        Taken from the rows, as the fitter takes its floor (:mod:`harness.stats.convergence`):
        the median over the curve's rows of measured minus corrected value, so the line is
        the floor the rows were corrected by (relMSE: the odd-batch half reference's
        denominator, :func:`harness.metrics.error.relmse_columns`).  Rows without the
        corrected column: the reference's mean variance of the mean (MSE metrics only).
        """
        cols = self._FLOOR_COLUMNS.get(metric)
        if cols is None:
            return None
        sub = self.res[(self.res["scene"] == scene) & (self.res["renderer"] == renderer)]
        v = None
        if len(sub) and all(c in sub.columns for c in cols):
            d = (sub[cols[0]].astype(float) - sub[cols[1]].astype(float)).to_numpy()
            d = d[np.isfinite(d)]
            v = float(np.median(d)) if d.size else None
        elif cols[0] == "mse":
            _, var = self.reference(scene, renderer)
            v = float(np.mean(np.nan_to_num(var))) if var is not None else None
        if v is None or not v > 0:
            return None
        return float(np.sqrt(v)) if metric.startswith("rmse") else v

    def convergence_section(self) -> str:
        parts = []
        metrics = self.metrics_to_plot()
        if not metrics:
            return "<p>No convergence curves (convergence.csv is empty).</p>"
        for scene in self.scenes:
            figs = []
            for metric in metrics:
                curves = []
                for renderer in self.renderers:
                    for label in self.labels:
                        sub = self._subset(scene, renderer, label)
                        if not len(sub) or metric not in sub:
                            continue
                        # geometric statistics: the natural centre and spread on a log axis
                        vals = sub[["spp", metric]].copy()
                        vals = vals[np.isfinite(vals[metric]) & (vals[metric] > 0)]
                        if not len(vals):
                            continue
                        lg = np.log(vals[metric]).groupby(vals["spp"])
                        mu, sd = lg.mean(), lg.std(ddof=1).fillna(0.0)
                        mean = np.exp(mu)
                        c = self.conv
                        crow = c[(c["scene"] == scene) & (c["renderer"] == renderer)
                                 & (c["label"] == label)
                                 & (c["metric"] == metric)]
                        curves.append(dict(renderer=renderer, label=label, spp=mean.index.values,
                                           mean=mean.values, lo=np.exp(mu - sd).values, hi=np.exp(mu + sd).values,
                                           slope=_num(crow["slope"].iloc[0]) if len(crow) else None))
                if not curves:
                    continue
                floors = {r: self.noise_floor(scene, r, metric) for r in self.renderers}
                path = self.out / f"convergence-{_slug(scene, metric)}.svg"
                if len(self.spps) == 1:
                    self._figure(plots.level_plot, path, scene, metric, self.spps[0], curves, self.labels,
                                 self.renderers, floors)
                else:
                    self._figure(plots.convergence_plot, path, scene, metric, curves, self.labels,
                                 self.renderers, floors)
                rend = _e(", ".join(self.renderers))
                corr = (" Non-positive corrected values (a render closer to the truth than the reference "
                        "can resolve) are left out of the means." if metric.endswith("_corrected") else "")
                what = (f"one spp level, so no slopes: the samplers compared at equal cost (markers: {rend})"
                        if len(self.spps) == 1 else
                        f"line styles are the renderers ({rend}), grey dashed lines the theory rates")
                figs.append(f'<figure class="conv" id="conv-{_slug(scene, metric)}">'
                            f'<img src="{self.rel(path)}" alt="{_e(scene)} {_e(metric)} convergence">'
                            f'<figcaption>{_e(scene)}: {_e(metric)}, geometric mean over seeds with ×/÷ one '
                            f'geometric s.d. bars; {what}; black lines the reference-noise floor (the error '
                            f'the reference itself contributes).{corr}</figcaption></figure>')
            eff = self.efficiency_figure(scene, metrics[0])
            if eff:
                figs.insert(1, eff)
            parts.append(f'<h3>{_e(scene)}</h3><div class="figrow">{"".join(figs)}</div>')
        return "\n".join(parts)

    def efficiency_figure(self, scene, metric) -> str:
        """Error against render seconds (medians over seeds per level), both renderers."""
        if "render_seconds" not in self.res.columns or metric not in self.res.columns:
            return ""
        curves = []
        for renderer in self.renderers:
            for label in self.labels:
                sub = self._subset(scene, renderer, label)
                sub = sub[np.isfinite(sub[metric]) & (sub[metric] > 0) & (sub["render_seconds"] > 0)]
                if not len(sub):
                    continue
                g = sub.groupby("spp")
                err = np.exp(np.log(sub[metric]).groupby(sub["spp"]).mean())
                curves.append(dict(renderer=renderer, label=label, seconds=g["render_seconds"].median().values,
                                   error=err.values, spp=err.index.values))
        if not curves:
            return ""
        path = self.out / f"efficiency-{_slug(scene, metric)}.svg"
        self._figure(plots.efficiency_plot, path, scene, metric, curves, self.labels, self.renderers)
        return (f'<figure class="conv" id="eff-{_slug(scene, metric)}"><img src="{self.rel(path)}" '
                f'alt="{_e(scene)} {_e(metric)} against render time">'
                f'<figcaption>{_e(scene)}: {_e(metric)} against render seconds (median over seeds per spp '
                f'level, geometric mean error): lower-left is better; a sampler that costs more per sample '
                f'moves right. Render times are wall-clock seconds of each render on the run\'s machine.'
                f'</figcaption></figure>')

    # -- images -------------------------------------------------------------------
    def grid_spps(self) -> list[int]:
        s = self.spps
        if len(s) <= MAX_GRID_COLUMNS:
            return s
        idx = np.unique(np.round(np.linspace(0, len(s) - 1, MAX_GRID_COLUMNS)).astype(int))
        return [s[i] for i in idx]

    def images_section(self) -> str:
        parts = []
        spps = self.grid_spps()
        bar = imgs.colorbar_png(self.out / "colorbar.png")
        for scene in self.scenes:
            for renderer in self.renderers:
                ref, _ = self.reference(scene, renderer)
                paths = {(lab, n): self.image_path(scene, renderer, lab, n, self.seed0)
                         for lab in self.labels for n in spps}
                paths = {k: p for k, p in paths.items() if p is not None}
                if not paths:
                    continue
                base = ref if ref is not None else self.exr(paths[max(paths, key=lambda k: k[1])])
                exposure = imgs.auto_exposure(base)
                cy, cx, cs = imgs.crop_window(base)
                # thumbnails as large as the row allows: fewer spp columns, bigger images
                th = int(np.clip((1230 / len(spps) - 12) / 3, 78, 170))
                up = max(1, -(-th // cs))
                ts = f' style="width:{th}px;height:{th}px"'
                tag = _slug(scene, renderer)
                errs = {}
                if ref is not None:
                    for k, p in paths.items():
                        errs[k] = imgs.signed_error(self.exr(p), ref)
                # one colour scale per spp column: samplers are compared at equal cost
                scales = {}
                for n in spps:
                    vals = [np.abs(e) for (lab, m), e in errs.items() if m == n]
                    scales[n] = float(np.percentile(np.concatenate([v.ravel() for v in vals]), 99)) \
                        if vals else 1.0
                head = "".join(f"<th>N = {n}<br><span class=\"small\">error scale ±{_fmt(scales[n], '.2g')}"
                               f"</span></th>" for n in spps)
                rows = []
                groups = {n: [] for n in spps}
                for lab in self.labels:
                    cells = []
                    for n in spps:
                        p = paths.get((lab, n))
                        if p is None:
                            cells.append('<td class="missing" title="no render on disk (see the headline\'s '
                                         'list of what is missing)">—</td>')
                            continue
                        img = self.exr(p)
                        stem = f"img-{tag}-{_slug(lab)}-{n}"
                        full = imgs.preview(self.out / f"{stem}.png", img, exposure)
                        crop = imgs.preview(self.out / f"{stem}-crop.png", img[cy:cy + cs, cx:cx + cs],
                                            exposure, upscale=up)
                        key = self.rel(self.out / f"view-{tag}-{n}.js")
                        self.view[(scene, renderer, lab, n)] = (key, lab)
                        rmse = (float(np.sqrt(np.mean((img.astype(np.float64) - ref) ** 2)))
                                if ref is not None else None)
                        groups[n].append(dict(name=lab, rgb=img, png=self.rel(full), exr=self.rel(p), rmse=rmse))
                        va = f' data-view="{_e(key)}" data-item="{_e(lab)}"'
                        cell = (f'<img class="thumb"{ts}{va} src="{self.rel(full)}" alt="{_e(lab)} N={n}" '
                                f'title="{_e(lab)}, N={n}, seed {self.seed0}: click for the viewer">'
                                f'<img class="thumb"{ts}{va} src="{self.rel(crop)}" alt="{_e(lab)} N={n} crop">')
                        if (lab, n) in errs:
                            em = imgs.error_map(self.out / f"{stem}-err.png", errs[(lab, n)], scales[n])
                            cell += (f'<img class="thumb"{ts}{va} src="{self.rel(em)}" '
                                     f'alt="{_e(lab)} N={n} error">')
                        cells.append(f'<td>{cell}</td>')
                    rows.append(f'<tr><th class="rowhead">{_e(lab)}</th>{"".join(cells)}</tr>')
                refcell = ""
                rp = None
                if ref is not None:
                    rp = imgs.preview(self.out / f"ref-{tag}.png", ref, exposure)
                ref_exr = self.run.reference_paths(scene, renderer)[0]
                for n, items in groups.items():
                    if not items:
                        continue
                    if ref is not None:
                        items = items + [dict(name="reference", rgb=ref, png=self.rel(rp),
                                              exr=self.rel(ref_exr) if ref_exr else None, rmse=None)]
                    h, w = items[0]["rgb"].shape[:2]
                    viewer.write_group(self.out / f"view-{tag}-{n}.js", self.rel(self.out / f"view-{tag}-{n}.js"),
                                       title=f"{scene} · {renderer} · N = {n} · seed {self.seed0}", width=w,
                                       height=h, exposure=exposure, scale=scales[n], items=items)
                if ref is not None:
                    rc = imgs.preview(self.out / f"ref-{tag}-crop.png", ref[cy:cy + cs, cx:cx + cs],
                                      exposure, upscale=up)
                    refcell = (f'<div class="refbox"><img class="thumb"{ts} src="{self.rel(rp)}" alt="reference">'
                               f'<img class="thumb"{ts} src="{self.rel(rc)}" alt="reference crop">'
                               f'<span class="small">reference ({_e(renderer)}); crop at x={cx}, y={cy}, '
                               f'{cs}×{cs} px (×{up}); exposure {exposure:+.1f} EV</span></div>')
                parts.append(
                    f'<h3>{_e(scene)} · {_e(renderer)}</h3>{refcell}'
                    f'<p class="caption">Each cell: the render (seed {self.seed0}), the zoomed crop, and the '
                    f'signed luminance error against the reference '
                    f'<img src="{self.rel(bar)}" alt="colour scale" class="cbar"> (blue: too dark, red: too '
                    f'bright, saturating at the column\'s scale = 99th percentile of |error|). Click any image '
                    f'for the full-resolution viewer: flip samplers and the reference, split, zoom, exposure, '
                    f'error map, links to the PNG and EXR.</p>'
                    f'<div class="scroll"><table class="grid"><thead><tr><th></th>{head}</tr></thead>'
                    f'<tbody>{"".join(rows)}</tbody></table></div>')
        return "\n".join(parts) or "<p>No renders found on disk.</p>"

    # -- the lecture's figure -------------------------------------------------------
    def lecture_samplers(self) -> list[tuple[str, str]]:
        """``(label, role)`` of the seed lecture's comparison, or [] when the run lacks one of them.

        The lecture (10 paths per pixel) sets stratified sampling, Halton/QMC and one
        fixed random sequence side by side; a run has the figure when it has all of
        stratified, a randomized and an unrandomized Halton, and ``fixed`` (``random``
        joins as the Monte Carlo baseline when present).
        """
        roles = {}
        for lab in self.labels:
            try:
                name, params = self.run.sampler_of(lab)
            except (IndexError, KeyError):
                continue
            if name == "halton":
                role = "QMC, unrandomized" if params.get("randomization") == "none" else "QMC, randomized"
            else:
                role = {"random": "independent (MC)", "stratified": "stratified", "halton_fixed":
                        "QMC, unrandomized", "fixed": "fixed random sequence"}.get(name)
            if role and role not in roles.values():
                roles[lab] = role
        need = {"stratified", "QMC, randomized", "QMC, unrandomized", "fixed random sequence"}
        if not need <= set(roles.values()):
            return []
        order = ["independent (MC)", "stratified", "QMC, randomized", "QMC, unrandomized",
                 "fixed random sequence"]
        return sorted(roles.items(), key=lambda kv: order.index(kv[1]))

    def lecture_section(self) -> str:
        chosen = self.lecture_samplers()
        spp = min(self.spps, key=lambda n: abs(np.log(n / 10.0)))  # the lecture's 10 paths per pixel
        figs = []
        for renderer in self.renderers:
            for scene in self.scenes:
                ref, _ = self.reference(scene, renderer)
                if ref is None:
                    figs.append(f"<p class=\"warn\">{_e(scene)} · {_e(renderer)}: no reference, no figure.</p>")
                    continue
                exposure = imgs.auto_exposure(ref)
                cy, cx, cs = imgs.crop_window(ref, frac=0.5)
                cols, errs = [], []
                for lab, role in chosen:
                    p = self.image_path(scene, renderer, lab, spp, self.seed0)
                    if p is None:
                        continue
                    img = self.exr(p)
                    crop = img[cy:cy + cs, cx:cx + cs]
                    rgb8 = (srgb(crop, exposure) * 255 + 0.5).astype(np.uint8)
                    err = imgs.signed_error(crop, ref[cy:cy + cs, cx:cx + cs])
                    errs.append(np.abs(err).ravel())
                    rmse = float(np.sqrt(np.mean((img.astype(np.float64) - ref) ** 2)))
                    cols.append(dict(label=f"{lab}\n({role})", crop=rgb8, error=err, rmse=rmse))
                if len(cols) < 2:
                    continue
                scale = float(np.percentile(np.concatenate(errs), 99)) or 1.0
                path = self.out / f"lecture-{_slug(scene, renderer)}.svg"
                self._figure(plots.lecture_panel, path,
                             f"{scene} · {renderer} · {spp} paths per pixel (seed {self.seed0}), crop x={cx} "
                             f"y={cy} {cs}×{cs} px, exposure {exposure:+.1f} EV", cols, scale)
                flagged = []
                if "artifact_flag" in self.res.columns:
                    for lab, _ in chosen:
                        sub = self._subset(scene, renderer, lab)
                        sub = sub[sub["spp"] == spp]
                        if len(sub) and sub["artifact_flag"].any():
                            flagged.append(f"{lab} ({int(sub['artifact_flag'].sum())}/{len(sub)} seeds)")
                fl = (f" The run's artifact test flags the error of {', '.join(flagged)} as structured."
                      if flagged else " The run's artifact test flags none of them.")
                figs.append(f'<figure class="lecture"><img src="{self.rel(path)}" alt="lecture figure '
                            f'{_e(scene)} {_e(renderer)}"><figcaption>Top: the same crop of each render at one '
                            f'exposure; bottom: its signed luminance error against the reference on one colour '
                            f'scale (±{scale:.2g}), with the RMSE of the whole image.{_e(fl)}</figcaption></figure>')
        return ('<p class="caption">The seed lecture\'s point, on this run: quasi-Monte Carlo points cover '
                'the path space more evenly than independent ones, so Halton and stratified sampling leave less '
                'error than random sampling at the same number of paths; but an unrandomized sequence, or one '
                'random sequence reused in every pixel, is the same in every pixel, so its error is not noise '
                'but a regular pattern that repeats across the image — which the eye finds far more '
                'objectionable than noise, and which more seeds do not average away.</p>' + "".join(figs))

    # -- artifacts ------------------------------------------------------------------
    ARTIFACT_COLUMNS = ("spectral_flatness", "lowfreq_ratio", "autocorr_lag1", "moran_z", "peak_score")

    def artifacts_section(self) -> str:
        parts = []
        nmax = max(self.spps) if self.spps else None
        cols = [c for c in self.ARTIFACT_COLUMNS if c in self.res.columns]
        for scene in self.scenes:
            for renderer in self.renderers:
                ref, var = self.reference(scene, renderer)
                from harness.metrics.error import independent_sigma

                # the rows' studentization: the reference's variance, as the run's metrics used it
                sigma = independent_sigma(SimpleNamespace(var_of_mean=var)) if var is not None else None
                tag = _slug(scene, renderer)
                items, rows = [], []
                for lab in self.labels:
                    sub = self._subset(scene, renderer, lab)
                    if not len(sub):
                        continue
                    n = int(sub["spp"].max())
                    top = sub[sub["spp"] == n]
                    flag = bool(top["artifact_flag"].any()) if "artifact_flag" in top else False
                    vals = "".join(f'<td class="num">{_fmt(top[c].mean(), ".3g")}</td>' for c in cols)
                    rows.append(f'<tr><td>{_e(lab)}</td><td class="num">{n}</td>{vals}'
                                f'<td>{"⚑ " + str(int(top["artifact_flag"].sum())) + "/" + str(len(top)) if flag else "—"}'
                                f'</td></tr>')
                    p = self.image_path(scene, renderer, lab, n, self.seed0)
                    if ref is None or p is None:
                        continue
                    from harness.metrics import artifacts

                    row0 = top[top["seed"] == self.seed0]
                    # the run's flags are authoritative (same test, recorded at render time)
                    flagged = (sorted(set(_text(row0["artifact_metrics"].iloc[0]).split("+")) - {""})
                               if len(row0) and "artifact_metrics" in row0 else None)
                    # the very field the run's metrics tested (same function, same seed)
                    items.append((lab, artifacts.error_image(self.exr(p), ref), flagged))
                if not rows:
                    continue
                figs = []
                spec_path, null_path = self.out / f"spectrum-{tag}.svg", self.out / f"null-{tag}.svg"
                if items:
                    self._figure(artifact_figures, spec_path, null_path, f"{scene} · {renderer}", nmax, items,
                                 self.seed0, self.labels, sigma)
                    figs.append(f'<figure class="spectrum"><img src="{self.rel(spec_path)}" '
                                f'alt="error spectra {_e(tag)}">'
                                f'<figcaption>Radially averaged power spectrum of the luminance error '
                                f'(seed {self.seed0}); white noise is flat, structured error peaks.'
                                f'</figcaption></figure>')
                head = "".join(f"<th>{_e(c)}</th>" for c in cols)
                figs.append(f'<div class="side"><table class="stats"><thead><tr><th>sampler</th><th>N</th>{head}'
                            f'<th>flagged seeds</th></tr></thead><tbody>{"".join(rows)}</tbody></table>'
                            f'<p class="caption">Means over seeds at the highest spp (from results.csv); '
                            f'flagged seeds: renders whose error is structured at level '
                            f'{_alpha_text()}.</p></div>')
                if items:
                    from harness.metrics import artifacts

                    figs.append(f'<figure class="wide"><img src="{self.rel(null_path)}" alt="artifact null {_e(tag)}">'
                                f'<figcaption>Each statistic of each sampler\'s error image (dot; red × when '
                                f'flagged) against its distribution over {artifacts.N_NULL} '
                                f'{_e(artifacts.DEFAULT_NULL)} '
                                f'resamples of the same error, which keep every pixel\'s error magnitude and '
                                f'destroy spatial correlation (box: quartiles, whiskers 1st–99th percentile, '
                                f'| the flag threshold).</figcaption></figure>')
                parts.append(f'<h3>{_e(scene)} · {_e(renderer)}</h3><div class="figrow">{"".join(figs)}</div>')
        return "\n".join(parts) or "<p>No artifact statistics.</p>"

    # -- samplers -------------------------------------------------------------------
    def image_width(self) -> int:
        if "width" in self.res.columns:
            return int(self.res["width"].iloc[0])
        for scene in self.scenes:
            for r in self.renderers:
                ref, _ = self.reference(scene, r)
                if ref is not None:
                    return int(ref.shape[1])
        row = self.res.iloc[0]
        p = self.image_path(row["scene"], row["renderer"], row["label"], row["spp"], row["seed"])
        return int(self.exr(p).shape[1]) if p else LAG_BLOCK

    def samplers_section(self) -> str:
        spp = min(max(self.spps), MAX_VIEW_SPP) if self.spps else 64
        width = self.image_width()
        block = min(LAG_BLOCK, width)
        figs, rows = [], []
        for lab in self.labels:
            name, params = self.run.sampler_of(lab)
            try:
                _quiet_create(name, self.seed0, spp, params)
            except (ValueError, KeyError) as exc:  # a sampler registered only in the run's process
                self.notes.append(f"sampler view: {lab}: {exc}")
                continue
            path = self.out / f"sampler-{_slug(lab)}.svg"
            rows.append(self._task(sampler_view, path, lab, name, params, self.seed0, spp, width, block))
            figs.append(f'<figure class="small"><img src="{self.rel(path)}" alt="{_e(lab)} points"></figure>')
        table = ('<table class="stats"><thead><tr><th>label</th><th>sampler</th>'
                 f'<th>D* dims 0,1 ({spp} pts)</th><th>L2* dims 0,1</th>'
                 f'<th>D* dims {HIGH_DIMS[0]},{HIGH_DIMS[1]}</th><th>L2* dims {HIGH_DIMS[0]},{HIGH_DIMS[1]}</th>'
                 f'<th>D* neighbours</th><th>L2* neighbours</th>'
                 f'</tr></thead><tbody>{"".join(rows)}</tbody></table>')
        notes = "".join(f"<p class=\"warn\">{_e(n)}</p>" for n in self.notes if n.startswith("sampler view"))
        pair = self._task(discrepancy_pair_view, self.out / "discrepancy-pair.svg", self.seed0)
        return (f'<h3>Low and high discrepancy</h3>{pair}'
                f'<h3>The run\'s samplers</h3>'
                '<p class="caption">Left: the first two dimensions (position inside the pixel) of all N '
                f'samples of pixel 0. Middle: dimensions {HIGH_DIMS[0]} and {HIGH_DIMS[1]} of the same samples, '
                'deep in the path, where radical inverses in large prime bases correlate unless randomized. '
                'Right: dimension 0 of the first samples in horizontally neighbouring '
                'pixels — a sequence reused in every pixel collapses onto the diagonal (the correlation the '
                '"fixed random sequence" shows as structured error). D*: star discrepancy, L2*: L2-star '
                'discrepancy (Warnock); lower is more uniform.</p>'
                f'{table}<div class="figrow">{"".join(figs)}</div>{notes}')

    # -- agreement ------------------------------------------------------------------
    def agreement_section(self) -> str:
        """The runner's reference agreement test (reference_agreement.csv), one row per pair.

        One test only: the runner's per-pixel Welch t with the Šidák-corrected global
        p-value (:func:`harness.metrics.agreement.reference_agreement`); the report shows it and
        does not recompute another.
        """
        import pandas as pd

        path = self.run.run_dir / "reference_agreement.csv"
        if not path.exists():
            return ("<p>Needs references of the same scene from two renderers "
                    "(<code>reference_agreement.csv</code>, written by <code>samplerbench run</code>).</p>")
        df = pd.read_csv(path)
        xml_labels = xml_source_renderers(self.run.config)
        rows = []
        for _, r in df.iterrows():
            alpha = _num(r.get("alpha"))
            p = _num(r.get("sidak_global_p"))
            verdict = ("agree" if p >= alpha else "differ") if np.isfinite(p) and np.isfinite(alpha) else "—"
            ratios = " / ".join(_fmt((_num(r.get(f"mean_ratio_{c}")) - 1.0) * 100, "+.3f") for c in "rgb")
            rows.append(f'<tr class="agree"><td>{_e(r["scene"])}</td>'
                        f'<td>{_renderer_cell(r["renderer_a"], xml_labels)} vs. '
                        f'{_renderer_cell(r["renderer_b"], xml_labels)}</td>'
                        f'<td class="num">{ratios} %</td>'
                        f'<td class="num">{_fmt(r.get("rel_rmse"), ".3g")}</td>'
                        f'<td class="num">{_fmt(_num(r.get("reject_fraction")) * 100, ".2f")} %</td>'
                        f'<td class="num">{_fmt(_num(r.get("z4_share")) * 100, ".1f")} %</td>'
                        f'<td class="num">{_fmt(r.get("t_abs_mean"), ".3f")}</td>'
                        f'<td class="num">{_fmt(p, ".3g")}</td>'
                        f'<td class="verdict v-{_verdict_class(verdict)}">{_e(verdict)}</td></tr>')
        if not rows:
            return "<p>No pair of references to compare.</p>"
        alpha = _num(df["alpha"].iloc[0]) if "alpha" in df.columns else float("nan")
        return ('<table class="stats"><thead><tr><th>scene</th><th>renderers</th>'
                '<th>Δ mean radiance (r / g / b)</th><th>relative RMSE between</th>'
                f'<th>pixel-channels with p &lt; {_fmt(alpha, "g")}</th><th>pixels with |t| &lt; 4</th>'
                '<th>mean |t|</th>'
                '<th>Šidák global p</th><th>verdict</th></tr></thead><tbody>'
                f'{"".join(rows)}</tbody></table>'
                '<p class="caption">The runner\'s test of the two converged references '
                '(reference_agreement.csv): per pixel and channel t = (a − b) / √(var<sub>a</sub> + '
                'var<sub>b</sub>) from each reference\'s batch-means variance of the mean, with '
                'Welch–Satterthwaite degrees of freedom (few batches: Student\'s t, not a normal law). '
                'When both renderers compute the same image the share of pixel-channels below the level '
                'is about the level itself; the Šidák-corrected global p-value of the smallest per-pixel '
                'p decides the verdict ("differ" when below the level). The references use each '
                'renderer\'s own independent sampler, so their noise is independent. Pixels with |t| &lt; 4: '
                'all three channels (the scene features\' bar: at least 97 %, with channel means within 1 %).</p>'
                f'{_xml_source_note(xml_labels)}')


# -- cross-renderer section: Mitsuba rendering the original XML --------------------------
def xml_source_renderers(config: dict | None) -> set[str]:
    """Labels of the run's Mitsuba renderers that render XML scenes from the file itself
    (``options: {scene_source: xml}``; :class:`harness.renderers.mitsuba.MitsubaRenderer`)."""
    out = set()
    for r in (config or {}).get("renderers") or []:
        if isinstance(r, dict) and (r.get("options") or {}).get("scene_source") == "xml":
            out.add(r.get("label") or r.get("name"))
    return out


def _renderer_cell(label: str, xml_labels: set[str]) -> str:
    extra = " (original XML)" if label in xml_labels else ""
    return f"{_e(label)}{extra}"


def _xml_source_note(xml_labels: set[str]) -> str:
    if not xml_labels:
        return ""
    names = ", ".join(f"<code>{_e(x)}</code>" for x in sorted(xml_labels))
    return ('<p class="caption">Original XML: ' + names + ' is Mitsuba rendering each XML scene from the '
            'file itself (Mitsuba\'s own parser, plugins, textures and emitters; only the film size, the box '
            'filter and the sampler are the harness\'s), not the scene converted into the common spec. '
            'Its rows against the other renderers test the conversion; against Mitsuba on the converted '
            'scene, with the same reference seeds, both trace the same paths, so any difference is the '
            'conversion\'s alone (relative RMSE near float rounding when it is exact).</p>')


def _quiet_create(name: str, seed: int, spp: int, params: dict):
    """``samplers.create`` without its quality warnings (e.g. Sobol' at a non-power-of-two
    spp): the run warned about them already; the report only draws the points."""
    import warnings

    import samplers

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return samplers.create(name, seed=seed, spp=spp, **params)


def sampler_view(path: Path, lab: str, name: str, params: dict, seed: int, spp: int, width: int,
                 block: int) -> str:
    """One sampler's scatter figure (written to ``path``) and its discrepancy table row."""
    _in_worker()
    s = _quiet_create(name, seed, spp, params)
    pts, lag = sampler_points(s, spp, width, block)
    high = np.asarray(s.sample_2d(np.zeros(spp, np.uint32), np.arange(spp, dtype=np.uint32),
                                  HIGH_DIMS[0]), dtype=np.float64)
    d_pix, d_lag, d_high = _discrepancies(pts), _discrepancies(lag), _discrepancies(high)
    h0, h1 = HIGH_DIMS
    panels = [
        dict(points=pts, title=f"pixel 0, dims (0,1), N={spp}", xlabel="u₀", ylabel="u₁", disc=d_pix),
        dict(points=high, title=f"pixel 0, dims ({h0},{h1}), N={spp}", xlabel=f"u{h0}".translate(_SUB),
             ylabel=f"u{h1}".translate(_SUB), disc=d_high),
        dict(points=lag, title=f"dim 0, samples 0–{min(spp, LAG_SAMPLES) - 1}, {block}×{block} px:\n"
             "pixel x vs. x+1", xlabel="u₀ at pixel x", ylabel="u₀ at pixel x+1", disc=d_lag)]
    plots.sampler_scatter(path, lab, panels)
    return (f'<tr><td>{_e(lab)}</td><td><code>{_e(name)}</code> {_e(json.dumps(params) if params else "")}'
            f'</td><td class="num">{_fmt(d_pix.get("D*"), ".4g")}</td>'
            f'<td class="num">{_fmt(d_pix.get("L2*"), ".4g")}</td>'
            f'<td class="num">{_fmt(d_high.get("D*"), ".4g")}</td>'
            f'<td class="num">{_fmt(d_high.get("L2*"), ".4g")}</td>'
            f'<td class="num">{_fmt(d_lag.get("D*"), ".4g")}</td>'
            f'<td class="num">{_fmt(d_lag.get("L2*"), ".4g")}</td></tr>')


DISCREPANCY_N = 256   # points of the low/high-discrepancy pair


def discrepancy_pair_view(path: Path, seed: int) -> str:
    """The lecture's first slide: a low- and a high-discrepancy set of equal N.

    Low: the first N points of the 2D Halton sequence (bases 2, 3, unrandomized, dims
    0-1 of the shared ``halton_fixed`` sampler); high: N independent uniform points
    (``random``, same pixel).  Their exact star discrepancies are in the titles.
    """
    import samplers
    from samplers import analysis

    _in_worker()
    n = DISCREPANCY_N
    idx = np.arange(n, dtype=np.uint32)
    pix = np.zeros(n, np.uint32)
    low = np.asarray(samplers.create("halton_fixed", seed=seed, spp=n).sample_2d(pix, idx, 0), np.float64)
    high = np.asarray(samplers.create("random", seed=seed, spp=n).sample_2d(pix, idx, 0), np.float64)
    d_low, d_high = float(analysis.star_discrepancy(low)), float(analysis.star_discrepancy(high))
    plots.discrepancy_pair(path, [dict(points=low, title="low discrepancy (Halton, bases 2 and 3)", dstar=d_low),
                                  dict(points=high, title="high discrepancy (independent uniform)",
                                       dstar=d_high)])
    return (f'<div class="figrow"><figure class="small"><img src="{REPORT_SUBDIR}/{path.name}" '
            f'alt="low and high discrepancy"></figure><p class="caption">{n} points each. The star discrepancy '
            f'D* is the largest difference, over boxes [0, x) × [0, y), between the share of points inside '
            f'and the box\'s area: {d_low:.4f} for the Halton points against {d_high:.4f} for independent '
            f'ones ({d_high / d_low:.1f}× higher). Independent points cluster and leave gaps; the Koksma–Hlawka '
            f'inequality bounds the integration error by D* times the integrand\'s variation.</p></div>')


def sampler_points(s, spp: int, width: int, block: int) -> tuple[np.ndarray, np.ndarray]:
    """The sampler view's two point sets.

    Returns
    -------
    pixel : array (spp, 2)
        dims (0, 1) of samples ``0 .. spp-1`` of pixel 0.
    neighbours : array (k * block * (block - 1), 2)
        ``(u_0 at pixel (x, y), u_0 at pixel (x + 1, y))`` of samples ``0 .. k-1``
        (``k = min(spp, LAG_SAMPLES)``) over the ``block x block`` pixels at the image's
        top-left corner (flat id ``y * width + x``).
    """
    idx = np.arange(spp, dtype=np.uint32)
    pts = np.asarray(s.sample_2d(np.zeros(spp, np.uint32), idx, 0), dtype=np.float64)
    k = min(spp, LAG_SAMPLES)
    yy, xx = np.mgrid[0:block, 0:block]
    pix = np.repeat((yy * width + xx).astype(np.uint32).ravel(), k)
    index = np.tile(np.arange(k, dtype=np.uint32), block * block)
    u = np.asarray(s.sample(pix, index, 0), dtype=np.float64).reshape(block, block, k)
    lag = np.stack([u[:, :-1].ravel(), u[:, 1:].ravel()], axis=1)
    return pts, lag


def _discrepancies(points: np.ndarray) -> dict:
    """Star (exact, up to 4096 points) and L2-star discrepancy of 2D points.

    References
    ----------
    .. [1] T. T. Warnock, "Computational investigations of low-discrepancy point sets",
       1972 (closed form of the L2-star discrepancy), via :mod:`samplers.analysis`.
    """
    from samplers import analysis

    return {"L2*": float(analysis.l2_star_discrepancy(points)),
            "D*": float(analysis.star_discrepancy(points)) if len(points) <= 4096 else None}


def artifact_view(err, seed, sigma=None) -> dict:
    """Statistics, null samples and spectrum of one error image (harness.metrics.artifacts).

    The same resampling as the run's metrics (``N_NULL`` resamples, the row's seed) and
    the same studentization (``sigma``: :func:`harness.metrics.error.independent_sigma`
    of the reference), so the plotted thresholds are the ones its flags were decided by.
    """
    from harness.metrics import artifacts

    st = artifacts.artifact_stats(err, seed=seed, keep_null=True, null=artifacts.DEFAULT_NULL, sigma=sigma)
    stats = {}
    for k in artifacts.STATISTICS:
        stats[k] = dict(observed=float(st[k]), null=np.asarray(st["null_samples"][k], float),
                        threshold=float(st[f"{k}_threshold"]), flag=bool(st[f"{k}_flag"]),
                        direction=int(artifacts.DIRECTION[k]))
    f, pw = st["spectrum"]
    return dict(stats=stats, freq=np.asarray(f), power=np.asarray(pw), null=str(st["null"]))


def artifact_figures(spec_path: Path, null_path: Path, title: str, nmax, items, seed, labels,
                     sigma=None) -> str:
    """The artifact section's two figures of one (scene, renderer): spectra and the null test.

    ``items``: ``(label, error image, flagged statistics or None)``; ``flagged`` (the
    run's recorded flags) overrides the view's own, which come from the same test;
    ``sigma``: the reference's per-pixel independent-error s.d. the rows were studentized by.
    """
    spectra, stats = [], []
    for lab, err, flagged in items:
        av = artifact_view(err, seed=seed, sigma=sigma)
        if flagged is not None:
            for k, v in av["stats"].items():
                v["flag"] = k in flagged
        spectra.append(dict(label=lab, freq=av["freq"], power=av["power"]))
        stats.append(dict(label=lab, stats=av["stats"], null=av["null"]))
    plots.spectrum_plot(spec_path, f"{title}: error power spectrum at N = {nmax}", spectra, labels)
    plots.null_plot(null_path, f"{title}: artifact statistics vs. {stats[0]['null']} null (N = {nmax})",
                    stats, labels)
    return ""
