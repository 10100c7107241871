"""The import graph only points down, and no module uses another's private names.

The graph: no cycles, fracdamp_env below agents below training below benchmarks, the kernel at the
bottom; checked with grimp's graph of every import statement, function-level ones included (an
import hidden inside a function is still an arrow).

Private names: an AST scan of every module (``test_no_private_name_crosses_modules``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from _extras import need

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("fracdamp_env", "agents", "training", "benchmarks")
RANK = {"fracdamp_env": 0, "agents": 1, "training": 2, "benchmarks": 3}
"""Each package may import those of lower rank only: benchmarks may import the other three, nothing imports it."""


@pytest.fixture(scope="module")
def graph():
    grimp = need("grimp", "test")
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
    """No import goes up the ranks of :data:`RANK`; every package is in the graph (benchmarks included), and
    benchmarks does import the packages below it, so the check has arrows to look at."""
    assert {m.split(".")[0] for m in graph.modules} == set(PACKAGES)
    up = [(a, b) for a, b in _edges(graph) if RANK[b.split(".")[0]] > RANK[a.split(".")[0]]]
    assert not up, up
    down = {b.split(".")[0] for a, b in _edges(graph) if a.startswith("benchmarks.")}
    assert down >= {"fracdamp_env", "agents", "training"}, down


def test_the_kernel_imports_only_the_kernel_and_the_model(graph):
    """The compiled kernel builds on the plant's data (fracdamp_env.model) and on nothing else of the package."""
    bad = [(a, b) for a, b in _edges(graph) if a.startswith("fracdamp_env.kernel")
           and not (b.startswith("fracdamp_env.kernel") or b.startswith("fracdamp_env.model"))]
    assert not bad, bad


def test_the_model_sits_below_the_kernel(graph):
    """fracdamp_env.model (the plant as data) imports nothing of the package but the argument checks of
    fracdamp_env.util.validation: no kernel, solver or envs module."""
    bad = [(a, b) for a, b in _edges(graph) if a.startswith("fracdamp_env.model")
           and not (b.startswith("fracdamp_env.model") or b == "fracdamp_env.util.validation")]
    assert not bad, bad
    assert any(b.startswith("fracdamp_env.model") for a, b in _edges(graph) if a.startswith("fracdamp_env.kernel"))


def test_agents_training_and_benchmarks_use_no_kernel_module(graph):
    """Controllers, training and benchmarks reach the compiled code through the solver's and the gradients' public
    modules (fracdamp_env.solver.compiled, fracdamp_env.gradients.rollout), never a fracdamp_env.kernel module; and
    they do import those public modules, so the check has arrows to look at."""
    outside = ("agents", "training", "benchmarks")
    bad = [(a, b) for a, b in _edges(graph) if a.split(".")[0] in outside and b.startswith("fracdamp_env.kernel")]
    assert not bad, bad
    used = {b for a, b in _edges(graph) if a.split(".")[0] in outside}
    assert {"fracdamp_env.solver.compiled", "fracdamp_env.gradients.rollout"} <= used, sorted(used)


NUMBA_INTERNALS = ("overloads", "typeof_pyval", "entry_point", "_cache", "get_call_template", "_compile_for_args",
                   "numba.core.dispatcher", "numba.core.registry", "numba.core.compiler", "numba.core.typeinfer",
                   "numba.core.codegen", "numba.core.cpu", "numba.core.options", "numba.np.ufunc.parallel")
"""Names of numba's dispatch and compiler internals (attributes and modules): none is used anywhere."""
NUMBA_ALLOWED = ("numba", "numba.core.caching", "numba.core.event", "numba.extending", "numba.types")
"""The numba modules imported: its public API, the documented event API (compile events, benchmarks), and the
cache locators (where numba caches, :mod:`fracdamp_env.kernel.caching`, also named by NUMBA_CACHE_LOCATOR_CLASSES)."""


def test_no_numba_internals_anywhere():
    """No module of the packages or the tests imports a numba module outside :data:`NUMBA_ALLOWED` or uses a name
    of :data:`NUMBA_INTERNALS` (an AST scan: imports, attributes and names); the scan does find numba imports."""
    found, bad = set(), []
    for f in sorted(p for pkg in (*PACKAGES, "tests") for p in (ROOT / pkg).rglob("*.py")):
        tree = ast.parse(f.read_text())
        for n in ast.walk(tree):
            mods = [a.name for a in n.names] if isinstance(n, ast.Import) else (
                [n.module] if isinstance(n, ast.ImportFrom) and n.module and n.level == 0 else [])
            for m in mods:
                if m == "numba" or m.startswith("numba."):
                    found.add(m)
                    if m not in NUMBA_ALLOWED:
                        bad.append(f"{f.relative_to(ROOT)}:{n.lineno}: import {m}")
            name = n.attr if isinstance(n, ast.Attribute) else (n.id if isinstance(n, ast.Name) else None)
            gym_spec = isinstance(n, ast.Attribute) and "spec" in ast.unparse(n.value)  # Gymnasium's EnvSpec's
            if name in NUMBA_INTERNALS and not gym_spec and f.name != "test_layering.py":
                bad.append(f"{f.relative_to(ROOT)}:{n.lineno}: {name}")
    assert not bad, bad
    assert {"numba", "numba.core.caching"} <= found, found


# ---------------------------------------------------------------- private names
def _private(name: str) -> bool:
    """A leading underscore and not a dunder."""
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _modules(root: Path = ROOT) -> dict[str, tuple[Path, bool]]:
    """Dotted name -> (file, is a package's __init__) of every module of :data:`PACKAGES`."""
    out = {}
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            parts = list(f.relative_to(root).with_suffix("").parts)
            is_pkg = parts[-1] == "__init__"
            out[".".join(parts[:-1] if is_pkg else parts)] = (f, is_pkg)
    return out


def _defined_private(tree: ast.AST) -> set[str]:
    """The private names a module defines: functions, classes, assigned names and attributes, class fields."""
    names: set[str] = set()
    for n in ast.walk(tree):
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(n.name)
        elif isinstance(n, ast.Attribute) and isinstance(n.ctx, ast.Store):
            names.add(n.attr)
        elif isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store):
            names.add(n.id)
        elif isinstance(n, ast.alias) and n.asname:
            names.add(n.asname)
        elif isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name):
            names.add(n.target.id)
    return {x for x in names if _private(x)}


def private_crossings(module: str, tree: ast.AST, is_pkg: bool, modules: set[str],
                      defined: dict[str, set[str]]) -> list[str]:
    """Where ``module`` (parsed as ``tree``) uses a private name of another module of :data:`PACKAGES`.

    ``modules`` are the dotted names of all of them, ``defined[m]`` the private names module m defines
    (:func:`_defined_private`). Found, as "line: what":

    * ``from x import _name`` (x another module, relative imports resolved);
    * ``import a._b`` / ``from a._b import c``: a private module, outside the package that holds it (within
      package a, a._b is a's own business);
    * ``mod._name`` where ``mod`` is bound to another project module by an import (chains included:
      ``fracdamp_env.kernel._x``);
    * ``obj._name`` on anything else (an instance, ``self`` of a subclass) where ``_name`` is not defined
      in ``module`` but is in another project module: a private attribute of another module's class.

    Aliasing a public name (``from .util import cache as _cache``) is no crossing; nor is a private name
    of an outside package (numba's, numpy's), which this test does not police.
    """
    out: list[str] = []
    bound: dict[str, str] = {}

    def resolve(level: int, target: str | None) -> str:
        if level == 0:
            return target or ""
        base = module.split(".") if is_pkg else module.split(".")[:-1]
        base = base[: len(base) - (level - 1)]
        return ".".join(base + ([target] if target else []))

    def private_module(target: str) -> str | None:
        parts = target.split(".")
        for i, part in enumerate(parts):
            parent = ".".join(parts[:i])
            if _private(part) and not (module == parent or module.startswith(parent + ".")):
                return ".".join(parts[: i + 1])
        return None

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] not in PACKAGES:
                    continue
                if private_module(a.name):
                    out.append(f"{node.lineno}: import {a.name}")
                bound[a.asname or a.name.split(".")[0]] = a.name if a.asname else a.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom):
            src = resolve(node.level, node.module)
            if src.split(".")[0] not in PACKAGES:
                continue
            if private_module(src):
                out.append(f"{node.lineno}: from {src} import ...")
            for a in node.names:
                if _private(a.name) and src != module:
                    out.append(f"{node.lineno}: from {src} import {a.name}")
                if f"{src}.{a.name}" in modules:
                    bound[a.asname or a.name] = f"{src}.{a.name}"
    others = set().union(*(d for m, d in defined.items() if m != module))
    own = defined.get(module, set())
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and _private(node.attr)):
            continue
        chain, base = [], node.value
        while isinstance(base, ast.Attribute):
            chain.append(base.attr)
            base = base.value
        target = ".".join([bound[base.id], *reversed(chain)]) if isinstance(base, ast.Name) and base.id in bound else ""
        if target in modules:
            if target != module:
                out.append(f"{node.lineno}: {target}.{node.attr}")
        elif node.attr not in own and node.attr in others:
            out.append(f"{node.lineno}: {ast.unparse(node)} (defined in another module)")
    return sorted(out, key=lambda f: int(f.split(":")[0]))


MODULES = _modules()
TREES = {m: ast.parse(f.read_text(), str(f)) for m, (f, _) in MODULES.items()}
DEFINED = {m: _defined_private(t) for m, t in TREES.items()}
KNOWN = {
}


@pytest.mark.parametrize("module", [pytest.param(m, marks=[pytest.mark.xfail(strict=True, raises=AssertionError,
                                                                             reason=KNOWN[m])] if m in KNOWN else [])
                                    for m in MODULES])
def test_no_private_name_crosses_modules(module):
    """No module of fracdamp_env, agents, training or benchmarks uses a private name of another one
    (:func:`private_crossings`): a name used across modules is public, with a docstring."""
    found = private_crossings(module, TREES[module], MODULES[module][1], set(MODULES), DEFINED)
    assert not found, f"{module} uses private names of other modules: {found}"


def test_the_private_name_scan_sees_each_kind_of_crossing():
    """The scan of :func:`private_crossings` on a made-up module finds each kind of crossing it claims to, and
    none in what is allowed: a public name aliased private, the module's own private names, a private module
    of its own package, an outside private name (a namedtuple's _replace)."""
    src = """
from . import layout
from .block_work import _W_X, soa_pad
from ..util import cache as _cache
import fracdamp_env.kernel._own
import fracdamp_env.util._hidden
import fracdamp_env
from fracdamp_env.paper import method

_OWN = 1


class Own:
    def __init__(self):
        self._mine = 0


def f(env, row):
    method._ab(1.0, 2.0, 1.0)
    fracdamp_env.kernel.block_work._B_X
    env._start_rows(row)
    row._replace(x=1)  # a namedtuple's public API; no project module defines it
    return _OWN, _cache, Own()._mine, layout.X, soa_pad, method.frozen_order
"""
    modules = {"fracdamp_env", "fracdamp_env.kernel", "fracdamp_env.kernel.block", "fracdamp_env.kernel.block_work",
               "fracdamp_env.kernel.layout", "fracdamp_env.paper", "fracdamp_env.paper.method", "fracdamp_env.util",
               "fracdamp_env.util.cache", "fracdamp_env.kernel._own", "fracdamp_env.util._hidden"}
    defined = {"fracdamp_env.envs.vector": {"_start_rows"}, "fracdamp_env.kernel.block_work": {"_W_X", "_B_X"}}
    tree = ast.parse(src)
    defined["fracdamp_env.kernel.block"] = _defined_private(tree)
    found = private_crossings("fracdamp_env.kernel.block", tree, False, modules, defined)
    assert [f.split(": ", 1)[1] for f in found] == [
        "from fracdamp_env.kernel.block_work import _W_X",
        "import fracdamp_env.util._hidden",
        "fracdamp_env.paper.method._ab",
        "fracdamp_env.kernel.block_work._B_X",
        "env._start_rows (defined in another module)",
    ], found
