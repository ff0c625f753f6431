"""heli_core/kernel/ as a package a newcomer can read: each equation of docs/MODEL.md's "Fixed by
the paper" table names the one kernel file that holds it (and the functions named are there), and
the package's files import one another without a circle."""

from __future__ import annotations

import ast
import re
from graphlib import CycleError, TopologicalSorter
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
KERNEL = REPO / "heli_core" / "kernel"


def fixed_by_the_paper() -> list[tuple[str, str, str]]:
    text = (REPO / "docs" / "MODEL.md").read_text()
    table = text.split("## Fixed by the paper", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in table.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        if len(cells) == 3 and cells[0] not in ("what", "---"):
            rows.append((cells[0], cells[1], cells[2]))
    return rows


def defined_names(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    return {node.name for node in tree.body if isinstance(node, (ast.FunctionDef, ast.ClassDef))}


def test_every_equation_names_the_one_kernel_file_that_holds_it():
    rows = [row for row in fixed_by_the_paper() if re.search(r"\beqs?\.", row[1])]
    assert len(rows) >= 10
    for what, where, code in rows:
        files = set(re.findall(r"heli_core/kernel/(\w+\.py)", code))
        assert len(files) == 1, f"{where} ({what[:40]}): {sorted(files)}"
        path = KERNEL / files.pop()
        assert path.exists(), path
        named = re.findall(r"\(`(\w+)`\)", code)
        for name in named:
            assert name in defined_names(path), f"{where}: {name} is not in {path.name}"


def test_the_package_replaces_the_one_file_and_has_no_import_circle():
    assert not (REPO / "heli_core" / "kernel.py").exists()
    rooms = {path.stem: path for path in KERNEL.glob("*.py") if path.stem != "__init__"}
    assert {"layouts", "mathfn", "plant", "decoupling", "fuzzy", "pid", "loop", "population"} <= set(rooms)
    graph = {}
    for room, path in rooms.items():
        imported = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                imported |= {node.module} if node.module else {alias.name for alias in node.names}
        assert imported <= set(rooms), f"{room} imports {imported - set(rooms)}"
        graph[room] = imported
    try:
        order = list(TopologicalSorter(graph).static_order())
    except CycleError as err:  # pragma: no cover - the failure message is the point
        raise AssertionError(f"import circle in heli_core/kernel: {err.args[1]}") from err
    assert order.index("layouts") < order.index("loop") < order.index("population")
