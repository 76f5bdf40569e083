"""The project's modules import each other without cycles, imports inside functions included.

A module's dependencies are every project module named by an ``import`` or ``from ...
import`` anywhere in its source (function bodies too, where this project puts heavy
or optional imports), plus the packages above each of them, whose ``__init__`` runs
first.  A cycle would make the layering (samplers -> scenes/renderers -> metrics ->
convergence -> run/report/check -> commands) a matter of import order.
"""

from __future__ import annotations

import ast
import graphlib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("samplers", "harness", "benchmarks")


def _modules(root: Path = ROOT, packages=PACKAGES) -> dict[str, Path]:
    mods = {}
    for pkg in packages:
        for f in sorted((root / pkg).rglob("*.py")):
            parts = list(f.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = f
    return mods


def _with_parents(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts) + 1)]


def import_graph(mods: dict[str, Path]) -> dict[str, set[str]]:
    """module -> the project modules its source imports (and their parent packages)."""

    def known(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph = {}
    for mod, path in mods.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        named = set()  # modules the source names
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                named.update(known(a.name) for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join(up + ([node.module] if node.module else []))
                for a in node.names:  # "from pkg import name": a submodule or an attribute of pkg
                    sub = f"{base}.{a.name}"
                    named.add(sub if sub in mods else known(base))
        named.discard(None)
        deps = set(named)
        for k in named:  # the packages above a named module run first, unless they contain mod
            deps.update(p for p in _with_parents(k)[:-1] if not mod.startswith(p + "."))
        deps.discard(mod)
        graph[mod] = deps
    return graph


def test_graph_sees_imports_inside_functions():
    # the graph must count function-level imports, or the test below could not fail
    g = import_graph(_modules())
    assert "harness.run.jobs" in g["harness.run.executors"]
    assert "harness.scenes" in g["harness.run.jobs"]  # imported inside _scene()
    assert "harness.renderers" in g["harness.run.plan"]  # imported inside plan()


def _cycle(graph) -> list | None:
    try:
        graphlib.TopologicalSorter(graph).prepare()
    except graphlib.CycleError as exc:
        return exc.args[1]
    return None


def test_a_cycle_through_a_function_level_import_is_found(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from pkg import b\n")
    (pkg / "b.py").write_text("def f():\n    from .c import g\n")
    (pkg / "c.py").write_text("import pkg.a\n")
    (pkg / "d.py").write_text("from pkg.a import x\n")  # depends on the cycle, not part of it
    cycle = _cycle(import_graph(_modules(tmp_path, ("pkg",))))
    assert cycle is not None and set(cycle) == {"pkg.a", "pkg.b", "pkg.c"}
    (pkg / "c.py").write_text("import pkg\n")
    assert _cycle(import_graph(_modules(tmp_path, ("pkg",)))) is None


def test_no_import_cycles():
    cycle = _cycle(import_graph(_modules()))
    assert cycle is None, f"import cycle: {' -> '.join(cycle)}"
