"""The plant's row-path rollout and its reverse mode, by scheme, for compiled code outside the package (the
optimal control's gradient).

* ``ROLLOUT[scheme]`` (state0, params, law, forces, nsub, h, nodes, traj) -> (status, n): one row stepped over
  the control intervals of ``forces``, every sub-step's row stored in ``traj``;
* ``INTERVAL_VJP[scheme]`` (traj, n, params, law, nsub, h, u0, du, nodes, lam, lpar) -> dJ/dF: the reverse
  mode of interval ``n`` of that rollout (``lam``: the cotangent of the row after it, turned into that of the
  row before; ``lpar``: the parameters' cotangents, :data:`N_PARAM_GRADS` of them, accumulated);
* the same as module globals, ``rollout_trapezoid``, ``interval_vjp_am3``, ..., for compiled callers, which
  must call them by name (a compiled function passed in or captured gives the cache a key no later process
  finds).

They are :mod:`fracdamp_env.kernel.adjoint`'s; :func:`fracdamp_env.gradients.step_vjp` is the checked Python API
over them.
"""

from __future__ import annotations

from ..kernel.adjoint import (
    INTERVAL_VJP,
    N_PARAM_GRADS,
    ROLLOUT,
    interval_vjp_am3,
    interval_vjp_trapezoid,
    rollout_am3,
    rollout_trapezoid,
)

__all__ = ["INTERVAL_VJP", "N_PARAM_GRADS", "ROLLOUT", "interval_vjp_am3", "interval_vjp_trapezoid", "rollout_am3",
           "rollout_trapezoid"]
