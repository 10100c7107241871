"""Direct product-integration solver: the same scheme as the fast one, exact kernel, O(n) per step.

The memory part of D^{q} w at t_{n+1} over [0, t_n] is the exact integral of the kernel
tau^(-q)/Gamma(1-q) against the piecewise-linear y = v - v0:

    sum_{k<n} y_k [P1(b_k) - P1(a_k)] + (y_{k+1} - y_k)/h [P2(b_k) - P2(a_k) - h P1(a_k)],

with a_k = t_{n+1} - t_{k+1}, b_k = a_k + h, P1(tau) = tau^(1-q)/Gamma(2-q) and
P2(tau) = tau^(2-q)/Gamma(3-q). Everything else (the implicit q iteration, the exact
last interval and singular part, the trapezoidal step :func:`fracdamp_env.kernel.trapezoid.implicit_update`,
the order iteration :func:`fracdamp_env.kernel.iteration.solve_order`) is the code of the fast method,
so ``method="direct"`` differs from ``"fast"`` only by the kernel's sum-of-exponentials
approximation. It is the reference that the tests use to check the fast method.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..kernel.iteration import solve_order
from ..kernel.orders import order
from ..kernel.special import singular
from ..kernel.trapezoid import implicit_update
from ..model.layout import OK
from ..solver.laws import CALLABLE, OrderLaw
from ..solver.python_law import callable_law_value
from ..solver.trajectory import Trajectory, status_error


def history_sum(y: np.ndarray, n: int, q: float, h: float, logj: np.ndarray) -> float:
    """The exact memory part over [0, t_n] of D^q w at t_{n+1} (the sum of the module docstring), O(n).

    ``y`` holds y_0..y_n (y = v - v0 on the grid of step ``h``), ``logj`` = log(max(j, 1)) for j = 0..n+1
    at least; 0 for q >= 1 or n = 0.
    """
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


def _law(law: OrderLaw, p: np.ndarray) -> Callable[[object, float, float], tuple[float, int]]:
    """The law as the iteration calls it, law(lctx, x, v) -> (q, status): compiled for a named law."""
    if law.code != CALLABLE:
        return lambda lctx, x, v: order(law.code, p, x, v)
    return callable_law_value


def simulate_direct(law: OrderLaw, params, x0: float, v0: float, n: int, dt: float,
                    force: Callable, substeps: int = 1) -> Trajectory:
    """Trajectory on t = 0, dt, ..., n dt by direct product integration (see module doc)."""
    m, k, c = params.mass, params.stiffness, params.damping
    p = np.array([m, k, c, params.guide_length, law.value])
    law_fn = _law(law, p)
    q, st = law_fn(law, x0, v0)
    if st != OK:
        raise law.start_error(x0, v0)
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
        out["d"][i] = singular(t, q, v0) + r
        if i == n:
            break
        f = force(i * dt, x, v, q, i)
        out["u"][i] = f
        for _ in range(substeps):
            ctx = (y, step, h, logj, m, k, c, f, x, v, v0, r, q, t)
            st, q1, sol, _ = solve_order.py_func(_solve, ctx, law_fn, law, 0, q, 0.0, 0.0, math.inf,
                                                 (0.0, 0.0, 0.0, 0.0), 0.0)
            if st != OK:
                raise status_error(st, law, sol[0], sol[1], t + h)
            step += 1
            x, v, r, q, t = sol[0], sol[1], sol[2], q1, t + h
            y[step] = v - v0
    return Trajectory(t=dt * np.arange(n + 1), **out)


def _solve(ctx: tuple, q1: float) -> tuple[float, float, float, float]:
    """The trapezoidal step at the trial order q1 with the exact memory (the iteration's ``solve``)."""
    y, step, h, logj, m, k, c, f, x, v, v0, r, q0, t = ctx
    x1, v1, r1 = implicit_update(m, k, c, h, f, x, v, v0, r, q0, q1, t, history_sum(y, step, q1, h, logj))
    return x1, v1, r1, 0.0
