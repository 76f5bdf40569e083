"""``samplerbench figures``: the report's plots as paper (or slide) figures, with a LaTeX snippet.

The figures are the page's own plot specs (``report/plots.json``, written with
``index.html``) drawn with matplotlib (:func:`harness.report.plots.draw`): the same data
and the same colour per sampler as the page, sized for a one-column (3.3 in) or
two-column (6.9 in) paper figure in 8-9 pt type, or for slides.  They go into
``RUN/figures/`` (the folder is the command's: rewritten on each call) with
``figures.tex``, one ``figure`` environment per file, which a paper ``\\input``s.
The same data give the same bytes (no dates in the files, fixed SVG ids).
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

from harness.atomic import write_text

from .builder import FIGURES_DIR, TEX_NAME  # noqa: E402  (one definition; the page links them)

FORMATS = ("pdf", "svg", "png")


def _stale(run_dir: Path, plots: Path) -> bool:
    if not plots.is_file():
        return True
    t = plots.stat().st_mtime
    return any(
        (run_dir / n).is_file() and (run_dir / n).stat().st_mtime > t for n in ("results.csv", "convergence.csv")
    )


def load_specs(run_dir: Path, say=print) -> dict:
    """``report/plots.json`` of the run folder, building the report first when it is missing or stale."""
    import json

    from . import build_report, load_run
    from .builder import PLOTS_JSON, REPORT_SUBDIR

    load_run(run_dir)  # RunFolderError (one line, exit 2) before anything is written
    plots = run_dir / REPORT_SUBDIR / PLOTS_JSON
    if _stale(run_dir, plots):
        say(f"{plots}: missing or older than the run's tables; building the report first")
        build_report(run_dir)
    return json.loads(plots.read_text())


_TEX = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "·": r"$\cdot$",
    "−": "-",
    "–": "--",
    "—": "---",
    "×": r"$\times$",
    "÷": r"$\div$",
    "≤": r"$\le$",
    "∞": r"$\infty$",
    "∝": r"$\propto$",
    "√": r"$\surd$",
    "|": r"$|$",
    "<": r"$<$",
    ">": r"$>$",
    "⁻": "",
    "ᐟ": "/",
    "²": r"\textsuperscript{2}",
    "¹": r"\textsuperscript{1}",
    "³": r"\textsuperscript{3}",
    "±": r"$\pm$",
    "Σ": r"$\Sigma$",
    "≈": r"$\approx$",
}


def tex_escape(text: str) -> str:
    """Plain text as LaTeX (pdflatex-safe for the symbols the report's titles use)."""
    text = re.sub(
        r"N⁻([¹²ᐟ]+)", lambda m: "$N^{-" + m.group(1).replace("¹", "1").replace("²", "2").replace("ᐟ", "/") + "}$", text
    )
    return "".join(_TEX.get(c, c) for c in text)


def build_figures(run_dir, fmt: str = "pdf", style: str = "paper", only=None, say=print) -> list[Path]:
    """Write every plot of the run's report as a figure file; return their paths (``figures.tex`` last).

    ``only``: shell patterns of plot ids (``conv-*``); default every plot.
    """
    import fnmatch

    from harness import UserError

    from . import plots as mpl

    run_dir = Path(run_dir)
    data = load_specs(run_dir, say=say)
    labels = list(data.get("colors") or {})
    ids = [pid for pid in data["plots"] if not only or any(fnmatch.fnmatchcase(pid, pat) for pat in only)]
    if not ids:
        raise UserError(
            f"no plot id matches {', '.join(only)}",
            file=str(run_dir / "report" / "plots.json"),
            allowed=", ".join(data["plots"]) or "none: the report has no plots",
        )
    renderers = list(data.get("renderers") or [])
    out = run_dir / FIGURES_DIR
    if out.exists():
        shutil.rmtree(out)  # the folder is this command's: no figure of an earlier call lingers
    out.mkdir(parents=True)
    written, tex = (
        [],
        [
            "% samplerbench figures: \\input{figures/figures.tex} (or set \\sbfigdir to this folder).",
            "% One-column figures are \\columnwidth wide, two-column ones \\textwidth (figure* environments).",
            "\\providecommand{\\sbfigdir}{figures}",
        ],
    )
    for pid in ids:
        spec = data["plots"][pid]
        path = mpl.draw(spec, out / f"{pid}.{fmt}", labels, renderers, style=style, fmt=fmt)
        written.append(path)
        wide = mpl.is_wide(spec)
        env = "figure*" if wide else "figure"
        width = r"\textwidth" if wide else r"\columnwidth"
        caption = tex_escape(mpl.plain(spec.get("title", pid)).replace("\n", " "))
        more = tex_escape(mpl.plain(spec.get("caption", "")).replace("\n", " "))
        tex += [
            f"\\begin{{{env}}}[t]",
            "  \\centering",
            f"  \\includegraphics[width={width}]{{\\sbfigdir/{path.name}}}",
            f"  \\caption{{{caption}{'. ' + more if more else ''}}}",
            f"  \\label{{fig:{pid}}}",
            f"\\end{{{env}}}",
            "",
        ]
    write_text(out / TEX_NAME, "\n".join(tex) + "\n", fsync=False)
    written.append(out / TEX_NAME)
    return written
