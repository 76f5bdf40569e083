"""Parsing the cell values a run folder's tables carry and the command line's ``KEY=VALUE``s.

One place for the conversions every reader needs: a CSV cell to a float (``nan`` or
``None`` when it is empty or not a number), a ``sampler_params`` cell (JSON text
written by the planner) or ``--param`` items to a dict, a flag column to booleans.
Imports nothing from the project but :class:`harness.UserError`, so every layer may use it.
"""

from __future__ import annotations

import json
import math


def to_float(value, default: float = float("nan")) -> float:
    """``float(value)``, or ``default`` (``nan``) when it is missing or not a number."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return default


def finite_or_none(value) -> float | None:
    """``float(value)`` when it is a finite number, else None (JSON has no NaN)."""
    x = to_float(value)
    return x if math.isfinite(x) else None


def _scalar(text: str):
    import yaml

    try:
        return yaml.safe_load(text) if text else ""
    except yaml.YAMLError:
        return text


def sampler_params(value, *, what: str | None = None) -> dict:
    """Sampler parameters as a dict, from any of the forms they are written in.

    Parameters
    ----------
    value
        a dict (returned as is); ``None``, ``nan`` or empty text (``{}``); JSON object
        text (the ``sampler_params`` column); ``"k=v,k=v"`` text; or a list of
        ``"k=v"`` items (``samplerbench render --param``).  Values given as ``k=v`` are
        YAML scalars (``3`` is an int, ``owen`` a string).
    what
        the option a list came from (``"--param"``): an item without ``=`` is then a
        :class:`harness.UserError` naming it.  Text that is neither JSON nor ``k=v``
        pairs gives ``{}``.
    """
    if isinstance(value, dict):
        return value
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return {}
    if isinstance(value, (list, tuple)):
        out = {}
        for item in value:
            key, sep, text = str(item).partition("=")
            if not sep or not key:
                from harness import UserError

                raise UserError(f"invalid parameter {item!r}", key=what, allowed="KEY=VALUE")
            out[key] = _scalar(text)
        return out
    text = str(value).strip()
    if not text:
        return {}
    try:
        out = json.loads(text)
    except ValueError:
        pairs = [p.partition("=") for p in text.split(",")]
        return {k.strip(): _scalar(v.strip()) for k, sep, v in pairs if sep and k.strip()}
    return out if isinstance(out, dict) else {}


def as_bool(series):
    """A flag column as booleans, also when a CSV round trip made the flags strings."""

    def one(v):
        if isinstance(v, str):
            return v.strip().lower() in ("true", "1", "yes")
        try:
            return bool(v) and not (isinstance(v, float) and math.isnan(v))
        except (TypeError, ValueError):
            return False

    return series.map(one).astype(bool)
