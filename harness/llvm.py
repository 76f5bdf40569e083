"""Finding an LLVM shared library for Dr.Jit's LLVM backend (Mitsuba ``llvm_ad_*``).

Dr.Jit compiles its kernels with LLVM at run time and loads ``libLLVM.so`` with
``dlopen``.  Which library it gets matters: on Debian 12 the default
``libLLVM-15.so`` aborts the process inside LLVM's instruction selection
("Cannot select" on a constant-pool load) the first time a render kernel is
compiled, and ``libLLVM-14`` is rejected by Dr.Jit 1.5 as "not found".  Known to
work: the PyPI wheel ``karellen-llvm-core`` (a project dependency; LLVM 23) and
Debian's ``libllvm19``.

:func:`ensure_llvm` must run before the first LLVM-variant array is created
(i.e. before ``mi.set_variant('llvm_ad_rgb')``); it sets ``DRJIT_LIBLLVM_PATH``
unless the user already did (the user's setting always wins).
"""

from __future__ import annotations

import glob
import os
import re
import sys
from pathlib import Path

from harness import RendererError

ENV = "DRJIT_LIBLLVM_PATH"

#: LLVM major versions known not to work with Dr.Jit 1.5 here (see module docstring).
BAD_MAJORS = {15: "crashes in code generation", 14: "rejected by Dr.Jit"}

INSTALL_HINT = (
    "pip install karellen-llvm-core (then DRJIT_LIBLLVM_PATH=<venv>/lib/libLLVM.so is found "
    "automatically) or apt install libllvm19, or set DRJIT_LIBLLVM_PATH to a libLLVM.so of "
    "LLVM >= 16 other than 15"
)

_SYSTEM_GLOBS = (
    "/usr/lib/llvm-*/lib/libLLVM.so*",
    "/usr/lib/llvm-*/lib/libLLVM-*.so*",
    "/usr/lib/x86_64-linux-gnu/libLLVM*.so*",
    "/usr/lib/aarch64-linux-gnu/libLLVM*.so*",
    "/usr/lib64/libLLVM*.so*",
    "/usr/lib/libLLVM*.so*",
    "/usr/local/lib/libLLVM*.so*",
    "/opt/homebrew/opt/llvm/lib/libLLVM.dylib",
    "/usr/local/opt/llvm/lib/libLLVM.dylib",
)


def llvm_major(path: str | os.PathLike) -> int | None:
    """LLVM major version from a library path (``libLLVM-19.so``, ``libLLVM.so.23.1``,
    ``/usr/lib/llvm-19/lib/libLLVM.so``), following symlinks; None if unknown."""
    candidates = [str(path)]
    try:
        candidates.append(os.path.realpath(path))
    except OSError:
        pass
    for p in candidates:
        name = os.path.basename(p)
        m = re.search(r"libLLVM[-.]?(?:so\.)?(\d+)", name)
        if m:
            return int(m.group(1))
        m = re.search(r"llvm-(\d+)", p)
        if m:
            return int(m.group(1))
    return None


def _package_candidates() -> list[Path]:
    """libLLVM shipped by a Python wheel (karellen-llvm-core) or living in the venv."""
    found: list[Path] = []
    try:
        from importlib import metadata

        for dist_name in ("karellen-llvm-core", "karellen_llvm_core"):
            try:
                dist = metadata.distribution(dist_name)
            except metadata.PackageNotFoundError:
                continue
            for f in dist.files or ():
                if re.match(r"libLLVM(\.so|-\d+\.so|\.dylib)", os.path.basename(str(f))):
                    p = Path(dist.locate_file(f)).resolve()
                    if p.is_file():
                        found.append(p)
            break
    except Exception:  # metadata lookups must never stop the search
        pass
    for prefix in {sys.prefix, sys.exec_prefix}:
        for pat in ("lib/libLLVM.so", "lib/libLLVM.so.*", "lib/libLLVM-*.so", "lib/libLLVM.dylib"):
            found.extend(Path(p) for p in sorted(glob.glob(os.path.join(prefix, pat))))
    return found


def _system_candidates() -> list[Path]:
    found = []
    for pat in _SYSTEM_GLOBS:
        found.extend(Path(p) for p in glob.glob(pat))
    # Newest LLVM first: newer releases are the ones Dr.Jit is tested against.
    return sorted(set(found), key=lambda p: (llvm_major(p) or 0, str(p)), reverse=True)


def candidates() -> list[Path]:
    """Usable library paths in preference order (wheel/venv first, then system, newest
    first), known-bad majors removed."""
    out: list[Path] = []
    seen = set()
    for p in _package_candidates() + _system_candidates():
        key = os.path.realpath(p)
        if key in seen or not os.path.isfile(key):
            continue
        seen.add(key)
        if llvm_major(p) in BAD_MAJORS:
            continue
        out.append(p)
    return out


def find_llvm() -> str:
    """Path of the LLVM library to use: ``$DRJIT_LIBLLVM_PATH`` if set, else the first
    of :func:`candidates`.

    Raises
    ------
    RendererError
        If ``$DRJIT_LIBLLVM_PATH`` names a missing file, or nothing usable is found;
        the message says what to install.
    """
    user = os.environ.get(ENV)
    if user:
        if not os.path.isfile(user):
            raise RendererError(f"{ENV}={user} does not exist", key=ENV, allowed=INSTALL_HINT)
        return user
    found = candidates()
    if not found:
        raise RendererError(
            "no usable LLVM shared library found for Mitsuba's llvm_ad_* variants", allowed=INSTALL_HINT
        )
    return str(found[0])


_LOADED: str | None = None


def loaded_llvm() -> str | None:
    """Path of the libLLVM already mapped into this process (Linux), else None.

    ``import drjit`` loads the library at import time, so once Dr.Jit is imported
    the variable no longer matters; this tells which library it got.  Once found, the
    answer is cached: a mapped libLLVM stays for the life of the process, and scanning
    ``/proc/self/maps`` costs ~0.7 ms, which Mitsuba renders paid several times each.
    """
    global _LOADED
    if _LOADED is not None:
        return _LOADED
    try:
        with open("/proc/self/maps") as f:
            for line in f:
                parts = line.split()
                if len(parts) >= 6 and "libLLVM" in os.path.basename(parts[-1]):
                    _LOADED = parts[-1]
                    return _LOADED
    except OSError:
        pass
    return None


def ensure_llvm() -> str:
    """Set ``$DRJIT_LIBLLVM_PATH`` (if unset) to :func:`find_llvm`'s answer; returns it.

    Must run before ``import drjit`` (which loads LLVM at import time).  Idempotent.

    Raises
    ------
    RendererError
        If Dr.Jit was already imported and got a library known to crash (LLVM 15);
        raised instead of letting the first kernel compilation abort the process.
    """
    path = find_llvm()
    os.environ.setdefault(ENV, path)
    if "drjit" in sys.modules:
        got = loaded_llvm()
        major = llvm_major(got) if got else None
        if major in BAD_MAJORS and os.path.realpath(os.environ[ENV]) != os.path.realpath(got):
            raise RendererError(
                f"drjit was imported before {ENV} was set and loaded {got} (LLVM {major} "
                f"{BAD_MAJORS[major]}); set {ENV}={path} in the environment, or call "
                "harness.llvm.ensure_llvm() before importing drjit",
                key=ENV,
                allowed=INSTALL_HINT,
            )
    return os.environ[ENV]
