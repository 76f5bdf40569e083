"""Scene files under the paths a user names, and the files each one depends on.

A folder is walked for ``*.xml`` files.  An XML file that another XML file of the
walked folders ``<include>``s is a fragment (``scenes/cbox/fragments/shapes.xml``,
``docs/scenes/include/matpreview.xml``), not a scene: it is listed as skipped with the
file that includes it; so is a walked file with nothing to render (no ``<shape>``,
``<sensor>``, ``<emitter>`` or ``<include>``: ``scenes/cbox/fragments/bsdfs-white.xml``,
a fragment no scene includes).  A file named on the command line is always a scene.

The files a scene depends on (its includes, recursively, and every
``<string name="filename">`` it names, resolved against its folder and its ``<path>``
entries) go into its cache key with the scene file itself: editing a mesh or a
fragment re-surveys the scenes that use it.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, field
from pathlib import Path

from harness import UserError


@dataclass
class Found:
    """The scenes under the named paths, and the fragments skipped."""

    scenes: list[Path] = field(default_factory=list)
    #: fragment -> a file that includes it
    included: dict[Path, Path] = field(default_factory=dict)
    #: walked files with nothing to render (no shape, sensor, emitter or include)
    empty: list[Path] = field(default_factory=list)
    #: the folder each scene was found under (for names relative to it)
    roots: dict[Path, Path] = field(default_factory=dict)


def _xml_root(path: Path):
    """The vetted ElementTree root of ``path``, or None (a file the loader will refuse)."""
    from harness.scenes import limits

    try:
        return limits.parse_xml(path)
    except Exception:  # noqa: BLE001 - refused or invalid: the scene's own row says why
        return None


def _expand(value: str, defaults: dict) -> str:
    return re.sub(r"\$([A-Za-z_]\w*)", lambda m: defaults.get(m.group(1), m.group(0)), value)


def references(path: Path, search=()) -> tuple[list[Path], list[Path], list[Path]]:
    """``(includes, filenames, search folders)`` of ``path``'s XML (the files that exist).

    Relative names are looked up as Mitsuba's file resolver does: in the folder of the
    scene being loaded (``search``: the including scene's folders, for a fragment), in
    the file's own folder and in the folders its ``<path>`` elements add; ``$name`` is
    replaced by the file's ``<default>`` value.
    """
    root = _xml_root(path)
    if root is None:
        return [], [], list(search)
    defaults = {d.get("name"): d.get("value", "") for d in root.iter("default")}
    base = path.parent
    dirs = list(search) + [base] + [base / _expand(p.get("value", ""), defaults) for p in root.iter("path")]

    def resolve(name: str | None) -> Path | None:
        if not name:
            return None
        name = _expand(name, defaults)
        for d in [Path("/")] if Path(name).is_absolute() else dirs:
            p = (d / name).resolve()
            if p.is_file():
                return p
        return None

    includes = [p for p in (resolve(e.get("filename")) for e in root.iter("include")) if p]
    names = [p for p in (resolve(e.get("value")) for e in root.iter("string") if e.get("name") == "filename") if p]
    return includes, names, dirs


def _renders_something(path: Path) -> bool:
    root = _xml_root(path)
    return root is None or any(
        next(root.iter(tag), None) is not None for tag in ("shape", "sensor", "emitter", "include")
    )


def find_scenes(paths) -> Found:
    """The XML scenes under ``paths`` (files or folder trees), in a stable order.

    Raises
    ------
    harness.UserError
        A path that does not exist, or a file that is not ``.xml`` (one line naming it).
    """
    found = Found()
    walked: list[tuple[Path, Path]] = []  # (file, root) from folder walks
    named: list[Path] = []
    for text in paths:
        p = Path(text)
        if not p.exists():
            raise UserError(
                f"no such file or folder: {text}", key="PATH", allowed="Mitsuba XML scene files or folders holding them"
            )
        if p.is_dir():
            walked += [(f.resolve(), p.resolve()) for f in sorted(p.rglob("*.xml")) if f.is_file()]
        elif p.suffix.lower() != ".xml":
            raise UserError(
                f"{text}: not a Mitsuba XML scene file", key="PATH", allowed="*.xml files or folders holding them"
            )
        else:
            named.append(p.resolve())
    for f, _ in walked:
        for dep in dependencies(f, xml_only=True)[1:]:
            found.included.setdefault(dep, f)
    seen = set()
    for f in named:
        if f not in seen:
            seen.add(f)
            found.scenes.append(f)
            found.roots[f] = f.parent
    for f, root in walked:
        if f in seen or f in found.included:
            continue
        if not _renders_something(f):
            found.empty.append(f)
            continue
        seen.add(f)
        found.scenes.append(f)
        found.roots[f] = root
    found.included = {k: v for k, v in found.included.items() if k not in seen}
    return found


def dependencies(path: Path, limit: int = 1000, xml_only: bool = False) -> list[Path]:
    """The scene file first, then every file it depends on (includes recursively, named
    files; ``xml_only``: the includes only)."""
    out, todo, seen = [], [(Path(path).resolve(), ())], set()
    while todo and len(seen) < limit:
        f, search = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        out.append(f)
        if f.suffix.lower() == ".xml":
            incs, names, dirs = references(f, search)
            todo += [(g, tuple(dirs)) for g in incs + ([] if xml_only else names)]
    return out[:1] + sorted(out[1:])


def content_sha256(path: Path) -> str:
    """sha256 over the scene file and its dependencies (relative path and bytes each)."""
    path = Path(path).resolve()
    h = hashlib.sha256()
    for f in dependencies(path):
        try:
            rel = f.relative_to(path.parent).as_posix()
        except ValueError:
            rel = f.as_posix()
        h.update(rel.encode() + b"\0")
        with open(f, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()
