"""``koksma_hlawka.csv``: the Koksma–Hlawka inequality checked on every analytic render.

For each render of the ``analytic`` renderer, one row about the point set that one pixel
(:data:`harness.renderers.analytic.KH_PIXEL`) actually used.  After the project's schema
``version`` column come the nine specified columns, in their order (:data:`SPEC_COLUMNS`):

``integrand, sampler, spp, seed, star_discrepancy, variation_hk, bound, abs_error, holds``

then what a reader needs to interpret them (:data:`EXTRA_COLUMNS`): ``discrepancy_method``
(``exact``, or the words ``upper bound (delta-cover ...)``), ``star_discrepancy_lower``,
``kind``, ``renderer``, ``sampler_name`` (``sampler`` is the config's label),
``sampler_params``, ``pixel``, ``n_points``.

* ``star_discrepancy`` is ``D*`` of that pixel's N points: exact in 1 and 2 dimensions up
  to 4096 points (``discrepancy_method = exact``), otherwise a delta-cover *upper bound*
  (the method column says so and ``star_discrepancy_lower`` gives the matching lower bound);
* ``bound = variation_hk * star_discrepancy``.  The Koksma–Hlawka inequality
  ``|error| <= V_HK(f) D*(P)`` holds for every point set, random or not, when ``V_HK`` is
  finite; ``holds`` records whether the measured ``abs_error`` (float64) respects it;
* infinite variation: ``bound = inf`` and ``holds`` empty -- the inequality says nothing;
  unknown variation (a declared integrand without one): ``bound`` and ``holds`` empty.

The numbers come from each render's sidecar (``renders/...exr.json``, metadata ``kh``),
written by the renderer when it rendered, so this table is rebuilt without rendering.

References
----------
.. [1] H. Niederreiter, *Random Number Generation and Quasi-Monte Carlo Methods*, SIAM,
   1992, Theorem 2.11 (Koksma–Hlawka inequality).
"""

from __future__ import annotations

import math
from pathlib import Path

FILENAME = "koksma_hlawka.csv"
#: The specified columns, in their order.
SPEC_COLUMNS = (
    "integrand",
    "sampler",
    "spp",
    "seed",
    "star_discrepancy",
    "variation_hk",
    "bound",
    "abs_error",
    "holds",
)
#: What says how each number was obtained (``discrepancy_method``: exact or an upper bound).
EXTRA_COLUMNS = (
    "discrepancy_method",
    "star_discrepancy_lower",
    "kind",
    "renderer",
    "sampler_name",
    "sampler_params",
    "pixel",
    "n_points",
)
COLUMNS = SPEC_COLUMNS + EXTRA_COLUMNS


def kh_row(row: dict, meta: dict) -> dict | None:
    """One table row from a results row and its render's metadata (None: not analytic)."""
    from harness.integrands import parse_variation

    kh, facts = meta.get("kh"), meta.get("integrand")
    if not isinstance(kh, dict) or not isinstance(facts, dict):
        return None
    v = parse_variation(facts.get("variation_hk"))
    dstar = float(kh["star_discrepancy"])
    err = float(kh["abs_error"])
    if math.isnan(v):
        bound, holds = math.nan, None
    elif math.isinf(v):
        bound, holds = math.inf, None
    else:
        bound = v * dstar
        holds = bool(err <= bound)
    return {
        "integrand": row.get("scene"),
        "renderer": row.get("renderer"),
        "sampler": row.get("label", row.get("sampler")),
        "sampler_name": row.get("sampler"),
        "sampler_params": row.get("sampler_params", ""),
        "spp": int(row["spp"]),
        "seed": int(row["seed"]),
        "pixel": int(kh.get("pixel", 0)),
        "n_points": int(kh.get("n", row["spp"])),
        "star_discrepancy": dstar,
        "star_discrepancy_lower": float(kh.get("star_discrepancy_lower", dstar)),
        "discrepancy_method": kh.get("discrepancy_method", ""),
        "variation_hk": v,
        "bound": bound,
        "abs_error": err,
        "holds": holds,
        "kind": facts.get("kind", ""),
    }


def _analytic_rows(run_dir: Path) -> list[dict]:
    """Results rows of analytic renders: from results.csv when present (one read), else rows/."""
    from harness import store

    path = run_dir / "results.csv"
    if path.exists():
        import pandas as pd

        df = pd.read_csv(
            path,
            usecols=lambda c: (
                c in {"scene", "renderer", "renderer_name", "label", "sampler", "sampler_params", "spp", "seed", "exr"}
            ),
            keep_default_na=False,
        )
        if "renderer_name" in df.columns:
            return df[df["renderer_name"] == "analytic"].to_dict("records")
    return [r for r in store.load_rows(run_dir) if r.get("renderer_name") == "analytic"]


def table(run_dir):
    """The Koksma–Hlawka table of a run folder as a DataFrame (empty: no analytic renders)."""
    import pandas as pd

    from harness import store

    run_dir = Path(run_dir)
    out = []
    for row in _analytic_rows(run_dir):
        if not row.get("exr"):
            continue
        side = store.read_json(store.sidecar_path(run_dir / row["exr"])) or {}
        r = kh_row(row, side.get("metadata") or {})
        if r is not None:
            out.append(r)
    df = pd.DataFrame(out, columns=list(COLUMNS))
    if len(df):
        df = df.sort_values(["integrand", "renderer", "sampler", "spp", "seed"], kind="stable")
        df["holds"] = df["holds"].astype(object)
    return df.reset_index(drop=True)


def write(run_dir) -> Path | None:
    """Write ``koksma_hlawka.csv`` in the run folder (atomically); None if no analytic renders.

    Skipped when results.csv and the table are those of the last write (a cached rerun).
    """
    from harness import store

    run_dir = Path(run_dir)
    path, stamp_path = run_dir / FILENAME, run_dir / ".koksma_hlawka.json"
    results = store.sha256_file(run_dir / "results.csv")
    stamp = store.read_json(stamp_path)
    if results and stamp and stamp.get("results") == results and stamp.get("table") == store.sha256_file(path):
        return path
    df = table(run_dir)
    if not len(df):
        return None
    store.write_csv_atomic(path, df)
    if results:
        store.write_json_atomic(stamp_path, {"results": results, "table": store.sha256_file(path)})
    return path


def read(run_dir):
    """The table as written (``holds`` as True/False/None), or None if absent."""
    import pandas as pd

    path = Path(run_dir) / FILENAME
    if not path.exists():
        return None
    df = pd.read_csv(path)

    def hold(v):
        if isinstance(v, str):
            return {"true": True, "false": False}.get(v.strip().lower())
        if isinstance(v, bool):
            return v
        return None if v is None or (isinstance(v, float) and math.isnan(v)) else bool(v)

    df["holds"] = df["holds"].map(hold).astype(object)
    return df
