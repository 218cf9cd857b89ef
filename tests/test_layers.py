"""The package is layered: no import cycles, and no module imports a layer above its own.

The layer order is declared once, in docs/architecture.md (section "Layers"),
and read from there.  Every ``import`` of a rankrl module counts: relative
ones, those inside functions and those under ``TYPE_CHECKING``.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "rankrl"
ARCHITECTURE = ROOT / "docs" / "architecture.md"


@dataclass(frozen=True)
class Import:
    """One import statement of a rankrl module."""

    importer: str
    imported: str
    path: Path
    line: int

    def __str__(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line} imports {self.imported}"


def declared_layers(text: str) -> list[list[str]]:
    """The numbered list under ``## Layers``, lowest layer first: each item's backticked names before its colon."""
    section = text.split("\n## Layers", 1)[1].split("\n## ", 1)[0]
    layers = []
    for line in section.splitlines():
        item = re.match(r"^\d+\.\s+(.*)$", line)
        if item:
            names = re.findall(r"`([^`]+)`", item.group(1).split(":", 1)[0])
            assert names, f"docs/architecture.md, Layers: no module named in {line!r}"
            layers.append(names)
    return layers


def module_files() -> dict[str, tuple[Path, bool]]:
    """Dotted module name -> (file, is a package ``__init__``) for every module under src/rankrl."""
    modules = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        modules[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return modules


def imports_of(name: str, path: Path, is_package: bool, modules: dict) -> list[Import]:
    """The rankrl modules ``name`` imports, anywhere in its file."""
    package = name if is_package else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            # ``from rankrl.envs import tasks`` imports the module rankrl.envs.tasks
            targets = [f"{source}.{a.name}" if f"{source}.{a.name}" in modules else source for a in node.names]
        else:
            continue
        for target in targets:
            if (target == "rankrl" or target.startswith("rankrl.")) and target != name:
                found.append(Import(name, target, path, node.lineno))
    return found


def layer_of(module: str, layers: list[list[str]]) -> int | None:
    """The index of the layer that names ``module`` or its nearest enclosing package (``rankrl``: the root)."""
    parts = module.split(".")[1:]
    keys = [".".join(parts[:end]) for end in range(len(parts), 0, -1)] if parts else ["rankrl"]
    for key in keys:
        for index, names in enumerate(layers):
            if key in names:
                return index
    return None


def find_cycles(edges: list[Import]) -> list[list[Import]]:
    """One cycle of imports through each strongly connected group of modules (Tarjan's algorithm)."""
    graph: dict[str, list[Import]] = {}
    for edge in edges:
        graph.setdefault(edge.importer, []).append(edge)
        graph.setdefault(edge.imported, [])
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    groups: list[set[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for edge in graph[node]:
            if edge.imported not in index:
                visit(edge.imported)
                low[node] = min(low[node], low[edge.imported])
            elif edge.imported in stack:
                low[node] = min(low[node], index[edge.imported])
        if low[node] == index[node]:
            group = set()
            while True:
                member = stack.pop()
                group.add(member)
                if member == node:
                    break
            if len(group) > 1:
                groups.append(group)

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return [_cycle_in(group, graph) for group in groups]


def _cycle_in(group: set[str], graph: dict[str, list[Import]]) -> list[Import]:
    """A shortest cycle of imports inside one strongly connected ``group``, from its first module."""
    start = min(group)
    paths: dict[str, list[Import]] = {start: []}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for edge in graph[node]:
                if edge.imported == start:
                    return paths[node] + [edge]
                if edge.imported in group and edge.imported not in paths:
                    paths[edge.imported] = paths[node] + [edge]
                    following.append(edge.imported)
        frontier = following
    raise AssertionError(f"no cycle through {start}")


@pytest.fixture(scope="module")
def layers() -> list[list[str]]:
    return declared_layers(ARCHITECTURE.read_text())


@pytest.fixture(scope="module")
def imports() -> list[Import]:
    modules = module_files()
    return [edge for name, (path, is_package) in modules.items() for edge in imports_of(name, path, is_package, modules)]


def test_layers_are_declared(layers: list[list[str]]) -> None:
    names = [name for layer in layers for name in layer]
    assert len(layers) >= 5 and "cli" in layers[-1] and "config" in layers[0]
    assert len(names) == len(set(names)), "a module is named in two layers"


def test_every_module_has_a_layer(layers: list[list[str]]) -> None:
    missing = [name for name in module_files() if layer_of(name, layers) is None]
    if missing:
        pytest.fail(f"modules in no layer of docs/architecture.md: {missing}", pytrace=False)


def test_imports_resolve_to_modules(imports: list[Import]) -> None:
    modules = module_files()
    unknown = [str(edge) for edge in imports if edge.imported not in modules]
    if unknown:
        pytest.fail("imports of modules that do not exist:\n  " + "\n  ".join(unknown), pytrace=False)


def test_no_import_cycles(imports: list[Import]) -> None:
    cycles = find_cycles(imports)
    if cycles:
        pytest.fail(
            "\n\n".join("import cycle:\n  " + "\n  ".join(str(edge) for edge in cycle) for cycle in cycles),
            pytrace=False,
        )


def upward_imports(imports: list[Import], layers: list[list[str]]) -> list[str]:
    """Each import of a module in a higher layer than the importer's, with both layers."""
    upward = []
    for edge in imports:
        own, other = layer_of(edge.importer, layers), layer_of(edge.imported, layers)
        if own is not None and other is not None and other > own:
            upward.append(f"{edge} (layer {other + 1} {layers[other]} from layer {own + 1} {layers[own]})")
    return upward


def test_no_module_imports_a_higher_layer(imports: list[Import], layers: list[list[str]]) -> None:
    upward = upward_imports(imports, layers)
    if upward:
        pytest.fail("imports of a higher layer (docs/architecture.md, Layers):\n  " + "\n  ".join(upward), pytrace=False)


def test_the_checks_catch_a_cycle_and_an_upward_import(layers: list[list[str]]) -> None:
    here = Path(__file__)
    edges = [Import("rankrl.a", "rankrl.b", here, 1), Import("rankrl.b", "rankrl.a", here, 2)]
    assert [len(cycle) for cycle in find_cycles(edges)] == [2]
    up, down = Import("rankrl.envs.tasks", "rankrl.cli.label", here, 3), Import("rankrl.cli", "rankrl.envs", here, 4)
    assert len(upward_imports([up, down], layers)) == 1
    assert f"{here.relative_to(ROOT)}:3 imports rankrl.cli.label" in upward_imports([up], layers)[0]
    assert layer_of("rankrl", layers) == 0 and layer_of("rankrl.nowhere", layers) is None
