"""Compiled (numba) time stepper of the variable-order oscillator, batch-first.

This module is the one place where the equations of motion are discretised; the
single solver, ``simulate``, the Gymnasium environment and the vector environment
all call :func:`step_batch` (or, for a Python order law, the same row functions
from Python). See :mod:`fracdamp_env.solver` for the scheme and its derivation.

State layout (one row per oscillator, float64):
    T, X, V, XI, VI, YP, R, Q, PHI0, PHI_1..PHI_J
    t since reset, position, velocity, initial position and velocity, y_{n-1} with
    y = v - v0, the regular part R = D^q w of the derivative (w = x - x0 - v0 t),
    the order used at the current time, the zero-frequency memory mode and the J
    exponential memory modes.
Parameter layout (one row per oscillator): M, K, C, L, QC = mass (kg), stiffness
(N/m), damping coefficient (N s^q/m), guide half-length (m), constant order.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .laws import CONSTANT, VISCOELASTIC, VISCOELASTIC_VISCOUS, VISCOUS_VISCOELASTIC

T, X, V, XI, VI, YP, R, Q, PHI0, PHI = range(10)
N_SCALARS = PHI
M, K, C, L, QC = range(5)
N_PARAMS = 5

OK = 0
LEFT_GUIDE = 1
ORDER_RANGE = 2
NON_FINITE = 3
NO_CONVERGENCE = 4

MAX_ITER = 30
Q_TOL = 1e-13
Q_NOISE = 1e-10  # a contraction that stops shrinking below this is at rounding noise
_INV_PI = 1.0 / math.pi


@njit(cache=True, fastmath=False)
def order(law, p, x, v):
    """Order q and a status code for law code ``law`` with parameter row ``p`` at (x, v)."""
    if law == CONSTANT:
        q = p[QC]
    elif law == VISCOELASTIC:
        q = 0.5 + 0.5 * math.tanh(abs(v))
    elif law == VISCOUS_VISCOELASTIC:
        r = x / p[L]
        if abs(r) > 1.0:
            return 0.5 * (1.0 + r * r), LEFT_GUIDE
        q = 0.5 * (1.0 + r * r)
    elif law == VISCOELASTIC_VISCOUS:
        r = x / p[L]
        if abs(r) >= 1.0:
            return 0.5 * (1.0 - r * r), LEFT_GUIDE
        q = 0.5 * (1.0 - r * r)
    else:
        return math.nan, ORDER_RANGE
    if not (q > 0.0 and q <= 1.0):
        return q, ORDER_RANGE
    return q, OK


@njit(cache=True)
def history(row, q, u0, du):
    """Memory part sum_j w_j(q) Phi_j + tail weight * Phi_0 of D^q w (see memory.py)."""
    if q >= 1.0:
        return 0.0
    nm = row.shape[0] - PHI
    r = math.exp(q * du)
    r2 = r * r
    r4 = r2 * r2
    # Horner's rule split in four interleaved chains (independent, so they pipeline).
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    a3 = 0.0
    top = nm - (nm % 4)
    for j in range(nm - 1, top - 1, -1):
        a0 = a0 * r + row[PHI + j]
    # a0 now holds the partial polynomial of the last (nm % 4) modes, to be scaled by r^top.
    rest = a0
    a0 = 0.0
    for j in range(top - 4, -1, -4):
        a0 = a0 * r4 + row[PHI + j]
        a1 = a1 * r4 + row[PHI + j + 1]
        a2 = a2 * r4 + row[PHI + j + 2]
        a3 = a3 * r4 + row[PHI + j + 3]
    acc = a0 + r * (a1 + r * (a2 + r * a3))
    if top < nm:
        acc += rest * r ** top
    return math.sin(math.pi * q) * _INV_PI * du * math.exp(q * u0) * (acc + row[PHI0] / math.expm1(q * du))


@njit(cache=True)
def singular(t, q, v0):
    """D^q of the v0 t part of x: v0 t^(1-q) / Gamma(2-q) (v0 at q = 1)."""
    if q >= 1.0:
        return v0
    if t <= 0.0:
        return 0.0
    return v0 * t ** (1.0 - q) / math.gamma(2.0 - q)


@njit(cache=True)
def advance_modes(row, h, decay, cnew, cold):
    """Move the memory modes from t_n to t_{n+1}: add the interval [t_{n-1}, t_n] (exact for linear y)."""
    yn = row[V] - row[VI]
    yp = row[YP]
    nm = row.shape[0] - PHI
    for j in range(nm):
        row[PHI + j] = decay[j] * row[PHI + j] + cnew[j] * yn + cold[j] * yp
    row[PHI0] += 0.5 * h * (yn + yp)


@njit(cache=True)
def _power_step(t, h, a):
    """(t + h)^a - t^a without cancellation at t >> h (a > 0)."""
    if t <= 0.0:
        return h**a
    return t**a * math.expm1(a * math.log1p(h / t))


@njit(cache=True)
def old_order_terms(t, h, q0, v0):
    """What a sub-step needs that does not depend on the new order: (i0, log1p(h/t)).

    i0 = v0 [(t+h)^(2-q0) - t^(2-q0)] / Gamma(3-q0) is the exact time integral over the
    step of the singular part v0 t^(1-q)/Gamma(2-q) frozen at the old order q0.
    """
    i0 = v0 * _power_step(t, h, 2.0 - q0) / math.gamma(3.0 - q0)
    l1p = math.log1p(h / t) if t > 0.0 else 0.0
    return i0, l1p


@njit(cache=True)
def update_given_order(m, k, c, h, force, x, v, v0, r_old, t, i0, l1p, q1, hist):
    """One trapezoidal step of m x'' + c D^q x + k x = force for a given new order q1.

    ``hist`` is the memory part of D^{q1} w at t + h over [0, t]; the last interval is
    integrated exactly against the kernel for y linear on it; the singular part
    v0 t^(1-q)/Gamma(2-q) is integrated exactly in time at the frozen orders q0 (``i0``,
    from :func:`old_order_terms`) and q1, and averaged. Returns (x1, v1, r1) with r1 the
    regular part D^{q1} w at t + h. This is the only place the equation of motion is
    discretised.
    """
    g1 = math.gamma(3.0 - q1)
    if q1 >= 1.0:
        beta = 1.0
    else:
        beta = h ** (1.0 - q1) / g1
    rg = hist + beta * (1.0 - q1) * (v - v0)
    a2 = 2.0 - q1
    if t <= 0.0:
        ps = h**a2
    else:
        ps = t**a2 * math.expm1(a2 * l1p)
    i1 = v0 * ps / g1
    a = m + 0.25 * h * h * k + 0.5 * c * h * beta
    rhs = (m * v + h * force - h * k * x - 0.25 * h * h * k * v
           - 0.5 * c * h * (r_old + rg - beta * v0) - 0.5 * c * (i0 + i1))
    v1 = rhs / a
    x1 = x + 0.5 * h * (v + v1)
    return x1, v1, rg + beta * (v1 - v0)


@njit(cache=True)
def implicit_update(m, k, c, h, force, x, v, v0, r_old, q0, q1, t, hist):
    """:func:`update_given_order` with the old-order terms computed here (one-off callers)."""
    i0, l1p = old_order_terms(t, h, q0, v0)
    return update_given_order(m, k, c, h, force, x, v, v0, r_old, t, i0, l1p, q1, hist)


@njit(cache=True)
def solve_row(row, p, force, q1, h, u0, du):
    """Candidate (x1, v1, r1) at t + h for new order q1; the modes must already be advanced."""
    hist = history(row, q1, u0, du)
    return implicit_update(p[M], p[K], p[C], h, force, row[X], row[V], row[VI], row[R], row[Q], q1, row[T], hist)


@njit(cache=True)
def commit_row(row, x1, v1, r1, q1, h):
    """Accept a solved step: shift y, advance t and store the new state."""
    row[YP] = row[V] - row[VI]
    row[T] += h
    row[X] = x1
    row[V] = v1
    row[R] = r1
    row[Q] = q1


@njit(cache=True)
def converged(dq, dq_old):
    """Stop the q iteration: change below Q_TOL, or stalled at rounding level (< Q_NOISE)."""
    return dq <= Q_TOL or (dq <= Q_NOISE and dq >= 0.5 * dq_old)


@njit(cache=True)
def step_row(row, p, f, law, nsub, h, u0, du, decay, cnew, cold):
    """Advance one row by ``nsub`` sub-steps of size h under constant force ``f``; returns the status.

    The same functions as :func:`solve_row` (bit-identical results), with what does not
    depend on the new order q1 (:func:`old_order_terms`) computed once per sub-step
    instead of once per q iteration.
    On failure the row is left part-way; the caller restores it.
    """
    m = p[M]
    k = p[K]
    c = p[C]
    st = OK
    for _ in range(nsub):
        advance_modes(row, h, decay, cnew, cold)
        x = row[X]
        v = row[V]
        v0 = row[VI]
        r_old = row[R]
        q0 = row[Q]
        t = row[T]
        i0, l1p = old_order_terms(t, h, q0, v0)
        q1 = q0
        st = NO_CONVERGENCE
        x1 = v1 = r1 = 0.0
        dq_old = math.inf
        for _it in range(MAX_ITER):
            hist = history(row, q1, u0, du)
            x1, v1, r1 = update_given_order(m, k, c, h, f, x, v, v0, r_old, t, i0, l1p, q1, hist)
            if not (math.isfinite(x1) and math.isfinite(v1)):
                st = NON_FINITE
                break
            qn, st = order(law, p, x1, v1)
            if st != OK:
                break
            dq = abs(qn - q1)
            if converged(dq, dq_old):
                break
            dq_old = dq
            q1 = qn
            st = NO_CONVERGENCE
        if st != OK:
            break
        commit_row(row, x1, v1, r1, q1, h)
    return st


@njit(cache=True)
def step_batch(state, params, force, law, nsub, h, u0, du, decay, cnew, cold, status):
    """Advance every row of ``state`` by ``nsub`` sub-steps of size h under constant ``force``.

    The new order is found by fixed-point iteration q <- q(x_{n+1}, v_{n+1}) within each
    sub-step until it changes by less than Q_TOL (or stalls at rounding level below
    Q_NOISE), so the scheme is implicit in q.
    A row whose step fails (order law off its guide or out of (0, 1], non-finite state,
    no convergence) is restored to its state before the call and ``status`` says why.
    """
    save = np.empty(state.shape[1])
    for i in range(state.shape[0]):
        row = state[i]
        save[:] = row
        st = step_row(row, params[i], force[i], law, nsub, h, u0, du, decay, cnew, cold)
        if st != OK:
            row[:] = save
        status[i] = st


@njit(cache=True, parallel=True)
def step_batch_parallel(state, params, force, law, nsub, h, u0, du, decay, cnew, cold, status):
    """:func:`step_batch` with the rows spread over threads (numba prange); same results per row."""
    save = state.copy()
    for i in prange(state.shape[0]):
        st = step_row(state[i], params[i], force[i], law, nsub, h, u0, du, decay, cnew, cold)
        if st != OK:
            state[i, :] = save[i, :]
        status[i] = st


@njit(cache=True)
def reset_rows(state, params, law, idx, x0, v0, status):
    """Reset rows ``idx`` to rest history at (x0, v0); status != 0 where q(x0, v0) is invalid."""
    for n in range(idx.shape[0]):
        i = idx[n]
        q, st = order(law, params[i], x0[n], v0[n])
        status[n] = st
        if st != OK:
            continue
        row = state[i]
        row[:] = 0.0
        row[X] = x0[n]
        row[V] = v0[n]
        row[XI] = x0[n]
        row[VI] = v0[n]
        row[Q] = q


@njit(cache=True)
def derivative(state, out):
    """D^q x at the current time for every row: singular part + regular part R."""
    for i in range(state.shape[0]):
        out[i] = singular(state[i, T], state[i, Q], state[i, VI]) + state[i, R]
