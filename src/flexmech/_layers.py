"""The layers of flexmech, lowest first, and the import graph that must respect them.

A module may import modules of its own layer or of a layer *below* it, never one above, and
the graph of flexmech's own imports has no cycle. Every ``import`` statement counts, those
inside functions too (a deferred import is still a dependency, only a later one). The import
of a package's ``__init__`` that Python performs on the way to a submodule is not an edge: it
is not written in the code, and the package ``__init__`` files import nothing of the layers
above them.

====  ==============  ========================================================================
rank  layer           modules (a module belongs to the longest prefix listed)
====  ==============  ========================================================================
0     foundation      ``flexmech`` (the root: version and the lazily resolved public names),
                      ``errors``, ``_environment``, ``_kernels``, ``_layers``, ``_progress``
                      (the progress line a command may listen to), ``limits`` (problem sizes),
                      ``_faults`` (test-only fault hooks)
1     io              ``io``: TOML -> validated plain data (``io.config``), writers of result
                      files (``io.results``), provenance, results kept on disk by their
                      inputs (``io.cache``). Knows no physics, so every layer may read a
                      validated configuration
2     linear          ``linear``: state-space models (the linearizations models hand out and
                      controllers design on)
3     integrators     ``integrators``: DOPRI5, ETDRK4 (and its operators), RK4. Generic: a
                      right-hand side is a function or a type that a model layer teaches
                      :func:`flexmech.integrators.dopri5.rhs_call` to evaluate
4     beams           ``beams``: Chapter 2 discretizations
5     mechanisms      ``mechanisms``: links, kinematics, dynamics (Chapters 3-4); ``plants``
                      (other codes' models of the same mechanisms, Exudyn)
6     control         ``control``: design and the controllers themselves (Chapters 5-6)
7     simulation      ``simulation``: sensors, trajectories, open-loop and sampled-data
                      drivers (Chapter 7)
8     experiments     ``experiments``: plant + sensors + controller + metrics composed from
                      typed options (and from a validated configuration)
9     api             ``api``: the Python API (systems from presets, ``simulate``)
10    studies         ``studies``: the thesis' chapters as reproducible runs
11    viz             ``viz``: result folders read back, drawn, animated and reported
12    cli             ``cli``, ``__main__``
====  ==============  ========================================================================

Run ``python -m flexmech._layers`` for the graph's summary (modules per layer, edges between
layers, and any cycle or upward import); ``tests/test_layers.py`` asserts both rules.
"""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass
from pathlib import Path

#: ``(layer, module prefixes)``, lowest layer first (module notes).
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("foundation", ("flexmech", "flexmech.errors", "flexmech._environment", "flexmech._kernels",
                    "flexmech._layers", "flexmech._progress", "flexmech.limits",
                    "flexmech._faults")),
    ("io", ("flexmech.io",)),
    ("linear", ("flexmech.linear",)),
    ("integrators", ("flexmech.integrators",)),
    ("beams", ("flexmech.beams",)),
    ("mechanisms", ("flexmech.mechanisms", "flexmech.plants")),
    ("control", ("flexmech.control",)),
    ("simulation", ("flexmech.simulation",)),
    ("experiments", ("flexmech.experiments",)),
    ("api", ("flexmech.api",)),
    ("studies", ("flexmech.studies",)),
    ("viz", ("flexmech.viz",)),
    ("cli", ("flexmech.cli", "flexmech.__main__")),
)

PACKAGE_ROOT = Path(__file__).resolve().parent


def layer_of(module: str) -> tuple[int, str]:
    """``(rank, name)`` of the layer of ``module`` (a dotted name inside flexmech): the layer
    whose prefix is the longest one matching. Raises ``KeyError`` for a module of no layer."""
    best = None
    for rank, (name, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and (
                    best is None or len(prefix) > best[0]):
                best = (len(prefix), rank, name)
    if best is None or (best[0] == len("flexmech") and module != "flexmech"):
        raise KeyError(f"module {module!r} is in no layer of flexmech._layers.LAYERS")
    return best[1], best[2]


def module_files(root: Path = PACKAGE_ROOT) -> dict[str, Path]:
    """Dotted module name -> source file, for every ``.py`` file of the package at ``root``."""
    modules = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


@dataclass(frozen=True)
class Edge:
    """``importer`` imports ``imported`` at ``line`` of its file (``deferred``: inside a
    function or method)."""

    importer: str
    imported: str
    line: int
    deferred: bool


def _resolve(importer: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = importer.split(".") if is_package else importer.split(".")[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(module: str, path: Path, known: set[str]) -> list[Edge]:
    """The imports of flexmech modules written in ``path``, top-level and in functions.

    ``from a.b import c`` is an edge to ``a.b.c`` when that is a module, else to ``a.b``.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"
    edges: list[Edge] = []
    seen: set[tuple[str, int]] = set()

    def visit(node: ast.AST, deferred: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = deferred or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                   ast.Lambda))
            targets = []
            if isinstance(child, ast.Import):
                targets = [alias.name for alias in child.names]
            elif isinstance(child, ast.ImportFrom):
                base = _resolve(module, is_package, child)
                targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
                           for alias in child.names]
            for target in targets:
                if target == "flexmech" or target.startswith("flexmech."):
                    while target not in known and "." in target:
                        target = target.rsplit(".", 1)[0]
                    if target != module and (target, child.lineno) not in seen:
                        seen.add((target, child.lineno))
                        edges.append(Edge(module, target, child.lineno, deferred))
            visit(child, inner)

    visit(tree, False)
    return edges


def import_graph(root: Path = PACKAGE_ROOT) -> dict[str, list[Edge]]:
    """Module -> its imports of other flexmech modules (:func:`imports_of`), every module."""
    files = module_files(root)
    known = set(files)
    return {module: imports_of(module, path, known) for module, path in files.items()}


def find_cycle(graph: dict[str, list[Edge]]) -> list[str] | None:
    """One cycle of the graph as ``[m0, m1, ..., m0]``, or None (iterative depth-first search)."""
    state: dict[str, int] = {}          # 1 on the current path, 2 finished
    for start in sorted(graph):
        if state.get(start):
            continue
        path = [start]
        stack = [iter(sorted({e.imported for e in graph[start]}))]
        state[start] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
                continue
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if not state.get(nxt) and nxt in graph:
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(sorted({e.imported for e in graph[nxt]})))
    return None


def upward_imports(graph: dict[str, list[Edge]]) -> list[str]:
    """Every import of a module of a higher layer, as ``"a (layer) -> b (layer), line n"``."""
    found = []
    for module, edges in sorted(graph.items()):
        rank, name = layer_of(module)
        for edge in edges:
            target_rank, target_name = layer_of(edge.imported)
            if target_rank > rank:
                where = "in a function, " if edge.deferred else ""
                found.append(f"{module} ({name}) -> {edge.imported} ({target_name}), "
                             f"{where}line {edge.line}")
    return found


def summary(graph: dict[str, list[Edge]]) -> str:
    """Modules per layer, imports between layers, then the cycle and upward imports if any."""
    lines = []
    per_layer: dict[str, list[str]] = {name: [] for name, _ in LAYERS}
    for module in graph:
        per_layer[layer_of(module)[1]].append(module)
    between: dict[tuple[str, str], int] = {}
    for module, edges in graph.items():
        for edge in edges:
            key = (layer_of(module)[1], layer_of(edge.imported)[1])
            between[key] = between.get(key, 0) + 1
    for rank, (name, _) in enumerate(LAYERS):
        targets = sorted(((_layer_rank(b), b, c)
                          for (a, b), c in between.items() if a == name and b != name),
                         reverse=True)
        uses = ", ".join(f"{b} ({c})" for _, b, c in targets) or "-"
        lines.append(f"{rank:2d} {name:12s} {len(per_layer[name]):3d} modules; imports {uses}")
    edges = sum(len(e) for e in graph.values())
    lines.append(f"{len(graph)} modules, {edges} imports of flexmech modules")
    cycle = find_cycle(graph)
    lines.append("cycle: " + (" -> ".join(cycle) if cycle else "none"))
    upward = upward_imports(graph)
    lines.append(f"upward imports: {len(upward) or 'none'}")
    lines.extend("  " + u for u in upward)
    return "\n".join(lines)


def _layer_rank(name: str) -> int:
    return [n for n, _ in LAYERS].index(name)


if __name__ == "__main__":
    graph = import_graph()
    print(summary(graph))
    sys.exit(1 if find_cycle(graph) or upward_imports(graph) else 0)
