"""Layers run one way: the import graph of flexmech has no cycle and no upward import.

The layer table is :data:`flexmech._layers.LAYERS` (written out in that module's notes and in
CONTRIBUTING.md). The graph is read from the source with :mod:`ast`, so every ``import`` counts,
also those inside functions. ``python -m flexmech._layers`` prints the graph's summary.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from flexmech import _layers


@pytest.fixture(scope="module")
def graph():
    return _layers.import_graph()


def test_every_module_has_a_layer(graph):
    unplaced = []
    for module in graph:
        try:
            _layers.layer_of(module)
        except KeyError:
            unplaced.append(module)
    assert unplaced == []


def test_no_import_cycle(graph):
    cycle = _layers.find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_upward_import(graph):
    upward = _layers.upward_imports(graph)
    assert upward == [], "imports from a higher layer:\n" + "\n".join(upward)


def test_graph_sees_function_level_and_relative_imports(tmp_path: Path):
    # The checker itself, on a package written for it: a deferred import is an edge, a cycle
    # through it is found, and a low module importing a high one is reported.
    root = tmp_path / "flexmech"
    (root / "beams").mkdir(parents=True)
    (root / "control").mkdir()
    (root / "__init__.py").write_text("")
    (root / "beams" / "__init__.py").write_text("")
    (root / "control" / "__init__.py").write_text("")
    (root / "beams" / "splines.py").write_text(
        "def f():\n    from flexmech.control import lq\n    return lq\n")
    (root / "control" / "lq.py").write_text("from ..beams import splines\n")
    graph = _layers.import_graph(root)
    assert [(e.imported, e.deferred) for e in graph["flexmech.beams.splines"]] == [
        ("flexmech.control.lq", True)]
    assert [e.imported for e in graph["flexmech.control.lq"]] == ["flexmech.beams.splines"]
    assert _layers.find_cycle(graph) == ["flexmech.beams.splines", "flexmech.control.lq",
                                         "flexmech.beams.splines"]
    assert _layers.upward_imports(graph) == [
        "flexmech.beams.splines (beams) -> flexmech.control.lq (control), in a function, line 2"]


def test_layer_table_is_the_longest_prefix():
    assert _layers.layer_of("flexmech")[1] == "foundation"
    assert _layers.layer_of("flexmech.errors")[1] == "foundation"
    assert _layers.layer_of("flexmech.control.lq")[1] == "control"
    with pytest.raises(KeyError, match="flexmech.nowhere"):
        _layers.layer_of("flexmech.nowhere")
