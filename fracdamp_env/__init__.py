"""fracdamp_env: control of a mass-spring-damper whose damper has a state-dependent fractional order.

The package, from the bottom up (each layer imports only those above it in this list):

* :mod:`.model`: the plant as data (physical parameters, order laws, the solver's state layout);
* :mod:`.kernel`: the compiled (numba) time steppers, their adjoints and batch loops;
* :mod:`.solver`: the Python solver over the kernel (:class:`BatchSolver`, :func:`simulate`);
* :mod:`.gradients`: the differentiable plant (vector-Jacobian products, :func:`identify`, torch);
* :mod:`.envs`: the Gymnasium environments, one step function for the single and the vector env;
* :mod:`.reference`: the exact and direct solutions the solver is checked against;
* :mod:`.paper`: the seed paper's own method, its free response and its figures;
* :mod:`.util`: argument validation, the numba cache, the choice of threads.

``import fracdamp_env`` registers the Gymnasium ids and nothing more: the names below are imported on first
access (PEP 562), so the import needs neither numba nor scipy, and the compiled kernel is loaded (or compiled)
where it is first used.
"""

from __future__ import annotations

import importlib
from typing import Any

from .envs import registration as _registration  # noqa: F401  (registers the Gymnasium ids on import)

_LAZY = {
    "LAW_NAMES": ".solver.laws",
    "LeftGuideError": ".solver.laws",
    "OrderLaw": ".solver.laws",
    "OrderRangeError": ".solver.laws",
    "make_law": ".solver.laws",
    "OscillatorParams": ".model.params",
    "BatchSolver": ".solver.batch",
    "Solver": ".solver.single",
    "simulate": ".solver.simulation",
    "NoConvergenceError": ".solver.trajectory",
    "NonFiniteStateError": ".solver.trajectory",
    "Trajectory": ".solver.trajectory",
    "Identification": ".gradients.identify",
    "identify": ".gradients.identify",
    "exact_constant_order": ".reference.exact",
}
"""Each public name -> the module that defines it, imported on first access."""

__all__ = sorted(_LAZY)
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    """The public name ``name`` from its module (:data:`_LAZY`), imported on first access and kept."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'fracdamp_env' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*__all__, "__version__", *(n for n in globals() if n.startswith("__") and n.endswith("__"))})
