"""The package's layers, as docs/architecture.md declares them, hold: no import runs upward, no
two packages import each other, and the documented tree is the package's."""

from __future__ import annotations

import ast
import re
import sys
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "shaketable"
ARCHITECTURE = ROOT / "docs" / "architecture.md"
TOP = "(top-level modules)"


def _code_block(text: str, after: str) -> list[str]:
    """The lines of the first fenced block after the line ``after``."""
    lines = text.splitlines()
    i = lines.index(after)
    start = next(j for j in range(i, len(lines)) if lines[j].startswith("```")) + 1
    end = next(j for j in range(start, len(lines)) if lines[j].startswith("```"))
    return lines[start:end]


def declared_layers(text: str) -> list[list[str]]:
    """The layers, bottom first: each a list of package names (or top-level module names)."""
    layers = []
    for line in _code_block(text, "## Layers"):
        names = re.split(r"\s{2,}", line.strip())[0].split()
        layers.append([n.removesuffix(".py") for n in names])
    return layers[::-1]


def documented_tree(text: str) -> dict[str, set[str]]:
    """Package (TOP for the top-level modules) -> the .py files the tree lists in it."""
    lines = _code_block(text, "# Architecture and contracts")
    assert lines[0] == "src/shaketable/"
    tree: dict[str, set[str]] = defaultdict(set)
    current = TOP
    for line in lines[1:]:
        if not line.startswith(" "):
            break  # tools/, benchmarks/: outside the package
        first = line.split()[0]
        if len(line) - len(line.lstrip()) == 2:
            current = first.rstrip("/") if first.endswith("/") else TOP
        tree[current] |= set(re.findall(r"\b(\w+\.py)\b", line))
    return {package: files for package, files in tree.items() if files}  # data/: no code


def actual_tree() -> dict[str, set[str]]:
    tree: dict[str, set[str]] = defaultdict(set)
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).parts
        if rel[-1] != "__init__.py":
            tree[rel[0] if len(rel) > 1 else TOP].add(rel[-1])
    return tree


def _owner(parts: list[str]) -> str:
    """The layer unit of module ``shaketable.<parts>``: its package, or a top-level module."""
    return parts[0] if (PACKAGE / parts[0]).is_dir() else parts[0].removesuffix(".py")


def imports() -> list[tuple[str, str, str, str]]:
    """Every import of a shaketable module inside the package: (unit, target unit, where,
    what), ``where`` the file and line, ``what`` the imported module."""
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = list(path.relative_to(PACKAGE).with_suffix("").parts)
        unit = _owner(rel if len(rel) > 1 else [path.name])
        package = rel[:-1]  # what a relative import of level 1 names, __init__ or not
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[: len(package) - node.level + 1]
                    names = [".".join(["shaketable", *base, *([node.module] if node.module
                                                              else [])])]
                else:
                    names = [node.module or ""]
                if names[0] == "shaketable":  # from shaketable import x: x is the unit
                    names = [f"shaketable.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for name in names:
                parts = name.split(".")
                if parts[0] != "shaketable" or len(parts) < 2:
                    continue
                target = _owner(parts[1:])
                if target != unit:
                    out.append((unit, target, f"src/shaketable/{path.relative_to(PACKAGE)}:"
                                f"{node.lineno}", name))
    return out


def violations(layers: list[list[str]],
               edges: list[tuple[str, str, str, str]]) -> list[str]:
    """Each import against the order: upward, or between two units of one layer."""
    rank = {unit: i for i, layer in enumerate(layers) for unit in layer}
    bad = []
    for unit, target, where, what in edges:
        if target not in rank or unit not in rank:
            continue  # reported by test_every_package_has_a_layer
        if rank[target] > rank[unit]:
            bad.append(f"{where}: {unit} imports {what}, from the layer above it ({target})")
        elif rank[target] == rank[unit]:
            bad.append(f"{where}: {unit} imports {what}, a package of its own layer ({target})")
    return bad


def cycles(edges: list[tuple[str, str, str, str]]) -> list[list[str]]:
    """The strongly connected components of more than one unit (Tarjan)."""
    graph: dict[str, set[str]] = defaultdict(set)
    for unit, target, _, _ in edges:
        graph[unit].add(target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


@pytest.fixture(scope="module")
def layers() -> list[list[str]]:
    return declared_layers(ARCHITECTURE.read_text())


def test_no_import_runs_against_the_declared_layers(layers: list[list[str]]) -> None:
    bad = violations(layers, imports())
    assert not bad, "imports against docs/architecture.md's layers:\n" + "\n".join(bad)


def test_no_packages_import_each_other() -> None:
    found = cycles(imports())
    assert not found, f"packages importing each other (directly or round a cycle): {found}"


def test_every_package_has_a_layer(layers: list[list[str]]) -> None:
    declared = [unit for layer in layers for unit in layer]
    assert len(declared) == len(set(declared)), "a unit is in two layers"
    units = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    units |= {p.stem for p in PACKAGE.glob("*.py") if p.name != "__init__.py"}
    assert set(declared) == units


def test_the_documented_tree_is_the_package() -> None:
    doc, real = documented_tree(ARCHITECTURE.read_text()), actual_tree()
    assert set(doc) == set(real), "packages: docs/architecture.md's tree differs"
    for package in sorted(real):
        assert doc[package] == real[package], (
            f"{package}: listed but absent {sorted(doc[package] - real[package])}, "
            f"present but not listed {sorted(real[package] - doc[package])}")


# The checks themselves, on graphs made for them: each must fail where it should.

def test_an_upward_import_is_named_with_its_file_and_line() -> None:
    layers = [["plants"], ["sim"], ["cli"]]
    edges = [("sim", "plants", "a.py:1", "shaketable.plants.pmsm"),
             ("plants", "sim", "src/shaketable/plants/pmsm.py:7", "shaketable.sim.loop")]
    assert violations(layers, edges) == [
        "src/shaketable/plants/pmsm.py:7: plants imports shaketable.sim.loop, from the layer "
        "above it (sim)"]


def test_an_import_within_one_layer_is_refused() -> None:
    edges = [("dashboard", "bench", "d.py:3", "shaketable.bench.cold")]
    assert violations([["dashboard", "bench"]], edges) == [
        "d.py:3: dashboard imports shaketable.bench.cold, a package of its own layer (bench)"]


def test_a_cycle_through_three_packages_is_found() -> None:
    edges = [("lab", "report", "", ""), ("report", "studies", "", ""),
             ("studies", "lab", "", ""), ("cli", "lab", "", "")]
    assert cycles(edges) == [["lab", "report", "studies"]]


def test_the_import_reader_sees_lazy_relative_and_type_checking_imports(tmp_path: Path,
                                                                        monkeypatch) -> None:
    pkg = tmp_path / "shaketable"
    (pkg / "sim").mkdir(parents=True)
    (pkg / "output").mkdir()
    for p in (pkg, pkg / "sim", pkg / "output"):
        (p / "__init__.py").write_text("")
    (pkg / "errors.py").write_text("")
    (pkg / "sim" / "runner.py").write_text(
        "from typing import TYPE_CHECKING\n"
        "from shaketable import errors\n"
        "if TYPE_CHECKING:\n    from shaketable.output.stream import SignalWriter\n"
        "def f():\n    from ..output import files\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", pkg)
    got = {(u, t, w.rsplit(":", 1)[1], n) for u, t, w, n in imports()}
    assert got == {("sim", "errors", "2", "shaketable.errors"),
                   ("sim", "output", "4", "shaketable.output.stream"),
                   ("sim", "output", "6", "shaketable.output")}
