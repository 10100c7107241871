"""fracdamp_env: control of a mass-spring-damper whose damper has a state-dependent fractional order."""

from .envs import registration as _registration  # noqa: F401  (registers the Gymnasium ids on import)
from .exact import exact_constant_order
from .identify import Identification, identify
from .laws import LAW_NAMES, LeftGuideError, OrderLaw, OrderRangeError, make_law
from .params import OscillatorParams
from .simulation import simulate
from .solver import BatchSolver, Solver
from .trajectory import Trajectory


def _guard_caches() -> None:
    """Drop numba's cached machine code of this package if any of its sources changed (:mod:`._cache`)."""
    from pathlib import Path

    from . import _cache, gradients, identify
    from .envs import core, reward
    from .kernel import adjoint, am3, block, iteration, orders, rows, special, threads, trapezoid

    modules = [adjoint, am3, block, iteration, orders, rows, special, threads, trapezoid, core, reward, gradients,
               identify]
    _cache.guard("fracdamp_env", modules, [Path(__file__).parent])


_guard_caches()

__all__ = [
    "LAW_NAMES",
    "BatchSolver",
    "Identification",
    "LeftGuideError",
    "OrderLaw",
    "OrderRangeError",
    "OscillatorParams",
    "Solver",
    "Trajectory",
    "exact_constant_order",
    "identify",
    "make_law",
    "simulate",
]
__version__ = "0.1.0"

