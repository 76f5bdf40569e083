"""Bounded YAML loading: size, nesting, node and alias limits checked before composing.

PyYAML builds whatever a document describes.  A few hundred bytes of nested anchors
expand to billions of nodes (the "billion laughs" alias bomb), 50,000 nested ``[`` make
the pure-Python composer recurse past the interpreter's limit (and its scanner takes
quadratic time in the flow depth), and a 40 MB scalar takes minutes to scan.  This module
refuses such input *before* any object is built:

1. the file is ``stat``-ed first: only a regular file of at most ``max_bytes`` is read
   (a device such as ``/dev/zero``, a FIFO or a symlink loop is refused by name), and
   at most ``max_bytes + 1`` bytes are read even if the file grows meanwhile;
2. the YAML *event stream* (PyYAML's parser, which keeps its own stack and never
   recurses) is walked once, counting nesting depth, nodes, and the number of nodes
   that aliases would add if expanded.  An anchor's expanded size is remembered when
   its node ends (memoisation), so an alias costs one dictionary lookup however large
   its target is, and the walk stops at the first event over a limit;
3. only then is the document composed and constructed (by PyYAML's pure-Python
   ``SafeLoader``, whose syntax-error messages the config errors quote).

Every refusal is one :class:`harness.UserError` line naming ``file:line`` and the limit.

The limits (:data:`CONFIG_LIMITS`, :data:`SCENE_LIMITS`) are far above what a real
config or scene needs: the shipped configs and built-in scenes nest at most 7 deep and
use under a tenth of the node limits (``tests/test_limits.py`` keeps it so).  Meshes and textures are separate files with their own limits
(:mod:`harness.scenes.limits`).
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass
from pathlib import Path

import yaml

from harness import UserError

MiB = 1 << 20


@dataclass(frozen=True)
class YamlLimits:
    """Limits for one kind of YAML file.

    Attributes
    ----------
    what : str
        Name used in messages ("config", "scene file").
    max_bytes : int
        Largest file (UTF-8 bytes) that is read at all.
    max_depth : int
        Deepest nesting of sequences/mappings (the top-level mapping is depth 1).
    max_nodes : int
        Most nodes (scalars, sequences, mappings, aliases) written in the file.
    max_alias_nodes : int
        Most nodes that aliases may add when expanded (an alias of an anchored
        10-node list adds 10).
    """

    what: str
    max_bytes: int
    max_depth: int
    max_nodes: int
    max_alias_nodes: int


CONFIG_LIMITS = YamlLimits("config file", max_bytes=1 * MiB, max_depth=64, max_nodes=20_000, max_alias_nodes=2_000)
SCENE_LIMITS = YamlLimits("scene file", max_bytes=16 * MiB, max_depth=64, max_nodes=250_000, max_alias_nodes=20_000)


def _human(n: int) -> str:
    """Limits are whole MiB; sizes are exact bytes (1,048,577 is over 1 MiB)."""
    return f"{n // MiB} MiB" if n % MiB == 0 and n else f"{n:,} bytes"


def read_text_bounded(path, limits: YamlLimits, error=UserError) -> str:
    """Read a UTF-8 text file of at most ``limits.max_bytes`` (refusing non-regular files).

    Raises
    ------
    error
        Not found, a folder, not a regular file, a symlink loop, too large, not UTF-8.
    """
    p = Path(path)
    f = str(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise error(f"{limits.what} not found", file=f) from None
    except OSError as exc:  # ELOOP (symlink loop), EACCES, ENAMETOOLONG, ...
        raise error(f"cannot read {limits.what}: {exc.strerror}", file=f) from None
    except ValueError:  # a NUL byte in the path
        raise error(f"invalid {limits.what} path", file=repr(f)) from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{limits.what} path is a folder, not a YAML file", file=f)
    if not stat.S_ISREG(st.st_mode):
        # /dev/zero would never end; a FIFO would block in open()
        raise error(f"{limits.what} path is not a regular file (a device, FIFO or socket)", file=f)
    if st.st_size > limits.max_bytes:
        raise error(f"{limits.what} is {st.st_size:,} bytes, over the limit of {_human(limits.max_bytes)}", file=f)
    try:
        with open(p, "rb") as fh:
            raw = fh.read(limits.max_bytes + 1)
    except OSError as exc:
        raise error(f"cannot read {limits.what}: {exc.strerror}", file=f) from None
    if len(raw) > limits.max_bytes:  # grew after stat, or a /proc-like file with size 0
        raise error(f"{limits.what} is over the limit of {_human(limits.max_bytes)}", file=f)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{limits.what} is not UTF-8 text ({exc.reason})", file=f) from None


def _event_parser(text: str, fast: bool):
    """PyYAML's event stream: libyaml's parser where PyYAML was built with it (faster)."""
    if fast and getattr(yaml, "__with_libyaml__", False):
        return yaml.parse(text, Loader=yaml.CSafeLoader)
    return yaml.parse(text, Loader=yaml.SafeLoader)


def check_events(text: str, file: str, limits: YamlLimits, error=UserError) -> None:
    """Walk ``text``'s YAML events and raise ``error`` at the first one over a limit.

    Nothing is composed or constructed.  YAML syntax errors are *not* reported here
    (the caller's loader reports them with its own wording); the walk stops at one.

    Raises
    ------
    error
        ``file:line: <limit> ...`` for the first event over ``limits``.
    """
    nbytes = len(text) if len(text) * 4 <= limits.max_bytes else len(text.encode("utf-8", "replace"))
    if nbytes > limits.max_bytes:
        raise error(f"{limits.what} is {nbytes:,} bytes, over the limit of {_human(limits.max_bytes)}", file=file)
    try:
        _walk(_event_parser(text, fast=True), file, limits, error)
    except yaml.YAMLError as exc:
        if "maximum nesting depth" in str(getattr(exc, "problem", "")):
            # libyaml's own cap (1000 levels, above ours) hit while it scanned ahead for a
            # possible simple key; PyYAML's scanner would spend seconds on the same
            # look-ahead (its simple-key bookkeeping is quadratic in the flow depth)
            mark = exc.problem_mark
            raise error(
                f"YAML nesting deeper than {limits.max_depth} levels (the limit for a {limits.what})",
                file=f"{file}:{mark.line + 1}" if mark else file,
            ) from None
        # libyaml and PyYAML disagree on a few edge cases of the spec; the pure-Python
        # parser is the one that will compose the document, so its stream is checked
        # too (up to its own first syntax error, which the caller then reports)
        try:
            _walk(_event_parser(text, fast=False), file, limits, error)
        except yaml.YAMLError:
            return


def _walk(events, file, limits: YamlLimits, error) -> None:
    anchors: dict[str, int] = {}
    stack: list[list] = []  # [anchor, expanded size] of each open collection
    nodes = 0
    alias_nodes = 0

    def where(ev) -> str:
        return f"{file}:{ev.start_mark.line + 1}" if ev.start_mark is not None else file

    def add(size: int) -> None:
        if stack:
            stack[-1][1] += size

    for ev in events:
        if isinstance(ev, (yaml.ScalarEvent, yaml.AliasEvent, yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            nodes += 1
            if nodes > limits.max_nodes:
                raise error(f"more than {limits.max_nodes} YAML nodes (the limit for a {limits.what})", file=where(ev))
        if isinstance(ev, yaml.ScalarEvent):
            if ev.anchor is not None:
                anchors[ev.anchor] = 1
            add(1)
        elif isinstance(ev, yaml.AliasEvent):
            size = anchors.get(ev.anchor, 1)  # an undefined alias is the loader's error
            alias_nodes += size
            if alias_nodes > limits.max_alias_nodes:
                raise error(
                    f"aliases expand to more than {limits.max_alias_nodes} YAML nodes "
                    f"(the limit for a {limits.what}; an alias bomb?)",
                    file=where(ev),
                )
            add(size)
        elif isinstance(ev, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            stack.append([ev.anchor, 1])
            if len(stack) > limits.max_depth:
                raise error(
                    f"YAML nesting deeper than {limits.max_depth} levels (the limit for a {limits.what})",
                    file=where(ev),
                )
        elif isinstance(ev, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            anchor, size = stack.pop()
            if anchor is not None:
                anchors[anchor] = size
            add(size)


def compose_bounded(text: str, file: str, limits: YamlLimits, error=UserError):
    """Check ``text`` against ``limits``, then compose it into PyYAML's node graph.

    Returns the root node (None for an empty document); :func:`construct` turns it into
    Python objects.  ``yaml.YAMLError`` from composing propagates to the caller, which
    words syntax errors its own way.
    """
    check_events(text, file, limits, error)
    loader = yaml.SafeLoader(text)
    try:
        return loader.get_single_node()
    finally:
        loader.dispose()


def construct(node):
    """Python objects of a composed (and therefore checked) node graph, safely."""
    if node is None:
        return None
    loader = yaml.SafeLoader("")
    try:
        return loader.construct_document(node)
    finally:
        loader.dispose()


def load_bounded(path, limits: YamlLimits, error=UserError, source: str | None = None):
    """Read, check and construct one YAML file: ``(data, node)``.

    Raises ``error`` for every limit and for YAML syntax errors (``file:line``).
    """
    file = source or str(path)
    text = read_text_bounded(path, limits, error)
    try:
        node = compose_bounded(text, file, limits, error)
        return construct(node), node
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f"{file}:{mark.line + 1}" if mark else file
        problem = getattr(exc, "problem", None) or getattr(exc, "context", None) or "invalid YAML"
        raise error(f"invalid YAML: {problem}", file=where) from None
