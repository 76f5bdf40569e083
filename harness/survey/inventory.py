"""Every plugin and parameter the surveyed scenes use, with its status (``plugins.csv``).

A scene uses the plugins of the file and of every file it ``<include>``s.  A plugin is
an element with a ``type`` (``bsdf plastic``, ``shape obj``; a ``$name`` type is
replaced by the file's ``<default>``) or a structural element (``include``, ``path``,
``default``, ``ref``); its parameters are the ``name`` attributes of its children.
The status comes from the survey's rows: ``refused`` where a row's refusal names the
plugin (or the parameter), with that line without its ``file:line``; ``converted``
where a scene that uses it rendered (``converted; refused in N`` when some of its
forms, e.g. a textured parameter, are refused); otherwise ``not reached`` (every scene
using it stopped at another plugin first).
"""

from __future__ import annotations

import re
from collections import Counter, defaultdict
from pathlib import Path

STRUCTURAL = ("include", "path", "default", "ref", "alias")
VALUE_TAGS = (
    "float",
    "integer",
    "boolean",
    "string",
    "rgb",
    "spectrum",
    "point",
    "vector",
    "transform",
    "matrix",
    "lookat",
    "translate",
    "rotate",
    "scale",
)


def _defaults(path: Path) -> dict:
    from .files import _xml_root

    root = _xml_root(path)
    return {} if root is None else {d.get("name"): d.get("value", "") for d in root.iter("default")}


def _uses(path: Path, outer: dict | None = None) -> set[tuple[str, str]]:
    """``(plugin, parameter)`` pairs of one file (parameter '' for the plugin itself);
    ``outer``: the including scene's ``<default>`` values, which a fragment's ``$name`` sees."""
    from .files import _expand, _xml_root

    root = _xml_root(path)
    out: set[tuple[str, str]] = set()
    if root is None:
        return out
    defaults = {**(outer or {}), **{d.get("name"): d.get("value", "") for d in root.iter("default")}}

    def walk(el, plugin: str | None):
        for c in el:
            if c.tag in STRUCTURAL:
                out.add((c.tag, ""))
            elif c.get("type") is not None:
                key = f"{c.tag} {_expand(c.get('type'), defaults)}"
                out.add((key, ""))
                if plugin and c.get("name"):
                    out.add((plugin, c.get("name")))
                walk(c, key)
            elif c.tag in VALUE_TAGS:
                if plugin and c.get("name"):
                    out.add((plugin, c.get("name")))
            else:
                walk(c, plugin)

    walk(root, None)
    return out


def inventory(rows: list[dict]) -> list[dict]:
    """The rows of ``plugins.csv`` for the survey's ``rows`` (each with its ``file``)."""
    from .files import dependencies

    scenes_of: dict[tuple[str, str], set[str]] = defaultdict(set)
    rendered_of: dict[tuple[str, str], set[str]] = defaultdict(set)
    for r in rows:
        f = Path(r["file"])
        uses = set()
        outer = _defaults(f)
        for dep in dependencies(f, xml_only=True):
            uses |= _uses(dep, outer)
        for u in uses:
            scenes_of[u].add(r["scene"])
            if r.get("status") in ("rendered", "partial"):
                rendered_of[u].add(r["scene"])
    refusals: dict[str, Counter] = defaultdict(Counter)
    param_refusals: dict[str, Counter] = defaultdict(Counter)
    for r in rows:
        if r.get("status") != "refused" or not r.get("reason"):
            continue
        line = re.sub(r"^\S+?:\d+: ", "", str(r["reason"]))
        line = re.sub(r"^\S+\.xml: ", "", line)
        refusals[str(r.get("plugin") or "")][line] += 1
        m = re.match(r"<\w+ name='([^']+)'>", line) or re.search(r"parameter '([^']+)'", line)
        if m:
            param_refusals[m.group(1)][line] += 1
    out = []
    for (plugin, param), scenes in sorted(scenes_of.items()):
        why = refusals.get(plugin) if not param else param_refusals.get(param)
        rendered = rendered_of.get((plugin, param))
        if why and rendered:  # converted, but refused in some of its forms
            status, reason = f"converted; refused in {sum(why.values())}", why.most_common(1)[0][0]
        elif why:
            status, reason = "refused", why.most_common(1)[0][0]
        elif rendered:
            status, reason = "converted", ""
        else:
            status, reason = "not reached", ""
        out.append(
            {
                "plugin": plugin,
                "parameter": param,
                "scenes": len(scenes),
                "rendered": len(rendered_of.get((plugin, param), ())),
                "status": status,
                "reason": reason,
            }
        )
    return out


def _short(reason: str) -> str:
    """A refusal line without what the table says elsewhere (the allowed list, the promise)."""
    reason = re.sub(r"\s*\(allowed: .*\)\s*$", "", reason)
    return reason.replace(" (the converter never substitutes another)", "")


def markdown(items: list[dict]) -> str:
    """The inventory as a Markdown table (one line per plugin, its parameters listed)."""
    by_plugin: dict[str, dict] = {}
    params: dict[str, list] = defaultdict(list)
    for it in items:
        if it["parameter"]:
            params[it["plugin"]].append(it)
        else:
            by_plugin[it["plugin"]] = it
    lines = [
        "| plugin | scenes | rendered | status | parameters (scenes; refused ones marked) |",
        "|---|---|---|---|---|",
    ]
    for plugin, it in sorted(by_plugin.items(), key=lambda kv: (-kv[1]["scenes"], kv[0])):
        ps = ", ".join(
            f"`{p['parameter']}` {p['scenes']}"
            + (" **refused**" if p["status"] == "refused" else " (partly refused)" if p["reason"] else "")
            for p in sorted(params.get(plugin, []), key=lambda p: -p["scenes"])
        )
        status = it["status"] + (f": {_short(it['reason'])}" if it["reason"] else "")
        lines.append(f"| `{plugin}` | {it['scenes']} | {it['rendered']} | {status.replace('|', '/')} | {ps} |")
    return "\n".join(lines) + "\n"
