"""An import-linter contract type: no module imports another module's private names (``from m import _x``).

Import-linter's own contracts see which modules import which, not which names; this one reads the sources of the
modules in ``containers`` (found through the import graph) and flags every ``from M import _name`` where ``M`` is
another module and ``_name`` is not a dunder. Relative imports count as imports from another module too.
"""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

from importlinter import Contract, ContractCheck, fields, output


def _source_file(module: str) -> Path | None:
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return None
    return Path(spec.origin)


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


class PrivateNamesContract(Contract):
    """``containers``: the packages whose modules are checked."""

    type_name = "private_names"
    containers = fields.ListField(subfield=fields.StringField())

    def check(self, graph, verbose: bool) -> ContractCheck:  # type: ignore[no-untyped-def]
        roots = tuple(str(c) for c in self.containers)  # type: ignore[attr-defined]
        bad: list[str] = []
        for module in sorted(graph.modules):
            if not any(module == r or module.startswith(r + ".") for r in roots):
                continue
            path = _source_file(module)
            if path is None:
                continue
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
            for node in ast.walk(tree):
                if isinstance(node, ast.ImportFrom) and (node.module != module or node.level):
                    for alias in node.names:
                        if _private(alias.name):
                            src = "." * node.level + (node.module or "")
                            bad.append(f"{module} (l.{node.lineno}) imports {alias.name} from {src}")
        return ContractCheck(kept=not bad, metadata={"bad": bad})

    def render_broken_contract(self, check: ContractCheck) -> None:
        for line in check.metadata["bad"]:
            output.print_error(f"- {line}")
            output.new_line()
