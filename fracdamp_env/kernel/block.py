"""The vectorised batch driver: a block of rows of the column-major storage, each stage one loop over rows.

:func:`vector_columns_trapezoid` and :func:`vector_columns_am3` advance rows lo:hi of a column-major
batch (``S``: the state with one column per oscillator, the layout of :mod:`fracdamp_env.model.layout`
down the first axis; ``P`` the parameters likewise) by ``nsub`` steps. Every stage of a step is a
loop over the block's rows, free of calls and (mostly) of branches, so that LLVM vectorises it
with the routines of :mod:`.vmath`:

1. ``predict``: the order-independent start of the step and the law at the predicted state;
2. ``iterate0``: the memory modes moved to t_{n+1} in the pass of the solve at that order,
   then Newton's step (:mod:`.iteration`);
3. ``iterate1``: the solve at the corrected order, the slope, the secant step and its
   interpolated state; then every row's result is picked (iterate 0, iterate 1 or interpolated);
4. ``stragglers``: the few rows per thousand still iterating continue one by one with the
   scalar iteration :func:`.iteration.solve_order`;
5. ``commit``: the accepted step is stored.

The stages are made by :func:`_scheme_stages` once per scheme (``_predict_trapezoid``,
``_predict_am3``, ...), each compiled on its own. The two schemes differ only in the functions of
:mod:`.trapezoid` and :mod:`.am3` that their stages call. A row's result does not depend on the
other rows nor on where it sits in the block, and equals the row-by-row path of :mod:`.rows` bit
for bit. A row whose step fails (order law off its guide or
out of (0, 1], non-finite state, no convergence) is restored to its state before the call and
``status`` says why. The GIL is released, so disjoint blocks can be stepped from several threads
(:mod:`.threads`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..model.layout import NODE_QPAR, NON_FINITE, OK
from . import am3 as am3_scheme
from . import trapezoid
from .block_work import (
    B_C,
    B_EP,
    B_F,
    B_FP,
    B_FPP,
    B_GL,
    B_K,
    B_M,
    B_NS,
    B_P0,
    B_Q,
    B_QC,
    B_QS,
    B_R,
    B_RP,
    B_SP,
    B_T,
    B_V,
    B_VI,
    B_X,
    B_XP,
    B_YP,
    B_YPP,
    I_LIVE,
    I_LSTAT,
    I_STAT,
    W_BASE,
    W_DQO,
    W_G1,
    W_GA,
    W_GC,
    W_GI0,
    W_GPV,
    W_GS,
    W_I0,
    W_JUMP,
    W_L1P,
    W_LT,
    W_LT1,
    W_Q1,
    W_QC,
    W_QN,
    W_QNX,
    W_QPV,
    W_R1,
    W_RA,
    W_RC,
    W_RS,
    W_S0,
    W_SLOPE,
    W_V1,
    W_VA,
    W_VC,
    W_VS,
    W_WW,
    W_X0,
    W_X1,
    W_XA,
    W_XC,
    W_XS,
    W_Y3,
    W_YN,
    select_rows,
    soa_pad,
    solve_rows,
    views,
)
from .iteration import INTERP_DQ, Q_TOL, converged, law_value, measure_slope, next_order, secant_state, solve_order
from .options import NO_REFCOUNT, scheme_njit
from .orders import law_rows
from .special import order_coefs, singular_at


@njit(cache=True, nogil=True, error_model="numpy")
def _straggler_trapezoid(ctx, lctx, q1, qb, gb, prev, slope):
    """The scalar iteration from iterate 2 for one row of a trapezoidal block (compiled on its own: it is
    reached by a few rows per thousand, and kept out of the batch loops' function it compiles faster)."""
    return solve_order(trapezoid.solve, ctx, law_value, lctx, 2, q1, qb, gb, abs(gb), prev, slope)


@njit(cache=True, nogil=True, error_model="numpy")
def _straggler_am3(ctx, lctx, q1, qb, gb, prev, slope):
    """:func:`_straggler_trapezoid` for an am3 block."""
    return solve_order(am3_scheme.solve, ctx, law_value, lctx, 2, q1, qb, gb, abs(gb), prev, slope)


def _scheme_stages(am3):
    """The five stages of a step for one scheme: (predict, iterate0, iterate1, stragglers, commit).

    ``am3`` is a constant of each stage (a closure variable), so numba drops the other scheme's
    branches before inlining and typing them: a scheme compiles only its own code and only its
    own straggler function (15 s against 22 s for the trapezoid's batch loops, cold).
    """

    @scheme_njit(am3, **NO_REFCOUNT)
    def predict(B, W, I, law, n, h, lh, first, qpar):
        """Stage 1: the start of the step (:func:`.trapezoid.predict` or :func:`.am3.am3_singular` and
        :func:`.am3.am3_start`) and the law at the predicted state, the first trial order."""
        t_, x_, v_, vi_, yp_, r_, q_ = B[B_T], B[B_X], B[B_V], B[B_VI], B[B_YP], B[B_R], B[B_Q]
        m_, k_, c_, f_ = B[B_M], B[B_K], B[B_C], B[B_F]
        lt_, l1p_, i0_, gi0_, xs_, vs_, yn_ = W[W_LT], W[W_L1P], W[W_I0], W[W_GI0], W[W_XS], W[W_VS], W[W_YN]
        qn_, q1_ = W[W_QN], W[W_Q1]
        live, stat, lstat = I[I_LIVE], I[I_STAT], I[I_LSTAT]
        if am3:
            lt1_, jump_, ww_, x0_, base_, s0_ = W[W_LT1], W[W_JUMP], W[W_WW], W[W_X0], W[W_BASE], W[W_S0]
            du, u0, lq = qpar[0], qpar[1], qpar[2]
            for i in range(n):
                gi0_[i] = order_coefs(du, u0, lq, q_[i])[3]
            # two loops: one that writes ten arrays does not vectorise (LLVM's alias checks)
            for i in range(n):  # S(t, q_n), S(t + h, q_n) into x0_, its integral into base_
                lt_[i], lt1_[i], s0_[i], x0_[i], base_[i] = am3_scheme.am3_singular(t_[i], q_[i], vi_[i], gi0_[i], h,
                                                                                    lh)
                yn_[i] = v_[i] - vi_[i]
            ns_, xp_, rp_, sp_, ep_, fp_ = B[B_NS], B[B_XP], B[B_RP], B[B_SP], B[B_EP], B[B_FP]
            for i in range(n):
                jump_[i], ww_[i], x0_[i], base_[i], xs_[i], vs_[i] = am3_scheme.am3_start(
                    ns_[i], x_[i], v_[i], vi_[i], r_[i], yp_[i], xp_[i], rp_[i], sp_[i], ep_[i], fp_[i], f_[i],
                    m_[i], k_[i], c_[i], h, s0_[i], x0_[i], base_[i])
        else:
            for i in range(n):
                lt_[i], l1p_[i], i0_[i], xs_[i], vs_[i] = trapezoid.predict(t_[i], x_[i], v_[i], vi_[i], yp_[i], r_[i],
                                                                            q_[i], gi0_[i], f_[i], m_[i], k_[i], c_[i],
                                                                            h, lh, first)
                yn_[i] = v_[i] - vi_[i]
        law_rows(law, B[B_GL], B[B_QC], xs_, vs_, qn_, lstat, n)
        for i in range(n):
            q1_[i] = qn_[i] if lstat[i] == OK else q_[i]
            live[i] = 1 if stat[i] == OK else 0


    @scheme_njit(am3, **NO_REFCOUNT)
    def iterate0(S, lo, B, W, I, law, n, h, lh, nodes):
        """Stage 2: move the modes from t_n to t_{n+1} (add [t_{n-1}, t_n]) in the pass of the solve at the
        first trial order, then Newton's step. live: 0 failed (or failed before), 1 iterating, 2 converged."""
        yn_, yp_, p0_ = W[W_YN], B[B_YP], B[B_P0]
        xa_, va_, ra_, ga_ = W[W_XA], W[W_VA], W[W_RA], W[W_GA]
        q1_, qn_, dqo_, qpv_, gpv_, slope_ = W[W_Q1], W[W_QN], W[W_DQO], W[W_QPV], W[W_GPV], W[W_SLOPE]
        live, stat, lstat = I[I_LIVE], I[I_STAT], I[I_LSTAT]
        if am3:
            ns_, m_, ypp_, fp_, fpp_, y3_ = B[B_NS], B[B_M], B[B_YPP], B[B_FP], B[B_FPP], W[W_Y3]
            for i in range(n):
                y3, w1, w2, w3 = am3_scheme.am3_interval(ns_[i], m_[i], h, yn_[i], yp_[i], ypp_[i], fp_[i], fpp_[i])
                y3_[i] = y3
                p0_[i] += w1 * yn_[i] + w2 * yp_[i] + w3 * y3
        else:
            for i in range(n):
                p0_[i] += 0.5 * h * (yn_[i] + yp_[i])
        solve_rows(S, lo, n, h, lh, W, B, (xa_, va_, ra_, ga_), True, nodes, am3)
        law_rows(law, B[B_GL], B[B_QC], xa_, va_, qn_, lstat, n)
        for i in range(n):
            alive = live[i] != 0
            q1 = q1_[i]
            qn = qn_[i]
            code = lstat[i] if (math.isfinite(xa_[i]) and math.isfinite(va_[i])) else NON_FINITE
            stat[i] = code if (alive and code != OK) else stat[i]
            dq = abs(qn - q1)
            ok = alive and code == OK
            go = ok and not converged(dq, math.inf)
            live[i] = 1 if go else (2 if ok else 0)
            dqo_[i] = dq
            qpv_[i] = q1
            gpv_[i] = qn - q1
            q1_[i] = next_order(0, q1, qn, 0.0, 0.0, math.inf, slope_[i]) if go else q1


    @scheme_njit(am3, **NO_REFCOUNT)
    def iterate1(S, lo, B, W, I, law, n, h, lh, nodes):
        """Stage 3: the solve at the corrected order, the slope, the secant step and its interpolated state; then
        the result of every row: iterate 0 (converged there), iterate 1 (converged), the interpolated state (the
        law there agrees), else the row goes on iterating (live = 1)."""
        xs_, vs_, rs_, gs_ = W[W_XS], W[W_VS], W[W_RS], W[W_GS]
        xa_, va_, ra_, ga_ = W[W_XA], W[W_VA], W[W_RA], W[W_GA]
        xc_, vc_, rc_, gc_ = W[W_XC], W[W_VC], W[W_RC], W[W_GC]
        q1_, qn_, dqo_, qpv_, gpv_, slope_ = W[W_Q1], W[W_QN], W[W_DQO], W[W_QPV], W[W_GPV], W[W_SLOPE]
        qc2_, qnx_ = W[W_QC], W[W_QNX]
        live, stat, lstat, cstat, conv, pick = I
        solve_rows(S, lo, n, h, lh, W, B, (xs_, vs_, rs_, gs_), False, nodes, am3)
        law_rows(law, B[B_GL], B[B_QC], xs_, vs_, qn_, lstat, n)
        for i in range(n):
            lv = live[i]
            alive = lv == 1
            q1 = q1_[i]
            qn = qn_[i]
            code = lstat[i] if (math.isfinite(xs_[i]) and math.isfinite(vs_[i])) else NON_FINITE
            stat[i] = code if (alive and code != OK) else stat[i]
            ok = alive and code == OK
            live[i] = (1 if ok else 0) if alive else lv
            q_prev = qpv_[i]
            g_prev = gpv_[i]
            dq_old = dqo_[i]
            slope = measure_slope(1, q1, qn, q_prev, g_prev, slope_[i])
            slope_[i] = slope if ok else slope_[i]
            conv[i] = 1 if converged(abs(qn - q1), dq_old) else 0
            qnx_[i] = next_order(1, q1, qn, q_prev, g_prev, dq_old, slope)
        for i in range(n):
            xc_[i], vc_[i], rc_[i], gc_[i] = secant_state(qnx_[i], q1_[i], qpv_[i], xs_[i], vs_[i], rs_[i], gs_[i],
                                                          xa_[i], va_[i], ra_[i], ga_[i])
        law_rows(law, B[B_GL], B[B_QC], xc_, vc_, qc2_, cstat, n)
        for i in range(n):
            lv = live[i]
            q1 = q1_[i]
            qnx = qnx_[i]
            more = lv == 1 and conv[i] == 0
            use_c = more and abs(qnx - q1) <= INTERP_DQ and cstat[i] == OK and abs(qc2_[i] - qnx) <= Q_TOL
            pick[i] = 1 if lv == 2 else (2 if use_c else 0)
            q1_[i] = qnx if use_c else q1
            live[i] = 1 if (more and not use_c) else 0
        select_rows(pick, xs_, xa_, xc_, W[W_X1], n)
        select_rows(pick, vs_, va_, vc_, W[W_V1], n)
        select_rows(pick, rs_, ra_, rc_, W[W_R1], n)
        select_rows(pick, gs_, ga_, gc_, W[W_G1], n)


    @scheme_njit(am3, **NO_REFCOUNT)
    def stragglers(S, P, lo, B, W, I, law, n, h, lh, nodes):
        """Stage 4: the rows still iterating (a few per thousand), one at a time from iterate 2 with the scalar
        iteration, continuing from the solves at iterates 1 (xs_ ...) and 0."""
        live, stat = I[I_LIVE], I[I_STAT]
        qpar = nodes[NODE_QPAR]
        for i in range(n):
            if live[i] == 0:
                continue
            col = S[:, lo + i]
            q1 = W[W_Q1][i]
            prev = (W[W_XS][i], W[W_VS][i], W[W_RS][i], W[W_GS][i])
            g = W[W_QN][i] - q1
            lctx = (law, B[B_GL][i], B[B_QC][i])
            if am3:
                c0 = (B[B_NS][i], B[B_T][i], W[W_LT][i], W[W_LT1][i], B[B_VI][i], B[B_V][i] - B[B_VI][i],
                      B[B_YP][i], W[W_JUMP][i], W[W_WW][i], W[W_X0][i], W[W_BASE][i], W[W_S0][i])
                st, q1, sol, slope = _straggler_am3((col, P[:, lo + i], h, qpar, c0), lctx, W[W_QNX][i], q1, g, prev,
                                                    W[W_SLOPE][i])
            else:
                ctx = (col, B[B_M][i], B[B_K][i], B[B_C][i], h, lh, B[B_F][i], W[W_LT][i], W[W_L1P][i],
                       W[W_I0][i], qpar)
                st, q1, sol, slope = _straggler_trapezoid(ctx, lctx, W[W_QNX][i], q1, g, prev, W[W_SLOPE][i])
            W[W_X1][i], W[W_V1][i], W[W_R1][i], W[W_G1][i] = sol
            W[W_Q1][i] = q1
            W[W_SLOPE][i] = slope
            if stat[i] == OK:
                stat[i] = st
            live[i] = 0


    @scheme_njit(am3, **NO_REFCOUNT)
    def commit(B, W, I, n, h):
        """Stage 5: accept the solved step: shift y, advance t and store the new state (with am3 also shift the
        previous-step columns, :func:`.am3.am3_commit`)."""
        stat = I[I_STAT]
        t_, x_, v_, vi_, yp_, r_, q_, qs_ = B[B_T], B[B_X], B[B_V], B[B_VI], B[B_YP], B[B_R], B[B_Q], B[B_QS]
        q1_, g1_ = W[W_Q1], W[W_G1]
        if am3:
            y3_, s0_, lt_ = W[W_Y3], W[W_S0], W[W_LT]
            ns_, xp_, rp_, sp_, ep_, fp_, fpp_, ypp_, f_ = (B[B_NS], B[B_XP], B[B_RP], B[B_SP], B[B_EP], B[B_FP],
                                                          B[B_FPP], B[B_YPP], B[B_F])
            for i in range(n):  # E_n into y3_ (free after the mode update), in a loop without branches
                y3_[i] = s0_[i] - singular_at(t_[i], q1_[i], vi_[i], g1_[i], lt_[i])
            for i in range(n):
                if stat[i] == OK:
                    ep_[i] = y3_[i]
                    sp_[i] = s0_[i]
                    xp_[i] = x_[i]
                    rp_[i] = r_[i]
                    ypp_[i] = yp_[i]
                    fpp_[i] = fp_[i]
                    fp_[i] = f_[i]
                    ns_[i] += 1.0
        x1_, v1_, r1_, slope_, gi0_ = W[W_X1], W[W_V1], W[W_R1], W[W_SLOPE], W[W_GI0]
        for i in range(n):
            if stat[i] == OK:
                yp_[i] = v_[i] - vi_[i]
                t_[i] += h
                x_[i] = x1_[i]
                v_[i] = v1_[i]
                r_[i] = r1_[i]
                q_[i] = q1_[i]
                qs_[i] = slope_[i]
                gi0_[i] = g1_[i]

    return predict, iterate0, iterate1, stragglers, commit


_predict_trapezoid, _iterate0_trapezoid, _iterate1_trapezoid, _stragglers_trapezoid, _commit_trapezoid = (
    _scheme_stages(False))
_predict_am3, _iterate0_am3, _iterate1_am3, _stragglers_am3, _commit_am3 = _scheme_stages(True)


@njit(inline="always", error_model="numpy")
def step_block(S, P, force, law, nsub, h, nodes, status, lo, hi, am3):
    """The batch loops for rows lo:hi (see the module docstring), inlined into the entry points that step a block
    (:func:`vector_columns_trapezoid`, the env's step); ``am3`` must be a constant there."""
    n = hi - lo
    nc = S.shape[0]
    # separate arrays, not rows of one 2-D array: LLVM then vectorises the loops that
    # write several of them (rows of one array it cannot tell apart)
    stride = soa_pad(n)
    sa = stride if am3 else 0
    W = (np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride),
         np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride),
         np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride),
         np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride),
         np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride),
         np.empty(stride), np.empty(stride), np.empty(stride), np.empty(stride), np.empty(sa), np.empty(sa),
         np.empty(sa), np.empty(sa), np.empty(sa), np.empty(sa), np.empty(sa))
    I = (np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n, np.int64),
         np.zeros(n, np.int64), np.zeros(n, np.int64))
    save = np.empty((nc, stride))
    lh = math.log(h)
    for c in range(nc):
        src = S[c, lo:hi]
        dst = save[c]
        for i in range(n):
            dst[i] = src[i]
    B = views(S, P, force, lo, hi)
    qpar = nodes[NODE_QPAR]
    q_, qs_ = B[B_Q], B[B_QS]
    gi0_, slope_ = W[W_GI0], W[W_SLOPE]
    du, u0, lq = qpar[0], qpar[1], qpar[2]
    for i in range(n):
        gi0_[i] = order_coefs(du, u0, lq, q_[i])[3]
        slope_[i] = qs_[i]
    for sub in range(nsub):  # am3 is a constant here: numba keeps one of the branches
        if am3:
            _predict_am3(B, W, I, law, n, h, lh, sub == 0, qpar)
            _iterate0_am3(S, lo, B, W, I, law, n, h, lh, nodes)
            _iterate1_am3(S, lo, B, W, I, law, n, h, lh, nodes)
            _stragglers_am3(S, P, lo, B, W, I, law, n, h, lh, nodes)
            _commit_am3(B, W, I, n, h)
        else:
            _predict_trapezoid(B, W, I, law, n, h, lh, sub == 0, qpar)
            _iterate0_trapezoid(S, lo, B, W, I, law, n, h, lh, nodes)
            _iterate1_trapezoid(S, lo, B, W, I, law, n, h, lh, nodes)
            _stragglers_trapezoid(S, P, lo, B, W, I, law, n, h, lh, nodes)
            _commit_trapezoid(B, W, I, n, h)
    stat = I[I_STAT]
    for i in range(n):
        status[lo + i] = stat[i]
        if stat[i] != OK:
            for c in range(nc):
                S[c, lo + i] = save[c, i]


@njit(cache=True, nogil=True, error_model="numpy")
def vector_columns_trapezoid(S, P, force, law, nsub, h, nodes, status, lo, hi):
    """Rows lo:hi of a column-major batch by ``nsub`` trapezoidal sub-steps in the batch loops."""
    step_block(S, P, force, law, nsub, h, nodes, status, lo, hi, False)


@njit(cache=True, nogil=True, error_model="numpy")
def vector_columns_am3(S, P, force, law, nsub, h, nodes, status, lo, hi):
    """Rows lo:hi of a column-major batch by ``nsub`` am3 steps in the batch loops."""
    step_block(S, P, force, law, nsub, h, nodes, status, lo, hi, True)
