"""The import graph only points down: no cycles, fracdamp_env below agents below training, the kernel at the bottom.

Checked with grimp's graph of every import statement, function-level ones included (an import
hidden inside a function is still an arrow).
"""

from __future__ import annotations

import pytest

grimp = pytest.importorskip("grimp")

PACKAGES = ("fracdamp_env", "agents", "training")


@pytest.fixture(scope="module")
def graph():
    return grimp.build_graph(*PACKAGES, include_external_packages=False)


def _edges(graph):
    return [(a, b) for a in sorted(graph.modules) for b in sorted(graph.find_modules_directly_imported_by(a))]


def test_no_import_cycles(graph):
    """Tarjan's strongly connected components of the module graph are all single modules."""
    adj = {m: sorted(graph.find_modules_directly_imported_by(m)) for m in graph.modules}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in adj[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for m in sorted(adj):
        if m not in index:
            visit(m)
    assert not cycles, cycles
    assert len(adj) > 40  # the graph saw the packages' modules


def test_layers_only_point_down(graph):
    rank = {"fracdamp_env": 0, "agents": 1, "training": 2}
    up = [(a, b) for a, b in _edges(graph) if rank[b.split(".")[0]] > rank[a.split(".")[0]]]
    assert not up, up


def test_the_kernel_imports_only_the_kernel_and_the_layout(graph):
    bad = [(a, b) for a, b in _edges(graph) if a.startswith("fracdamp_env.kernel")
           and not (b.startswith("fracdamp_env.kernel") or b == "fracdamp_env.model.layout")]
    assert not bad, bad
