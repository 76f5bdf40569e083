"""CI regression check of convergence rates against a committed baseline.

``samplerbench baseline RUN_DIR -o BASELINE.json`` records, per curve (scene,
renderer, sampler label, metric), the fitted slope of log error against log spp with
its confidence interval and the artifact flag, plus the versions that make two runs
comparable.  ``samplerbench check RUN_DIR --baseline BASELINE.json`` compares a run
with it and prints an asv-style table, one mark per curve:

=====  ==================================================================
mark   meaning
=====  ==================================================================
``+``  worse: the slope rose (slower convergence) by more than the tolerance
       **and** the run's confidence interval lies entirely above the baseline's
``-``  better: the mirror image of ``+`` (reported, never a failure)
``!``  a new artifact flag: the baseline curve was clean, the run's is flagged
``x``  missing: a baseline curve has no counterpart in the run
``?``  not comparable: samplerbench or the curve's renderer changed version
``n``  new: a curve the baseline does not have (reported, never a failure)
(sp.)  unchanged
=====  ==================================================================

``+``, ``!`` and ``x`` fail the check (exit code 1).  A slope is an exponent: MSE of
independent sampling falls as N^-1, stratification reaches N^-1.5 on edges and QMC
up to N^-2 on smooth integrands, so :data:`DEFAULT_TOLERANCE` = 0.15 is a tenth of
the gap between those regimes -- a regression that matters.  Both conditions must
hold, as in asv's ``compare`` (a change must exceed its factor *and* be significant,
which asv judges by non-overlapping confidence intervals).  Disjoint intervals, not
just "the run's interval excludes the baseline's point", because the baseline's
slope is itself an estimate: re-randomizing Owen-scrambled Halton (same sampler,
new hash constants) moved one CI-sized slope by 0.22 with the new interval just
excluding the old point, while the two intervals overlapped by half their width.
Without a baseline interval the point rule is used.

References
----------
.. [1] airspeed velocity (asv), ``asv/results.py`` and ``asv compare`` (versioned
   result files, +/-/x/! marks, "not comparable" across environments).
"""
from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from pathlib import Path

from harness import UserError
from harness.values import finite_or_none

SCHEMA_VERSION = 1
KIND = "samplerbench-baseline"
#: A slope may rise by this much (in log-log units) before it counts as worse.
DEFAULT_TOLERANCE = 0.15

MARK_WORSE, MARK_BETTER, MARK_FLAG, MARK_MISSING, MARK_INCOMPARABLE, MARK_NEW, MARK_SAME = \
    "+", "-", "!", "x", "?", "n", " "
FAILING = (MARK_WORSE, MARK_FLAG, MARK_MISSING)


class BaselineError(UserError):
    """The baseline file is missing, unreadable or of another schema."""


def _key(c: dict) -> tuple:
    return (c["scene"], c["renderer"], c["sampler"], c["metric"])


_f = finite_or_none


def curves_of(run) -> list[dict]:
    """The run's curves as plain dicts (one per convergence.csv row)."""
    out = []
    for _, c in run.convergence.iterrows():
        # curves are identified by the sampler's label: the config's name for it
        out.append({"scene": str(c["scene"]), "renderer": str(c["renderer"]), "sampler": str(c["label"]),
                    "metric": str(c["metric"]), "slope": _f(c.get("slope")),
                    "slope_lo": _f(c.get("slope_lo")), "slope_hi": _f(c.get("slope_hi")),
                    "expected_lo": _f(c.get("expected_lo")), "expected_hi": _f(c.get("expected_hi")),
                    "verdict": None if c.get("verdict") is None else str(c.get("verdict")),
                    "artifact_flag": bool(c.get("artifact_flag", False))})
    return out


def make_baseline(run) -> dict:
    """Baseline document of a run (see the module docstring)."""
    return {
        "version": SCHEMA_VERSION,
        "kind": KIND,
        "created": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "source": {"run": run.run_dir.name, "experiment": run.config.get("experiment") or run.config.get("name"),
                   "commit": ((run.machine or {}).get("git") or {}).get("commit")
                   if isinstance((run.machine or {}).get("git"), dict) else None},
        "versions": run.versions(),
        "curves": sorted(curves_of(run), key=_key),
    }


def write_baseline(run, path) -> Path:
    from harness.store import write_json_atomic

    path = Path(path)
    write_json_atomic(path, make_baseline(run))
    return path


def load_baseline(path) -> dict:
    """A baseline JSON (:func:`harness.store.load_json`: kind, version, upgrades); BaselineError."""
    from harness.store import load_json

    path = Path(path)
    doc = load_json(path, kind=KIND, version=SCHEMA_VERSION, error=BaselineError,
                    allowed="a JSON written by `samplerbench baseline RUN_DIR -o FILE`", what="baseline file")
    curves = doc.get("curves")
    if not isinstance(curves, list):
        raise BaselineError("missing list of curves", file=str(path), key="curves")
    for i, c in enumerate(curves):
        for k in ("scene", "renderer", "sampler", "metric", "slope"):
            if not isinstance(c, dict) or k not in c:
                raise BaselineError(f"curve lacks {k!r}", file=str(path), key=f"curves[{i}]")
    return doc


@dataclass
class Comparison:
    """One line of the check table."""

    mark: str
    key: tuple
    base: dict | None
    new: dict | None
    note: str = ""

    @property
    def failed(self) -> bool:
        return self.mark in FAILING


def compare(baseline: dict, run_curves: list[dict], run_versions: dict,
            tolerance: float = DEFAULT_TOLERANCE) -> list[Comparison]:
    """Compare a run's curves with a baseline document; one :class:`Comparison` per curve."""
    if not (tolerance >= 0):
        raise UserError(f"--tolerance must be >= 0, got {tolerance}")
    bv = baseline.get("versions", {}) or {}
    sb_differs = bv.get("samplerbench") != run_versions.get("samplerbench")
    base = {_key(c): c for c in baseline["curves"]}
    new = {_key(c): c for c in run_curves}
    out = []
    for k, b in base.items():
        n = new.get(k)
        if n is None:
            out.append(Comparison(MARK_MISSING, k, b, None, "curve missing from the run"))
            continue
        rb = (bv.get("renderers") or {}).get(k[1])
        rn = (run_versions.get("renderers") or {}).get(k[1])
        if sb_differs or rb != rn:
            what = (f"samplerbench {bv.get('samplerbench')} -> {run_versions.get('samplerbench')}" if sb_differs
                    else f"{k[1]} {rb} -> {rn}")
            out.append(Comparison(MARK_INCOMPARABLE, k, b, n, f"not comparable: {what}"))
            continue
        bs, ns, lo, hi = _f(b.get("slope")), n.get("slope"), n.get("slope_lo"), n.get("slope_hi")
        if bs is None:  # nothing to compare against (e.g. a single spp level)
            out.append(Comparison(MARK_SAME if ns is None else MARK_NEW, k, b, n,
                                  "" if ns is None else "the baseline has no slope"))
            continue
        if ns is None:
            out.append(Comparison(MARK_MISSING, k, b, n, "no slope fitted in the run"))
            continue
        if n.get("artifact_flag") and not b.get("artifact_flag"):
            out.append(Comparison(MARK_FLAG, k, b, n, f"new artifact flag (slope {ns - bs:+.2f})"))
            continue
        # intervals: a missing bound falls back to the point estimate
        lo = ns if lo is None else lo
        hi = ns if hi is None else hi
        b_lo, b_hi = _f(b.get("slope_lo")), _f(b.get("slope_hi"))
        b_lo = bs if b_lo is None else b_lo
        b_hi = bs if b_hi is None else b_hi
        if ns - bs > tolerance and lo > b_hi:
            out.append(Comparison(MARK_WORSE, k, b, n, f"slope worse by {ns - bs:+.2f}"))
        elif bs - ns > tolerance and hi < b_lo:
            out.append(Comparison(MARK_BETTER, k, b, n, f"slope better by {bs - ns:+.2f}"))
        else:
            out.append(Comparison(MARK_SAME, k, b, n, ""))
    for k, n in new.items():
        if k not in base:
            out.append(Comparison(MARK_NEW, k, None, n, "not in the baseline"))
    order = {m: i for i, m in enumerate((MARK_WORSE, MARK_FLAG, MARK_MISSING, MARK_INCOMPARABLE,
                                         MARK_BETTER, MARK_NEW, MARK_SAME))}
    out.sort(key=lambda c: (order[c.mark], c.key))
    return out


def _slope_text(c: dict | None) -> str:
    if not c or c.get("slope") is None:
        return "—"
    s = f"{c['slope']:+.3f}"
    if c.get("slope_lo") is not None and c.get("slope_hi") is not None:
        s += f" [{c['slope_lo']:+.2f}, {c['slope_hi']:+.2f}]"
    return s


def format_table(comparisons: list[Comparison], tolerance: float) -> str:
    """asv-style plain-text table (fixed width, one line per curve)."""
    head = ("", "baseline slope [CI]", "run slope [CI]", "flag", "curve (scene/renderer/sampler/metric)", "")
    rows = [head]
    for c in comparisons:
        flag = ("yes" if (c.new or {}).get("artifact_flag") else "no") if c.new else "—"
        rows.append((c.mark, _slope_text(c.base), _slope_text(c.new), flag, "/".join(c.key), c.note))
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = []
    for j, r in enumerate(rows):
        lines.append("  ".join(v.ljust(widths[i]) for i, v in enumerate(r)).rstrip())
        if j == 0:
            lines.append("  ".join("=" * w for w in widths).rstrip())
    counts = {m: sum(c.mark == m for c in comparisons) for m in (MARK_WORSE, MARK_FLAG, MARK_MISSING,
                                                                  MARK_INCOMPARABLE, MARK_BETTER, MARK_NEW)}
    failed = sum(c.failed for c in comparisons)
    lines.append("")
    lines.append(f"{len(comparisons)} curves: {counts['+']} worse (+), {counts['!']} new flags (!), "
                 f"{counts['x']} missing (x), {counts['?']} not comparable (?), {counts['-']} better (-), "
                 f"{counts['n']} new (n); worse/better = slope change beyond {tolerance:g} with disjoint 95% CIs")
    if counts["?"]:
        lines.append(f"WARNING: {counts['?']} curves were not compared (versions differ from the baseline's); "
                     "regenerate it with `samplerbench baseline RUN_DIR -o BASELINE.json`")
    lines.append("FAILED: convergence-rate regression" if failed else "OK: no regression")
    return "\n".join(lines)


def check_run(run, baseline: dict, tolerance: float = DEFAULT_TOLERANCE) -> tuple[list[Comparison], str]:
    comps = compare(baseline, curves_of(run), run.versions(), tolerance)
    return comps, format_table(comps, tolerance)
