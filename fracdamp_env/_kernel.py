"""Compiled (numba) time steppers of the variable-order oscillator, batch-first.

This module is the one place where the equations of motion are discretised. Two
schemes share the state layout, the memory modes and the order iteration:

* ``trapezoid`` (:func:`step_batch`, the default of :class:`fracdamp_env.BatchSolver`):
  second order; the trapezoidal rule with linear product integration of the memory.
  It is also the step that the controllers of ``agents/`` linearise and differentiate
  (``agents/lqr.py``, ``agents/optimal.py``) and the time step of the direct reference
  method (:mod:`fracdamp_env.direct`).
* ``am3`` (:func:`step_batch_am3`, opt-in with ``scheme="am3"``): third order; the
  two-step Adams-Moulton rule in time, quadratic product integration of the memory,
  and the kinks that a piecewise-constant force puts into y' at step boundaries
  removed exactly. Two steps per control interval give the default accuracy.

The single solver, ``simulate``, the Gymnasium environment and the vector environment
all step through :class:`fracdamp_env.BatchSolver`, which calls one of the two. See
:mod:`fracdamp_env.solver` for the schemes and their derivation.

State layout (one row per oscillator, float64):
    T, X, V, XI, VI, YP, R, Q, QS, XP, RP, YPP, SP, EP, FP, FPP, NS, PHI0, PHI_1..PHI_J
    t since reset, position, velocity, initial position and velocity, y_{n-1} with
    y = v - v0, the regular part R = D^q w of the derivative (w = x - x0 - v0 t),
    the order used at the current time, the slope of the order iteration measured on
    the last step (it only speeds up the next one, see :func:`next_order`); then the
    previous-step values that the two-step scheme reads: x_{n-1}, R_{n-1}, y_{n-2},
    S_{n-1} = S(t_{n-1}, q_{n-1}) (S the singular part, :func:`singular_at`),
    E_{n-1} = S(t_{n-1}, q_{n-1}) - S(t_{n-1}, q_n), the forces F_{n-1}, F_{n-2} of the
    last two steps and the step count n; then the zero-frequency memory mode and the J
    exponential memory modes. The trapezoidal scheme reads and writes only the
    columns before XP, PHI0 and the modes; the am3 scheme all of them.
Parameter layout (one row per oscillator): M, K, C, L, QC = mass (kg), stiffness
(N/m), damping coefficient (N s^q/m), guide half-length (m), constant order.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .laws import CONSTANT, VISCOELASTIC, VISCOELASTIC_VISCOUS, VISCOUS_VISCOELASTIC

T, X, V, XI, VI, YP, R, Q, QS, XP, RP, YPP, SP, EP, FP, FPP, NS, PHI0, PHI = range(19)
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
SLOPE_MIN_DQ = 1e-10  # first corrections below this are too close to rounding to give a slope
INTERP_DQ = 1e-9  # a last secant correction below this is applied by interpolation, not a new solve
_INV_PI = 1.0 / math.pi
_FMA = {"contract"}  # let LLVM fuse a * b + c into one rounding (Horner loops only)
QT_SEG = 128  # segments of [0, 1] in the order-coefficient table (memory.q_table)
QT_DEG = 10  # polynomial coefficients per function and segment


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


@njit(cache=True, fastmath=_FMA)
def qcoefs(qtab, q):
    """The order-only coefficients at order q (0 < q <= 1) from the table of memory.q_table.

    Returns (r, a, ab, gi, beta) = (exp(q du), sin(pi q)/pi du exp(q u0), a / expm1(q du),
    1/Gamma(3-q), h^(1-q)/Gamma(3-q)): piecewise polynomials on QT_SEG equal segments of
    [0, 1], accurate to a few units in the last place (tests/test_solver.py), at a small
    fraction of the cost of the special functions they replace.
    """
    s = q * QT_SEG
    i = int(s)
    if i >= QT_SEG:
        i = QT_SEG - 1
    z = 2.0 * (s - i) - 1.0
    c = qtab[i]
    f0 = c[0, QT_DEG - 1]
    f1 = c[1, QT_DEG - 1]
    f2 = c[2, QT_DEG - 1]
    f3 = c[3, QT_DEG - 1]
    f4 = c[4, QT_DEG - 1]
    for d in range(QT_DEG - 2, -1, -1):
        f0 = f0 * z + c[0, d]
        f1 = f1 * z + c[1, d]
        f2 = f2 * z + c[2, d]
        f3 = f3 * z + c[3, d]
        f4 = f4 * z + c[4, d]
    return f0, f1, f2, f3, f4


@njit(cache=True, fastmath=_FMA)
def history(row, r, a, ab):
    """Memory part a sum_j r^j Phi_j + ab Phi_0 of D^q w (see memory.py); (r, a, ab) from :func:`qcoefs`."""
    nm = row.shape[0] - PHI
    r2 = r * r
    r4 = r2 * r2
    r8 = r4 * r4
    # Horner's rule in r^8 split in eight interleaved chains (independent, so they pipeline);
    # the top nm % 8 modes first, as one chain in r.
    top = nm - (nm % 8)
    rest = 0.0
    for j in range(nm - 1, top - 1, -1):
        rest = rest * r + row[PHI + j]
    b0 = b1 = b2 = b3 = b4 = b5 = b6 = b7 = 0.0
    for j in range(top - 8, -1, -8):
        o = PHI + j
        b0 = b0 * r8 + row[o]
        b1 = b1 * r8 + row[o + 1]
        b2 = b2 * r8 + row[o + 2]
        b3 = b3 * r8 + row[o + 3]
        b4 = b4 * r8 + row[o + 4]
        b5 = b5 * r8 + row[o + 5]
        b6 = b6 * r8 + row[o + 6]
        b7 = b7 * r8 + row[o + 7]
    acc = (b0 + r * b1 + r2 * (b2 + r * b3)) + r4 * (b4 + r * b5 + r2 * (b6 + r * b7))
    if top < nm:
        rt = 1.0
        for _ in range(top // 8):
            rt *= r8
        acc += rest * rt
    return a * acc + ab * row[PHI0]


@njit(cache=True)
def singular_at(t, q, v0, gi, lt):
    """D^q of the v0 t part of x, v0 t^(1-q)/Gamma(2-q) = v0 t^(1-q) (2-q) gi (v0 at q = 1).

    gi = 1/Gamma(3-q) (from :func:`qcoefs`) and lt = log t are given by the caller.
    """
    if q >= 1.0:
        return v0
    if t <= 0.0:
        return 0.0
    return v0 * math.exp((1.0 - q) * lt) * (2.0 - q) * gi


@njit(cache=True)
def singular(t, q, v0):
    """D^q of the v0 t part of x: v0 t^(1-q) / Gamma(2-q) (v0 at q = 1), special functions direct."""
    return singular_at(t, q, v0, 1.0 / math.gamma(3.0 - q), math.log(t) if t > 0.0 else 0.0)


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
def time_logs(t, h):
    """(log t, log1p(h/t)) for :func:`power_step` (zeros at t = 0)."""
    if t <= 0.0:
        return 0.0, 0.0
    return math.log(t), math.log1p(h / t)


@njit(cache=True)
def power_step(t, h, a, lt, l1p):
    """(t + h)^a - t^a without cancellation at t >> h (a > 0); lt, l1p from :func:`time_logs`."""
    if t <= 0.0:
        return h**a
    return math.exp(a * lt) * math.expm1(a * l1p)


@njit(cache=True)
def update_given_order(m, k, c, h, force, x, v, v0, r_old, i0, i1, q1, beta, hist):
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


@njit(cache=True)
def singular_integral(t, h, q, v0, gi, lt, l1p):
    """v0 [(t+h)^(2-q) - t^(2-q)] gi: the time integral over [t, t+h] of v0 t^(1-q)/Gamma(2-q).

    ``gi`` = 1/Gamma(3-q), lt and l1p from :func:`time_logs`.
    """
    if q >= 1.0:
        return v0 * h
    return v0 * power_step(t, h, 2.0 - q, lt, l1p) * gi


@njit(cache=True)
def last_interval_coefs(q, h):
    """(gi, beta) = (1/Gamma(3-q), h^(1-q)/Gamma(3-q)) of :func:`qcoefs`, from the special functions."""
    gi = 1.0 / math.gamma(3.0 - q)
    if q >= 1.0:
        return gi, 1.0
    return gi, h ** (1.0 - q) * gi


@njit(cache=True)
def implicit_update(m, k, c, h, force, x, v, v0, r_old, q0, q1, t, hist):
    """:func:`update_given_order` with the special functions evaluated directly (one-off callers)."""
    lt, l1p = time_logs(t, h)
    gi0 = last_interval_coefs(q0, h)[0]
    gi1, beta = last_interval_coefs(q1, h)
    i0 = singular_integral(t, h, q0, v0, gi0, lt, l1p)
    i1 = singular_integral(t, h, q1, v0, gi1, lt, l1p)
    return update_given_order(m, k, c, h, force, x, v, v0, r_old, i0, i1, q1, beta, hist)


@njit(cache=True)
def step_coefs(qtab, q):
    """:func:`qcoefs`, with the exact values at q = 1 (viscous damping: no memory, beta = 1)."""
    if q >= 1.0:
        return 1.0, 0.0, 0.0, 1.0, 1.0
    return qcoefs(qtab, q)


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
def begin_substep(row, p, f, h, decay, cnew, cold, gi0, first):
    """Start a sub-step of row (order q0 = row[Q], gi0 = 1/Gamma(3-q0)): advance the modes.

    Returns (lt, l1p, i0, xp, vp): the logs of :func:`time_logs`, the singular integral
    at the old order, and the state predicted at t + h by Taylor's rule with the
    acceleration at t (the equation of motion under the force f) and, unless ``first``
    (the force may just have changed), its rate from the last sub-step's mean
    acceleration. The law at (xp, vp) starts the order iteration.
    """
    advance_modes(row, h, decay, cnew, cold)
    x = row[X]
    v = row[V]
    v0 = row[VI]
    q0 = row[Q]
    t = row[T]
    lt, l1p = time_logs(t, h)
    i0 = singular_integral(t, h, q0, v0, gi0, lt, l1p)
    acc = (f - p[K] * x - p[C] * (singular_at(t, q0, v0, gi0, lt) + row[R])) / p[M]
    jerk = 0.0 if first else 2.0 * (acc - (v - row[YP] - v0) / h) / h
    return lt, l1p, i0, x + h * v + 0.5 * h * h * acc + h * h * h * jerk / 6.0, v + h * acc + 0.5 * h * h * jerk


@njit(cache=True)
def solve_given_order(row, p, f, h, qtab, lt, l1p, i0, q1):
    """Candidate (x1, v1, r1, gi1) at t + h for the new order q1 (modes already advanced)."""
    r, a, ab, gi1, beta = step_coefs(qtab, q1)
    hist = history(row, r, a, ab) if q1 < 1.0 else 0.0
    v0 = row[VI]
    i1 = singular_integral(row[T], h, q1, v0, gi1, lt, l1p)
    x1, v1, r1 = update_given_order(p[M], p[K], p[C], h, f, row[X], row[V], v0, row[R], i0, i1, q1, beta, hist)
    return x1, v1, r1, gi1


@njit(cache=True)
def measure_slope(it, q1, qn, q_prev, g_prev, slope):
    """The slope of the map q -> q(x1(q), v1(q)) between iterates 0 and 1 (else ``slope`` unchanged).

    Measured only when the first correction is well above rounding; it changes little
    from one sub-step to the next, so it gives Newton's step for the next sub-step.
    """
    if it == 1 and abs(g_prev) > SLOPE_MIN_DQ:
        s = 1.0 + (qn - q1 - g_prev) / (q1 - q_prev)
        if abs(s) < 0.5:
            return s
        return 0.0
    return slope


@njit(cache=True)
def secant_state(qc, qb, qa, xb, vb, rb, gb, xa, va, ra, ga):
    """The step's (x1, v1, r1, gi1) at order qc, linear through the solves at qb and qa.

    The step is smooth in q, so for |qc - qb| <= INTERP_DQ after a first correction
    |qb - qa| of ~1e-6 the interpolation error, ~|qc - qb| |qc - qa| times the second
    derivative, is far below rounding: the last secant step costs one law evaluation
    instead of a solve (the result is accepted only if the law there agrees to Q_TOL).
    """
    w = (qc - qb) / (qb - qa)
    return xb + w * (xb - xa), vb + w * (vb - va), rb + w * (rb - ra), gb + w * (gb - ga)


@njit(cache=True)
def secant_accept(law, p, qc, qb, qa, xb, vb, rb, gb, xa, va, ra, ga):
    """(ok, x1, v1, r1, gi1): the step at qc by :func:`secant_state`, ok if the law there gives qc to Q_TOL."""
    xc, vc, rc, gc = secant_state(qc, qb, qa, xb, vb, rb, gb, xa, va, ra, ga)
    q, st = order(law, p, xc, vc)
    return st == OK and abs(q - qc) <= Q_TOL, xc, vc, rc, gc


@njit(cache=True)
def next_order(it, q1, qn, q_prev, g_prev, dq_old, slope):
    """The next iterate of q1 = q(x1(q1), v1(q1)) after iterate ``it`` gave the law value qn.

    Iterate 0 takes Newton's step with ``slope`` (:func:`measure_slope`; 0 at first: a
    plain fixed-point step); later iterates take the secant step through the last two,
    or the fixed-point step where the secant would not contract. Any step that would
    leave (0, 1] is replaced by the fixed-point step.
    """
    g = qn - q1
    if it == 0:
        qs = q1 + g / (1.0 - slope)
    elif abs(g) < 0.5 * dq_old and g != g_prev:
        qs = q1 - g * (q1 - q_prev) / (g - g_prev)
    else:
        qs = qn
    if qs > 0.0 and qs <= 1.0:
        return qs
    return qn


@njit(cache=True)
def step_row(row, p, f, law, nsub, h, decay, cnew, cold, qtab):
    """Advance one row by ``nsub`` sub-steps of size h under constant force ``f``; returns the status.

    Each sub-step solves q1 = q(x1(q1), v1(q1)), with (x1, v1) from
    :func:`update_given_order`, until |q(x1, v1) - q1| <= Q_TOL (or the change stalls at
    rounding level below Q_NOISE), so the scheme is implicit in q: starting from the
    law at the predicted state (:func:`begin_substep`), with the steps of
    :func:`next_order`. On failure the row is left part-way; the caller restores it.
    """
    st = OK
    gi0 = step_coefs(qtab, row[Q])[3]
    slope = row[QS]
    for sub in range(nsub):
        lt, l1p, i0, xp, vp = begin_substep(row, p, f, h, decay, cnew, cold, gi0, sub == 0)
        q1, st = order(law, p, xp, vp)
        if st != OK:
            q1 = row[Q]
        st = NO_CONVERGENCE
        x1 = v1 = r1 = gi1 = 0.0
        dq_old = math.inf
        q_prev = g_prev = 0.0
        xa = va = ra = ga = 0.0
        for it in range(MAX_ITER):
            x1, v1, r1, gi1 = solve_given_order(row, p, f, h, qtab, lt, l1p, i0, q1)
            if not (math.isfinite(x1) and math.isfinite(v1)):
                st = NON_FINITE
                break
            qn, st = order(law, p, x1, v1)
            if st != OK:
                break
            dq = abs(qn - q1)
            slope = measure_slope(it, q1, qn, q_prev, g_prev, slope)
            if converged(dq, dq_old):
                break
            st = NO_CONVERGENCE
            q_next = next_order(it, q1, qn, q_prev, g_prev, dq_old, slope)
            if it >= 1 and abs(q_next - q1) <= INTERP_DQ:
                ok, xc, vc, rc, gc = secant_accept(law, p, q_next, q1, q_prev, x1, v1, r1, gi1, xa, va, ra, ga)
                if ok:
                    x1, v1, r1, gi1, q1, st = xc, vc, rc, gc, q_next, OK
                    break
            xa, va, ra, ga = x1, v1, r1, gi1
            dq_old = dq
            q_prev = q1
            g_prev = qn - q1
            q1 = q_next
        if st != OK:
            break
        commit_row(row, x1, v1, r1, q1, h)
        row[QS] = slope
        gi0 = gi1
    return st


@njit(cache=True, nogil=True)
def step_batch(state, params, force, law, nsub, h, decay, cnew, cold, qtab, status):
    """Advance every row of ``state`` by ``nsub`` sub-steps of size h under constant ``force``.

    Rows are independent (:func:`step_row`); the function releases the GIL, so disjoint
    row ranges can be stepped from several threads with the same results.
    A row whose step fails (order law off its guide or out of (0, 1], non-finite state,
    no convergence) is restored to its state before the call and ``status`` says why.
    """
    save = np.empty(state.shape[1])
    for i in range(state.shape[0]):
        row = state[i]
        save[:] = row
        st = step_row(row, params[i], force[i], law, nsub, h, decay, cnew, cold, qtab)
        if st != OK:
            row[:] = save
        status[i] = st


# ---------------------------------------------------------------------------- am3 scheme
@njit(cache=True)
def add_interval(row, decay, c1, c2, c3, w1, w2, w3, y1, y2, y3):
    """Phi_j <- decay_j Phi_j + c1_j y1 + c2_j y2 + c3_j y3 and Phi_0 += w1 y1 + w2 y2 + w3 y3.

    Kept free of branches so that the mode loop vectorises (a branch in the same
    function made it five times slower).
    """
    nm = row.shape[0] - PHI
    row[PHI0] += w1 * y1 + w2 * y2 + w3 * y3
    for j in range(nm):
        row[PHI + j] = decay[j] * row[PHI + j] + c1[j] * y1 + c2[j] * y2 + c3[j] * y3


@njit(cache=True)
def am3_setup(row, p, f, h, decay, quad0, quad1, quad2, cnew, cold, qtab):
    """Start an am3 step of row under force f: advance the modes, return the step's constants.

    Returns (c0, xp, vp): the tuple of the order-independent parts of the step (read by
    :func:`am3_solve`) and the state predicted at t + h by Taylor's rule with the
    acceleration at t under the new force and its rate from the last step, whose law
    value starts the order iteration.
    """
    m = p[M]
    k = p[K]
    c = p[C]
    n = row[NS]
    # Move the modes from t_n to t_{n+1}: add [t_{n-1}, t_n] with y quadratic through
    # y_{n-2}, y_{n-1}, y_n (linear on the first interval, n = 1). y' jumps by
    # (F_{n-1} - F_{n-2}) / m at t_{n-1}, so y_{n-2} enters as the value of the branch
    # right of that kink, y_{n-2} - jump h.
    if n >= 2.0:
        ypp = row[YPP] - (row[FP] - row[FPP]) / m * h
        add_interval(row, decay, quad0, quad1, quad2, 5.0 * h / 12.0, 8.0 * h / 12.0, -h / 12.0,
                     row[V] - row[VI], row[YP], ypp)
    elif n >= 1.0:
        add_interval(row, decay, cnew, cold, quad2, 0.5 * h, 0.5 * h, 0.0, row[V] - row[VI], row[YP], 0.0)
    t = row[T]
    x = row[X]
    v = row[V]
    v0 = row[VI]
    q0 = row[Q]
    r0 = row[R]
    gi0 = step_coefs(qtab, q0)[3]
    lt, l1p = time_logs(t, h)
    lt1 = lt + l1p if t > 0.0 else math.log(h)
    s0 = singular_at(t, q0, v0, gi0, lt)
    s1q0 = singular_at(t + h, q0, v0, gi0, lt1)
    is0 = singular_integral(t, h, q0, v0, gi0, lt, l1p)
    g0 = -k * x - c * r0
    acc = (f + g0 - c * s0) / m
    y = v - v0
    if n >= 1.0:
        jump = (f - row[FP]) / m
        vp_ = row[YP] + v0
        w = 5.0 * h / 12.0
        x0 = x + h / 12.0 * (8.0 * v - vp_) + h * h * jump / 12.0
        gp = -k * row[XP] - c * row[RP]
        rest = h / 12.0 * (8.0 * g0 - gp) - c * (is0 - w * s1q0 - h / 12.0 * row[EP])
        jerk = ((row[FP] + g0 - c * s0) - (row[FP] + gp - c * row[SP])) / (m * h)
    else:
        jump = 0.0
        w = 0.5 * h
        x0 = x + 0.5 * h * v
        rest = 0.5 * h * g0 - c * (is0 - w * s1q0)
        jerk = 0.0
    base = m * v + h * f - w * k * x0 + rest
    xp = x + h * v + 0.5 * h * h * acc + h * h * h * jerk / 6.0
    vp = v + h * acc + 0.5 * h * h * jerk
    c0 = (n, t, lt, lt1, v0, y, row[YP], jump, w, x0, base, s0)
    return c0, xp, vp


@njit(cache=True, fastmath=_FMA)
def am3_solve(row, p, h, qtab, c0, q1):
    """Candidate (x1, v1, r1, s1, gi1) at t + h for the new order q1 (after :func:`am3_setup`).

    The step (derivation in :mod:`fracdamp_env.solver`), linear in v1 for a given q1:
    x1 = x0 + w v1 and m v1 = base + w g1 + (q1 terms), with g = -k x - c R~ on the
    Adams-Moulton weights (5, 8, -1) h/12 (trapezoid on the first step), R~ the regular
    part without the exact kink term of the force jump, and the singular part
    integrated exactly at q_n plus its change with q on the same weights.
    """
    n, t, lt, lt1, v0, y, ym1, jump, w, x0, base, s0 = c0
    m = p[M]
    k = p[K]
    c = p[C]
    r, a, ab, gi1, beta1 = step_coefs(qtab, q1)
    hist = history(row, r, a, ab) if q1 < 1.0 else 0.0
    s1 = singular_at(t + h, q1, v0, gi1, lt1)
    if n >= 1.0:
        g4 = beta1 / (3.0 - q1)
        cn = 0.5 * g4 * (5.0 - q1)
        ht = hist + cn * (-v0 - jump * h) + g4 * (1.0 - q1) * ((4.0 - q1) * y - 0.5 * ym1)
        extra = -c * jump * h * h * g4
    else:
        cn = beta1
        ht = hist - beta1 * v0
        extra = 0.0
    v1 = (base - w * c * ht + extra - c * w * s1) / (m + w * (k * w + c * cn))
    x1 = x0 + w * v1
    r1 = ht + cn * v1 + jump * h * beta1
    return x1, v1, r1, s1, gi1


@njit(cache=True)
def am3_commit(row, c0, x1, v1, r1, q1, gi1, f, h):
    """Accept a solved am3 step: shift the previous-step columns, advance t and n."""
    n, t, lt, lt1, v0, y, ym1, jump, w, x0, base, s0 = c0
    row[EP] = s0 - singular_at(t, q1, v0, gi1, lt)
    row[SP] = s0
    row[XP] = row[X]
    row[RP] = row[R]
    row[YPP] = row[YP]
    row[YP] = y
    row[FPP] = row[FP]
    row[FP] = f
    row[T] = t + h
    row[NS] = n + 1.0
    row[X] = x1
    row[V] = v1
    row[R] = r1
    row[Q] = q1


@njit(cache=True)
def step_row_am3(row, p, f, law, nsub, h, decay, quad0, quad1, quad2, cnew, cold, qtab):
    """Advance one row by ``nsub`` am3 steps of size h under constant force ``f``; returns the status.

    Each step solves q1 = q(x1(q1), v1(q1)) as :func:`step_row` does, from the law at
    the predicted state. On failure the row is left part-way; the caller restores it.
    The order iteration repeats that of :func:`step_row` line for line: a shared
    (even IR-inlined) function measured 11 % slower for both schemes.
    """
    st = OK
    slope = row[QS]
    for _ in range(nsub):
        c0, xp, vp = am3_setup(row, p, f, h, decay, quad0, quad1, quad2, cnew, cold, qtab)
        q1, st = order(law, p, xp, vp)
        if st != OK:
            q1 = row[Q]
        st = NO_CONVERGENCE
        x1 = v1 = r1 = gi1 = 0.0
        dq_old = math.inf
        q_prev = g_prev = 0.0
        xa = va = ra = ga = 0.0
        for it in range(MAX_ITER):
            x1, v1, r1, s1, gi1 = am3_solve(row, p, h, qtab, c0, q1)
            if not (math.isfinite(x1) and math.isfinite(v1)):
                st = NON_FINITE
                break
            qn, st = order(law, p, x1, v1)
            if st != OK:
                break
            dq = abs(qn - q1)
            slope = measure_slope(it, q1, qn, q_prev, g_prev, slope)
            if converged(dq, dq_old):
                break
            st = NO_CONVERGENCE
            q_next = next_order(it, q1, qn, q_prev, g_prev, dq_old, slope)
            if it >= 1 and abs(q_next - q1) <= INTERP_DQ:
                ok, xc, vc, rc, gc = secant_accept(law, p, q_next, q1, q_prev, x1, v1, r1, gi1, xa, va, ra, ga)
                if ok:
                    x1, v1, r1, gi1, q1, st = xc, vc, rc, gc, q_next, OK
                    break
            xa, va, ra, ga = x1, v1, r1, gi1
            dq_old = dq
            q_prev = q1
            g_prev = qn - q1
            q1 = q_next
        if st != OK:
            break
        am3_commit(row, c0, x1, v1, r1, q1, gi1, f, h)
        row[QS] = slope
    return st


@njit(cache=True, nogil=True)
def step_batch_am3(state, params, force, law, nsub, h, decay, quad0, quad1, quad2, cnew, cold, qtab, status):
    """:func:`step_batch` with the am3 scheme (:func:`step_row_am3`); same contract."""
    save = np.empty(state.shape[1])
    for i in range(state.shape[0]):
        row = state[i]
        save[:] = row
        st = step_row_am3(row, params[i], force[i], law, nsub, h, decay, quad0, quad1, quad2, cnew, cold, qtab)
        if st != OK:
            row[:] = save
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
