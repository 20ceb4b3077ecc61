"""The import graph of the library: no cycles, layers that point one way, domain code apart from commands.

The layers (README "Layout", docs/index.md): ``reference_engine`` → ``adapters`` → ``validation`` →
``benchmarks``/``scripts``; an arrow means "may be imported by".  The graph is built from the source, not by
importing it: every ``.py`` file of the packages is parsed (:mod:`ast`), every ``import`` statement counted,
at module level or inside a function (a function-level import is a dependency all the same, only a later
one), but for those under ``if TYPE_CHECKING:`` (never executed).  Relative imports are resolved against
the importing module's package.

An edge goes to the module imported: ``from a.b import c`` is an edge to ``a.b.c`` when that is a module,
else to ``a.b`` (a name defined or re-exported by it).  The package ``__init__`` that Python runs on the way
(``a`` for ``a.b.c``) is not an edge: every package runs before its modules, and a package's ``__init__``
that re-exports its children (``adapters/__init__.py``) would otherwise form a cycle with each of them.
Importing a name *from* the package (``from adapters import Scene`` inside ``adapters/``) is an edge to
``adapters`` and is counted.  Between packages, a parent and its child are the one pair allowed to import
each other (:func:`package_graph` says why).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: the library packages, lowest layer first: each may import only the ones before it
LAYERS = ("reference_engine", "adapters", "validation")
#: tools above the library: their modules must not form cycles either, and the library imports none of them
TOOLS = ("benchmarks",)
#: a command module's last name: argument parsing and printing, imported by nothing of the domain
COMMAND_NAMES = ("cli", "cli_common")


def module_files(root: Path, packages=LAYERS + TOOLS) -> dict[str, Path]:
    """Dotted module name → file, for every ``.py`` file in the packages (``a/__init__.py`` is ``a``)."""
    out = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if any(not p.isidentifier() for p in parts):
                continue                                   # a data folder (``__pycache__`` copies, ...)
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _import_nodes(tree: ast.AST):
    """Every Import/ImportFrom in ``tree``, at any depth, but not under ``if TYPE_CHECKING:``."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        children = list(ast.iter_child_nodes(node))
        if isinstance(node, ast.If) and _is_type_checking(node):
            children = node.orelse
        stack.extend(children)


def _known(name: str, modules) -> str | None:
    """``name`` or its longest prefix that is one of ``modules``."""
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        if candidate in modules:
            return candidate
    return None


def import_graph(root: Path = ROOT, packages=LAYERS + TOOLS) -> dict[str, set[str]]:
    """Module → the modules of ``packages`` it imports (see the module docstring for what counts)."""
    files = module_files(root, packages)
    graph = {}
    for module, path in files.items():
        is_package = path.name == "__init__.py"
        edges = set()
        for node in _import_nodes(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                base = node.module or ""
                if node.level:
                    anchor = module.split(".") if is_package else module.split(".")[:-1]
                    anchor = anchor[:len(anchor) - (node.level - 1)]
                    base = ".".join(anchor + ([node.module] if node.module else []))
                targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in files else base
                           for alias in node.names]
            edges.update(t for t in (_known(t, files) for t in targets) if t is not None and t != module)
        graph[module] = edges
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan), each sorted: every import cycle."""
    index, low, on_stack, stack, out, counter = {}, {}, set(), [], [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def package_of(module: str, graph) -> str:
    """The package a module belongs to: itself for a package's ``__init__``, else its parent."""
    return module if any(m.startswith(module + ".") for m in graph) else module.rpartition(".")[0] or module


def package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """Package → the other packages its modules import, but for a parent and its child (``adapters`` and
    ``adapters.yade``, ``validation`` and ``validation.drag``): a package's ``__init__`` re-exports its
    children, and a parent's own modules both serve its children and use them — ``validation/`` holds the
    shared domain modules (paper.py, checks.py, theory.py, collisions.py) that drag/, compare/ and studies/
    import, and the commands and certify.py that run them.  Between modules such a pair is still held to no
    cycle (:func:`test_no_import_cycle_between_modules`)."""
    out: dict[str, set[str]] = {}
    for module, edges in graph.items():
        mine = package_of(module, graph)
        out.setdefault(mine, set())
        for target in edges:
            theirs = package_of(target, graph)
            if theirs != mine and not (theirs.startswith(mine + ".") or mine.startswith(theirs + ".")):
                out[mine].add(theirs)
    return out


def is_command(module: str) -> bool:
    last = module.rpartition(".")[2]
    return last in COMMAND_NAMES or last.endswith("_cli")


def layer_violations(graph) -> list[str]:
    """``a -> b`` for every import of a higher layer (or a tool) by a lower one."""
    rank = {p: i for i, p in enumerate(LAYERS + TOOLS)}
    top = max(rank.values())
    bad = []
    for module, edges in sorted(graph.items()):
        mine = rank[module.split(".")[0]]
        for target in sorted(edges):
            theirs = rank[target.split(".")[0]]
            if theirs > mine or (theirs == top and mine < top):
                bad.append(f"{module} -> {target}")
    return bad


@pytest.fixture(scope="module")
def graph():
    return import_graph()


def test_the_graph_sees_the_imports_it_must(graph):
    """The builder itself: relative, nested, function-level and from-package imports resolve (a check
    that finds no edge would pass every rule below)."""
    assert "adapters.scene" in graph["adapters.reference"]            # from .scene import ...
    assert "adapters.yade.parse" in graph["adapters.yade"]             # from .parse import (package __init__)
    assert "reference_engine" in graph["adapters.reference"]           # absolute, package-level name
    assert "adapters.factory" in graph["adapters"]                     # re-export in __init__
    assert "validation.cli_common" in graph["validation.collide_cli"]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert layer_violations({"adapters.x": {"validation.y"}, "validation.y": {"adapters.x"}}) == [
        "adapters.x -> validation.y"]


def test_no_import_cycle_between_modules(graph):
    assert cycles(graph) == []


def test_no_import_cycle_between_packages(graph):
    assert cycles(package_graph(graph)) == []


def test_layers_point_one_way(graph):
    """reference_engine imports nothing of adapters or validation, adapters nothing of validation, and
    the library nothing of the tools (benchmarks)."""
    assert layer_violations(graph) == []


def test_no_domain_module_imports_a_command_module(graph):
    """Commands (``*_cli.py``, ``cli.py``, ``cli_common.py``) parse arguments and print: what another
    module needs from one belongs in the domain package it is about."""
    bad = [f"{m} -> {t}" for m, edges in sorted(graph.items()) if not is_command(m) and m.split(".")[0] in LAYERS
           for t in sorted(edges) if is_command(t)]
    assert bad == []


def test_durable_files_know_no_domain(graph):
    """adapters/files.py (atomic writes, seals, quarantine, locks) imports nothing of dragbench: the Scene
    and Result formats (adapters/formats.py) build on it, never the reverse."""
    assert graph["adapters.files"] == set()
    assert "adapters.files" in graph["adapters.formats"]
    assert not {"adapters.scene", "adapters.result"} & graph["adapters.formats"]


def test_every_module_a_result_passes_through_is_in_every_engine_fingerprint(graph):
    """adapters.identity.COMMON_SOURCES (part of every engine's source fingerprint, so of every cache key)
    holds each adapters module that the Scene and the Result import, at any depth: a change to how a scene
    or a result is written or read invalidates the caches it could change."""
    from adapters.identity import COMMON_SOURCES

    reached, todo = set(), ["adapters.scene", "adapters.result"]
    while todo:
        module = todo.pop()
        if module not in reached:
            reached.add(module)
            todo += [m for m in graph[module] if m.startswith("adapters.")]
    listed = {p.resolve() for p in COMMON_SOURCES if p.exists()}
    assert len(listed) == len(COMMON_SOURCES), "a COMMON_SOURCES file is missing"
    assert {module_files(ROOT)[m].resolve() for m in reached} <= listed
