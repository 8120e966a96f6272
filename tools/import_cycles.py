"""An import-linter contract type: no import cycle among the modules of ``containers``, of any kind.

Import-linter's graph (grimp) already holds the imports of a module's body, but a cycle can hide from a reader
and from a tool behind an import inside a function (run later, so it "works") or under ``if TYPE_CHECKING``
(never run, but the two modules still know each other). This contract reads every source with ``ast`` and takes
ALL import statements as edges, wherever they stand, then reports each strongly connected set of modules with
one cycle through it and the line of each import on it.

An import names a module as grimp does: ``import a.b`` -> ``a.b``; ``from a import b`` -> ``a.b`` when that is a
module, else ``a``; relative imports are resolved against the importing module. Importing ``a.b.c`` also runs the
packages ``a`` and ``a.b`` (their ``__init__``) first, so those are edges too, except the importer's own
packages (already running when it runs): a package that re-exports a module which imports a sibling package
closes a cycle that only shows when that module is imported first. ``python -m tools.import_cycles
[package ...]`` prints the same report (exit 1 on a cycle).
"""

from __future__ import annotations

import ast
import importlib.util
import itertools
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path

from importlinter import Contract, ContractCheck, fields, output

#: module -> {imported module: line of the first such import}
Graph = dict[str, dict[str, int]]


def package_root(package: str) -> Path | None:
    """The directory holding top-level ``package`` (found without importing it), or None."""
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(next(iter(spec.submodule_search_locations))).parent


def module_files(package: str) -> dict[str, Path]:
    """Every module of top-level ``package`` and its source file."""
    root = package_root(package)
    if root is None:
        return {}
    files: dict[str, Path] = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        if all(p.isidentifier() for p in parts):
            files[".".join(parts)] = path
    return files


def _resolve(module: str, is_package: bool, level: int, name: str | None) -> str:
    """The absolute module name of ``from <level dots><name> import ...`` written in ``module``."""
    if not level:
        return name or ""
    base = module.split(".")
    if not is_package:
        base.pop()
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join([*base, name] if name else base)


def imports_of(module: str, source: str, is_package: bool, known: Iterable[str]) -> dict[str, int]:
    """The modules of ``known`` that ``source`` (module ``module``) imports anywhere, with the first line."""
    names = set(known)
    found: dict[str, int] = {}
    own = {".".join(module.split(".")[:k]) for k in range(1, module.count(".") + 1)}  # running before us

    def add(target: str, line: int) -> None:
        while target and target not in names:  # ``import a.b.c`` of a name inside a module: the module
            target = target.rpartition(".")[0]
        if target and target != module:
            found.setdefault(target, line)
        parent = target.rpartition(".")[0]
        while parent:  # importing a.b.c runs a/__init__ and a/b/__init__ first, unless they are our own
            if parent in names and parent not in own and parent != module:
                found.setdefault(parent, line)
            parent = parent.rpartition(".")[0]

    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, is_package, node.level, node.module)
            for alias in node.names:
                sub = f"{base}.{alias.name}" if base else alias.name
                add(sub if sub in names else base, node.lineno)
    return found


def import_graph(packages: Iterable[str]) -> Graph:
    """Every import among the modules of ``packages`` (function-local and ``TYPE_CHECKING`` ones included)."""
    files: dict[str, Path] = {}
    for package in packages:
        files.update(module_files(package))
    return {
        module: imports_of(module, path.read_text(encoding="utf-8"), path.name == "__init__.py", files)
        for module, path in files.items()
    }


def strongly_connected(graph: Mapping[str, Mapping[str, int]]) -> list[list[str]]:
    """The sets of two or more modules that import each other, directly or not (Tarjan, iterative), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found: list[list[str]] = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph.get(start, {}))))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == index[node]:
                    members = []
                    while True:
                        top = stack.pop()
                        on_stack.discard(top)
                        members.append(top)
                        if top == node:
                            break
                    if len(members) > 1:
                        found.append(sorted(members))
            elif child not in index:
                index[child] = low[child] = counter
                counter += 1
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(sorted(graph.get(child, {})))))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    return sorted(found)


def a_cycle(graph: Mapping[str, Mapping[str, int]], members: list[str]) -> list[str]:
    """One cycle through the first of ``members`` (a strongly connected set), as [m0, m1, ..., m0]."""
    inside = set(members)
    start = members[0]
    came_from: dict[str, str] = {}
    frontier = [start]
    while frontier:  # breadth first: the shortest way back to the start
        nxt = []
        for node in frontier:
            for child in sorted(graph.get(node, {})):
                if child == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(came_from[path[-1]])
                    return [*reversed(path), start]
                if child in inside and child not in came_from:
                    came_from[child] = node
                    nxt.append(child)
        frontier = nxt
    return [start]


def report(graph: Mapping[str, Mapping[str, int]]) -> list[str]:
    """One line per import cycle: ``a (l.12) -> b (l.40) -> a``; empty when there is none."""
    lines = []
    for members in strongly_connected(graph):
        cycle = a_cycle(graph, members)
        hops = [f"{a} (l.{graph[a][b]})" for a, b in itertools.pairwise(cycle)]
        extra = f" [{len(members)} modules in the cycle set: {', '.join(members)}]" if len(members) > 2 else ""
        lines.append(" -> ".join([*hops, cycle[-1]]) + extra)
    return lines


class NoCyclesContract(Contract):
    """``containers``: the top-level packages whose modules may not import each other in a cycle."""

    type_name = "no_cycles"
    containers = fields.ListField(subfield=fields.StringField())

    def check(self, graph, verbose: bool) -> ContractCheck:  # type: ignore[no-untyped-def]
        cycles = report(import_graph(str(c) for c in self.containers))  # type: ignore[attr-defined]
        return ContractCheck(kept=not cycles, metadata={"cycles": cycles})

    def render_broken_contract(self, check: ContractCheck) -> None:
        for line in check.metadata["cycles"]:
            output.print_error(f"- {line}")
            output.new_line()


def main(argv: list[str]) -> int:
    lines = report(import_graph(argv or ["tiltlink", "sitl"]))
    for line in lines:
        print(line)
    return 1 if lines else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
