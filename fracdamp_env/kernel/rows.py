"""Row-by-row drivers: one oscillator at a time, in scalars.

:func:`scalar_row_trapezoid` and :func:`scalar_row_am3` advance one state row by ``nsub`` steps of
their scheme, solving each step's order with the scalar iteration :func:`.iteration.solve_order`.
Their callers:

* :func:`scalar_columns_trapezoid`, :func:`scalar_columns_am3`: rows lo:hi of the column-major
  storage of :class:`fracdamp_env.BatchSolver` (the single env: one row); the vectorised loops
  of :mod:`.block` would cost about 15 us per call whatever the block size, so blocks of at most
  :data:`SMALL_BATCH` rows take this path. The results are bit-identical to the batch loops: the
  same functions in the same order (tests/solver/test_solver.py);
* :func:`scalar_rows_trapezoid`, :func:`scalar_rows_am3`: a row-major batch (the controllers of ``agents/``);
* :func:`reset_rows`, :func:`derivative`: resets and D^q x.

``nodes`` is the bundle of the memory nodes' arrays, :attr:`fracdamp_env.solver.memory.MemoryNodes.arrays`:
(decay, coef_new, coef_old, quad0, quad1, quad2, qpar).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..model.layout import NODE_QPAR, OK, QC, QS, VI, XI, L, Q, R, T, V, X
from . import am3, trapezoid
from .iteration import law_value, solve_order
from .orders import order
from .special import caputo_derivative, order_coefs


@njit(cache=True, forceinline=True)
def copy_into(dst, src):
    """dst[i] = src[i] for every i of the 1-D ``src``, element by element: a slice assignment of an array would
    compile numba's shape check with its formatted message (seconds of numba's string machinery, cold)."""
    for i in range(src.shape[0]):
        dst[i] = src[i]


SMALL_BATCH = 3
"""Blocks of at most this many rows are stepped row by row (about 5 us per row and step): the batch
loops of :mod:`.block` cost about 15 us per call at any block size (measured: 16 us for 1 row, 25 us
for 8, 1.2 us per row at 1024), of which about 3.5 us per sub-step."""


@njit(inline="always", error_model="numpy")
def _step_row(begin, solve, commit, row, p, f, law, nsub, h, nodes):
    """Advance one row by ``nsub`` steps of the scheme given as its three functions (see :mod:`.trapezoid`).

    Each step: ``begin`` (modes moved, the predicted state), the law there as the first trial
    order, :func:`.iteration.solve_order`, ``commit``. (The Python path of callable laws,
    :func:`fracdamp_env.solver.python_law.step_row`, runs the same loop with a Python law.)
    """
    qpar = nodes[NODE_QPAR]
    lctx = (law, p[L], p[QC])
    gi0 = order_coefs(qpar[0], qpar[1], qpar[2], row[Q])[3]
    slope = row[QS]
    st = OK
    for sub in range(nsub):
        ctx, xp, vp = begin(row, p, f, h, nodes, gi0, sub == 0)
        qn, lst = law_value(lctx, xp, vp)
        q1 = qn if lst == OK else row[Q]
        st, q1, sol, slope = solve_order(solve, ctx, law_value, lctx, 0, q1, 0.0, 0.0, math.inf,
                                         (0.0, 0.0, 0.0, 0.0), slope)
        if st != OK:
            return st
        commit(ctx, sol, q1, f, h)
        row[QS] = slope
        gi0 = sol[3]
    return st


@njit(cache=True, error_model="numpy")
def scalar_row_trapezoid(row, p, f, law, nsub, h, nodes):
    """Advance one state ``row`` (parameter row ``p``) by ``nsub`` trapezoidal sub-steps of size h under
    the force f. Returns the status; on failure the row is left part-way and the caller restores it."""
    return _step_row(trapezoid.begin, trapezoid.solve, trapezoid.commit, row, p, f, law, nsub, h, nodes)


@njit(cache=True, error_model="numpy")
def scalar_row_am3(row, p, f, law, nsub, h, nodes):
    """:func:`scalar_row_trapezoid` with the am3 scheme."""
    return _step_row(am3.begin, am3.solve, am3.commit, row, p, f, law, nsub, h, nodes)


@njit(inline="always", error_model="numpy")
def step_columns(step_one, S, P, force, law, nsub, h, nodes, status, lo, hi):
    """Columns lo:hi of S through ``step_one`` (:func:`scalar_row_trapezoid` or :func:`scalar_row_am3`) on a copy of
    each (the failed ones are left as they were): the row path of a column-major batch, inlined into the entry
    points that step one (:func:`scalar_columns_trapezoid`, the env's step)."""
    nc = S.shape[0]
    npar = P.shape[0]
    row = np.empty(nc)
    p = np.empty(npar)
    for i in range(lo, hi):
        for c in range(nc):
            row[c] = S[c, i]
        for c in range(npar):
            p[c] = P[c, i]
        st = step_one(row, p, force[i], law, nsub, h, nodes)
        status[i] = st
        if st == OK:
            for c in range(nc):
                S[c, i] = row[c]


@njit(cache=True, nogil=True, error_model="numpy")
def scalar_columns_trapezoid(S, P, force, law, nsub, h, nodes, status, lo, hi):
    """Rows lo:hi of a column-major batch (S: state, P: parameters, one column per row) by ``nsub``
    trapezoidal sub-steps, one row at a time; a failed row keeps its state, ``status`` says why."""
    step_columns(scalar_row_trapezoid, S, P, force, law, nsub, h, nodes, status, lo, hi)


@njit(cache=True, nogil=True, error_model="numpy")
def scalar_columns_am3(S, P, force, law, nsub, h, nodes, status, lo, hi):
    """:func:`scalar_columns_trapezoid` with the am3 scheme."""
    step_columns(scalar_row_am3, S, P, force, law, nsub, h, nodes, status, lo, hi)


@njit(inline="always", error_model="numpy")
def _step_batch(step_one, state, params, force, law, nsub, h, nodes, status):
    save = np.empty(state.shape[1])
    for i in range(state.shape[0]):
        row = state[i]
        copy_into(save, row)
        st = step_one(row, params[i], force[i], law, nsub, h, nodes)
        if st != OK:
            copy_into(row, save)
        status[i] = st


@njit(cache=True, nogil=True, error_model="numpy")
def scalar_rows_trapezoid(state, params, force, law, nsub, h, nodes, status):
    """A row-major batch (state (N, N_SCALARS + J), params (N, N_PARAMS)) by ``nsub`` trapezoidal
    sub-steps; a failed row keeps its state and ``status`` says why (the controllers of ``agents/``,
    which step small batches of their own)."""
    _step_batch(scalar_row_trapezoid, state, params, force, law, nsub, h, nodes, status)


@njit(cache=True, nogil=True, error_model="numpy")
def scalar_rows_am3(state, params, force, law, nsub, h, nodes, status):
    """:func:`scalar_rows_trapezoid` with the am3 scheme."""
    _step_batch(scalar_row_am3, state, params, force, law, nsub, h, nodes, status)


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


@njit(cache=True, error_model="numpy")
def derivative(state, qpar, out):
    """D^q x at the current time for every row (:func:`.special.caputo_derivative`)."""
    for i in range(state.shape[0]):
        out[i] = caputo_derivative(state[i, T], state[i, Q], state[i, VI], state[i, R], qpar)

