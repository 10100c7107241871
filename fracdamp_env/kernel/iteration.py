"""The order iteration: solving q1 = q(x1(q1), v1(q1)) within a step.

The new order enters the derivative at t_{n+1}, so each step is implicit in q (taking q from
the previous step would make the scheme first order). The iteration starts from the law at a
Taylor-predicted state (error ~1e-7 in q), takes one Newton step with the slope of the map
q -> q(x1(q), v1(q)) measured on the previous step (:func:`measure_slope`), and secant steps
after that (:func:`next_order`), until |q(x1, v1) - q1| <= Q_TOL or the change stalls at
rounding level (:func:`converged`); a last secant correction below INTERP_DQ is applied by
interpolating the step between the two solves (:func:`secant_state`) instead of solving again,
accepted only if the law there agrees to Q_TOL. About two solves per step.

Two drivers use these primitives: the vectorised batch loops of :mod:`.block` (iterates 0 and 1
for a whole block at once) and :func:`solve_order`, the scalar iteration, which every row path
runs — the scalar rows of :mod:`.rows` with either scheme, the rows of a block still iterating
after iterate 1, and the Python path of callable laws (through ``solve_order.py_func`` with a
Python law). A scheme is a pair of functions: ``solve(ctx, q1) -> (x1, v1, r1, gi1)`` (the step
at a trial order, :func:`.trapezoid.solve`, :func:`.am3.solve`) and ``law(lctx, x, v) -> (q,
status)`` (:func:`law_value` for the compiled laws).
"""

from __future__ import annotations

import math

from numba import njit

from ..model.layout import NO_CONVERGENCE, NON_FINITE, OK
from .orders import order_at

_MAX_ITER = 30
Q_TOL = 1e-13
_Q_NOISE = 1e-10  # a contraction that stops shrinking below this is at rounding noise
_SLOPE_MIN_DQ = 1e-10  # first corrections below this are too close to rounding to give a slope
INTERP_DQ = 1e-9  # a last secant correction below this is applied by interpolation, not a new solve


@njit(cache=True, forceinline=True, error_model="numpy")
def converged(dq, dq_old):
    """Stop the q iteration: change below Q_TOL, or stalled at rounding level (< _Q_NOISE)."""
    return dq <= Q_TOL or (dq <= _Q_NOISE and dq >= 0.5 * dq_old)


@njit(cache=True, forceinline=True, error_model="numpy")
def measure_slope(it, q1, qn, q_prev, g_prev, slope):
    """The slope of the map q -> q(x1(q), v1(q)) between iterates 0 and 1 (else ``slope`` unchanged).

    Measured only when the first correction is well above rounding; it changes little
    from one sub-step to the next, so it gives Newton's step for the next sub-step.
    """
    if it == 1 and abs(g_prev) > _SLOPE_MIN_DQ:
        s = 1.0 + (qn - q1 - g_prev) / (q1 - q_prev)
        if abs(s) < 0.5:
            return s
        return 0.0
    return slope


@njit(cache=True, forceinline=True, error_model="numpy")
def secant_state(qc, qb, qa, xb, vb, rb, gb, xa, va, ra, ga):
    """The step's (x1, v1, r1, gi1) at order qc, linear through the solves at qb and qa.

    The step is smooth in q, so for |qc - qb| <= INTERP_DQ after a first correction
    |qb - qa| of ~1e-6 the interpolation error, ~|qc - qb| |qc - qa| times the second
    derivative, is far below rounding: the last secant step costs one law evaluation
    instead of a solve (the result is accepted only if the law there gives qc to Q_TOL).
    """
    w = (qc - qb) / (qb - qa)
    return xb + w * (xb - xa), vb + w * (vb - va), rb + w * (rb - ra), gb + w * (gb - ga)


@njit(cache=True, forceinline=True, error_model="numpy")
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


@njit(cache=True, forceinline=True, error_model="numpy")
def law_value(lctx, x, v):
    """(q, status) of a compiled law, ``lctx`` = (law code, guide half-length, constant order) (:func:`order_at`)."""
    return order_at(lctx[0], lctx[1], lctx[2], x, v)


@njit(inline="always", error_model="numpy")
def solve_order(solve, ctx, law, lctx, it0, q1, q_prev, g_prev, dq_old, prev, slope):
    """The scalar order iteration from iterate ``it0`` at the trial order ``q1``.

    ``solve(ctx, q) -> (x1, v1, r1, gi1)`` is the step at a trial order, ``law(lctx, x, v) ->
    (q, status)`` the order law. A start at iterate 0 passes q_prev = g_prev = 0, dq_old = inf
    and any ``prev``; a continuation (the batch's stragglers, at iterate 2) passes the state
    after the last iterate: the order and law residual g = q(x1, v1) - q1 it had, |g|, and its
    solve ``prev``. Returns (status, q1, (x1, v1, r1, gi1), slope): the accepted order and step,
    or a failure status (the law's, NON_FINITE, or NO_CONVERGENCE after _MAX_ITER iterates).
    """
    sol = prev
    for it in range(it0, _MAX_ITER):
        sol = solve(ctx, q1)
        if not (math.isfinite(sol[0]) and math.isfinite(sol[1])):
            return NON_FINITE, q1, sol, slope
        qn, st = law(lctx, sol[0], sol[1])
        if st != OK:
            return st, q1, sol, slope
        dq = abs(qn - q1)
        slope = measure_slope(it, q1, qn, q_prev, g_prev, slope)
        if converged(dq, dq_old):
            return OK, q1, sol, slope
        q_next = next_order(it, q1, qn, q_prev, g_prev, dq_old, slope)
        if it >= 1 and abs(q_next - q1) <= INTERP_DQ:
            sc = secant_state(q_next, q1, q_prev, sol[0], sol[1], sol[2], sol[3], prev[0], prev[1], prev[2], prev[3])
            qc, stc = law(lctx, sc[0], sc[1])
            if stc == OK and abs(qc - q_next) <= Q_TOL:
                return OK, q_next, sc, slope
        prev = sol
        dq_old = dq
        q_prev = q1
        g_prev = qn - q1
        q1 = q_next
    return NO_CONVERGENCE, q1, sol, slope
