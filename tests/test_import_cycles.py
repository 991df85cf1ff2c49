"""No import cycles: imports flow one way, imports inside functions included.

import-linter's contracts (``tests/test_architecture.py``) order the layers; within a layer
two modules may still import each other, often hidden by an import inside a function.
grimp's graph holds every import statement, at module level or inside a function; only
imports under ``if TYPE_CHECKING:`` are left out (``exclude_type_checking_imports``), as
they never run.  A cycle is reported as the direct imports that form it, ``a -> b`` pairs,
each with the chain of imports that leads back from ``b`` to ``a``.

``SCOPES`` names the packages held to the rule; ``"flapopt"`` is all of it, so a cycle anywhere
fails, and the sub-packages are listed as well so that a failure names the layer it is in.
"""

from __future__ import annotations

import functools
import textwrap

import grimp
import pytest

#: Packages (with all their submodules) that must not take part in an import cycle.
SCOPES = ["flapopt", "flapopt.batch", "flapopt.ocp", "flapopt.model", "flapopt.fem"]


@functools.cache
def _flapopt_graph() -> grimp.ImportGraph:
    return grimp.build_graph("flapopt", exclude_type_checking_imports=True, cache_dir=None)


def _in_scope(module: str, scope: str) -> bool:
    return module == scope or module.startswith(scope + ".")


def _components(graph: grimp.ImportGraph) -> list[set[str]]:
    """The strongly connected components of the import graph with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[set[str]] = []
    for root in sorted(graph.modules):
        if root in index:
            continue
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        work = [(root, iter(sorted(graph.find_modules_directly_imported_by(root))))]
        while work:
            node, targets = work[-1]
            for target in targets:
                if target not in index:
                    index[target] = low[target] = len(index)
                    stack.append(target)
                    on_stack.add(target)
                    work.append((target, iter(sorted(graph.find_modules_directly_imported_by(target)))))
                    break
                if target in on_stack:
                    low[node] = min(low[node], index[target])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == index[node]:
                    component = set()
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.add(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        found.append(component)
    return found


def cycle_pairs(graph: grimp.ImportGraph, scope: str) -> list[tuple[str, str, tuple[str, ...]]]:
    """Every direct import that lies on an import cycle through a module of ``scope``.

    Parameters
    ----------
    graph : grimp.ImportGraph
        The import graph.
    scope : str
        A package: it and its submodules are checked (the cycle may pass through other modules).

    Returns
    -------
    list of (importer, imported, back)
        One entry per import on a cycle; ``back`` is the shortest chain of imports from
        ``imported`` back to ``importer``.  Empty when there is no cycle.
    """
    pairs = []
    for component in _components(graph):
        if not any(_in_scope(m, scope) for m in component):
            continue
        for importer in sorted(component):
            for imported in sorted(graph.find_modules_directly_imported_by(importer) & component):
                back = graph.find_shortest_chain(importer=imported, imported=importer) or ()
                pairs.append((importer, imported, tuple(back)))
    return sorted(pairs)


def _report(pairs: list[tuple[str, str, tuple[str, ...]]]) -> str:
    return "\n".join(f"  {a} -> {b}   (back: {' -> '.join(back)})" for a, b, back in pairs)


@pytest.mark.parametrize("scope", SCOPES)
def test_no_import_cycles(scope):
    pairs = cycle_pairs(_flapopt_graph(), scope)
    assert not pairs, f"{len(pairs)} import(s) on a cycle through {scope}:\n{_report(pairs)}"


def test_the_check_sees_imports_inside_functions_and_skips_type_checking_ones(tmp_path, monkeypatch):
    """On a made-up package: a cycle closed by an import inside a function is reported, pair by pair;
    one closed only under ``if TYPE_CHECKING:`` is not (it never runs)."""
    pkg = tmp_path / "cyclepkg"
    pkg.mkdir()
    files = {
        "__init__.py": "",
        "a.py": "from cyclepkg import b\n",
        "b.py": "def f():\n    from cyclepkg import c\n    return c\n",
        "c.py": "import cyclepkg.a\n",
        "d.py": "from typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n    from cyclepkg import e\n",
        "e.py": "from cyclepkg import d\n",
    }
    for name, text in files.items():
        (pkg / name).write_text(textwrap.dedent(text))
    monkeypatch.syspath_prepend(str(tmp_path))
    graph = grimp.build_graph("cyclepkg", exclude_type_checking_imports=True, cache_dir=None)
    pairs = cycle_pairs(graph, "cyclepkg")
    assert [(a, b) for a, b, _ in pairs] == [("cyclepkg.a", "cyclepkg.b"), ("cyclepkg.b", "cyclepkg.c"),
                                             ("cyclepkg.c", "cyclepkg.a")], _report(pairs)
    assert pairs[0][2] == ("cyclepkg.b", "cyclepkg.c", "cyclepkg.a")
    assert cycle_pairs(graph, "cyclepkg.d") == [] and cycle_pairs(graph, "cyclepkg.a") != []
