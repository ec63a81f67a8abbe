"""The package's modules import each other without cycles (issue 25): no module reaches
itself through the imports of others, counting imports inside functions and under
``TYPE_CHECKING``. (The last cycle, config <-> world, went when the config schema was split
from world-file parsing: ``config`` holds the dataclasses, ``world.world_file`` reads them.)"""

from __future__ import annotations

import grimp
from scipy.sparse import csr_array
from scipy.sparse.csgraph import connected_components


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


def test_no_import_cycles():
    assert import_cycles() == set()
