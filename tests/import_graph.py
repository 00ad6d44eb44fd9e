"""The import graph of the source packages, read with :mod:`ast`, and its cycles.

Every ``import`` and ``from ... import`` in ``src/`` counts, at module level
or inside a function (those are flagged: an import inside a function hides a
dependency from a reader, not from the graph). An edge goes from the importing
file to the module it names: ``from a.b import c`` is an edge to ``a.b.c`` when
that is a module, else to ``a.b`` (as grimp, import-linter's graph, counts it).

Printed (``python tests/import_graph.py``):

- the imports that go against the target layers of docs/architecture.md
  (:data:`TARGET_LAYERS`: a core module importing a library, an adapter or an
  application; a library importing an adapter or an application; ...);
- cycles between the top-level packages (``centroidal_lpg``, ``wb_ik``, ...);
- package cycles: strongly connected components of the graph of Python packages
  (folders: ``centroidal_lpg`` holds its top-level modules, ``centroidal_lpg.ocp``
  its own, ...), each with the file-level edges that close it;
- file circles: strongly connected components of the file graph itself.

``tests/test_architecture.py`` imports :func:`build_graph` and
:func:`cycles` and tests them on a small tree; docs/architecture.md lists what it prints.
"""

from __future__ import annotations

import argparse
import ast
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

SRC = Path(__file__).resolve().parents[1] / "src"
# Every package of src/ (the three of the design, and any added since).
PACKAGES = tuple(sorted(p.parent.name for p in SRC.glob("*/__init__.py")))


# The target layers of docs/architecture.md, by module prefix (the longest prefix wins): 0 the
# ROS-free core, 1 the libraries above it, 2 the ROS adapters, 3 the applications.
TARGET_LAYERS: dict[str, int] = {
    "centroidal_lpg": 0,
    "centroidal_lpg.run": 3, "centroidal_lpg.serve": 3, "centroidal_lpg.view": 3,
    "centroidal_lpg.publish_plan": 3, "centroidal_lpg.experiments": 3, "centroidal_lpg.cwc.figure": 3,
    "centroidal_lpg.cwc.examples": 1,
    "centroidal_lpg.nodes": 2,
    "centroidal_lpg.bag": 3, "centroidal_lpg.bag.writer": 1, "centroidal_lpg.bag.reader": 1,
    "centroidal_lpg.bag.definitions": 1, "centroidal_lpg.bag.repair": 1,
    "centroidal_lpg.viz": 1, "centroidal_lpg.viz.render": 3, "centroidal_lpg.viz.browser": 3,
    "centroidal_lpg.viz.ik_bag": 3,
    "proxy_learning": 1, "proxy_learning.proxy": 0, "proxy_learning.gmm": 0,
    "proxy_learning.__main__": 3, "proxy_learning.figures": 3, "proxy_learning.effect": 3,
    "wb_ik": 1, "wb_ik.__main__": 3, "wb_ik.sim.__main__": 3, "wb_ik.sim.node": 2,
    "contact_planner": 1,
}
LAYER_NAMES = ("core", "libraries", "ROS adapters", "applications")


def target_layer(module: str) -> int:
    """The layer of ``module`` in the target design (longest matching prefix of TARGET_LAYERS)."""
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        layer = TARGET_LAYERS.get(".".join(parts[:n]))
        if layer is not None:
            return layer
    raise KeyError(f"{module} has no target layer: add its prefix to TARGET_LAYERS")


@dataclass(frozen=True)
class Edge:
    """One import statement between two modules of ``src/``."""

    source: str
    target: str
    line: int
    in_function: bool
    type_only: bool = False
    """Under ``if TYPE_CHECKING:``: never executed, but still a dependency of the text."""


def module_files(src: Path = SRC, packages: tuple[str, ...] = PACKAGES) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` under ``packages`` in ``src``."""
    modules: dict[str, Path] = {}
    for package in packages:
        for path in sorted((src / package).rglob("*.py")):
            parts = list(path.relative_to(src).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join(parts)] = path
    return modules


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The longest prefix of ``name`` that is a module of ``src/`` (None: external)."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in modules:
            return candidate
        parts.pop()
    return None


class _Collector(ast.NodeVisitor):
    """Collects the imports of one file, remembering whether each sits in a function."""

    def __init__(self, module: str, is_package: bool, modules: dict[str, Path]) -> None:
        self.module = module
        self.package = module if is_package else module.rpartition(".")[0]
        self.modules = modules
        self.depth = 0
        self.type_checking = 0
        self.edges: list[Edge] = []

    def _add(self, name: str, line: int) -> None:
        target = _resolve(name, self.modules)
        edge = Edge(self.module, target or "", line, self.depth > 0, self.type_checking > 0)
        # ``from m import a, b`` is one statement: one edge.
        if target is not None and target != self.module and edge not in self.edges:
            self.edges.append(edge)

    def _function(self, node: ast.AST) -> None:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    def visit_If(self, node: ast.If) -> None:
        test = node.test
        guarded = (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
            isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")
        self.type_checking += guarded
        for child in node.body:
            self.visit(child)
        self.type_checking -= guarded
        for child in node.orelse:
            self.visit(child)

    visit_FunctionDef = _function
    visit_AsyncFunctionDef = _function
    visit_Lambda = _function

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(alias.name, node.lineno)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if node.level:
            base = self.package.split(".")
            base = base[: len(base) - (node.level - 1)]
            prefix = ".".join(base + ([node.module] if node.module else []))
        else:
            prefix = node.module or ""
        for alias in node.names:
            # ``from pkg import submodule`` imports the submodule; ``from mod import name`` the module.
            full = f"{prefix}.{alias.name}"
            self._add(full if full in self.modules else prefix, node.lineno)


def build_graph(src: Path = SRC, packages: tuple[str, ...] = PACKAGES) -> list[Edge]:
    """Every import edge between modules of ``packages`` in ``src``."""
    modules = module_files(src, packages)
    edges: list[Edge] = []
    for module, path in modules.items():
        collector = _Collector(module, path.name == "__init__.py", modules)
        collector.visit(ast.parse(path.read_text(), str(path)))
        edges.extend(collector.edges)
    return edges


def strongly_connected(nodes: set[str], arcs: set[tuple[str, str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan, iterative), sorted."""
    successors: dict[str, list[str]] = {n: [] for n in nodes}
    for a, b in arcs:
        successors[a].append(b)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    counter = 0
    for root in sorted(nodes):
        if root in index:
            continue
        work = [(root, iter(sorted(successors[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        components.append(sorted(component))
            elif child not in index:
                index[child] = low[child] = counter
                counter += 1
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(sorted(successors[child]))))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    return sorted(components)


def top_level(module: str) -> str:
    """The top-level package of ``module`` (``wb_ik.sim.node`` -> ``wb_ik``)."""
    return module.split(".")[0]


def directory_of(modules: dict[str, Path]) -> Callable[[str], str]:
    """Module -> the Python package (folder) holding it: itself for an ``__init__``."""
    def key(module: str) -> str:
        return module if modules[module].name == "__init__.py" else module.rpartition(".")[0]
    return key


def same(module: str) -> str:
    """The module itself: the file graph."""
    return module


def cycles(edges: list[Edge], key: Callable[[str], str]) -> list[tuple[list[str], list[Edge]]]:
    """Components of the graph with each module replaced by ``key(module)``, with the edges
    between different members of each."""
    nodes = {key(m) for e in edges for m in (e.source, e.target)}
    arcs = {(key(e.source), key(e.target)) for e in edges if key(e.source) != key(e.target)}
    result = []
    for component in strongly_connected(nodes, arcs):
        members = set(component)
        inside = [e for e in edges if key(e.source) in members and key(e.target) in members
                  and key(e.source) != key(e.target)]
        result.append((component, sorted(inside, key=lambda e: (e.source, e.line))))
    return result


def _print(title: str, found: list[tuple[list[str], list[Edge]]], key: Callable[[str], str],
           limit: int) -> None:
    """Each component, then its edges grouped by direction (first ``limit`` of each)."""
    print(f"{title}: {len(found)}")
    for component, inside in found:
        print("  " + " <-> ".join(component))
        directions: dict[tuple[str, str], list[Edge]] = {}
        for edge in inside:
            directions.setdefault((key(edge.source), key(edge.target)), []).append(edge)
        for (a, b), group in sorted(directions.items()):
            hidden = sum(e.in_function for e in group)
            print(f"    {a} -> {b}: {len(group)} imports, {hidden} inside functions")
            for edge in group[:limit]:
                where = "in a function" if edge.in_function else "module level"
                where += ", TYPE_CHECKING only" if edge.type_only else ""
                print(f"      {edge.source}:{edge.line} -> {edge.target} ({where})")
            if len(group) > limit:
                print(f"      ... {len(group) - limit} more")


def main(argv: list[str] | None = None) -> int:
    """Print the package cycles and file circles; exit 1 when there is any."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--edges", type=int, default=3, help="edges printed per direction of a cycle")
    args = parser.parse_args(argv)
    modules = module_files()
    edges = build_graph()
    local = sum(e.in_function for e in edges)
    typing_only = sum(e.type_only for e in edges)
    print(f"{len(modules)} modules, {len(edges)} import edges between them, {local} inside "
          f"functions, {typing_only} under TYPE_CHECKING")
    upward = [e for e in edges if target_layer(e.source) < target_layer(e.target)]
    print(f"imports against the target layers (a lower layer importing a higher one): {len(upward)}")
    for edge in sorted(upward, key=lambda e: (e.source, e.line)):
        where = "in a function" if edge.in_function else "module level"
        print(f"    {edge.source}:{edge.line} ({LAYER_NAMES[target_layer(edge.source)]}) -> "
              f"{edge.target} ({LAYER_NAMES[target_layer(edge.target)]}, {where})")
    levels = [("top-level packages", top_level), ("package cycles (folders)", directory_of(modules)),
              ("file circles", same)]
    found = []
    for title, key in levels:
        found.append(cycles(edges, key))
        _print(title, found[-1], key, args.edges)
    return 1 if any(found) or upward else 0


if __name__ == "__main__":
    sys.exit(main())
