"""The no-cycles contract (tools.import_cycles): every import statement is an edge, cycles are found and shown."""

from __future__ import annotations

from tools.import_cycles import a_cycle, imports_of, report, strongly_connected

KNOWN = ["pkg", "pkg.a", "pkg.b", "pkg.sub", "pkg.sub.c", "other"]


def test_imports_in_functions_and_under_type_checking_count() -> None:
    source = """
from typing import TYPE_CHECKING
import other
if TYPE_CHECKING:
    from pkg.b import Thing
def f():
    from pkg.sub import c
    import pkg.sub.c.name_in_c
"""
    assert imports_of("pkg.a", source, False, KNOWN) == {"other": 3, "pkg.b": 5, "pkg.sub.c": 7, "pkg.sub": 7}


def test_importing_a_submodule_runs_its_packages_first() -> None:
    """``import pkg.sub.c`` runs pkg.sub's ``__init__`` (an edge), not pkg's when pkg is the importer's own
    package; a package re-exporting a module that imports it back closes a cycle."""
    assert imports_of("other", "import pkg.sub.c\n", False, KNOWN) == {"pkg.sub.c": 1, "pkg.sub": 1, "pkg": 1}
    assert imports_of("pkg.sub.c", "from pkg.a import x\n", False, KNOWN) == {"pkg.a": 1}
    known = [*KNOWN, "pkg.sub.d"]  # pkg.sub re-exports c; c imports a; a imports sub's other module d
    graph = {
        "pkg.sub": imports_of("pkg.sub", "from pkg.sub.c import main\n", True, known),
        "pkg.sub.c": imports_of("pkg.sub.c", "import pkg.a\n", False, known),
        "pkg.a": imports_of("pkg.a", "from pkg.sub.d import x\n", False, known),
        "pkg.sub.d": {},
    }
    assert strongly_connected(graph) == [["pkg.a", "pkg.sub", "pkg.sub.c"]]


def test_relative_imports_resolve_against_the_module_or_package() -> None:
    assert imports_of("pkg.sub.c", "from .. import a\nfrom ..b import x\n", False, KNOWN) == {"pkg.a": 1, "pkg.b": 2}
    assert imports_of("pkg.sub", "from . import c\nfrom .c import y\n", True, KNOWN) == {"pkg.sub.c": 1}
    assert imports_of("pkg.a", "from pkg import a\nimport numpy\n", False, KNOWN) == {}  # itself, outside


def test_cycles_are_found_with_the_lines_of_their_imports() -> None:
    graph = {"a": {"b": 3}, "b": {"c": 5}, "c": {"a": 7, "d": 1}, "d": {}, "e": {"f": 2}, "f": {"e": 9}}
    assert strongly_connected(graph) == [["a", "b", "c"], ["e", "f"]]
    assert a_cycle(graph, ["a", "b", "c"]) == ["a", "b", "c", "a"]
    assert report(graph) == [
        "a (l.3) -> b (l.5) -> c (l.7) -> a [3 modules in the cycle set: a, b, c]",
        "e (l.2) -> f (l.9) -> e",
    ]


def test_an_acyclic_graph_passes() -> None:
    assert report({"a": {"b": 1, "c": 2}, "b": {"c": 1}, "c": {}}) == []
