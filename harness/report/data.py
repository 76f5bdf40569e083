"""Reading a run folder for the report and the CI check.

The report reads only files: ``results.csv`` (one row per render), ``convergence.csv``
(one row per curve), ``config.yaml``, ``machine.json``, the renders under
``renders/<scene>/<renderer>/<sampler label>/spp<N>-seed<S>.exr`` and the references
under ``references/<scene>/<renderer>.exr`` (+ ``.var.exr``).  Nothing is re-rendered.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness import UserError

# Order in which error metrics are preferred when one curve metric is shown.
METRIC_PREFERENCE = ("mse_corrected", "mse", "relmse", "rmse")


class RunFolderError(UserError):
    """The folder is not a samplerbench run folder (or misses a file the command needs)."""


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        return {}
    except json.JSONDecodeError as exc:
        raise RunFolderError(f"not valid JSON ({exc.msg} at line {exc.lineno})", file=str(path)) from None
    except UnicodeDecodeError:
        raise RunFolderError("not a text file", file=str(path)) from None


def _read_yaml(path: Path) -> dict:
    import yaml

    try:
        return yaml.safe_load(path.read_text()) or {}
    except FileNotFoundError:
        return {}
    except yaml.YAMLError as exc:
        raise RunFolderError(f"not valid YAML: {' '.join(str(exc).split())}", file=str(path)) from None
    except UnicodeDecodeError:
        raise RunFolderError("not a text file", file=str(path)) from None


def ensure_csvs(run_dir: Path, rebuild: bool = False) -> None:
    """Make sure results.csv and convergence.csv exist, assembling them from ``rows/``.

    ``rebuild`` re-assembles even when they exist (``samplerbench report``).
    """
    rows = run_dir / "rows"
    have = (run_dir / "results.csv").exists() and (run_dir / "convergence.csv").exists()
    if rows.is_dir() and (rebuild or not have):
        from harness import store

        store.assemble(run_dir)
        return
    if not have:
        missing = [n for n in ("results.csv", "convergence.csv") if not (run_dir / n).exists()]
        raise RunFolderError(f"missing {', '.join(missing)} and no rows/ folder to assemble them from",
                             file=str(run_dir), allowed="a run folder written by `samplerbench run`")


@dataclass
class Run:
    """One run folder's tables and metadata."""

    run_dir: Path
    results: "object"      # pandas DataFrame, one row per render
    convergence: "object"  # pandas DataFrame, one row per curve
    config: dict = field(default_factory=dict)
    machine: dict = field(default_factory=dict)

    # -- identities ---------------------------------------------------------
    @property
    def scenes(self) -> list[str]:
        return _ordered(self.results["scene"])

    @property
    def renderers(self) -> list[str]:
        return _ordered(self.results["renderer"])

    @property
    def labels(self) -> list[str]:
        return _ordered(self.results["label"])

    @property
    def spps(self) -> list[int]:
        return sorted(int(s) for s in set(self.results["spp"]))

    def sampler_of(self, label: str) -> tuple[str, dict]:
        """Registry name and parameters of the sampler behind ``label``."""
        row = self.results[self.results["label"] == label].iloc[0]
        name = row["sampler_name"] if "sampler_name" in row.index else row["sampler"]
        return str(name), parse_params(row.get("sampler_params", ""))

    def image_path(self, scene, renderer, label, spp, seed) -> Path | None:
        """Path of one render, or None when it is not on disk."""
        sel = self.results
        sel = sel[(sel["scene"] == scene) & (sel["renderer"] == renderer) & (sel["label"] == label)
                  & (sel["spp"] == spp) & (sel["seed"] == seed)]
        for col in ("path", "image", "exr"):
            if col in sel.columns and len(sel) and isinstance(sel.iloc[0][col], str):
                p = self.run_dir / sel.iloc[0][col]
                if p.exists():
                    return p
        names = [label]
        if len(sel):
            names.append(str(sel.iloc[0]["sampler"]))
        for name in names:
            p = self.run_dir / "renders" / scene / renderer / name / f"spp{int(spp)}-seed{int(seed)}.exr"
            if p.exists():
                return p
        return None

    def reference_paths(self, scene, renderer) -> tuple[Path | None, Path | None]:
        from harness import store

        paths = store.run_reference_paths(self.run_dir, scene, renderer)
        mean, var = paths["mean"], paths["var"]
        return (mean if mean.exists() else None), (var if var.exists() else None)

    def versions(self) -> dict:
        """Versions that make two runs comparable: samplerbench and each renderer's."""
        out = {}
        m = self.machine or {}
        vers = m.get("versions", {}) if isinstance(m.get("versions"), dict) else {}
        sb = vers.get("samplerbench") or m.get("samplerbench") or m.get("samplerbench_version")
        if sb is None:
            import harness

            sb = harness.__version__
        out["samplerbench"] = str(sb)
        renderers = {}
        for src in (m.get("renderers"), vers.get("renderers")):
            if isinstance(src, dict):
                for k, v in src.items():
                    renderers[k] = v.get("version") if isinstance(v, dict) else v
        if "renderer_version" in self.results.columns:
            for r, g in self.results.groupby("renderer"):
                renderers.setdefault(str(r), str(g["renderer_version"].iloc[0]))
        for r in self.renderers:
            renderers.setdefault(r, None)
            if renderers[r] is not None:
                renderers[r] = str(renderers[r])
        out["renderers"] = {k: renderers[k] for k in sorted(renderers)}
        return out


def _ordered(values) -> list:
    """Unique values in first-seen order (keeps the config's order)."""
    seen = {}
    for v in values:
        seen.setdefault(v, None)
    return list(seen)


def parse_params(value) -> dict:
    """``sampler_params`` cell (JSON text, or empty) to a dict."""
    if isinstance(value, dict):
        return value
    if value is None or (isinstance(value, float) and np.isnan(value)) or str(value).strip() in ("", "{}"):
        return {}
    try:
        out = json.loads(value)
    except (TypeError, json.JSONDecodeError):
        return {}
    return out if isinstance(out, dict) else {}


def _params_key(value) -> str:
    return json.dumps(parse_params(value), sort_keys=True)


def _curve_labels(results, convergence) -> list[str]:
    """Sampler label of each convergence row.

    Curves are fitted per (scene, renderer, sampler, sampler_params); the label the
    config gave that sampler is looked up in results.csv (falls back to the name).
    """
    if not len(convergence):
        return []
    keys = {}
    has_params = "sampler_params" in results.columns and "sampler_params" in convergence.columns
    for _, r in results.drop_duplicates(["scene", "renderer", "sampler", "label"]).iterrows():
        k = (r["scene"], r["renderer"], str(r["sampler"]),
             _params_key(r.get("sampler_params")) if has_params else "")
        keys.setdefault(k, str(r["label"]))
    out = []
    for _, c in convergence.iterrows():
        k = (c["scene"], c["renderer"], str(c["sampler"]),
             _params_key(c.get("sampler_params")) if has_params else "")
        out.append(keys.get(k, str(c["sampler"])))
    return out


def load_run(run_dir, rebuild: bool = False) -> Run:
    """Read a run folder (assembling its CSVs from ``rows/`` if needed)."""
    import pandas as pd

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunFolderError("no such run folder", file=str(run_dir))
    ensure_csvs(run_dir, rebuild=rebuild)
    try:
        results = pd.read_csv(run_dir / "results.csv", keep_default_na=True)
        convergence = pd.read_csv(run_dir / "convergence.csv", keep_default_na=True)
    except pd.errors.EmptyDataError as exc:
        raise RunFolderError(f"empty table: {exc}", file=str(run_dir)) from None
    need = {"scene", "renderer", "sampler", "spp", "seed"}
    if not need <= set(results.columns):
        raise RunFolderError(f"results.csv lacks columns {sorted(need - set(results.columns))}",
                             file=str(run_dir / "results.csv"))
    if "label" not in results.columns:
        results["label"] = results["sampler"]
    results["label"] = results["label"].astype(str)
    results["spp"] = results["spp"].astype(int)
    results["seed"] = results["seed"].astype(int)
    from harness.convergence import as_bool

    for col in ("artifact_flag", "reference_noise_flag"):
        if col in results.columns:
            results[col] = as_bool(results[col])
    if "artifact_flag" in convergence.columns:
        convergence["artifact_flag"] = as_bool(convergence["artifact_flag"])
    for col in ("scene", "renderer", "sampler", "metric"):
        if col in convergence.columns:
            convergence[col] = convergence[col].astype(str)
    if "label" not in convergence.columns:
        convergence["label"] = _curve_labels(results, convergence)
    convergence["label"] = convergence["label"].astype(str)
    return Run(run_dir=run_dir, results=results, convergence=convergence,
               config=_read_yaml(run_dir / "config.yaml"), machine=_read_json(run_dir / "machine.json"))
