"""The memory-consistent solver of m x'' + c D^q x + k x = F: the Python API over the compiled kernel.

* :mod:`.batch`: :class:`BatchSolver` (N oscillators stepped together) and :class:`Solver` (one);
* :mod:`.memory`: the exponential memory modes that carry the damper's history in O(1) per step;
* :mod:`.python_law`: stepping with an order law written in Python;
* :mod:`.simulation` and :mod:`.trajectory`: a whole response, :func:`fracdamp_env.simulate`.
"""

from .batch import BatchSolver
from .single import Solver

__all__ = ["BatchSolver", "Solver"]
