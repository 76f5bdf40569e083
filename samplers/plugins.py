"""Third-party samplers: entry points, ``"module:Class"`` references, provenance.

Two ways to make a sampler outside this package usable by name:

* an installed distribution declares an entry point in the group
  :data:`ENTRY_POINT_GROUP` (``samplerbench.samplers``), ``my-sampler =
  mypkg.module:MySampler``; ``name: my-sampler`` then works in configs and commands;
* a reference ``"mypkg.module:MySampler"`` names the class directly (module importable
  from ``sys.path``; the working directory is searched too, after ``sys.path``).

Either way the class must be a concrete :class:`samplers.Sampler` subclass that declares
its facts (:func:`samplers.validate_class`).  :func:`provenance` describes where the code
came from (distribution name and version, sha256 over the module's package sources) so a
changed plugin changes the cache keys of the rows it rendered.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata as md
import os
import re
import sys
from pathlib import Path

from .base import SamplerError, validate_class

#: The entry-point group third-party samplers register under.
ENTRY_POINT_GROUP = "samplerbench.samplers"

_REF_RE = re.compile(r"^[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*:[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*$")
_EP_CACHE: dict = {}
_SOURCE_HASH: dict = {}


def is_reference(name: str) -> bool:
    """Whether ``name`` has the form ``"package.module:Attribute"`` (not ``mitsuba:<plugin>``)."""
    return isinstance(name, str) and not name.startswith("mitsuba:") and bool(_REF_RE.match(name))


def entry_points() -> dict:
    """``{name: EntryPoint}`` of the group on the current ``sys.path`` (cached per path)."""
    key = tuple(sys.path)
    hit = _EP_CACHE.get(key)
    if hit is None:
        hit = {ep.name: ep for ep in md.entry_points(group=ENTRY_POINT_GROUP)}
        _EP_CACHE.clear()
        _EP_CACHE[key] = hit
    return hit


def load_reference(ref: str) -> type:
    """The sampler class named by ``"module:Attribute"`` (validated).

    Raises
    ------
    SamplerError
        ``key="name"``: the module cannot be imported (its error shown), it has no such
        attribute, or the attribute is not a usable sampler class.
    """
    if not is_reference(ref):
        raise SamplerError(
            f"sampler reference {ref!r} is not of the form 'package.module:Class'",
            key="name",
            allowed="a registered name or 'package.module:Class'",
        )
    mod_name, attr = ref.split(":", 1)
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        # console scripts do not search the working directory; a reference to a module next
        # to the config (``mysampler.py``) should work as it does with ``python -m``
        sys.path.append(cwd)
    try:
        mod = importlib.import_module(mod_name)
    except Exception as exc:  # any import-time failure of foreign code is the user's to fix
        raise SamplerError(
            f"sampler {ref!r}: cannot import module {mod_name!r} ({type(exc).__name__}: {exc})", key="name"
        ) from exc
    obj = mod
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise SamplerError(f"sampler {ref!r}: module {mod_name!r} has no attribute {attr!r}", key="name") from None
    return _validated(obj, ref)


def load_entry_point(name: str) -> type | None:
    """The class of entry point ``name`` in :data:`ENTRY_POINT_GROUP`, or None if none."""
    ep = entry_points().get(name)
    if ep is None:
        return None
    try:
        obj = ep.load()
    except Exception as exc:
        raise SamplerError(
            f"sampler {name!r} (entry point {ep.value!r}): cannot load it ({type(exc).__name__}: {exc})", key="name"
        ) from exc
    return _validated(obj, name)


def _validated(obj, label):
    try:
        return validate_class(obj)
    except SamplerError as exc:
        raise SamplerError(f"sampler {label!r}: {exc.message}", key="name", allowed=exc.allowed) from None


def _source_files(module_name: str) -> tuple[Path, list[Path]]:
    """The top-level package directory (or single module file) of ``module_name`` and its .py files."""
    top = module_name.split(".")[0]
    mod = sys.modules.get(top) or importlib.import_module(top)
    path = getattr(mod, "__file__", None)
    if path is None:  # namespace package: hash the defining module only
        f = Path(sys.modules[module_name].__file__)
        return f.parent, [f]
    path = Path(path)
    if path.name == "__init__.py":
        return path.parent, sorted(path.parent.rglob("*.py"))
    return path.parent, [path]


def source_hash(module_name: str) -> str:
    """sha256 over the relative paths and contents of the module's package sources."""
    root, files = _source_files(module_name)
    key = tuple((str(f), f.stat().st_mtime_ns, f.stat().st_size) for f in files)
    hit = _SOURCE_HASH.get(key)
    if hit is None:
        h = hashlib.sha256()
        for f in files:
            h.update(f.relative_to(root).as_posix().encode() + b"\0")
            h.update(hashlib.sha256(f.read_bytes()).digest())
        hit = _SOURCE_HASH[key] = h.hexdigest()
    return hit


def distribution_of(module_name: str) -> tuple[str | None, str | None]:
    """(distribution name, version) that installs ``module_name``'s top-level package, if any."""
    top = module_name.split(".")[0]
    try:
        dists = md.packages_distributions().get(top) or []
    except Exception:  # broken metadata on the path must not stop a run
        dists = []
    for dist in dists:
        try:
            return dist, md.version(dist)
        except md.PackageNotFoundError:
            continue
    return None, None


def class_provenance(cls) -> dict:
    """``{"module", "class", "package", "version", "source_sha256"}`` of a sampler class
    defined outside :mod:`samplers` (empty for the built-ins: their code is part of the
    harness's own fingerprint)."""
    module = cls.__module__
    if module == "samplers" or module.startswith("samplers."):
        return {}
    package, version = distribution_of(module)
    return {
        "module": module,
        "class": cls.__qualname__,
        "package": package,
        "version": version,
        "source_sha256": source_hash(module),
    }
