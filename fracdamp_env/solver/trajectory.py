"""A simulated trajectory, and the errors a failed step raises (shared by both solution methods)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.laws import LeftGuideError, OrderLaw, OrderRangeError
from ..model.layout import LEFT_GUIDE, NON_FINITE, ORDER_RANGE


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
    """The error for a step that failed with ``status`` (:mod:`fracdamp_env.model.layout`) near (t, x, v)."""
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
        return OrderRangeError(f"the state became non-finite near t = {t:.6g} (x = {x!r}, v = {v!r})")
    return OrderRangeError(f"the order iteration did not converge near t = {t:.6g} (x = {x!r}, v = {v!r})")
