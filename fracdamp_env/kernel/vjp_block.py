"""One control interval's vector-Jacobian product in the batch layout: forward pass, then reverse sweep.

:func:`interval_vjp_block` is :func:`.adjoint.interval_vjp` for many rows at once (the layout of :mod:`.block`):
the forward pass steps all rows one sub-step at a time with the production batch loops (bit-identical to the row
path), keeping per sub-step the scalar columns and two mode sums (:func:`mode_sums`); the reverse sweep runs
:func:`.adjoint_block.substep_vjp_block` (trapezoid) or :func:`.am3_adjoint_block.substep_vjp_block_am3`.
:func:`fracdamp_env.gradients.vjp.vjp_arrays` calls it for more than SMALL_BATCH rows.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..model.layout import OK, PHI, Q
from .adjoint_block import substep_vjp_block
from .am3_adjoint_block import N_WORK_AM3, substep_vjp_block_am3
from .block import vector_columns_am3, vector_columns_trapezoid
from .options import scheme_njit
from .vmath import vexp


@njit(cache=True, nogil=True, error_model="numpy")
def mode_sums(S, du, msum, dmsum, r, n):
    """msum[i] = sum_j r^j Phi_j and dmsum[i] = sum_j j du r^j Phi_j over the modes of column i < n of ``S``, at
    r = e^{q du} of its order q (e^{du/2} at q = 1, where the reverse gives them weight 0); d/dq of the first is
    the second. Horner's rule from the top mode for the polynomial and its derivative (one loop writing two
    arrays, which vectorises), dmsum = du r p'(r). ``r`` (n,) receives r, which the reverse sub-step reuses."""
    nm = S.shape[0] - PHI
    q_ = S[Q, :n]
    top = S[PHI + nm - 1, :n]
    for i in range(n):
        q = q_[i]
        r[i] = vexp((q if q < 1.0 else 0.5) * du)
        msum[i] = top[i]
        dmsum[i] = 0.0
    for j in range(nm - 2, -1, -1):
        ph_ = S[PHI + j, :n]
        for i in range(n):
            dmsum[i] = dmsum[i] * r[i] + msum[i]
            msum[i] = msum[i] * r[i] + ph_[i]
    for i in range(n):
        dmsum[i] *= du * r[i]


@njit(cache=True, nogil=True)
def _to_columns(rows, cols, n):
    """cols[c, i] = rows[i, c] for i < n: a row-major (n, ncols) block into column-major storage, in tiles."""
    nc = rows.shape[1]
    for i0 in range(0, n, 64):
        i1 = min(i0 + 64, n)
        for c in range(nc):
            for i in range(i0, i1):
                cols[c, i] = rows[i, c]


@njit(cache=True, nogil=True)
def _copy_columns(src, dst, n):
    """dst[c, i] = src[c, i] for i < n: column-major (ncols, >= n) into the padded column-major work array."""
    for c in range(src.shape[0]):
        d = dst[c]
        s = src[c]
        for i in range(n):
            d[i] = s[i]


@njit(cache=True, nogil=True)
def _to_rows(cols, rows, n):
    """rows[i, c] = cols[c, i] for i < n (:func:`_to_columns` back), in tiles."""
    nc = rows.shape[1]
    for i0 in range(0, n, 64):
        i1 = min(i0 + 64, n)
        for i in range(i0, i1):
            for c in range(nc):
                rows[i, c] = cols[c, i]


def workspace(n: int, ncols: int, nsub: int, stride: int) -> tuple:
    """Fresh work arrays of :func:`interval_vjp_block` for n rows:
    (S, P, F, traj, ms, dms, w, lam, lpar, rr, st, pg)."""
    return (np.zeros((ncols, stride)), np.zeros((5, stride)), np.zeros(stride), np.empty((nsub + 1, PHI, n)),
            np.empty((nsub, n)), np.empty((nsub, n)), np.empty((N_WORK_AM3, n)), np.empty((ncols, n)),
            np.empty((5, n)), np.empty((nsub, n)), np.zeros(stride, dtype=np.int64), np.empty((2, n)))


def _driver(am3):
    """:func:`interval_vjp_block` for one scheme. ``am3`` is a constant of the driver (a closure variable, as in
    :func:`.block._scheme_stages`), so numba drops the other scheme's branches before typing: a scheme compiles
    only its own batch loops and reverse sweep (both, behind a runtime flag, cost about 2 min cold)."""

    @scheme_njit(am3, cache=True, nogil=True, error_model="numpy")
    def interval_vjp(state_cols, param_cols, forces, law, nsub, h, u0, du, nodes, cot, out_state, out_par, out_force,
                     status, after, work):
        """:func:`interval_vjp_block` of this driver's scheme (its arguments less ``am3``)."""
        S, P, F, traj, ms, dms, w, lam, lpar, rr, st, pg = work
        n = state_cols.shape[1]
        _copy_columns(state_cols, S, n)
        _copy_columns(param_cols, P, n)
        _to_columns(cot, lam, n)
        for i in range(n):
            F[i] = forces[i]
            status[i] = OK
            st[i] = OK
            out_force[i] = 0.0
        for c in range(5):
            for i in range(n):
                lpar[c, i] = 0.0
        _copy_columns(S[:PHI], traj[0], n)  # loops, not a slice assignment (numba's formatted shape check)
        # int64 values, not the literals 1 and 0: numba compiles a call with a literal argument as a separate
        # specialisation, here a second copy of the whole batch loop (about 45 s cold per scheme)
        one, zero = np.int64(1), np.int64(0)
        for s in range(nsub):
            if am3:
                vector_columns_am3(S, P, F, law, one, h, nodes, st, zero, n)
            else:
                vector_columns_trapezoid(S, P, F, law, one, h, nodes, st, zero, n)
            for i in range(n):
                if st[i] != OK and status[i] == OK:
                    status[i] = st[i]
            _copy_columns(S[:PHI], traj[s + 1], n)
            mode_sums(S, du, ms[s], dms[s], rr[s], n)
        _to_rows(S, after, n)
        # each reverse sub-step leaves in pg the special functions of its old order, the next one's new order
        for s in range(nsub - 1, -1, -1):
            have = s < nsub - 1
            if am3:
                substep_vjp_block_am3(traj[s], traj[s + 1], ms[s], dms[s], rr[s], pg, have, P, law, h, u0, du, nodes,
                                      lam, lpar, out_force, n, w)
            else:
                substep_vjp_block(traj[s], traj[s + 1], ms[s], dms[s], rr[s], pg, have, P, law, h, u0, du, nodes, lam,
                                  lpar, out_force, n, w)
        _to_rows(lam, out_state, n)
        _to_rows(lpar, out_par, n)
        for i in range(n):
            if status[i] != OK:
                out_state[i, :] = np.nan
                out_par[i, :] = np.nan
                out_force[i] = np.nan
                after[i, :] = np.nan

    return interval_vjp


_interval_vjp_block_trapezoid = _driver(False)
_interval_vjp_block_am3 = _driver(True)


def interval_vjp_block(state_cols, param_cols, forces, law, nsub, h, u0, du, nodes, cot, out_state, out_par, out_force,
                       status, after, am3, work):
    """Forward and reverse mode of one control interval for n rows given column-major: ``state_cols`` (ncols, n)
    the rows before it, ``param_cols`` (5, n) their parameters (C-contiguous: the solver's own column storage
    copies into them row by row, where a row-major copy would transpose twice).

    ``forces`` (n,), ``cot`` (n, ncols) the cotangent of the rows after it. Out (row-major):
    ``out_state`` the cotangent of the rows before, ``out_par`` (n, 5), ``out_force`` (n,), ``after`` the rows
    after the interval and ``status`` (NaN rows where a row failed). ``work`` is :func:`workspace`'s tuple for
    these sizes (reused by the caller across calls: a fresh 3 MB ``traj`` costs its page faults each time).
    The rows are moved to the column-major layout of :mod:`.block`; the forward pass keeps, per sub-step, the
    scalar columns and the two mode sums the reverse needs (:func:`mode_sums`), not the modes. ``am3`` selects
    the scheme's compiled driver (:func:`.block.vector_columns_am3` and
    :func:`.am3_adjoint_block.substep_vjp_block_am3`,
    or the trapezoid's).
    """
    fn = _interval_vjp_block_am3 if am3 else _interval_vjp_block_trapezoid
    fn(state_cols, param_cols, forces, law, nsub, h, u0, du, nodes, cot, out_state, out_par, out_force, status, after,
       work)
