"""Integrands on ``[0, 1]^d`` with known integrals: the "scenes" of the ``analytic`` renderer.

>>> from harness.integrands import get_integrand
>>> f = get_integrand("gaussian-2d")
>>> f.dims, round(f.integral, 6), round(f.variation_hk, 6)      # doctest: +SKIP

An :class:`Integrand` carries its function (``(N, d)`` float64 -> ``(N,)``), its exact
integral, its Hardy–Krause variation (``math.inf`` when infinite, ``nan`` when not
known) and its ``kind`` (``smooth`` | ``discontinuous`` | ``other``: which convergence
theory applies).  Built-ins are in :mod:`harness.integrands.builtin`; users declare
more in YAML (see :func:`parse_declaration`)::

    name: bump                 # folder-safe label
    dims: 2
    expr: "exp(-(x0**2 + x1**2))"     # harness.integrands.expr grammar, or
    # entry_point: "mypkg.fns:bump"  # a Python function of an (N, d) array
    integral: 0.5577462853510335      # required: the exact value
    variation_hk: 0.8646647167633873  # optional (here 1 - e^-2): a number, "inf"; omitted = unknown
    kind: smooth                      # optional: smooth | discontinuous | other
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from harness import ConfigError

#: Bumped when a built-in integrand's definition changes (part of the scene hash).
BUILTIN_VERSION = "1"
KINDS = ("smooth", "discontinuous", "other")
#: Largest dimension a declared integrand may have (the delta-cover bound degrades
#: to "at most 1" far below this; the limit only keeps arrays bounded).
MAX_DIMS = 64
_LABEL_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+-]*$")


class IntegrandError(ConfigError):
    """An unknown integrand name or an invalid integrand declaration."""


@dataclass(frozen=True)
class Integrand:
    """One integrand with its exact integral and its Hardy–Krause variation.

    Attributes
    ----------
    name : str
    dims : int
    func : callable
        ``(N, dims)`` float64 array in ``[0, 1)`` -> ``(N,)`` float64.
    integral : float
        The exact value of ``∫_[0,1]^d f``.
    variation_hk : float
        ``V_HK(f)`` anchored at 1; ``math.inf`` if infinite, ``nan`` if unknown.
    kind : str
        ``smooth``, ``discontinuous`` or ``other``.
    description, integral_note, variation_note : str
        What it is and how its two numbers are known.
    definition : dict
        JSON-able definition (what the scene hash covers).
    source : str
        ``builtin:<name>``, a file path, or ``inline``.
    """

    name: str
    dims: int
    func: Callable = field(repr=False, compare=False)
    integral: float = math.nan
    variation_hk: float = math.nan
    kind: str = "other"
    description: str = ""
    integral_note: str = ""
    variation_note: str = ""
    definition: dict = field(default_factory=dict, compare=False)
    source: str = ""

    @property
    def finite_variation(self) -> bool:
        return math.isfinite(self.variation_hk)

    def facts(self) -> dict:
        """JSON-able summary (image metadata, report tables); infinite/unknown as strings."""
        return {
            "name": self.name,
            "dims": self.dims,
            "integral": self.integral,
            "variation_hk": _num_text(self.variation_hk),
            "kind": self.kind,
            "description": self.description,
            "integral_note": self.integral_note,
            "variation_note": self.variation_note,
            "source": self.source,
        }

    def content_hash(self) -> str:
        return hashlib.sha256(json.dumps(self.definition, sort_keys=True, default=str).encode()).hexdigest()


def _num_text(v: float):
    if math.isnan(v):
        return "unknown"
    if math.isinf(v):
        return "inf"
    return float(v)


def parse_variation(v) -> float:
    """``variation_hk`` of metadata or YAML: a number, ``inf``/``infinite``, or unknown (nan)."""
    if v is None:
        return math.nan
    if isinstance(v, str):
        t = v.strip().lower()
        if t in ("inf", "infinite", ".inf", "+inf"):
            return math.inf
        if t in ("unknown", "", "nan"):
            return math.nan
        return float(t)
    return float(v)


def builtin_names() -> list[str]:
    from .builtin import BUILTINS

    return sorted(BUILTINS)


_CACHE: dict = {}


def get_integrand(name: str) -> Integrand:
    """A built-in integrand by name; raises :class:`IntegrandError` for unknown names."""
    from .builtin import BUILTINS

    if name not in BUILTINS:
        import difflib

        m = difflib.get_close_matches(str(name), list(BUILTINS), n=1, cutoff=0.6)
        hint = f" (did you mean {m[0]!r}?)" if m else ""
        raise IntegrandError(
            f"unknown integrand {name!r}{hint}", allowed=", ".join(builtin_names()) + ", or an integrand .yaml file"
        )
    if name not in _CACHE:
        func, dims, kind, desc, facts, inote, vnote = BUILTINS[name]
        integral, variation = facts()
        _CACHE[name] = Integrand(
            name=name,
            dims=dims,
            func=func,
            integral=float(integral),
            variation_hk=float(variation),
            kind=kind,
            description=desc,
            integral_note=inote,
            variation_note=vnote,
            definition={"builtin": name, "version": BUILTIN_VERSION},
            source=f"builtin:{name}",
        )
    return _CACHE[name]


# --------------------------------------------------------------------------- declarations
_KEYS = {
    "name",
    "dims",
    "expr",
    "entry_point",
    "integral",
    "variation_hk",
    "kind",
    "description",
    "integral_note",
    "variation_note",
}


def parse_declaration(data, where: str = "<integrand>", base_dir: Path | None = None) -> Integrand:
    """An :class:`Integrand` from a YAML mapping (see the module docstring).

    Raises
    ------
    IntegrandError
        One line naming ``where``, the key and what is allowed: unknown keys, a missing
        ``integral``, neither or both of ``expr`` / ``entry_point``, an expression
        outside the grammar, an entry point that does not import.
    """

    def err(key, msg, allowed=None):
        return IntegrandError(msg, file=where, key=key, allowed=allowed)

    if not isinstance(data, dict):
        raise err(None, "an integrand declaration must be a mapping", ", ".join(sorted(_KEYS)))
    unknown = sorted(set(data) - _KEYS)
    if unknown:
        import difflib

        m = difflib.get_close_matches(unknown[0], sorted(_KEYS), n=1, cutoff=0.6)
        raise err(
            unknown[0],
            f"unknown key {unknown[0]!r}" + (f" (did you mean {m[0]!r}?)" if m else ""),
            ", ".join(sorted(_KEYS)),
        )
    for k in ("name", "dims"):
        if k not in data:
            raise err(k, "required key is missing")
    name = data["name"]
    if not isinstance(name, str) or not _LABEL_RE.match(name):
        raise err("name", f"name {name!r} must be a folder-safe label matching {_LABEL_RE.pattern}")
    dims = data["dims"]
    if isinstance(dims, bool) or not isinstance(dims, int) or not 1 <= dims <= MAX_DIMS:
        raise err("dims", f"dims must be an integer in 1..{MAX_DIMS}, got {dims!r}")
    if "integral" not in data or data["integral"] is None:
        raise err(
            "integral", "required key is missing: a declared integrand needs its exact integral", "a finite number"
        )
    integral = data["integral"]
    if isinstance(integral, bool) or not isinstance(integral, (int, float)) or not math.isfinite(integral):
        raise err("integral", f"integral must be a finite number, got {integral!r}")
    try:
        variation = parse_variation(data.get("variation_hk"))
    except (TypeError, ValueError):
        raise err(
            "variation_hk",
            f"variation_hk must be a number or 'inf', got {data.get('variation_hk')!r}",
            "a non-negative number, inf, or omitted (unknown)",
        ) from None
    if variation < 0:
        raise err("variation_hk", f"variation_hk must be non-negative, got {variation!r}")
    kind = data.get("kind", "other")
    if kind not in KINDS:
        raise err("kind", f"unknown kind {kind!r}", ", ".join(KINDS))
    for k in ("description", "integral_note", "variation_note"):
        if k in data and not isinstance(data[k], str):
            raise err(k, f"{k} must be a string")
    has_expr, has_ep = data.get("expr") is not None, data.get("entry_point") is not None
    if has_expr == has_ep:
        raise err("expr", "give exactly one of 'expr' (an expression) or 'entry_point' (module:function)")
    definition = {
        "name": name,
        "dims": dims,
        "integral": float(integral),
        "variation_hk": _num_text(variation),
        "kind": kind,
    }
    if has_expr:
        from .expr import ExprError, compile_expr

        try:
            func = compile_expr(data["expr"], dims)
        except ExprError as exc:
            raise err("expr", str(exc)) from None
        definition["expr"] = func.text
        desc = data.get("description") or f"f(x) = {func.text}"
    else:
        func, src_hash = _entry_point(data["entry_point"], err, base_dir)
        definition["entry_point"] = data["entry_point"]
        definition["entry_point_source"] = src_hash
        desc = data.get("description") or f"f = {data['entry_point']}"
    return Integrand(
        name=name,
        dims=dims,
        func=func,
        integral=float(integral),
        variation_hk=variation,
        kind=kind,
        description=desc,
        integral_note=data.get("integral_note", "declared"),
        variation_note=data.get("variation_note", "declared" if "variation_hk" in data else "not declared (unknown)"),
        definition=definition,
        source=where,
    )


def _entry_point(text, err, base_dir):
    """Import ``module:function``; returns it and the sha256 of the module's source."""
    import importlib
    import sys

    if not isinstance(text, str) or not re.match(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$", text):
        raise err("entry_point", f"entry_point {text!r} must look like 'package.module:function'")
    mod_name, fn_name = text.split(":")
    added = False
    if base_dir is not None and str(base_dir) not in sys.path:
        sys.path.insert(0, str(base_dir))  # a module beside the YAML file
        added = True
    try:
        mod = importlib.import_module(mod_name)
    except Exception as exc:  # noqa: BLE001 - any import failure is the user's to fix
        raise err("entry_point", f"cannot import {mod_name!r}: {type(exc).__name__}: {exc}") from None
    finally:
        if added:
            sys.path.remove(str(base_dir))
    fn = getattr(mod, fn_name, None)
    if not callable(fn):
        raise err("entry_point", f"module {mod_name!r} has no function {fn_name!r}")
    src = getattr(mod, "__file__", None)
    h = hashlib.sha256(Path(src).read_bytes()).hexdigest() if src and Path(src).is_file() else None
    return fn, h


def load_integrand_file(path) -> Integrand:
    """Parse an integrand YAML file (see :func:`parse_declaration`)."""
    import yaml

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise IntegrandError("integrand file not found", file=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise IntegrandError(f"cannot read integrand file: {exc}", file=str(path)) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark else str(path)
        raise IntegrandError(f"invalid YAML: {getattr(exc, 'problem', exc)}", file=where) from None
    return parse_declaration(data, where=str(path), base_dir=p.resolve().parent)


def is_integrand_file(text: str) -> bool:
    return text.endswith((".yaml", ".yml")) or "/" in text


def resolve(spec, base_dir: Path | None = None) -> Integrand:
    """An integrand from a scene's ``integrand:`` value: built-in name, YAML path or mapping.

    Relative file paths are resolved against ``base_dir`` (the config's folder).
    """
    if isinstance(spec, dict):
        return parse_declaration(spec, where="inline integrand", base_dir=base_dir)
    if not isinstance(spec, str):
        raise IntegrandError(f"integrand must be a name, a .yaml path or a mapping, got {spec!r}")
    if is_integrand_file(spec):
        p = Path(spec).expanduser()
        if not p.is_absolute() and base_dir is not None:
            p = Path(base_dir) / p
        return load_integrand_file(p)
    return get_integrand(spec)


__all__ = [
    "Integrand",
    "IntegrandError",
    "builtin_names",
    "get_integrand",
    "parse_declaration",
    "load_integrand_file",
    "resolve",
    "parse_variation",
    "KINDS",
]
