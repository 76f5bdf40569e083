"""Small text helpers shared by the report's sections (escaping, numbers, intervals)."""

from __future__ import annotations

import html
import re

import numpy as np

from harness.values import to_float

num = to_float
SUB = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")


def e(x) -> str:
    """HTML-escaped text of ``x`` (quotes too: safe in attributes)."""
    return html.escape(str(x), quote=True)


def slug(*parts) -> str:
    """A file- and id-safe name made of ``parts``."""
    return "-".join(re.sub(r"[^A-Za-z0-9_.]+", "_", str(p)) for p in parts)


def fmt(v, spec=".3g", none="—") -> str:
    """``v`` formatted with ``spec`` and a typographic minus; ``none`` when not a finite number."""
    f = num(v)
    if not np.isfinite(f):
        return none
    return format(f, spec).replace("-", "−")


def interval(lo, hi, spec="+.2f") -> str:
    if not (np.isfinite(num(lo)) and np.isfinite(num(hi))):
        return "—"
    return f"[{fmt(lo, spec)}, {fmt(hi, spec)}]"


def text(v) -> str:
    return "" if v is None or (isinstance(v, float) and not np.isfinite(v)) else str(v)


def verdict_class(verdict: str) -> str:
    v = verdict.lower()
    for key, cls in (
        ("pre-asymptotic", "pre"),
        ("slower", "bad"),
        ("fail", "bad"),
        ("differ", "bad"),
        ("worse", "bad"),
        ("faster", "fast"),
        ("better", "fast"),
        ("no expectation", "none"),
        ("expected", "good"),
        ("agree", "good"),
        ("pass", "good"),
    ):
        if key in v:
            return cls
    return "none"


def sort_key(v) -> str:
    """A table cell's sort key (``data-v``): the number, or empty."""
    f = num(v)
    return repr(f) if np.isfinite(f) else ""


def lazy(html_text: str) -> str:
    """Every ``<img>`` lazy-loaded and decoded off the main thread (the page has hundreds)."""
    return html_text.replace("<img ", '<img loading="lazy" decoding="async" ')


def config_order(values: list, entries) -> list:
    """``values`` in the order the config lists them (by label or name); others after, in their order."""
    names = []
    for x in entries if isinstance(entries, list) else []:
        names.append(str(x.get("label") or x.get("name")) if isinstance(x, dict) else str(x))
    return sorted(values, key=lambda v: names.index(v) if v in names else len(names))


def line_ranges(lines) -> str:
    """``[3, 4, 5, 9] -> '3–5, 9'`` (file line numbers of the rows a point comes from)."""
    out, run = [], []
    for v in sorted(int(x) for x in lines):
        if run and v == run[-1] + 1:
            run.append(v)
            continue
        if run:
            out.append(f"{run[0]}–{run[-1]}" if len(run) > 1 else str(run[0]))
        run = [v]
    if run:
        out.append(f"{run[0]}–{run[-1]}" if len(run) > 1 else str(run[0]))
    return ", ".join(out)
