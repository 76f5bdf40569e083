"""Mitsuba XML scene files read by Mitsuba's own parser, with the file limits in front.

:func:`parse` vets the scene file and every file it ``<include>``\\ s (size, regular
file, no DTD or entity declaration: :func:`harness.scenes.limits.parse_xml`; include
cycles, missing includes and too deep nesting refused naming the including file and
line), then hands the file to ``mitsuba.parser`` (Mitsuba 3's scene parser: includes,
``<path>``, ``$name`` substitution anywhere, named references, upgrades of files
written for older versions) and applies Mitsuba's own transformations except the two
that merge shapes and equal nodes.  The result, :class:`Parsed`, is the node graph
Mitsuba would instantiate, with each node's ``file:line``.

:func:`plugin` instantiates one small node (a BSDF, an emitter, a texture without a
file, a sensor) in Mitsuba's ``scalar_rgb`` variant, so that a converter can ask the
loaded object for a value as Mitsuba's RGB variants compute it (spectra given by
wavelengths, named IORs, conductor presets, defaults).  Meshes and image files are
never opened by Mitsuba here: the converter reads them behind the file limits.
"""

from __future__ import annotations

import contextlib
import os
import re
import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

from harness import SceneError

from . import limits

#: deepest ``<include>`` nesting (Mitsuba's own ``ParserConfig.max_include_depth``)
MAX_INCLUDE_DEPTH = 15
#: all XML read for one scene, includes counted each time they are included
MAX_TOTAL_XML_BYTES = limits.MAX_XML_BYTES
VARIANT = "scalar_rgb"

_SUB = re.compile(r"\$([A-Za-z_][A-Za-z0-9_]*)")


@dataclass
class _Element:
    tag: str
    attrib: dict
    line: int
    children: list = field(default_factory=list)


def _elements(path: Path, source: str) -> _Element:
    """The element tree of a vetted file with line numbers (expat; nothing is expanded)."""
    root = _Element("#document", {}, 0)
    stack = [root]
    p = xml.parsers.expat.ParserCreate()

    def start(tag, attrib):
        n = _Element(tag, dict(attrib), p.CurrentLineNumber)
        stack[-1].children.append(n)
        stack.append(n)

    def end(tag):
        stack.pop()

    def refuse(*args):  # parse_xml refused these already; never expand anything here
        raise SceneError("XML entity declarations are not allowed in scene files", file=source)

    p.StartElementHandler = start
    p.EndElementHandler = end
    p.EntityDeclHandler = refuse
    p.StartDoctypeDeclHandler = refuse
    p.Parse(path.read_bytes(), True)
    return root


@dataclass
class Vetted:
    """What :func:`vet` found: the files read (absolute) and the ``<path>`` folders."""

    files: list = field(default_factory=list)
    search: list = field(default_factory=list)
    total_bytes: int = 0


def vet(path, source: str | None = None) -> Vetted:
    """Check ``path`` and every file it includes before Mitsuba's parser reads any of them.

    Raises
    ------
    harness.SceneError
        One line naming ``file:line`` of the offending ``<include>`` (cycle, missing
        file, too deep) or the file itself (size, DTD, entity, syntax).
    """
    path = Path(path)
    out = Vetted()
    defaults: dict[str, str] = {}

    def visit(p: Path, shown: str, chain: list, where: str | None):
        if len(chain) > MAX_INCLUDE_DEPTH:
            raise SceneError(
                f"<include> nested deeper than {MAX_INCLUDE_DEPTH} files",
                file=where,
                allowed=f"at most {MAX_INCLUDE_DEPTH} levels",
            )
        size = limits.check_regular_file(p, "XML scene", limits.MAX_XML_BYTES, file=where) if where else None
        limits.parse_xml(p, file=shown)  # size, DTD, entities, external references, syntax
        out.total_bytes += size if size is not None else os.path.getsize(p)
        if out.total_bytes > MAX_TOTAL_XML_BYTES:
            raise SceneError(
                f"the scene's XML files (with their includes) exceed {MAX_TOTAL_XML_BYTES:,} bytes", file=where or shown
            )
        key = os.path.realpath(p)
        out.files.append(key)
        here = Path(os.path.abspath(p)).parent

        def walk(e: _Element):
            for c in e.children:
                if c.tag == "default" and "name" in c.attrib and c.attrib["name"] not in defaults:
                    defaults[c.attrib["name"]] = c.attrib.get("value", "")
                elif c.tag == "path" and "value" in c.attrib:
                    d = Path(_SUB.sub(lambda m: defaults.get(m.group(1), m.group(0)), c.attrib["value"]))
                    out.search.append(d if d.is_absolute() else here / d)
                elif c.tag == "spectrum" and c.attrib.get("filename"):
                    # Mitsuba's parser reads a spectrum file itself: the file limits first
                    name = _SUB.sub(lambda m: defaults.get(m.group(1), m.group(0)), c.attrib["filename"])
                    target = find(name, here, main) or (Path(os.path.abspath(name)) if os.path.lexists(name) else None)
                    if target is not None:
                        limits.check_regular_file(target, "spectrum", MAX_TOTAL_XML_BYTES, file=f"{shown}:{c.line}")
                elif c.tag == "include":
                    at = f"{shown}:{c.line}"
                    name = _SUB.sub(lambda m: defaults.get(m.group(1), m.group(0)), c.attrib.get("filename", ""))
                    if not name:
                        raise SceneError("<include> without a filename", file=at)
                    target = find(name, here, main)
                    if target is None:
                        raise SceneError(
                            f"<include>: included file {name!r} not found",
                            file=at,
                            allowed="a file relative to the including file or a <path> folder",
                        )
                    real = os.path.realpath(target)
                    if real in chain:
                        loop = " -> ".join([*(Path(c_).name for c_ in chain[chain.index(real) :]), Path(real).name])
                        raise SceneError(f"<include> cycle: {name!r} is already being included ({loop})", file=at)
                    visit(target, str(target), [*chain, real], at)
                walk(c)

        walk(_elements(p, shown))

    def find(name: str, here: Path, main: Path) -> Path | None:
        # Mitsuba looks next to the including file, then on its file resolver: the
        # scene file's folder and the <path> folders
        q = Path(name)
        cands = [q] if q.is_absolute() else [here / q, main / q, *(d / q for d in out.search)]
        for c in cands:
            if os.path.lexists(c):
                return Path(os.path.abspath(c))
        return None

    main = Path(os.path.abspath(path)).parent
    visit(path, source or str(path), [os.path.realpath(path)], None)
    return out


@contextlib.contextmanager
def variant():
    """Mitsuba switched to ``scalar_rgb`` (the previous variant restored afterwards)."""
    from harness import RendererError
    from harness.llvm import ensure_llvm

    try:
        ensure_llvm()  # importing Dr.Jit loads libLLVM, even for the scalar variants
    except RendererError:
        pass  # scalar_rgb itself runs without it
    try:
        import mitsuba as mi
    except ImportError as exc:
        raise SceneError(
            f"Mitsuba XML scenes are read by Mitsuba's parser, which cannot be imported: {exc}",
            allowed="pip install mitsuba",
        ) from None

    prev = mi.variant()
    if prev != VARIANT:
        mi.set_variant(VARIANT)
    try:
        yield mi
    finally:
        if prev is not None and prev != VARIANT:
            mi.set_variant(prev)


_LOC = re.compile(r"Error while (?:loading|parsing) (?P<file>.+?) \(line (?P<line>\d+), col \d+\): (?P<msg>.*)")
_LOC_FILE = re.compile(r'Error while loading XML file "(?P<file>[^"]+)": (?P<msg>.*)')
_LOC_NODE = re.compile(r"^(?P<file>.+?) \(line (?P<line>\d+), col \d+\)$")


def mitsuba_error(exc: Exception, source: str, main: str, default_where: str | None = None) -> SceneError:
    """One line from an exception of Mitsuba's parser or a plugin (the innermost location)."""
    text = str(exc).strip()
    lines = [ln for ln in text.splitlines() if ln.strip()]
    for ln in reversed(lines):
        m = _LOC.search(ln)
        if m:
            f = m.group("file")
            f = source if os.path.abspath(f) == os.path.abspath(main) else f
            return SceneError(f"Mitsuba's parser: {_strip(m.group('msg'))}", file=f"{f}:{m.group('line')}")
    msg = _strip(lines[-1] if lines else type(exc).__name__)
    m = _LOC_FILE.search(msg)
    if m:
        f = m.group("file")
        f = source if os.path.abspath(f) == os.path.abspath(main) else f
        return SceneError(f"Mitsuba's parser: {m.group('msg')}", file=f"{f}:1" if "root element" in msg else f)
    return SceneError(f"Mitsuba: {msg}", file=default_where or source)


def _strip(msg: str) -> str:
    return re.sub(r"^\[[\w.]+:\d+\]\s*", "", msg).strip()


class Parsed:
    """Mitsuba's parsed node graph of one scene file, with locations.

    Attributes
    ----------
    state : mitsuba.parser.ParserState
    source : str
        The scene file as the user named it (errors in it say this name).
    path : Path
        The scene file (absolute).
    vetted : Vetted
    """

    def __init__(self, mi, state, source: str, path: Path, vetted: Vetted):
        self.mi = mi
        self.state = state
        self.source = source
        self.path = path
        self.vetted = vetted

    def where(self, node) -> str:
        """``file:line`` of a node (the scene file as the user named it)."""
        import mitsuba.parser as mp

        loc = mp.file_location(self.state, node)
        m = _LOC_NODE.match(loc)
        if not m:
            return self.source
        f = m.group("file")
        if node.file_index == 0 or os.path.abspath(f) == str(self.path):
            f = self.source
        return f"{f}:{m.group('line')}"

    def file_of(self, node) -> Path:
        """Absolute path of the XML file that holds ``node``."""
        f = Path(str(self.state.files[node.file_index]))
        return f if f.is_absolute() else Path(os.path.abspath(f))

    def children(self, node) -> list:
        """[(property name, child node)] of a node's nested or referenced objects, in order."""
        props = node.props
        T = self.mi.Properties.Type
        out = []
        for k in props.keys():
            if props.type(k) == T.ResolvedReference:
                out.append((k, self.state.nodes[props[k].index()]))
        return out

    def resolve_file(self, name: str, node) -> Path:
        """Where Mitsuba's file resolver finds a relative ``filename`` of ``node``.

        Searched in order: the scene file's folder, the ``<path>`` folders, the folder of
        the XML file holding the node; the first that has it wins (else the first).
        """
        p = Path(name)
        if p.is_absolute():
            return p
        cands = [self.path.parent / p, *(d / p for d in self.vetted.search), self.file_of(node).parent / p]
        for c in cands:
            if os.path.lexists(c):
                return Path(os.path.abspath(c))
        return Path(os.path.abspath(cands[0]))


def parse(path, source: str | None = None) -> Parsed:
    """Vet ``path`` and its includes (:func:`vet`), then parse it with ``mitsuba.parser``.

    Raises
    ------
    harness.SceneError
        One line with ``file:line`` (from the limits, or Mitsuba's parser's innermost location).
    """
    path = Path(path)
    source = source or str(path)
    vetted = vet(path, source)
    ctx = variant()
    mi = ctx.__enter__()
    try:
        import mitsuba.parser as mp

        cfg = mp.ParserConfig(VARIANT)
        cfg.merge_meshes = False
        cfg.merge_equivalent = False
        try:
            try:
                state = mp.parse_file(cfg, str(path))
            except RuntimeError as exc:
                # a sample count left to the command line (``mitsuba -Dspp=...``): the
                # harness supplies the samplers and their counts, so any value will do
                if "undefined parameter: $spp" not in str(exc):
                    raise
                state = mp.parse_file(cfg, str(path), spp="1")
            mp.transform_all(cfg, state)
        except Exception as exc:  # Mitsuba raises RuntimeError with the file's location
            raise mitsuba_error(exc, source, str(path)) from None
        # the parser read exactly the files vetted (a file found another way is refused)
        for f in state.files:
            real = os.path.realpath(str(f))
            if real not in vetted.files:
                raise SceneError(f"Mitsuba's parser read {f}, which the include check did not find", file=source)
        return Parsed(mi, state, source, Path(os.path.abspath(path)), vetted)
    finally:
        ctx.__exit__(None, None, None)


def plugin(parsed: Parsed, node, props=None):
    """The Mitsuba object (``scalar_rgb``) of a node without nested objects, or of ``props``.

    Raises
    ------
    harness.SceneError
        Mitsuba's refusal in one line, at the node's ``file:line``.
    """
    with variant() as mi:
        pm = mi.PluginManager.instance()
        try:
            return pm.create_object(props if props is not None else node.props)
        except Exception as exc:
            raise mitsuba_error(exc, parsed.source, str(parsed.path), parsed.where(node)) from None


def params(obj) -> dict:
    """{name: value} of ``mi.traverse(obj)``, values as Python floats/lists."""
    with variant() as mi:
        p = mi.traverse(obj)
        out = {}
        for k in p.keys():
            v = p[k]
            try:
                out[k] = float(v)
            except TypeError:
                try:
                    out[k] = [float(x) for x in v]
                except TypeError:
                    out[k] = v
        return out
