"""Experiment configuration: a strict pydantic schema, YAML loading with line numbers.

An experiment YAML names the scenes, renderers, samplers, spp levels, seeds, the
reference and the executor.  Loading validates *everything* a user can get wrong
before anything is written: YAML syntax, types, unknown keys (with a "did you mean"),
scene/sampler/renderer names, spp <= 0, missing scene files, native Mitsuba samplers
scheduled on the embree renderer.  Every problem is raised as one
:class:`harness.ConfigError` naming ``file:line`` and the dotted key path.

>>> cfg = load_config("configs/quick.yaml")           # doctest: +SKIP
>>> [s.label for s in cfg.samplers]                    # doctest: +SKIP
['random', 'fixed', 'stratified', 'halton-owen', 'sobol']

Relative scene-file paths are resolved against the config file's folder; ``output``
and ``cache`` are relative to the current directory (like any CLI output option).
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import os
import re
import typing
import warnings
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from harness import ConfigError
from harness.safeyaml import CONFIG_LIMITS, compose_bounded, construct, read_text_bounded

SCHEMA_VERSION = 1
NATIVE_PREFIX = "mitsuba:"
_LABEL_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+-]*$")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=False)


# --------------------------------------------------------------------------- models
class SceneSpec(_Strict):
    """One scene: a built-in name or a scene YAML file, at a resolution."""

    name: str | None = Field(None, description="built-in scene name (harness.scenes.builtin_names())")
    file: str | None = Field(None, description="path to a scene YAML or Mitsuba 3 XML (relative to the config file)")
    label: str | None = Field(None, description="folder name in the run folder (default: name or file stem)")
    resolution: int | list[int] | None = Field(
        None, description="image width (square) or [width, height]; default: top-level resolution"
    )
    max_depth: int | None = Field(None, ge=1, description="override the scene's max path depth")
    rr_depth: int | None = Field(None, ge=1, description="override the depth where Russian roulette starts")
    integrand: str | dict[str, Any] | None = Field(
        None,
        description="analytic renderer: a built-in integrand (harness.integrands.builtin_names()), "
        "an integrand .yaml (relative to the config file) or an inline declaration",
    )

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, v):
        if isinstance(v, str):
            from harness.integrands import builtin_names as _integrands

            if v in _integrands():
                return {"integrand": v}
            if v.endswith((".yaml", ".yml", ".xml")) or "/" in v:
                return {"file": v}
            return {"name": v}
        return v

    @model_validator(mode="after")
    def _one_source(self):
        if sum(x is not None for x in (self.name, self.file, self.integrand)) != 1:
            raise ValueError(
                "give exactly one of 'name' (built-in scene), 'file' (scene YAML) or 'integrand' (analytic renderer)"
            )
        if self.label is not None and not _LABEL_RE.match(self.label):
            raise ValueError(f"label {self.label!r} must match {_LABEL_RE.pattern}")
        if isinstance(self.resolution, list):
            if len(self.resolution) != 2:
                raise ValueError("resolution must be one integer or [width, height]")
        res = [self.resolution] if isinstance(self.resolution, int) else (self.resolution or [])
        if any(r <= 0 for r in res):
            raise ValueError("resolution must be positive")
        return self

    @property
    def key(self) -> str:
        if self.label:
            return self.label
        if self.integrand is not None:
            i = self.integrand
            return (
                str(i.get("name", "integrand"))
                if isinstance(i, dict)
                else (Path(i).stem if i.endswith((".yaml", ".yml")) or "/" in i else i)
            )
        return self.name if self.name else Path(self.file).stem


class RendererSpec(_Strict):
    """A renderer: ``embree`` or ``mitsuba`` (with a JIT variant)."""

    name: Literal["embree", "mitsuba", "analytic"] = Field(description="renderer name")
    variant: str | None = Field(None, description="Mitsuba variant, e.g. llvm_ad_rgb (mitsuba only)")
    label: str | None = Field(None, description="folder name (default: the renderer name)")
    options: dict[str, Any] = Field(default_factory=dict, description="extra renderer options")

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, v):
        return {"name": v} if isinstance(v, str) else v

    @model_validator(mode="after")
    def _check(self):
        if self.variant is not None and self.name != "mitsuba":
            raise ValueError("'variant' only applies to the mitsuba renderer")
        if self.label is not None and not _LABEL_RE.match(self.label):
            raise ValueError(f"label {self.label!r} must match {_LABEL_RE.pattern}")
        if "threads" in self.options:
            raise ValueError("'threads' is set by the executor (workers x threads <= cores)")
        return self

    @property
    def key(self) -> str:
        return self.label or self.name

    def get_options(self) -> dict:
        opts = dict(self.options)
        if self.variant is not None:
            opts["variant"] = self.variant
        return opts


class SppRange(_Strict):
    """A geometric range of spp levels: min, min*factor, ..., <= max."""

    min: int = Field(1, ge=1)
    max: int = Field(ge=1)
    factor: int = Field(2, ge=2)

    @model_validator(mode="after")
    def _order(self):
        if self.max < self.min:
            raise ValueError(f"max ({self.max}) must be >= min ({self.min})")
        return self

    def levels(self) -> list[int]:
        out, n = [], self.min
        while n <= self.max:
            out.append(n)
            n *= self.factor
        return out


class SamplerSpec(_Strict):
    """A sampler: a shared sampler name (or ``mitsuba:<plugin>``), its parameters, a label."""

    name: str = Field(
        description="samplers.names() (built-in or an installed 'samplerbench.samplers' entry "
        "point), a 'package.module:Class' reference, or mitsuba:<plugin> "
        "(mitsuba renderer only)"
    )
    params: dict[str, Any] = Field(default_factory=dict, description="sampler parameters")
    label: str | None = Field(None, description="label in results and folders (default: name + params)")
    renderers: list[str] | None = Field(
        None, description="restrict this sampler to these renderer labels (default: all)"
    )
    spp: list[Annotated[int, Field(gt=0)]] | SppRange | None = Field(
        None,
        description="this sampler's own spp levels (default: the experiment's), e.g. for "
        "native Mitsuba samplers that take only some counts",
    )

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, v):
        return {"name": v} if isinstance(v, str) else v

    @model_validator(mode="after")
    def _check_label(self):
        if self.label is not None and not _LABEL_RE.match(self.label):
            raise ValueError(f"label {self.label!r} must match {_LABEL_RE.pattern}")
        return self

    @property
    def native(self) -> bool:
        return self.name.startswith(NATIVE_PREFIX)

    @property
    def key(self) -> str:
        if self.label:
            return self.label
        base = self.name.replace(":", "-")
        parts = [base]
        for k in sorted(self.params):
            v = self.params[k]
            parts.append(str(v) if isinstance(v, str) else f"{k}{v}")
        return re.sub(r"[^A-Za-z0-9._+-]", "_", "-".join(parts))


class ReferenceSpec(_Strict):
    """The converged reference: ``spp`` samples split into ``batches`` independent seeds."""

    spp: int = Field(4096, ge=1, description="total reference samples per pixel")
    batches: int = Field(8, ge=2, description="independent batches for the variance-of-the-mean image")
    renderer: str | None = Field(
        None, description="renderer label that renders the reference for all (default: each its own)"
    )
    seed: int = Field(1_000_000, ge=0, lt=2**32 - 4096, description="first batch seed (batches use seed, seed+1, ...)")
    agreement: bool = Field(True, description="write reference_agreement.csv (cross-renderer rows)")

    @model_validator(mode="after")
    def _divisible(self):
        if self.spp % self.batches:
            raise ValueError(f"spp ({self.spp}) must be a multiple of batches ({self.batches})")
        return self


class ExecutorSpec(_Strict):
    """Where jobs run: a local process pool (default) or a Dask distributed scheduler."""

    kind: Literal["local", "dask"] = "local"
    workers: int | None = Field(None, ge=1, description="local worker processes (default: cores)")
    scheduler: str | None = Field(None, description="dask scheduler address tcp://HOST:PORT")
    threads: int | None = Field(None, ge=1, description="renderer threads per job (default: cores // workers)")

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, v):
        return {"kind": v} if isinstance(v, str) else v

    @model_validator(mode="after")
    def _check(self):
        if self.kind == "dask" and not self.scheduler:
            raise ValueError("executor kind 'dask' needs 'scheduler: tcp://HOST:PORT'")
        if self.scheduler is not None:
            if self.kind != "dask":
                raise ValueError("'scheduler' needs kind: dask")
            if not re.match(r"^(tcp|tls|inproc|ws|wss)://[^/:\s]+(:\d+)?$", self.scheduler):
                raise ValueError(f"scheduler {self.scheduler!r} is not an address like tcp://HOST:PORT")
        return self


class FitSpec(_Strict):
    """The convergence fit's range of spp levels, fixed before the data are seen.

    Levels outside ``[spp_min, spp_max]`` are rendered and shown but not fitted
    (harness.stats.convergence).  Writing a ``fit:`` block asks for fits with intervals:
    the range must then hold at least 3 levels of every sampler and the run at least
    the minimum number of seeds (8).
    """

    spp_min: int = Field(
        4,
        ge=1,
        description="lowest spp level fitted (default 4: below it the "
        "rare large errors of a render are mostly not drawn yet)",
    )
    spp_max: int | None = Field(None, ge=1, description="highest spp level fitted (default: all)")

    @model_validator(mode="after")
    def _order(self):
        if self.spp_max is not None and self.spp_max < self.spp_min:
            raise ValueError(f"spp_max ({self.spp_max}) is below spp_min ({self.spp_min})")
        return self


#: Where a row metric is computed: at every spp level, only at each sampler's top
#: level, or nowhere (its column is then NaN and the row's ``metrics_skipped`` names it).
METRIC_LEVELS = ("top", "all", "off")
MetricLevel = Literal["top", "all", "off"]


class MetricsSpec(_Strict):
    """Which row metrics a run computes, at which spp levels, and which curves it fits.

    The squared-error family (MSE, relMSE and their corrected forms, with tiles) and the
    artifact statistics are computed at every level: the convergence fits and the
    artifact flags' multiple-testing read every level.  The costlier image metrics are
    chosen per metric: ``all`` levels, the ``top`` level of each sampler (every seed
    there), or ``off``.  HDR-FLIP defaults to ``top``: it costs about as much as a
    64-spp render at 128^2 (``samplerbench bench metrics``) and has no rate theory, so
    the report reads it where it is final.  A bare list is the ``curves`` shorthand.
    """

    curves: list[str] | None = Field(
        None, description="convergence-curve metrics to fit (harness.stats.convergence.METRICS; default: its defaults)"
    )
    flip: MetricLevel = Field(
        "top", description="HDR-FLIP: top (each sampler's top spp level, every seed), all (every level) or off"
    )
    ssim: MetricLevel = Field("all", description="SSIM: all, top or off")
    blur_sigma: float = Field(
        1.0,
        description="Gaussian sigma in pixels of the 'error you see' columns "
        "(blur_mse, blur_mse_corrected, lowfreq_error_share; "
        "harness.metrics.perceptual), > 0",
    )

    @field_validator("blur_sigma", mode="before")
    @classmethod
    def _positive_sigma(cls, v):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v > 0) or v != v or v == float("inf"):
            raise ValueError(f"blur_sigma must be a number of pixels > 0 (allowed: e.g. 0.5, 1, 2), got {v!r}")
        return float(v)

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, v):
        return {"curves": v} if isinstance(v, list) else v

    @field_validator("flip", "ssim", mode="before")
    @classmethod
    def _yaml_bool(cls, v):
        # YAML 1.1 reads a bare off/no/false as False and on/yes/true as True
        return {False: "off", True: "all"}.get(v, v) if isinstance(v, bool) else v

    #: optional row metrics and the curve metrics (harness.stats.convergence.METRICS) each feeds
    OPTIONAL: typing.ClassVar[dict] = {"flip": ("flip",), "ssim": ("dssim",)}

    def computed(self, spp: int, top_spp: int) -> tuple[str, ...]:
        """The optional metrics a row at ``spp`` computes (its sampler's top level ``top_spp``)."""
        return tuple(
            m for m in self.OPTIONAL if getattr(self, m) == "all" or (getattr(self, m) == "top" and spp == top_spp)
        )


class ExperimentConfig(_Strict):
    """A samplerbench experiment (``samplerbench run CONFIG``)."""

    version: int = Field(SCHEMA_VERSION, description="config schema version")
    experiment: str = Field(description="experiment name (folder under output)")
    description: str | None = None
    output: str = Field("reports", description="output folder; run folder is output/experiment/run-id")
    run_id: str | None = Field(None, description="run folder name (default: hash of the config)")
    cache: str = Field("cache", description="cache folder (references)")
    resolution: int | list[int] = Field(64, description="default scene resolution: width or [w, h]")
    scenes: list[SceneSpec] = Field(min_length=1)
    renderers: list[RendererSpec] = Field(min_length=1)
    samplers: list[SamplerSpec] = Field(min_length=1)
    spp: list[Annotated[int, Field(gt=0)]] | SppRange = Field(description="spp levels: a list, or {min, max, factor}")
    seeds: int | list[int] = Field(3, description="number of seeds (0..n-1) or an explicit list")
    reference: ReferenceSpec = Field(default_factory=ReferenceSpec)
    metrics: MetricsSpec = Field(
        default_factory=MetricsSpec,
        description="row metrics and their spp levels (flip, ssim: top|all|off) and the "
        "convergence curves to fit (curves:, or a bare list)",
    )
    fit: FitSpec = Field(default_factory=FitSpec, description="spp range of the convergence fits")
    executor: ExecutorSpec = Field(default_factory=ExecutorSpec)
    report: bool = Field(True, description="build the HTML report at the end")
    progressive: bool = Field(
        True,
        description="render all spp levels of a nested sampler (samplers.facts(name).nested) once, "
        "at the top spp, and write every level from the running sums; false: one "
        "render per level (samplers that are not nested always render per level)",
    )

    # not part of the YAML: where it came from (for resolving relative scene files)
    _source: str | None = None
    _lines: tuple | None = None

    def where(self, *loc) -> str | None:
        """``file:line`` of a key path in the source YAML (for errors found after loading)."""
        if not self._source:
            return None
        line = _line_for(loc, *self._lines) if self._lines else None
        return f"{self._source}:{line}" if line else self._source

    @field_validator("version")
    @classmethod
    def _version(cls, v):
        if v != SCHEMA_VERSION:
            raise ValueError(f"unsupported config version {v} (this samplerbench reads version {SCHEMA_VERSION})")
        return v

    @field_validator("experiment", "run_id")
    @classmethod
    def _safe_name(cls, v):
        if v is not None and not _LABEL_RE.match(v):
            raise ValueError(f"{v!r} must be a folder-safe name matching {_LABEL_RE.pattern}")
        return v

    @field_validator("spp")
    @classmethod
    def _spp(cls, v):
        if isinstance(v, list):
            if not v:
                raise ValueError("spp needs at least one level")
            for x in v:
                if x <= 0:
                    raise ValueError(f"spp levels must be positive integers, got {x}")
            if len(set(v)) != len(v):
                raise ValueError("spp levels must be distinct")
        return v

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v):
        if isinstance(v, int):
            if v < 1:
                raise ValueError(f"seeds must be a positive count, got {v}")
        else:
            if not v:
                raise ValueError("seeds list is empty")
            if any(s < 0 or s >= 2**32 for s in v):
                raise ValueError("seeds must be in [0, 2**32)")
            if len(set(v)) != len(v):
                raise ValueError("seeds must be distinct")
        return v

    @field_validator("resolution")
    @classmethod
    def _res(cls, v):
        vals = [v] if isinstance(v, int) else v
        if isinstance(v, list) and len(v) != 2:
            raise ValueError("resolution must be one integer or [width, height]")
        if any(x <= 0 for x in vals):
            raise ValueError("resolution must be positive")
        return v

    # -- derived ------------------------------------------------------------
    def spp_levels(self) -> list[int]:
        """The experiment's spp levels (union with the samplers' own levels)."""
        levels = set(_levels(self.spp))
        for s in self.samplers:
            if s.spp is not None:
                levels |= set(_levels(s.spp))
        return sorted(levels)

    def sampler_spp(self, sampler: SamplerSpec) -> list[int]:
        """spp levels rendered with ``sampler``."""
        return _levels(sampler.spp if sampler.spp is not None else self.spp)

    def sampler_sources(self) -> dict[str, dict]:
        """Where each third-party or file-backed sampler comes from, by sampler label.

        ``samplers.provenance``: package, version and source sha256 of a plugin class, a
        points file's sha256; built-in and native samplers are left out (the harness's own
        code fingerprint covers them).  Part of those samplers' rows' cache keys and written
        to the run folder's ``sampler_sources.json``.
        """
        import samplers as _s

        out = {}
        for s in self.samplers:
            if not s.native:
                src = _s.provenance(s.name, s.params)
                if src:
                    out[s.key] = src
        return out

    def seed_list(self) -> list[int]:
        return list(range(self.seeds)) if isinstance(self.seeds, int) else list(self.seeds)

    def scene_resolution(self, scene: SceneSpec) -> tuple[int, int]:
        r = scene.resolution if scene.resolution is not None else self.resolution
        return (r, r) if isinstance(r, int) else (r[0], r[1])

    def scene_path(self, scene: SceneSpec) -> str:
        """Built-in name, or the scene file path resolved against the config folder."""
        if scene.name:
            return scene.name
        p = Path(scene.file).expanduser()
        if not p.is_absolute() and self._source:
            p = Path(self._source).parent / p
        return str(p)

    def content_hash(self) -> str:
        """Hash of what determines the results (not where or how they are computed)."""
        # defaults are left out, so that a schema gaining an optional key (with a default
        # that changes nothing) keeps every existing run's hash
        d = self.model_dump(
            mode="json",
            exclude_defaults=True,
            exclude={"output", "run_id", "cache", "executor", "report", "description", "progressive"},
        )
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()

    def default_run_id(self) -> str:
        return self.run_id or self.content_hash()[:12]


def _levels(spp) -> list[int]:
    return sorted(set(spp)) if isinstance(spp, list) else spp.levels()


# --------------------------------------------------------------------------- YAML
def _line_map(node, path=(), out=None, key_lines=None):
    """Map key paths (tuples) to 1-based lines; raises on duplicate mapping keys."""
    if out is None:
        out, key_lines = {}, {}
    out[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        seen = {}
        for k, v in node.value:
            key = k.value if isinstance(k, yaml.ScalarNode) else str(k.value)
            if key in seen:
                raise _Dup(key, path, k.start_mark.line + 1, seen[key])
            seen[key] = k.start_mark.line + 1
            key_lines[path + (key,)] = k.start_mark.line + 1
            _line_map(v, path + (key,), out, key_lines)
    elif isinstance(node, yaml.SequenceNode):
        for i, v in enumerate(node.value):
            _line_map(v, path + (i,), out, key_lines)
    return out, key_lines


class _Dup(Exception):
    def __init__(self, key, path, line, first):
        self.key, self.path, self.line, self.first = key, path, line, first


def dotted(path) -> str:
    """('samplers', 2, 'name') -> 'samplers[2].name'."""
    s = ""
    for p in path:
        if isinstance(p, int):
            s += f"[{p}]"
        else:
            s += ("." if s else "") + str(p)
    return s


def _model_at(loc) -> type[BaseModel] | None:
    """The pydantic model class whose fields are addressed by ``loc``."""
    cls: Any = ExperimentConfig
    for part in loc:
        if isinstance(part, int):
            continue
        if not (isinstance(cls, type) and issubclass(cls, BaseModel)):
            return None
        f = cls.model_fields.get(part)
        if f is None:
            return None
        cls = _find_model(f.annotation)
    return cls if isinstance(cls, type) and issubclass(cls, BaseModel) else None


def _find_model(ann):
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for a in typing.get_args(ann):
        m = _find_model(a)
        if m is not None:
            return m
    return None


def _did_you_mean(word: str, options) -> str:
    m = difflib.get_close_matches(str(word), list(options), n=1, cutoff=0.6)
    return f" (did you mean {m[0]!r}?)" if m else ""


def _clean_loc(loc) -> tuple:
    # pydantic puts union-member tags ('int', 'list[int]', 'function-after[...]') in loc
    out = []
    for p in loc:
        if isinstance(p, str) and (
            p in {"int", "str", "list[int]", "SppRange", "bool"} or "[" in p or p.startswith("function-")
        ):
            continue
        out.append(p)
    return tuple(out)


def _line_for(loc, lines, key_lines) -> int | None:
    loc = tuple(loc)
    while True:
        if loc in key_lines:
            return key_lines[loc]
        if loc in lines:
            return lines[loc]
        if not loc:
            return None
        loc = loc[:-1]


def _short(v, n=40) -> str:
    s = repr(v)
    return s if len(s) <= n else s[: n - 3] + "..."


def _from_validation_error(exc: ValidationError, file: str, lines, key_lines) -> ConfigError:
    errors = exc.errors(include_url=False)
    # prefer the most specific error: unknown keys first, then the deepest path
    # (a type mismatch against one member of a union is less telling than a value error
    # inside the member whose type matched)
    errors.sort(key=lambda e: (e["type"] != "extra_forbidden", e["type"].endswith("_type"), -len(e["loc"])))
    e = errors[0]
    loc = _clean_loc(e["loc"])
    line = _line_for(loc, lines, key_lines)
    where = f"{file}:{line}" if line else file
    allowed = None
    if e["type"] == "extra_forbidden":
        model = _model_at(loc[:-1])
        fields = sorted(model.model_fields) if model else []
        msg = f"unknown key {loc[-1]!r}{_did_you_mean(loc[-1], fields)}"
        allowed = ", ".join(fields) or None
    elif e["type"] == "missing":
        msg = "required key is missing"
    elif e["type"] == "literal_error":
        opts = re.findall(r"'([^']*)'", (e.get("ctx") or {}).get("expected", ""))
        msg = f"unknown value {_short(e.get('input'))}{_did_you_mean(e.get('input'), opts)}"
        allowed = ", ".join(opts) or None
    else:
        msg = e["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        if "input" in e and e["type"] not in ("value_error",) and not isinstance(e["input"], dict):
            msg += f" (got {_short(e['input'])})"
        ctx = e.get("ctx") or {}
        if "expected" in ctx:
            allowed = str(ctx["expected"])
    return ConfigError(msg, file=where, key=dotted(loc) or None, allowed=allowed)


def parse_config_text(
    text: str, file: str = "<config>", check_names: bool = True, check_files: bool = True
) -> ExperimentConfig:
    """Parse and validate a config from YAML text.

    Raises
    ------
    harness.ConfigError
        One line with ``file:line``, the key path, what is wrong and what is allowed.
    """
    try:
        # bounded: size, nesting, node count and alias expansion are checked on the
        # event stream before anything is composed (harness.safeyaml)
        node = compose_bounded(text, file, CONFIG_LIMITS, ConfigError)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = f":{mark.line + 1}" if mark else ""
        problem = exc.problem or exc.context or "invalid YAML"
        raise ConfigError(f"YAML syntax error: {problem}", file=f"{file}{line}") from None
    except yaml.YAMLError as exc:  # pragma: no cover - non-marked YAML errors are rare
        raise ConfigError(f"YAML error: {exc}", file=file) from None
    if node is None:
        raise ConfigError("config is empty", file=file)
    if not isinstance(node, yaml.MappingNode):
        raise ConfigError(
            "config must be a mapping of keys (experiment:, scenes:, ...)", file=f"{file}:{node.start_mark.line + 1}"
        )
    try:
        lines, key_lines = _line_map(node)
    except _Dup as d:
        raise ConfigError(
            f"duplicate key {d.key!r} (first at line {d.first})", file=f"{file}:{d.line}", key=dotted(d.path + (d.key,))
        ) from None
    try:
        data = construct(node)
    except yaml.YAMLError as exc:  # constructor errors (e.g. bad timestamps)
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark else ""
        raise ConfigError(f"YAML error: {getattr(exc, 'problem', exc)}", file=f"{file}{line}") from None
    _reject_non_json(data, (), file, lines)
    try:
        cfg = ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise _from_validation_error(exc, file, lines, key_lines) from None
    cfg._source = file if file != "<config>" else None
    cfg._lines = (lines, key_lines)
    _semantic_checks(cfg, file, lines, key_lines, check_names, check_files)
    return cfg


def _reject_non_json(data, path, file, lines):
    # YAML can produce dates, sets, binary; the config is JSON-shaped (for the schema)
    if isinstance(data, dict):
        for k, v in data.items():
            if not isinstance(k, str):
                raise ConfigError(
                    f"keys must be strings, got {_short(k)}",
                    file=f"{file}:{_line_for(path, lines, {}) or 1}",
                    key=dotted(path) or None,
                )
            _reject_non_json(v, path + (k,), file, lines)
    elif isinstance(data, list):
        for i, v in enumerate(data):
            _reject_non_json(v, path + (i,), file, lines)
    elif data is None or isinstance(data, (str, int, float, bool)):
        if isinstance(data, float) and not math.isfinite(data):
            raise ConfigError(
                "value must be finite", file=f"{file}:{_line_for(path, lines, {}) or 1}", key=dotted(path) or None
            )
    else:
        raise ConfigError(
            f"unsupported YAML value of type {type(data).__name__}",
            file=f"{file}:{_line_for(path, lines, {}) or 1}",
            key=dotted(path) or None,
        )


def load_config(path, check_names: bool = True, check_files: bool = True) -> ExperimentConfig:
    """Load and validate an experiment YAML file (see :func:`parse_config_text`).

    Only a regular file of at most 1 MiB is read, and its YAML is checked against
    :data:`harness.safeyaml.CONFIG_LIMITS` (nesting, nodes, alias expansion) before it
    is composed; each refusal is one ConfigError line with ``file:line`` and the limit.
    """
    # stat first, then at most CONFIG_LIMITS.max_bytes: a device, FIFO, symlink loop or
    # an oversized file is refused without reading it
    text = read_text_bounded(path, CONFIG_LIMITS, ConfigError)
    return parse_config_text(text, file=str(path), check_names=check_names, check_files=check_files)


# --------------------------------------------------------------------------- semantics
def _semantic_checks(cfg: ExperimentConfig, file, lines, key_lines, check_names, check_files):
    def err(msg, loc, allowed=None):
        line = _line_for(loc, lines, key_lines)
        return ConfigError(msg, file=f"{file}:{line}" if line else file, key=dotted(loc), allowed=allowed)

    # scenes
    builtin: list[str] = []
    if check_names:
        from harness.scenes import builtin_names

        builtin = list(builtin_names())
    seen = {}
    for i, sc in enumerate(cfg.scenes):
        if sc.name is not None and check_names and sc.name not in builtin:
            raise err(
                f"unknown built-in scene {sc.name!r}{_did_you_mean(sc.name, builtin)}",
                ("scenes", i, "name") if ("scenes", i, "name") in lines else ("scenes", i),
                ", ".join(builtin) + ", or a scene .yaml file",
            )
        if sc.file is not None and check_files:
            p = Path(cfg.scene_path(sc))
            if not os.path.lexists(p):  # a device or symlink loop: the scene loader names it
                raise err(
                    f"scene file {str(p)!r} not found",
                    ("scenes", i, "file") if ("scenes", i, "file") in lines else ("scenes", i),
                )
        if sc.key in seen:
            raise err(f"scene label {sc.key!r} used twice (also scenes[{seen[sc.key]}]); give a 'label'", ("scenes", i))
        seen[sc.key] = i

    # renderers
    rkeys = {}
    for i, r in enumerate(cfg.renderers):
        if r.key in rkeys:
            raise err(
                f"renderer label {r.key!r} used twice (also renderers[{rkeys[r.key]}]); give a 'label'",
                ("renderers", i),
            )
        rkeys[r.key] = i
    if cfg.reference.renderer is not None and cfg.reference.renderer not in rkeys:
        raise err(
            f"unknown renderer {cfg.reference.renderer!r}{_did_you_mean(cfg.reference.renderer, rkeys)}",
            ("reference", "renderer"),
            ", ".join(rkeys),
        )

    # samplers
    shared: list[str] = []
    if check_names:
        import samplers as _s

        shared = list(_s.names())
    skeys = {}
    for i, s in enumerate(cfg.samplers):
        nloc = ("samplers", i, "name") if ("samplers", i, "name") in lines else ("samplers", i)
        if s.native:
            from harness.renderers.mitsuba.native import NATIVE_SAMPLERS, native_sampler_names

            plugin = s.name[len(NATIVE_PREFIX) :]
            if plugin not in NATIVE_SAMPLERS:
                raise err(
                    f"unknown native Mitsuba sampler {s.name!r}{_did_you_mean(s.name, native_sampler_names())}",
                    nloc,
                    ", ".join(native_sampler_names()),
                )
            bad = sorted(set(s.params) - set(NATIVE_SAMPLERS[plugin]["params"]))
            if bad:
                ploc = ("samplers", i, "params", bad[0])
                raise err(
                    f"{s.name} has no parameter {bad[0]!r}",
                    ploc,
                    ", ".join(NATIVE_SAMPLERS[plugin]["params"]) or "none",
                )
        elif check_names and s.name not in shared:
            _check_sampler_reference(s, nloc, shared, err)
        if s.key in skeys:
            raise err(
                f"sampler label {s.key!r} used twice (also samplers[{skeys[s.key]}]); give a 'label'", ("samplers", i)
            )
        skeys[s.key] = i
        if s.renderers is not None:
            for j, rk in enumerate(s.renderers):
                if rk not in rkeys:
                    raise err(
                        f"unknown renderer {rk!r}{_did_you_mean(rk, rkeys)}",
                        ("samplers", i, "renderers", j),
                        ", ".join(rkeys),
                    )
        targets = s.renderers if s.renderers is not None else list(rkeys)
        for rk in targets:
            r = cfg.renderers[rkeys[rk]]
            if s.native and r.name != "mitsuba":
                raise err(
                    f"native Mitsuba sampler {s.name!r} cannot run on renderer {rk!r} "
                    f"(add 'renderers: [<mitsuba label>]' to this sampler)",
                    nloc,
                    "shared samplers on every renderer; mitsuba:<plugin> only on mitsuba",
                )
        if s.native:
            from harness.renderers.mitsuba.native import NATIVE_SAMPLERS, native_spp_ok

            plugin = s.name[len(NATIVE_PREFIX) :]
            for n in cfg.sampler_spp(s):
                if not native_spp_ok(plugin, n):
                    where = ("samplers", i, "spp") if s.spp is not None else ("spp",)
                    raise err(
                        f"{s.name} cannot take spp {n} (Mitsuba would silently change it); "
                        f"give samplers[{i}] its own 'spp:' list",
                        where,
                        NATIVE_SAMPLERS[plugin]["rule"],
                    )
        if check_names and not s.native:
            _check_sampler_params(cfg, s, i, err, lines)
            if any(cfg.renderers[rkeys[rk]].name == "mitsuba" for rk in targets):
                _check_sampler_traces(cfg, s, i, err, nloc)

    if check_names:  # integrands, the analytic renderer and their pairing
        from harness.renderers.analytic import check_config as _check_analytic

        _check_analytic(cfg, err)

    # reference seeds must not coincide with render seeds of the `random` sampler
    ref_seeds = set(range(cfg.reference.seed, cfg.reference.seed + cfg.reference.batches))
    clash = ref_seeds & set(cfg.seed_list())
    if clash:
        raise err(
            f"seed {min(clash)} is also a reference batch seed: references must be independent of renders",
            ("seeds",),
            f"seeds outside [{cfg.reference.seed}, {cfg.reference.seed + cfg.reference.batches})",
        )

    if "fit" in cfg.model_fields_set:
        from harness.stats.convergence import MIN_LEVELS, MIN_SEEDS, fit_range_levels

        for i, s in enumerate(cfg.samplers):
            levels = fit_range_levels(cfg.sampler_spp(s), cfg.fit.spp_min, cfg.fit.spp_max)
            if len(levels) < MIN_LEVELS:
                raise err(
                    f"the fit range holds {len(levels)} spp level(s) of sampler {s.key!r} "
                    f"({', '.join(map(str, cfg.sampler_spp(s)))})",
                    ("fit",),
                    f"a range with >= {MIN_LEVELS} of the sampler's levels",
                )
        if len(cfg.seed_list()) < MIN_SEEDS:
            raise err(
                f"{len(cfg.seed_list())} seeds are too few for the fits' intervals",
                ("seeds",),
                f">= {MIN_SEEDS} seeds (or leave out 'fit:' for point slopes only)",
            )

    curves = cfg.metrics.curves
    # a bare list's items sit at metrics[i], a mapping's at metrics.curves[i]
    cpath = ("metrics",) if ("metrics", "curves") not in lines else ("metrics", "curves")
    if curves is not None and check_names:
        allowed = _metric_names()
        if allowed:
            for i, m in enumerate(curves):
                if m not in allowed:
                    raise err(f"unknown metric {m!r}{_did_you_mean(m, allowed)}", cpath + (i,), ", ".join(allowed))
    for i, m in enumerate(curves or ()):
        for opt, fed in MetricsSpec.OPTIONAL.items():
            if m in fed and getattr(cfg.metrics, opt) != "all":
                raise err(
                    f"the {m!r} curve needs {opt} at every spp level, but metrics.{opt} is "
                    f"{getattr(cfg.metrics, opt)!r}",
                    cpath + (i,),
                    f"metrics.{opt}: all, or leave {m!r} out of the curves",
                )


def _check_sampler_reference(s: SamplerSpec, nloc, shared, err):
    """A name that is not registered: a ``package.module:Class`` reference or an error."""
    import samplers as _s
    from samplers.plugins import is_reference

    if not is_reference(s.name):
        raise err(
            f"unknown sampler {s.name!r}{_did_you_mean(s.name, shared)}",
            nloc,
            ", ".join(shared) + ", 'package.module:Class', or mitsuba:<plugin>",
        )
    try:
        _s.get_class(s.name)
    except _s.SamplerError as exc:
        raise err(exc.message, nloc, exc.allowed) from None


def _check_sampler_traces(cfg, s: SamplerSpec, i, err, nloc):
    """A third-party sampler on a Mitsuba renderer must give numpy's bits on Dr.Jit arrays.

    Built-ins are tested for that; a plugin is evaluated once here (``samplers.contract``),
    so a sampler that Dr.Jit cannot trace is refused before anything renders.  It can
    still run on embree (restrict it with ``renderers:``).
    """
    import samplers as _s
    from samplers.contract import drjit_llvm, drjit_mismatch

    if _s.is_builtin(s.name) or drjit_llvm() is None:
        return  # no Dr.Jit here: the Mitsuba renderer reports that itself
    w, h = max((cfg.scene_resolution(sc) for sc in cfg.scenes), key=lambda wh: wh[0] * wh[1])
    spp = max(cfg.sampler_spp(s))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        why = drjit_mismatch(_s.create(s.name, seed=0, spp=spp, **_s.with_image_size(s.name, s.params, w, h)))
    if why:
        raise err(
            f"sampler {s.name!r} cannot run on Mitsuba: {why}",
            nloc,
            "renderers: [<embree label>] for this sampler (it runs on embree)",
        )


def _check_sampler_params(cfg, s: SamplerSpec, i, err, lines):
    """Instantiate the sampler once so bad parameters fail at load time."""
    import samplers as _s

    # samplers indexed by global pixel position get the film size, as the renderers do
    w, h = max((cfg.scene_resolution(sc) for sc in cfg.scenes), key=lambda wh: wh[0] * wh[1])
    params = _s.with_image_size(s.name, s.params, w, h)
    for spp in cfg.sampler_spp(s):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # e.g. sobol's non-power-of-two note: not an error
                _s.create(s.name, seed=0, spp=spp, **params)
        except (ValueError, TypeError) as exc:
            # a SamplerError names the sampler and the parameter at fault (its fields): a
            # parameter the config gave, the spp level, or neither (the sampler's parameters)
            known = isinstance(exc, _s.SamplerError)
            key = exc.key if known else None
            text = exc.message if known else f"sampler {s.name!r}: {exc}"
            if key == "spp":
                text = f"at spp {spp}: {text}"
                loc = ("samplers", i, "spp") if s.spp is not None else ("spp",)
            elif key in s.params:
                loc = ("samplers", i, "params", key)
            else:
                loc = ("samplers", i, "params") if ("samplers", i, "params") in lines else ("samplers", i)
            # a plugin's own exception (the SamplerError's cause) stays chained: --debug shows
            # the plugin's traceback; without --debug the CLI prints this one line
            raise err(text, loc, exc.allowed if known else None) from (exc.__cause__ if known else None)


def _metric_names() -> list[str]:
    """Curve metrics the convergence fitter knows (``metrics:`` selects among them)."""
    from harness.stats.convergence import METRICS

    return list(METRICS)


def json_schema() -> dict:
    """The JSON Schema of :class:`ExperimentConfig` (for editor completion)."""
    schema = ExperimentConfig.model_json_schema()
    # scenes, renderers, samplers and the executor also accept a plain string
    shorthand = {f"#/$defs/{m}" for m in ("SceneSpec", "RendererSpec", "SamplerSpec", "ExecutorSpec")}

    def walk(node):
        if isinstance(node, dict):
            if node.get("$ref") in shorthand and len(node) == 1:
                return {"anyOf": [{"type": "string"}, {"$ref": node["$ref"]}]}
            return {k: walk(v) for k, v in node.items()}
        if isinstance(node, list):
            return [walk(v) for v in node]
        return node

    schema = walk(schema)
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "samplerbench experiment"
    return schema
