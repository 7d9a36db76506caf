"""wbc's import graph has no cycle (issue 19: "no import circles, lazy or not").

The graph is built from the source with :mod:`ast`, not by importing: every
``import`` / ``from ... import`` in a module counts, at the top, inside a
function (a lazy import) or under ``if TYPE_CHECKING:``.  A node is a module of
``wbc/`` (a package is its ``__init__.py``); ``from wbc.a import b`` is an edge
to ``wbc.a.b`` when that is a module, else to ``wbc.a``.  Importing
``wbc.a.b`` also runs the packages ``wbc`` and ``wbc.a``: those are edges too,
except to the importing module's own packages (Python has begun them already).
The root's lazy exports (``wbc.__getattr__`` -> :func:`importlib.import_module`)
are not edges: nothing inside ``wbc/`` imports a name through them.

``docs/architecture.md`` draws the packages' part of this graph.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "wbc"

#: cycles allowed for now, each with its reason (none: keep it empty)
ALLOWED: list[frozenset[str]] = []


def _modules(root: Path) -> dict[str, Path]:
    out = {}
    for p in root.rglob("*.py"):
        parts = list(p.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """module -> the wbc modules it imports (see the module docstring)."""
    mods = _modules(root)
    top = root.name

    def resolve(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {}
    for m, p in mods.items():
        pkg = m if p.name == "__init__.py" else m.rpartition(".")[0]
        deps: set[str | None] = set()
        for node in ast.walk(ast.parse(p.read_text(), str(p))):
            if isinstance(node, ast.Import):
                deps |= {resolve(a.name) for a in node.names
                         if a.name.split(".")[0] == top}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                if mod.split(".")[0] != top:
                    continue
                for a in node.names:
                    full = f"{mod}.{a.name}"
                    deps.add(full if full in mods else resolve(mod))
        own = {".".join(m.split(".")[:i]) for i in range(1, m.count(".") + 1)}
        found = {d for d in deps if d is not None}
        found |= {".".join(d.split(".")[:i]) for d in found for i in range(1, d.count(".") + 1)}
        graph[m] = found - own - {m}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each
    as one cycle through all of its modules' shortest loop from the first."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    comps: list[list[str]] = []

    def visit(v: str) -> None:   # (the graph is ~200 modules: recursion is fine)
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_loop(graph, c) for c in comps]


def _loop(graph: dict[str, set[str]], comp: list[str]) -> list[str]:
    """A shortest import loop from ``comp[0]`` back to it, inside the component."""
    start, inside = comp[0], set(comp)
    prev: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & inside):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(prev[path[-1]])
                    return [start, *reversed(path[:-1]), start]
                if w not in prev:
                    prev[w] = v
                    nxt.append(w)
        frontier = nxt
    return comp   # pragma: no cover - a component always has a loop


def test_the_graph_sees_lazy_and_type_checking_imports(tmp_path: Path) -> None:
    pkg = tmp_path / "wbc"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("from wbc.sub.b import B\n")
    (pkg / "sub" / "a.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from wbc.sub.b import B\n")
    (pkg / "sub" / "b.py").write_text("def f():\n    from . import a\n    return a\nB = 1\n")
    (pkg / "c.py").write_text("import wbc.sub.a\n")
    g = import_graph(pkg)
    assert g["wbc.sub.a"] == {"wbc.sub.b"}            # under TYPE_CHECKING
    assert g["wbc.sub.b"] == {"wbc.sub.a"}            # lazy, relative
    assert g["wbc.c"] == {"wbc.sub.a", "wbc.sub"}     # and the package it runs
    assert g["wbc.sub"] == {"wbc.sub.b"}
    assert cycles(g) == [["wbc.sub.a", "wbc.sub.b", "wbc.sub.a"]]


def test_wbc_has_no_import_cycle() -> None:
    g = import_graph()
    assert len(g) > 100 and "wbc.native" in g["wbc.stack"]   # (a lazy import, seen)
    found = [c for c in cycles(g) if frozenset(c) not in ALLOWED]
    assert not found, "import cycles in wbc/:\n" + "\n".join(" -> ".join(c) for c in found)
