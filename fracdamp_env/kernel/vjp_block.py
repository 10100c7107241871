"""One control interval's vector-Jacobian product for a column-major batch: forward pass, then reverse sweep.

:func:`interval_vjp_block` is :func:`.adjoint.interval_vjp` for many rows at once (the layout of :mod:`.block`):
the forward pass steps all rows one sub-step at a time with the production batch loops (bit-identical to the row
path), keeping per sub-step the scalar columns and two mode sums (:func:`mode_sums`); the reverse sweep runs
:func:`.adjoint_block.substep_vjp_block` (trapezoid) or :func:`.am3_adjoint_block.substep_vjp_block_am3`.
:func:`fracdamp_env.gradients.vjp_arrays` calls it for more than SMALL_BATCH rows.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..layout import OK, PHI, Q
from .adjoint_block import N_WORK, substep_vjp_block
from .am3_adjoint_block import N_WORK_AM3, substep_vjp_block_am3
from .block import step_block_am3, step_block_trapezoid
from .vmath import vexp


@njit(cache=True, nogil=True, error_model="numpy")
def mode_sums(S, du, msum, dmsum, r, n):
    """msum[i] = sum_j r^j Phi_j and dmsum[i] = sum_j j du r^j Phi_j over the modes of column i < n of ``S``, at
    r = e^{q du} of its order q (e^{du/2} at q = 1, where the reverse gives them weight 0); d/dq of the first is
    the second. Horner's rule from the top mode for the polynomial and its derivative (one loop writing two
    arrays, which vectorises), dmsum = du r p'(r). ``r`` is work space (n,)."""
    nm = S.shape[0] - PHI
    q_ = S[Q]
    top = S[PHI + nm - 1]
    for i in range(n):
        q = q_[i]
        r[i] = vexp((q if q < 1.0 else 0.5) * du)
        msum[i] = top[i]
        dmsum[i] = 0.0
    for j in range(nm - 2, -1, -1):
        ph_ = S[PHI + j]
        for i in range(n):
            dmsum[i] = dmsum[i] * r[i] + msum[i]
            msum[i] = msum[i] * r[i] + ph_[i]
    for i in range(n):
        dmsum[i] *= du * r[i]


@njit(cache=True, nogil=True, error_model="numpy")
def interval_vjp_block(S, P, force, law, nsub, h, u0, du, nodes, cot, lam, lpar, lf, status, after, n, am3):
    """Forward and reverse mode of one control interval for rows 0:n of a column-major batch.

    ``S`` (ncols, stride) holds the rows before the interval and is stepped in place (the rows after it; a row
    that failed keeps its state and gets ``status`` != OK); ``cot`` (ncols, n) is the cotangent of the rows after
    it. Out: ``lam`` (ncols, n) the cotangent of the rows before, ``lpar`` (5, n), ``lf`` (n,) (zeroed here) and
    ``after`` (ncols, n). Failed rows come back NaN in ``lam``, ``lpar``, ``lf``. The forward pass keeps, per
    sub-step, the scalar columns and the two mode sums the reverse needs (:func:`mode_sums`), not the modes.
    ``am3`` selects the scheme (:func:`.block.step_block_am3` and :func:`.am3_adjoint_block.substep_vjp_block_am3`).
    """
    traj = np.empty((nsub + 1, PHI, n))
    ms = np.empty((nsub, n))
    dms = np.empty((nsub, n))
    rr = np.empty(n)
    st = np.zeros(S.shape[1], dtype=np.int64)
    for i in range(n):
        status[i] = OK
    traj[0] = S[:PHI, :n]
    for s in range(nsub):
        if am3:
            step_block_am3(S, P, force, law, 1, h, nodes, st, 0, n)
        else:
            step_block_trapezoid(S, P, force, law, 1, h, nodes, st, 0, n)
        for i in range(n):
            if st[i] != OK and status[i] == OK:
                status[i] = st[i]
        traj[s + 1] = S[:PHI, :n]
        mode_sums(S, du, ms[s], dms[s], rr, n)
    after[:, :] = S[:, :n]
    lam[:, :] = cot
    lpar[:, :] = 0.0
    lf[:] = 0.0
    w = np.empty((N_WORK_AM3 if am3 else N_WORK, n))
    for s in range(nsub - 1, -1, -1):
        if am3:
            substep_vjp_block_am3(traj[s], traj[s + 1], ms[s], dms[s], P, law, h, u0, du, nodes, lam, lpar, lf, n, w)
        else:
            substep_vjp_block(traj[s], traj[s + 1], ms[s], dms[s], P, law, h, u0, du, nodes, lam, lpar, lf, n, w)
    for i in range(n):
        if status[i] != OK:
            lam[:, i] = np.nan
            lpar[:, i] = np.nan
            lf[i] = np.nan
            after[:, i] = np.nan
