"""A simulated trajectory, and the errors a failed step raises (shared by both solution methods).

Each failure status of :mod:`fracdamp_env.model.layout` has its own exception: ``LEFT_GUIDE``
:class:`~fracdamp_env.LeftGuideError`, ``ORDER_RANGE`` :class:`~fracdamp_env.OrderRangeError`, ``NON_FINITE``
:class:`NonFiniteStateError`, ``NO_CONVERGENCE`` :class:`NoConvergenceError`. All four subclass OrderRangeError
(and so ValueError): ``except OrderRangeError`` catches every failed step, as it did when all but the first
were raised as OrderRangeError itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.layout import LEFT_GUIDE, NO_CONVERGENCE, NON_FINITE, ORDER_RANGE
from .laws import LeftGuideError, OrderLaw, OrderRangeError


class NonFiniteStateError(OrderRangeError):
    """A step's state became non-finite (status ``NON_FINITE``): the plant overflowed, e.g. under a force far
    beyond what the step size resolves. The solver keeps the state from before the step."""


class NoConvergenceError(OrderRangeError):
    """The order iteration q1 = q(x1(q1), v1(q1)) of a step did not converge (status ``NO_CONVERGENCE``), e.g. for
    a callable law with no fixed point near the state (a jump the step straddles). The solver keeps the state
    from before the step."""


@dataclass
class Trajectory:
    """A simulated trajectory on the grid t_n = n dt.

    Attributes (NumPy arrays of length N+1 unless noted):
        t: times (s); x: positions (m); v: velocities (m/s); q: orders;
        u: external force applied on [t_n, t_{n+1}) (N), length N+1 with u[-1] = nan;
        d: D^q x (m / s^q).
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    q: np.ndarray
    u: np.ndarray
    d: np.ndarray


def status_error(status: int, law: OrderLaw, x: float, v: float, t: float) -> ValueError:
    """The error for a step that failed with ``status`` (:mod:`fracdamp_env.model.layout`) near (t, x, v): an
    OrderRangeError subclass per status (module docstring); ValueError naming 'status' for one that is not a
    failure (OK, or an unknown code)."""
    if status == LEFT_GUIDE:
        return LeftGuideError(
            f"the {law.name} law left its guide |x| <= L = {law.guide_length!r} at t = {t:.6g}: "
            f"'x' would be {x!r}; the damper is not defined there"
        )
    if status == ORDER_RANGE:
        return OrderRangeError(
            f"'law' ({law.name}) gave an order outside (0, 1] near t = {t:.6g}, x = {x!r}, v = {v!r}"
        )
    if status == NON_FINITE:
        return NonFiniteStateError(f"the state became non-finite near t = {t:.6g} (x = {x!r}, v = {v!r})")
    if status == NO_CONVERGENCE:
        return NoConvergenceError(f"the order iteration did not converge near t = {t:.6g} (x = {x!r}, v = {v!r})")
    raise ValueError(f"'status' = {status!r} is not a failure status of fracdamp_env.model.layout")
