"""The package's modules import each other without cycles (issue 25), but for the one that
is known and listed here: loading a world file (``config``) expands and checks the world
with ``world``'s geometry, and ``world`` reads the config's dataclasses."""

from __future__ import annotations

import grimp
from scipy.sparse import csr_array
from scipy.sparse.csgraph import connected_components

KNOWN = {
    frozenset(
        {
            "aerial_vantage.config",
            "aerial_vantage.world.generator",
            "aerial_vantage.world.geometry",
            "aerial_vantage.world.movers",
        }
    )
}
"""Import cycles that remain until the config schema is split from world-file parsing."""


def import_cycles() -> set[frozenset[str]]:
    """The strongly connected groups of two or more modules of the import graph."""
    graph = grimp.build_graph("aerial_vantage")
    modules = sorted(graph.modules)
    index = {m: i for i, m in enumerate(modules)}
    edges = [
        (index[a], index[b])
        for a in modules
        for b in graph.find_modules_directly_imported_by(a)
        if b in index
    ]
    rows, cols = zip(*edges, strict=True)
    adjacency = csr_array(([1] * len(edges), (rows, cols)), shape=(len(modules),) * 2)
    _, label = connected_components(adjacency, directed=True, connection="strong")
    groups: dict[int, set[str]] = {}
    for module, g in zip(modules, label, strict=True):
        groups.setdefault(int(g), set()).add(module)
    return {frozenset(g) for g in groups.values() if len(g) > 1}


def test_no_import_cycles_but_the_known_one():
    assert import_cycles() == KNOWN
