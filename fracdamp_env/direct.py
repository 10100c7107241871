"""Direct product-integration solver: the same scheme as the fast one, exact kernel, O(n) per step.

The memory part of D^{q} w at t_{n+1} over [0, t_n] is the exact integral of the kernel
tau^(-q)/Gamma(1-q) against the piecewise-linear y = v - v0:

    sum_{k<n} y_k [P1(b_k) - P1(a_k)] + (y_{k+1} - y_k)/h [P2(b_k) - P2(a_k) - h P1(a_k)],

with a_k = t_{n+1} - t_{k+1}, b_k = a_k + h, P1(tau) = tau^(1-q)/Gamma(2-q) and
P2(tau) = tau^(2-q)/Gamma(3-q). Everything else (the implicit q iteration, the exact
last interval and singular part, the trapezoidal step) is the compiled code of
:mod:`fracdamp_env._kernel`, so ``method="direct"`` differs from ``"fast"`` only by
the kernel's sum-of-exponentials approximation. It is the reference that the tests
use to check the fast method.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from . import _kernel as kn
from .laws import CALLABLE, LeftGuideError, OrderLaw, OrderRangeError


def _history(y: np.ndarray, n: int, q: float, h: float, logj: np.ndarray) -> float:
    """Exact memory part over [0, t_n] at t_{n+1}; y holds y_0..y_n."""
    if q >= 1.0 or n == 0:
        return 0.0
    j = logj[: n + 2]  # log(0..n+1), log(0) unused
    p1 = np.zeros(n + 2)
    p2 = np.zeros(n + 2)
    p1[1:] = np.exp((1.0 - q) * j[1:]) * (h ** (1.0 - q) / math.gamma(2.0 - q))
    p2[1:] = np.exp((2.0 - q) * j[1:]) * (h ** (2.0 - q) / math.gamma(3.0 - q))
    k = np.arange(n)
    ia = n - k  # a_k / h
    ib = ia + 1
    yk = y[:n]
    dy = (y[1 : n + 1] - yk) / h
    return float(yk @ (p1[ib] - p1[ia]) + dy @ (p2[ib] - p2[ia] - h * p1[ia]))


def _order(law: OrderLaw, p: np.ndarray, x: float, v: float) -> tuple[float, int]:
    if law.code != CALLABLE:
        return kn.order(law.code, p, x, v)
    try:
        return law.checked(x, v), kn.OK
    except LeftGuideError:
        return math.nan, kn.LEFT_GUIDE
    except OrderRangeError:
        return math.nan, kn.ORDER_RANGE


def simulate_direct(law: OrderLaw, params, x0: float, v0: float, n: int, dt: float,
                    force: Callable, substeps: int = 1):
    """Trajectory on t = 0, dt, ..., n dt by direct product integration (see module doc)."""
    from .solver import Trajectory, _status_error

    m, k, c = params.mass, params.stiffness, params.damping
    p = np.array([m, k, c, params.guide_length, law.value])
    q, st = _order(law, p, x0, v0)
    if st != kn.OK:
        law.checked(x0, v0)
    h = dt / substeps
    total = n * substeps
    y = np.zeros(total + 1)
    logj = np.log(np.maximum(np.arange(total + 2), 1))
    x, v, r, t = x0, v0, 0.0, 0.0
    out = {key: np.empty(n + 1) for key in ("x", "v", "q", "u", "d")}
    out["u"][-1] = np.nan
    step = 0
    for i in range(n + 1):
        out["x"][i], out["v"][i], out["q"][i] = x, v, q
        out["d"][i] = kn.singular(t, q, v0) + r
        if i == n:
            break
        f = force(i * dt, x, v, q, i)
        out["u"][i] = f
        for _ in range(substeps):
            q1 = q
            dq_old = math.inf
            for _it in range(kn.MAX_ITER):
                hist = _history(y, step, q1, h, logj)
                x1, v1, r1 = kn.implicit_update(m, k, c, h, f, x, v, v0, r, q, q1, t, hist)
                qn, st = _order(law, p, x1, v1)
                if st != kn.OK:
                    raise _status_error(st, law, x1, v1, t + h)
                dq = abs(qn - q1)
                if kn.converged(dq, dq_old):
                    break
                dq_old = dq
                q1 = qn
            else:
                raise _status_error(kn.NO_CONVERGENCE, law, x1, v1, t + h)
            step += 1
            x, v, r, q, t = x1, v1, r1, q1, t + h
            y[step] = v - v0
    return Trajectory(t=dt * np.arange(n + 1), **out)
