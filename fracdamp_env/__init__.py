"""fracdamp_env: control of a mass-spring-damper whose damper has a state-dependent fractional order.

The package, from the bottom up (each layer imports only those above it in this list):

* :mod:`.model`: the plant as data (physical parameters, order laws, the solver's state layout);
* :mod:`.kernel`: the compiled (numba) time steppers, their adjoints and batch loops;
* :mod:`.solver`: the Python solver over the kernel (:class:`BatchSolver`, :func:`simulate`);
* :mod:`.gradients`: the differentiable plant (vector-Jacobian products, :func:`identify`, torch);
* :mod:`.envs`: the Gymnasium environments, one step function for the single and the vector env;
* :mod:`.reference`: the exact and direct solutions the solver is checked against;
* :mod:`.paper`: the seed paper's own method, its free response and its figures;
* :mod:`.util`: argument validation, the numba cache guard, the choice of threads.
"""

from .envs import registration as _registration  # noqa: F401  (registers the Gymnasium ids on import)
from .gradients.identify import Identification, identify
from .model.laws import LAW_NAMES, LeftGuideError, OrderLaw, OrderRangeError, make_law
from .model.params import OscillatorParams
from .reference.exact import exact_constant_order
from .solver.batch import BatchSolver, Solver
from .solver.simulation import simulate
from .solver.trajectory import NoConvergenceError, NonFiniteStateError, Trajectory


def _guard_caches() -> None:
    """Drop numba's cached machine code of this package if any of its sources changed (:mod:`.util.cache`).

    Every module of the kernel is guarded, found by listing the package (a hand-kept list had missed
    the batch-layout adjoint's modules, whose caches could then outlive an edit of a function they inline),
    and the modules outside it that compile functions of their own."""
    import importlib
    import pkgutil
    from pathlib import Path

    from . import kernel
    from .envs import reward, step
    from .gradients import identify, vjp
    from .util import cache

    kernel_modules = [importlib.import_module(f"{kernel.__name__}.{m.name}")
                      for m in pkgutil.iter_modules(kernel.__path__)]
    cache.guard("fracdamp_env", [*kernel_modules, step, reward, vjp, identify], [Path(__file__).parent])


_guard_caches()

__all__ = [
    "LAW_NAMES",
    "BatchSolver",
    "Identification",
    "LeftGuideError",
    "NoConvergenceError",
    "NonFiniteStateError",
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

