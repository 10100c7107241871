"""The solver's compiled building blocks for compiled code outside the package (the controllers' tuning loops).

The kernel (:mod:`fracdamp_env.kernel`) is the package's own; these are the few of its functions that other
packages' ``@njit`` code may call, under the solver's names. They take the solver's arrays as they are laid out
in :mod:`fracdamp_env.model.layout` (a row-major state row per oscillator, a parameter row, the memory nodes'
bundle :attr:`fracdamp_env.solver.memory.MemoryNodes.arrays`):

* :func:`step_rows` (state, params, force, law, nsub, h, nodes, status): ``nsub`` trapezoidal sub-steps of size h of
  a row-major batch in place, a failed row left as it was with its status (the scheme the controllers model);
* :func:`law_order` (law, params_row, x, v) -> (q, status): the compiled order law (eq. 4.1.8 / 4.2.1);
* :func:`singular_part` (t, q, v0): the part v0 t^(1-q)/Gamma(2-q) of D^q x that the initial velocity contributes;
* :func:`memory_coefs` (du, u0, log h, q) -> (r, a, ab, 1/Gamma(3-q), beta): the memory weights at order q
  (:func:`fracdamp_env.kernel.special.order_coefs`);
* :data:`CONSTANT`: the law code of a constant order (the parameter column ``QC``);
* :func:`scheme_njit`: ``@njit`` for a function made once per scheme, under a cache name of its own;
* :func:`prepare_caches`: the one cache guard (:mod:`fracdamp_env.kernel.caching`) for another package whose
  compiled functions inline these: its stale caches dropped when its sources or the package's change.

Compiled code that calls them inlines the kernel, so its package runs :func:`prepare_caches` before defining it.
"""

from __future__ import annotations

from ..kernel.caching import PACKAGE_DIR
from ..kernel.caching import prepare as prepare_caches
from ..kernel.options import scheme_njit
from ..kernel.orders import CONSTANT
from ..kernel.orders import order as law_order
from ..kernel.rows import scalar_rows_trapezoid as step_rows
from ..kernel.special import order_coefs as memory_coefs
from ..kernel.special import singular as singular_part

__all__ = ["CONSTANT", "PACKAGE_DIR", "law_order", "memory_coefs", "prepare_caches", "scheme_njit", "singular_part",
           "step_rows"]
