"""heli_core and backend import their own modules without a circle, the lazy imports inside
functions included (a circle hidden in a function is still a circle: it only fails later), and
heli_core never imports backend.

The graph is read from the source (ast), module by module: ``from . import x`` is an edge to the
submodule x where one exists, ``from .a import b`` an edge to a (or to a.b, where b is a
module). A package's ``__init__`` and its submodules are modules like any other, so a submodule
that imports its own package's ``__init__`` back is a circle too.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def module_files(package: str) -> dict[str, Path]:
    files = {}
    for path in (REPO / package).rglob("*.py"):
        parts = list(path.relative_to(REPO).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        files[".".join(parts)] = path
    return files


def imported_modules(name: str, path: Path, known: set[str]) -> set[str]:
    """The modules of ``known`` that ``name`` (in ``path``) imports anywhere in its body."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            targets = []
            for alias in node.names:  # a submodule by name, else the module the names come from
                targets.append(f"{module}.{alias.name}" if f"{module}.{alias.name}" in known else module)
        else:
            continue
        for target in targets:
            while target and target not in known:  # `import a.b.c` of a name inside a module
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in graph[node]:
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in graph:
        if node not in index:
            visit(node)
    return found


def import_graph(package: str, known: set[str] | None = None) -> dict[str, set[str]]:
    files = module_files(package)
    known = set(files) | (known or set())
    return {name: imported_modules(name, path, known) for name, path in files.items()}


@pytest.mark.parametrize("package", ["heli_core", "backend"])
def test_no_import_circle(package):
    graph = import_graph(package)
    assert len(graph) > 20  # the walk found the package's modules
    assert circles(graph) == []


def test_heli_core_never_imports_backend():
    graph = import_graph("heli_core", known=set(module_files("backend")))
    offenders = {name: sorted(m for m in targets if m.startswith("backend"))
                 for name, targets in graph.items() if any(m.startswith("backend") for m in targets)}
    assert offenders == {}


def test_the_walk_sees_a_circle_through_a_lazy_import(tmp_path, monkeypatch):
    # the detector itself: two modules, one importing the other inside a function
    package = tmp_path / "loopy"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from .b import value\n")
    (package / "b.py").write_text("value = 1\n\ndef later():\n    from . import a\n    return a\n")
    monkeypatch.setattr(sys.modules[__name__], "REPO", tmp_path)
    assert circles(import_graph("loopy")) == [["loopy.a", "loopy.b"]]
    (package / "b.py").write_text("value = 1\n")
    assert circles(import_graph("loopy")) == []
