"""CI regression check of error levels and convergence rates against a committed baseline.

``samplerbench baseline RUN_DIR -o BASELINE.json`` records, per curve (scene, renderer,
sampler label, metric), the fitted slope with its 95 % interval, the comparison with
``random`` (MSE ratio at the top spp, slope difference, each with its interval) and the
artifact flag share, and per (scene, renderer, label, spp) the per-seed ``log MSE``
values, plus the versions that make two runs comparable.
``samplerbench check RUN_DIR --baseline BASELINE.json`` tests the run against it:

* **level**: at every spp level, the mean over seeds of ``log MSE`` (Welch t test,
  baseline seeds vs run seeds): a constant-factor loss -- half the samples used, a
  stratification lost -- moves every level by ``log 2`` or more while the slopes stay;
* **slope**: the slope difference, its standard error from the two intervals (in the
  metric's own units);
* **vs random**: the within-run ``log`` ratio to ``random`` at the top spp and the slope
  difference to it, each against the baseline's, standard errors from the intervals.
  A change that affects every sampler alike (a renderer change) moves the levels but
  not these;
* **flag**: a curve whose images were flagged in at most :data:`FLAG_LOW` of them in
  the baseline and in at least :data:`FLAG_HIGH` in the run gains an artifact flag.
  Only these decisive shares count: a flag that fires in 30-70 % of a curve's images
  (weak power) is not compared, so reseeding cannot toggle it.

Every test gives a two-sided p-value; Holm's procedure over all of them keeps the
probability that a run differing from the baseline only in its seeds fails below
:data:`CHECK_ALPHA` (if the tests are calibrated: measured by
:mod:`harness.studies.check_power`, docs/METHODS.md).  Tolerances are therefore the
intervals themselves, in each metric's units; there is no fixed slope tolerance.
Deterministic samplers (no seed spread) compare their level exactly: any change of
``log MSE`` beyond :data:`DETERMINISTIC_RTOL` is a change.

=====  ==================================================================
mark   meaning
=====  ==================================================================
``+``  worse: a test rejected with the error higher / the slope flatter /
       the ratio to random higher
``-``  better: the mirror image of ``+`` (reported, never a failure)
``!``  a new artifact flag (decisive shares, see above)
``x``  missing: a baseline curve or level has no counterpart in the run
``?``  not comparable: baseline schema, samplerbench or renderer version differ
``n``  new: in the run, not in the baseline (reported, never a failure)
(sp.)  unchanged
=====  ==================================================================

``+``, ``!`` and ``x`` fail the check (exit code 1).

References
----------
.. [1] airspeed velocity (asv), ``asv/results.py`` and ``asv compare`` (versioned
   result files, +/-/x/! marks, "not comparable" across environments).
.. [2] B. L. Welch, "The generalization of Student's problem when several different
   population variances are involved", Biometrika 34, 28-35, 1947.
.. [3] S. Holm, "A simple sequentially rejective multiple test procedure", Scand. J.
   Statist. 6, 65-70, 1979.
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness import UserError
from harness.stats.multitest import holm_adjust
from harness.values import finite_or_none

SCHEMA_VERSION = 2
KIND = "samplerbench-baseline"
#: Family-wise rate of failing a seed-only change (Holm over every test of a check).
CHECK_ALPHA = 0.005
#: Flag shares that count as decisive (clean / flagged).
FLAG_LOW, FLAG_HIGH = 0.1, 0.9
#: Relative change of a deterministic sampler's MSE that counts as a change.
DETERMINISTIC_RTOL = 1e-6

MARK_WORSE, MARK_BETTER, MARK_FLAG, MARK_MISSING, MARK_INCOMPARABLE, MARK_NEW, MARK_SAME = (
    "+",
    "-",
    "!",
    "x",
    "?",
    "n",
    " ",
)
FAILING = (MARK_WORSE, MARK_FLAG, MARK_MISSING)


class BaselineError(UserError):
    """The baseline file is missing, unreadable or not a baseline."""


_f = finite_or_none


_CURVE_FIELDS = (
    "slope",
    "slope_lo",
    "slope_hi",
    "expected_lo",
    "expected_hi",
    "mse_ratio_vs_random",
    "ratio_lo",
    "ratio_hi",
    "slope_diff_vs_random",
    "diff_lo",
    "diff_hi",
    "artifact_share",
)


def curves_of_table(conv) -> list[dict]:
    """A convergence table's curves as plain dicts (one per row), keyed by label."""
    import pandas as pd

    from harness.stats.convergence import as_bool, is_deterministic

    out = []
    for _, c in conv.iterrows():
        d = {
            "scene": str(c["scene"]),
            "renderer": str(c["renderer"]),
            "sampler": str(c["label"]),
            "metric": str(c["metric"]),
            "verdict": None if c.get("verdict") is None else str(c.get("verdict")),
            "vs_random": None if c.get("vs_random") is None else str(c.get("vs_random")),
            "n_seeds": int(c["n_seeds"]) if _f(c.get("n_seeds")) is not None else 0,
            "deterministic": bool(is_deterministic(str(c["sampler"]), c.get("sampler_params"))),
            "artifact_flag": bool(as_bool(pd.Series([c.get("artifact_flag", False)])).iloc[0]),
        }
        for k in _CURVE_FIELDS:
            d[k] = _f(c.get(k))
        out.append(d)
    return out


def levels_of_table(results) -> list[dict]:
    """Per (scene, renderer, label, spp): the per-seed ``log MSE`` values in seed order."""
    df = results.copy()
    if "label" not in df.columns:
        df["label"] = df["sampler"]
    df["label"] = df["label"].fillna(df["sampler"]).astype(str)
    out = []
    for (scene, renderer, label, spp), g in df.groupby(["scene", "renderer", "label", "spp"], sort=True):
        g = g.drop_duplicates("seed", keep="last").sort_values("seed")
        m = g["mse"].astype(float).to_numpy()
        out.append(
            {
                "scene": str(scene),
                "renderer": str(renderer),
                "sampler": str(label),
                "spp": int(spp),
                "seeds": [int(s) for s in g["seed"]],
                "log_mse": [float(np.log(v)) if v > 0 else None for v in m],
            }
        )
    return out


def curves_of(run) -> list[dict]:
    """The run's curves (one per convergence.csv row)."""
    return curves_of_table(run.convergence)


def make_baseline(run) -> dict:
    """Baseline document of a run (see the module docstring)."""
    return {
        "version": SCHEMA_VERSION,
        "kind": KIND,
        "created": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "source": {
            "run": run.run_dir.name,
            "experiment": run.config.get("experiment") or run.config.get("name"),
            "commit": ((run.machine or {}).get("git") or {}).get("commit")
            if isinstance((run.machine or {}).get("git"), dict)
            else None,
        },
        "versions": run.versions(),
        "curves": sorted(curves_of(run), key=_key),
        "levels": levels_of_table(run.results),
    }


def write_baseline(run, path) -> Path:
    from harness.store import write_json_atomic

    path = Path(path)
    write_json_atomic(path, make_baseline(run))
    return path


def load_baseline(path) -> dict:
    """A baseline JSON (:func:`harness.store.load_json`: kind, version, upgrades); BaselineError.

    A schema-1 baseline (slopes only, intervals from tiles) loads through
    :func:`_from_schema_1`; :func:`compare` then reports each of its items as ``?``.
    """
    from harness.store import load_json

    path = Path(path)
    doc = load_json(
        path,
        kind=KIND,
        version=SCHEMA_VERSION,
        error=BaselineError,
        allowed="a JSON written by `samplerbench baseline RUN_DIR -o FILE`",
        what="baseline file",
    )
    curves = doc.get("curves")
    if not isinstance(curves, list):
        raise BaselineError("missing list of curves", file=str(path), key="curves")
    for i, c in enumerate(curves):
        for k in ("scene", "renderer", "sampler", "metric"):
            if not isinstance(c, dict) or k not in c:
                raise BaselineError(f"curve lacks {k!r}", file=str(path), key=f"curves[{i}]")
    levels = doc.get("levels")
    if not isinstance(levels, list):
        raise BaselineError("missing list of levels", file=str(path), key="levels")
    for i, lv in enumerate(levels):
        for k in ("scene", "renderer", "sampler", "spp", "log_mse"):
            if not isinstance(lv, dict) or k not in lv:
                raise BaselineError(f"level lacks {k!r}", file=str(path), key=f"levels[{i}]")
    return doc


def _from_schema_1(doc: dict) -> dict:
    """Schema 1 -> 2: no per-level values; the document remembers it came from 1."""
    doc["levels"] = []
    doc["upgraded_from"] = 1
    return doc


def _register_upgrade():
    from harness.store import register_upgrade

    register_upgrade(KIND, 1)(_from_schema_1)


_register_upgrade()


def _key(c: dict) -> tuple:
    return (c["scene"], c["renderer"], c["sampler"], c["metric"])


@dataclass
class Comparison:
    """One line of the check table: one test (or a missing / incomparable item)."""

    mark: str
    key: tuple
    test: str  # "level", "slope", "ratio", "diff", "flag", or "" (no test)
    base: str = "—"
    new: str = "—"
    note: str = ""
    delta: float = math.nan
    p: float = math.nan

    @property
    def failed(self) -> bool:
        return self.mark in FAILING


def _welch(a, b):
    """Two-sided Welch p-value of mean(b) - mean(a), the difference and its 95 % interval."""
    from scipy import stats

    a, b = np.asarray(a, float), np.asarray(b, float)
    d = float(b.mean() - a.mean())
    if a.size < 2 or b.size < 2:
        return math.nan, d, math.nan, math.nan
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    se = math.sqrt(va + vb)
    if not se > 0:
        return (1.0 if d == 0 else 0.0), d, d, d
    df = (va + vb) ** 2 / (va**2 / (a.size - 1) + vb**2 / (b.size - 1)) if va + vb > 0 else a.size + b.size - 2
    q = float(stats.t.ppf(0.975, df))
    return float(2 * stats.t.sf(abs(d) / se, df)), d, d - q * se, d + q * se


def _se_of(lo, hi, n_seeds):
    """Standard error behind a 95 % t interval of ``n_seeds - 1`` degrees of freedom."""
    from scipy import stats

    if lo is None or hi is None or n_seeds < 2:
        return None
    return (hi - lo) / (2 * float(stats.t.ppf(0.975, n_seeds - 1)))


def _z_test(b_est, b_se, n_est, n_se, df):
    """Two-sided p of ``n_est - b_est`` with standard error from both (t with ``df``)."""
    from scipy import stats

    d = n_est - b_est
    se = math.sqrt(b_se**2 + n_se**2)
    if not se > 0:
        return math.nan, d
    return float(2 * stats.t.sf(abs(d) / se, max(df, 1))), d


def _versions_note(baseline, run_versions, renderer):
    old = baseline.get("upgraded_from", baseline.get("version"))
    if old != SCHEMA_VERSION:
        return (
            f"baseline schema version {old} has no per-level values or intervals "
            f"from seeds (this samplerbench writes {SCHEMA_VERSION}); regenerate it"
        )
    bv = baseline.get("versions", {}) or {}
    if bv.get("samplerbench") != run_versions.get("samplerbench"):
        return f"samplerbench {bv.get('samplerbench')} -> {run_versions.get('samplerbench')}"
    rb = (bv.get("renderers") or {}).get(renderer)
    rn = (run_versions.get("renderers") or {}).get(renderer)
    if rb != rn:
        return f"{renderer} {rb} -> {rn}"
    return ""


def _fmt(est, lo=None, hi=None, digits=3):
    if est is None or not math.isfinite(est):
        return "—"
    s = f"{est:+.{digits}f}"
    if lo is not None and hi is not None and math.isfinite(lo) and math.isfinite(hi):
        s += f" [{lo:+.2f}, {hi:+.2f}]"
    return s


def compare(
    baseline: dict, run_curves: list[dict], run_levels: list[dict], run_versions: dict, alpha: float = CHECK_ALPHA
) -> list[Comparison]:
    """Compare a run with a baseline document; one :class:`Comparison` per test."""
    if not (0 < alpha < 1):
        raise UserError(f"--alpha must be in (0, 1), got {alpha}")
    base_c = {_key(c): c for c in baseline.get("curves", [])}
    new_c = {_key(c): c for c in run_curves}
    lkey = lambda d: (d["scene"], d["renderer"], d["sampler"], f"mse@{int(d['spp'])}")  # noqa: E731
    base_l = {lkey(d): d for d in baseline.get("levels", []) or []}
    new_l = {lkey(d): d for d in run_levels}
    det = {
        (c["scene"], c["renderer"], c["sampler"]) for c in run_curves + list(base_c.values()) if c.get("deterministic")
    }
    out: list[Comparison] = []
    tests: list[Comparison] = []

    def paired(base: dict, new: dict, what: str, test: str):
        """``(key, baseline item, run item)`` for the keys both hold, if their versions
        compare; the missing, incomparable and new items go into ``out``."""
        for k, b in base.items():
            n = new.get(k)
            if n is None:
                out.append(Comparison(MARK_MISSING, k, test, note=f"{what} missing from the run"))
                continue
            why = _versions_note(baseline, run_versions, k[1])
            if why:
                out.append(Comparison(MARK_INCOMPARABLE, k, "", note=f"not comparable: {why}"))
                continue
            yield k, b, n
        for k in new:
            if k not in base:
                out.append(Comparison(MARK_NEW, k, test, note=f"{what} not in the baseline"))

    # ---- levels: log MSE per spp --------------------------------------------
    for k, b, n in paired(base_l, new_l, "level", "level"):
        a = [v for v in b["log_mse"] if v is not None]
        c = [v for v in n["log_mse"] if v is not None]
        if not a or not c:
            out.append(Comparison(MARK_SAME, k, "level", note="no positive MSE to compare"))
            continue
        if k[:3] in det:
            d = float(np.mean(c) - np.mean(a))
            changed = abs(d) > DETERMINISTIC_RTOL
            mark = (MARK_WORSE if d > 0 else MARK_BETTER) if changed else MARK_SAME
            out.append(
                Comparison(
                    mark,
                    k,
                    "level",
                    _fmt(float(np.mean(a))),
                    _fmt(float(np.mean(c))),
                    f"deterministic sampler: log MSE {d:+.2g}" if changed else "",
                    d,
                    0.0 if changed else 1.0,
                )
            )
            continue
        p, d, lo, hi = _welch(a, c)
        tests.append(
            Comparison(
                MARK_SAME,
                k,
                "level",
                _fmt(float(np.mean(a))),
                _fmt(float(np.mean(c))),
                f"log MSE {_fmt(d, lo, hi)}",
                d,
                p,
            )
        )

    # ---- curves: slope, ratio and slope difference to random, flags ------------
    for k, b, n in paired(base_c, new_c, "curve", ""):
        nb, nn = int(b.get("n_seeds") or 0), int(n.get("n_seeds") or 0)
        df = min(nb, nn) - 1
        for test, est, lo, hi, log in (
            ("slope", "slope", "slope_lo", "slope_hi", False),
            ("ratio", "mse_ratio_vs_random", "ratio_lo", "ratio_hi", True),
            ("diff", "slope_diff_vs_random", "diff_lo", "diff_hi", False),
        ):
            vals = [b.get(est), b.get(lo), b.get(hi), n.get(est), n.get(lo), n.get(hi)]
            if any(v is None for v in vals) or (log and min(vals) <= 0):
                continue
            if log:
                vals = [math.log(v) for v in vals]
            se_b, se_n = _se_of(vals[1], vals[2], nb), _se_of(vals[4], vals[5], nn)
            if se_b is None or se_n is None:
                continue
            p, d = _z_test(vals[0], se_b, vals[3], se_n, df)
            unit = "log ratio" if log else test
            tests.append(
                Comparison(
                    MARK_SAME,
                    k,
                    test,
                    _fmt(vals[0], vals[1], vals[2]),
                    _fmt(vals[3], vals[4], vals[5]),
                    f"{unit} {d:+.3f}",
                    d,
                    p,
                )
            )
        sb, sn = b.get("artifact_share"), n.get("artifact_share")
        if sb is not None and sn is not None and sb <= FLAG_LOW and sn >= FLAG_HIGH:
            out.append(
                Comparison(
                    MARK_FLAG,
                    k,
                    "flag",
                    f"{sb:.0%}",
                    f"{sn:.0%}",
                    f"new artifact flag: {sn:.0%} of the images flagged (baseline {sb:.0%})",
                )
            )

    # ---- Holm over every test ----------------------------------------------------
    ps = np.array([t.p for t in tests], dtype=float)
    ok = np.isfinite(ps)
    if ok.any():
        adj = np.full(ps.size, np.nan)
        adj[ok] = holm_adjust(ps[ok])
        rej = np.isfinite(adj) & (adj <= alpha)  # Holm's step-down rejection
        for t, r, q in zip(tests, rej, adj):
            if r:
                t.mark = MARK_WORSE if t.delta > 0 else MARK_BETTER
                t.note += f" (Holm p {q:.1g})"
    out.extend(tests)
    order = {
        m: i
        for i, m in enumerate(
            (MARK_WORSE, MARK_FLAG, MARK_MISSING, MARK_INCOMPARABLE, MARK_BETTER, MARK_NEW, MARK_SAME)
        )
    }
    out.sort(key=lambda c: (order[c.mark], c.key, c.test))
    return out


def format_table(comparisons: list[Comparison], alpha: float = CHECK_ALPHA, verbose: bool = False) -> str:
    """asv-style plain-text table; unchanged tests are summarised unless ``verbose``."""
    head = ("", "test", "baseline", "run", "scene/renderer/sampler/what", "")
    shown = [c for c in comparisons if verbose or c.mark != MARK_SAME]
    rows = [head] + [(c.mark, c.test or "—", c.base, c.new, "/".join(map(str, c.key)), c.note) for c in shown]
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = []
    for j, r in enumerate(rows):
        lines.append("  ".join(v.ljust(widths[i]) for i, v in enumerate(r)).rstrip())
        if j == 0:
            lines.append("  ".join("=" * w for w in widths).rstrip())
    counts = {
        m: sum(c.mark == m for c in comparisons)
        for m in (MARK_WORSE, MARK_FLAG, MARK_MISSING, MARK_INCOMPARABLE, MARK_BETTER, MARK_NEW, MARK_SAME)
    }
    failed = sum(c.failed for c in comparisons)
    lines.append("")
    lines.append(
        f"{len(comparisons)} tests/items: {counts['+']} worse (+), {counts['!']} new flags (!), "
        f"{counts['x']} missing (x), {counts['?']} not comparable (?), {counts['-']} better (-), "
        f"{counts['n']} new (n), {counts[' ']} unchanged; Holm over all tests at {alpha:g}"
    )
    if counts["?"]:
        lines.append(
            f"WARNING: {counts['?']} items were not compared (see their reason); "
            "regenerate the baseline with `samplerbench baseline RUN_DIR -o BASELINE.json`"
        )
    lines.append("FAILED: regression" if failed else "OK: no regression")
    return "\n".join(lines)


def check_run(run, baseline: dict, alpha: float = CHECK_ALPHA, verbose: bool = False):
    """``(comparisons, table text)`` of a run folder against a baseline document."""
    comps = compare(baseline, curves_of(run), levels_of_table(run.results), run.versions(), alpha)
    return comps, format_table(comps, alpha, verbose)
