"""The trapezoidal step (second order), the default scheme: the one place its equations stand.

One sub-step of size h from t to t + h for the model m x'' + c D^q x + k x = F with
x = x0 + v0 t + w and y = w' = v - v0 (derived below):

1. :func:`advance_modes` moves the memory modes from t_n to t_{n+1} (the interval [t_{n-1}, t_n],
   exact for y linear on it);
2. :func:`predict` gives the order-independent start (logs of t, the singular part's integral at
   the old order, a Taylor-predicted state whose law value starts the order iteration);
3. for a trial order q1, :func:`solve` (:func:`solve_lane` on scalars) evaluates the memory part
   and :func:`_update_given_order`, the trapezoidal rule for x' = v, m v' = F - k x - c D^q x;
4. :func:`_commit_row` accepts the solved sub-step.

The same functions serve the scalar rows (:mod:`.rows`), the vectorised batch loops
(:mod:`.block`) and the Python path of callable laws. Their derivatives, for the adjoint of
:mod:`agents.optimal`, stand next to them: :func:`update_given_order_dq` (in the order) and
:func:`update_given_order_vjp` (reverse mode at a fixed order), :func:`advance_modes_vjp`.

The scheme (second order in the step h)
---------------------------------------
Write x = x0 + v0 t + w, so that D^q x = v0 t^(1-q)/Gamma(2-q) + D^q w. The first
(weakly singular) part is known in closed form and is integrated exactly in time; the
naive scheme would converge with order 2 - q only. The regular part D^q w is the
convolution of the kernel with y = w' = v - v0, which is piecewise linear in time:

* over [0, t_n] it is the fixed-node exponential memory of :mod:`fracdamp_env.solver.memory`
  (O(1) work and memory per step, whatever the history length), or, for
  ``method="direct"``, the exact product-integration sum (O(n) per step);
* over the last interval [t_n, t_{n+1}] it is integrated exactly against the kernel:
  h^(1-q)/Gamma(3-q) (y_{n+1} + (1-q) y_n).

The equations of motion are advanced with the trapezoidal rule, x' = v and
m v' = F - k x - c D^q x, with the force held constant over each step (zero-order
hold). The new order enters the derivative at t_{n+1}, so each step is implicit in q:
for a given q_{n+1} the step is linear in v_{n+1} and solved in closed form, and
q_{n+1} = q(x_{n+1}, v_{n+1}) is solved to |q(x_{n+1}, v_{n+1}) - q_{n+1}| <= 1e-13
(taking q from the previous step instead would make the scheme first order). The
iteration starts from the law at a Taylor-predicted state (error ~1e-7 in q), takes one
Newton step with the slope of the map q -> q(x_{n+1}(q), v_{n+1}(q)) measured on the
previous sub-step, and secant steps after that: two evaluations per sub-step, where
plain fixed-point iteration from q_n took four. A last secant correction below 1e-9 is
applied by interpolating the step linearly between the two solves instead of solving
again (the step is smooth in q, so this is exact to rounding; the law at the
interpolated state must still agree to 1e-13). The special functions of q that a step
needs (1/Gamma(3-q), h^(1-q), sin(pi q), e^{q u}) are evaluated by branch-free
polynomial and exponential routines that vectorise over a batch, accurate to a few
ulps (:func:`fracdamp_env.kernel.special.order_coefs`, :mod:`fracdamp_env.kernel.vmath`). A control
interval ``dt`` is split into ``substeps`` equal steps h = dt / substeps; the
defaults (4 sub-steps, 40-50 memory modes) keep max |x - x_exact| <= 1e-5 over the
paper's horizon (see ``python -m benchmarks.accuracy``).
"""

from __future__ import annotations

import math

from numba import njit

from ..model.layout import (
    NODE_DECAY,
    NODE_NEW,
    NODE_OLD,
    NODE_QPAR,
    PHI,
    PHI0,
    VI,
    YP,
    C,
    K,
    M,
    Q,
    R,
    T,
    V,
    X,
)
from .special import last_interval_coefs, mode_sum, order_coefs, singular_at, singular_integral, time_logs


@njit(cache=True, forceinline=True)
def advance_modes(row, h, decay, cnew, cold):
    """Move the memory modes from t_n to t_{n+1}: add the interval [t_{n-1}, t_n] (exact for linear y)."""
    yn = row[V] - row[VI]
    yp = row[YP]
    nm = row.shape[0] - PHI
    for j in range(nm):
        row[PHI + j] = decay[j] * row[PHI + j] + cnew[j] * yn + cold[j] * yp
    row[PHI0] += 0.5 * h * (yn + yp)


@njit(cache=True, forceinline=True)
def advance_modes_vjp(lam, h, decay, cnew, cold, lv):
    """Reverse mode of :func:`advance_modes`: ``lam`` (adjoint of the modes after) becomes that of the
    modes before; returns (lv + the adjoint it adds to v, the adjoint of y_{n-1})."""
    lyp = 0.0
    for j in range(lam.shape[0] - PHI):
        lp = lam[PHI + j]
        lv += cnew[j] * lp
        lyp += cold[j] * lp
        lam[PHI + j] = decay[j] * lp
    lv += 0.5 * h * lam[PHI0]
    lyp += 0.5 * h * lam[PHI0]
    return lv, lyp


@njit(cache=True, forceinline=True, error_model="numpy")
def _update_given_order(m, k, c, h, force, x, v, v0, r_old, i0, i1, q1, beta, hist):
    """One trapezoidal step of m x'' + c D^q x + k x = force for a given new order q1.

    ``hist`` is the memory part of D^{q1} w at t + h over [0, t]; the last interval is
    integrated exactly against the kernel for y linear on it, with weight
    beta = h^(1-q1)/Gamma(3-q1) (1 at q1 = 1); the singular part v0 t^(1-q)/Gamma(2-q)
    is integrated exactly in time over the step at the frozen orders q0 (``i0``) and q1
    (``i1``), see :func:`singular_integral`, and averaged. Returns (x1, v1, r1) with r1
    the regular part D^{q1} w at t + h. This is the only place the equation of motion is
    discretised.
    """
    rg = hist + beta * (1.0 - q1) * (v - v0)
    a = m + 0.25 * h * h * k + 0.5 * c * h * beta
    rhs = (m * v + h * force - h * k * x - 0.25 * h * h * k * v
           - 0.5 * c * h * (r_old + rg - beta * v0) - 0.5 * c * (i0 + i1))
    v1 = rhs / a
    x1 = x + 0.5 * h * (v + v1)
    return x1, v1, rg + beta * (v1 - v0)


@njit(cache=True, forceinline=True)
def update_given_order_dq(m, k, c, h, v, v0, v1, q1, beta, dbeta, dhist, di1):
    """(a, dx1/dq1, dv1/dq1, dr1/dq1) of :func:`_update_given_order` at fixed inputs.

    ``a`` is its denominator m + h^2 k/4 + c h beta/2; dbeta, dhist and di1 the q-derivatives
    of beta, of the memory part and of the singular integral at q1.
    """
    yn = v - v0
    a = m + 0.25 * h * h * k + 0.5 * c * h * beta
    drg = dhist + dbeta * (1.0 - q1) * yn - beta * yn
    da = 0.5 * c * h * dbeta
    drhs = -0.5 * c * h * (drg - dbeta * v0) - 0.5 * c * di1
    dv1 = (drhs - v1 * da) / a
    dx1 = 0.5 * h * dv1
    dr1 = drg + dbeta * (v1 - v0) + beta * dv1
    return a, dx1, dv1, dr1


@njit(cache=True, forceinline=True)
def update_given_order_vjp(m, k, c, h, q1, beta, a, lx1, lv1, lr1, lv):
    """Reverse mode of :func:`_update_given_order` at a fixed order q1.

    (lx1, lv1, lr1) are the adjoints of (x1, v1, r1), ``lv`` the adjoint already gathered on v;
    ``a`` the denominator of :func:`update_given_order_dq`. Returns the adjoints of
    (x, v, force, r_old, hist, i0).
    """
    lrg = lr1
    lv1 += lr1 * beta
    lx = lx1
    lv += 0.5 * h * lx1
    lv1 += 0.5 * h * lx1
    lrhs = lv1 / a
    lv += lrhs * (m - 0.25 * h * h * k)
    lf = lrhs * h
    lx -= lrhs * h * k
    lr = -0.5 * c * h * lrhs
    lrg -= 0.5 * c * h * lrhs
    li0 = -0.5 * c * lrhs
    lv += lrg * beta * (1.0 - q1)
    return lx, lv, lf, lr, lrg, li0


@njit(cache=True, error_model="numpy")
def implicit_update(m, k, c, h, force, x, v, v0, r_old, q0, q1, t, hist):
    """:func:`_update_given_order` with the special functions evaluated directly (one-off callers)."""
    lt, l1p = time_logs(t, h)
    lh = math.log(h)
    gi0 = last_interval_coefs(q0, h)[0]
    gi1, beta = last_interval_coefs(q1, h)
    i0 = singular_integral(t, h, lh, q0, v0, gi0, lt, l1p)
    i1 = singular_integral(t, h, lh, q1, v0, gi1, lt, l1p)
    return _update_given_order(m, k, c, h, force, x, v, v0, r_old, i0, i1, q1, beta, hist)


@njit(cache=True, forceinline=True, error_model="numpy")
def predict(t, x, v, v0, yp, r0, q0, gi0, f, m, k, c, h, lh, first):
    """The order-independent start of a trapezoidal sub-step from t (scalars of one row).

    Returns (lt, l1p, i0, xp, vp): the logs of :func:`time_logs`, the singular integral
    at the old order q0 (gi0 = 1/Gamma(3-q0)), and the state predicted at t + h by
    Taylor's rule with the acceleration at t (the equation of motion under the force f)
    and, unless ``first`` (the force may just have changed), its rate from the last
    sub-step's mean acceleration. The law at (xp, vp) starts the order iteration.
    Branch-free, for the batch loops.
    """
    lt, l1p = time_logs(t, h)
    i0 = singular_integral(t, h, lh, q0, v0, gi0, lt, l1p)
    acc = (f - k * x - c * (singular_at(t, q0, v0, gi0, lt) + r0)) / m
    jerk = 0.0 if first else 2.0 * (acc - (v - yp - v0) / h) / h
    return lt, l1p, i0, x + h * v + 0.5 * h * h * acc + h * h * h * jerk / 6.0, v + h * acc + 0.5 * h * h * jerk


@njit(cache=True, forceinline=True, error_model="numpy")
def solve_lane(m, k, c, h, lh, f, t, x, v, v0, r_old, lt, l1p, i0, q1, a, ab, gi1, beta, msum, phi0):
    """Candidate (x1, v1, r1) at t + h for the new order q1 (scalars of one row).

    ``msum`` = sum_j r^j Phi_j of the advanced modes at r = e^{q1 du}, (a, ab, gi1, beta)
    the coefficients of :func:`order_coefs` at q1: the memory part of D^{q1} w is
    a msum + ab Phi_0 (zero at q1 = 1, where a = ab = 0). Branch-free.
    """
    i1 = singular_integral(t, h, lh, q1, v0, gi1, lt, l1p)
    return _update_given_order(m, k, c, h, f, x, v, v0, r_old, i0, i1, q1, beta, a * msum + ab * phi0)


@njit(cache=True, forceinline=True, error_model="numpy")
def begin(row, p, f, h, nodes, gi0, first):
    """Start a sub-step of one row (order q0 = row[Q], gi0 = 1/Gamma(3-q0)): advance the modes, then
    :func:`predict`. Returns (ctx, xp, vp): the context of :func:`solve` and the predicted state."""
    decay = nodes[NODE_DECAY]
    cnew = nodes[NODE_NEW]
    cold = nodes[NODE_OLD]
    qpar = nodes[NODE_QPAR]
    advance_modes(row, h, decay, cnew, cold)
    lh = math.log(h)
    lt, l1p, i0, xp, vp = predict(row[T], row[X], row[V], row[VI], row[YP], row[R], row[Q], gi0, f, p[M], p[K],
                                  p[C], h, lh, first)
    return (row, p[M], p[K], p[C], h, lh, f, lt, l1p, i0, qpar), xp, vp


@njit(cache=True, forceinline=True, error_model="numpy")
def solve(ctx, q1):
    """The sub-step's (x1, v1, r1, gi1) at the trial order q1 (modes advanced; ``ctx`` from :func:`begin`).

    The row may be a row of a row-major state or a column of a column-major one: the mode
    sum is the same Horner sum either way (:func:`mode_sum`).
    """
    row, m, k, c, h, lh, f, lt, l1p, i0, qpar = ctx
    r, a, ab, gi1, beta = order_coefs(qpar[0], qpar[1], qpar[2], q1)
    x1, v1, r1 = solve_lane(m, k, c, h, lh, f, row[T], row[X], row[V], row[VI], row[R], lt, l1p, i0, q1, a, ab, gi1,
                            beta, mode_sum(row, r), row[PHI0])
    return x1, v1, r1, gi1


@njit(cache=True, forceinline=True, error_model="numpy")
def commit(ctx, sol, q1, f, h):
    """Accept the solved sub-step ``sol`` = (x1, v1, r1, gi1) at order q1 (:func:`_commit_row`)."""
    _commit_row(ctx[0], sol[0], sol[1], sol[2], q1, h)


@njit(cache=True, forceinline=True)
def _commit_row(row, x1, v1, r1, q1, h):
    """Accept a solved step: shift y, advance t and store the new state."""
    row[YP] = row[V] - row[VI]
    row[T] += h
    row[X] = x1
    row[V] = v1
    row[R] = r1
    row[Q] = q1
