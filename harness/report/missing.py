"""What a run folder lacks, for the report to say on its first screen.

A run can be interrupted, a job can fail, a file can be deleted or replaced after its
metrics were computed.  The report still builds from what is there; this module lists
what is not, and why as far as the files tell:

* **rows**: a job of the config's matrix (scene x renderer x sampler x spp x seed,
  with each sampler's own ``renderers`` / ``spp`` restrictions) has no row in
  results.csv -- its EXR is on disk (metrics not computed: the run stopped after
  rendering) or not (not rendered: failed, interrupted, or excluded by ``--only``);
* **renders**: a row whose EXR is gone, or whose EXR's sha256 is not the one its
  metrics were computed from (replaced since: showing it would present a stale image
  as the one measured);
* **references**: a (scene, renderer) without its reference (no error maps, artifact
  views or noise floor for it);
* **curves**: a (scene, renderer, sampler) with rows but no convergence.csv row.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace


@dataclass
class Missing:
    """What is missing, as short sentences per kind, and the renders not to show."""

    rows: list[str] = field(default_factory=list)
    renders: list[str] = field(default_factory=list)
    references: list[str] = field(default_factory=list)
    curves: list[str] = field(default_factory=list)
    bad_renders: set = field(default_factory=set)  # relative EXR paths not to show

    def __bool__(self):
        return bool(self.rows or self.renders or self.references or self.curves)

    def items(self):
        return [
            ("rows", self.rows),
            ("renders", self.renders),
            ("references", self.references),
            ("curves", self.curves),
        ]


def _label(entry, key="label") -> str:
    return str(entry.get(key) or entry.get("name")) if isinstance(entry, dict) else str(entry)


def expected_jobs(config: dict) -> set | None:
    """``{(scene, renderer, sampler label, spp, seed)}`` of a resolved config, or None.

    Only a resolved config (``config.yaml`` of a run folder: explicit lists) is read;
    anything else returns None (the report then cannot say which rows are missing).
    """
    try:
        from harness.renderers.analytic import renders_scene  # the planner's own pairing rule

        # (label, the entry as renders_scene reads it) and (label, renderer name)
        scenes = [
            (_label(s), SimpleNamespace(integrand=s.get("integrand") if isinstance(s, dict) else None))
            for s in config["scenes"]
        ]
        renderers = [(_label(r), _label(r, "name")) for r in config["renderers"]]
        spps = [int(n) for n in config["spp"]]
        seeds = [int(s) for s in config["seeds"]]
        jobs = set()
        for s in config["samplers"]:
            lab = _label(s)
            rs = s.get("renderers") if isinstance(s, dict) else None
            ns = s.get("spp") if isinstance(s, dict) else None
            for sc, entry in scenes:
                for r, name in renderers:
                    if (rs and r not in rs) or not renders_scene(name, entry):
                        continue
                    for n in [int(v) for v in ns] if isinstance(ns, list) else spps:
                        for seed in seeds:
                            jobs.add((sc, r, lab, n, seed))
        return jobs
    except (KeyError, TypeError, ValueError):
        return None


def _ranges(values) -> str:
    return ", ".join(str(v) for v in sorted(values))


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def find_missing(run) -> Missing:
    """Compare the run folder with its config and its own tables (see the module doc)."""
    m = Missing()
    res, conv, run_dir = run.results, run.convergence, run.run_dir
    have = set(
        zip(
            res["scene"].astype(str),
            res["renderer"].astype(str),
            res["label"].astype(str),
            res["spp"].astype(int),
            res["seed"].astype(int),
        )
    )
    expected = expected_jobs(run.config)
    if expected is not None:
        lost = expected - have
        groups: dict = {}
        for sc, r, lab, n, seed in lost:
            exr = run_dir / "renders" / sc / r / lab / f"spp{n}-seed{seed}.exr"
            why = "rendered, metrics not computed" if exr.exists() else "not rendered"
            groups.setdefault((sc, r, lab, why), []).append((n, seed))
        for (sc, r, lab, why), jobs in sorted(groups.items()):
            spps = sorted({n for n, _ in jobs})
            seeds = sorted({s for _, s in jobs})
            m.rows.append(
                f"{sc} · {r} · {lab}: {len(jobs)} of the config's renders have no row "
                f"(spp {_ranges(spps)}; seeds {_ranges(seeds)}) — {why}"
            )
    elif not run.config:
        m.rows.append("config.yaml is missing: cannot tell which renders the run should have")
    if "exr" in res.columns:
        sha = res["exr_sha256"] if "exr_sha256" in res.columns else None
        gone, changed = {}, {}
        for i, rel in enumerate(res["exr"]):
            if not isinstance(rel, str):
                continue
            p = run_dir / rel
            key = (res["scene"].iat[i], res["renderer"].iat[i], res["label"].iat[i])
            if not p.exists():
                gone.setdefault(key, []).append(rel)
                m.bad_renders.add(rel)
            elif sha is not None and isinstance(sha.iat[i], str) and len(sha.iat[i]) == 64 and _sha256(p) != sha.iat[i]:
                changed.setdefault(key, []).append(rel)
                m.bad_renders.add(rel)
        for (sc, r, lab), rels in sorted(gone.items()):
            m.renders.append(
                f"{sc} · {r} · {lab}: {len(rels)} EXR file(s) listed in results.csv are gone "
                f"(e.g. {rels[0]}); their images are not shown, their metrics are"
            )
        for (sc, r, lab), rels in sorted(changed.items()):
            m.renders.append(
                f"{sc} · {r} · {lab}: {len(rels)} EXR file(s) changed since their metrics "
                f"were computed (sha256 differs; e.g. {rels[0]}); not shown — rerun "
                f"`samplerbench run` to re-measure them"
            )
    for sc in run.scenes:
        for r in sorted(set(res.loc[res["scene"] == sc, "renderer"])):
            mean, _ = run.reference_paths(sc, r)
            if mean is None:
                m.references.append(
                    f"{sc} · {r}: no reference image — no error maps, artifact views or reference-noise floor for it"
                )
    if len(res):
        curves = set(zip(conv["scene"], conv["renderer"], conv["label"])) if len(conv) else set()
        levels = res.groupby(["scene", "renderer", "label"], sort=False)["spp"].nunique()
        for key, n_levels in levels.items():
            if n_levels >= 2 and key not in curves:
                m.curves.append(
                    f"{' · '.join(map(str, key))}: rows but no convergence.csv curve "
                    f"(convergence.csv out of date: `samplerbench report RUN_DIR` "
                    f"re-assembles it)"
                )
    return m
