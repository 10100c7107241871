"""The block's work arrays and the batched solve of every row at its trial order (for :mod:`.block`).

A block keeps one work array per quantity (``W``, indexed by the ``W_*`` constants), views of
its state and parameter columns (``B``, the ``B_*`` constants, :func:`views`) and its integer
iteration state (``I``, the ``I_*`` constants): separate 1-D arrays, which LLVM can tell apart, so
the loops that write several of them vectorise. :func:`solve_rows` is the step at a trial order
for all rows, :func:`select_rows` picks each row's result; :func:`soa_pad` is the row stride of the
column-major storage and of the work arrays.
"""

from __future__ import annotations

from numba import njit

from ..model.layout import (
    EP,
    FP,
    FPP,
    NODE_DECAY,
    NODE_NEW,
    NODE_OLD,
    NODE_QPAR,
    NODE_QUAD0,
    NODE_QUAD1,
    NODE_QUAD2,
    NS,
    PHI,
    PHI0,
    QC,
    QS,
    RP,
    SP,
    VI,
    XP,
    YP,
    YPP,
    C,
    K,
    L,
    M,
    Q,
    R,
    T,
    V,
    X,
)
from . import am3 as am3_scheme
from . import trapezoid
from .special import order_coefs

# Work rows of a block (one value per row): the start, iterates 0 (..A) and 1 (..S), the
# interpolated state (..C), the result (..1); the last seven are am3's (:func:`.am3.am3_start`).
(W_LT, W_L1P, W_I0, W_GI0, W_Q1, W_XS, W_VS, W_RS, W_GS, W_QN, W_XA, W_VA, W_RA, W_GA, W_DQO,
 W_QPV, W_GPV, W_SLOPE, _W_R, _W_A, _W_AB, _W_BETA, _W_SUM, W_X1, W_V1, W_R1, W_G1, W_YN, W_XC, W_VC,
 W_QC, W_QNX, W_RC, W_GC, W_LT1, W_JUMP, W_WW, W_X0, W_BASE, W_S0, W_Y3) = range(41)
# Views of the block's state and parameter columns (:func:`views`).
(B_T, B_X, B_V, B_VI, B_YP, B_R, B_Q, B_QS, B_P0, B_M, B_K, B_C, B_GL, B_QC, B_F, B_NS, B_XP,
 B_RP, B_SP, B_EP, B_FP, B_FPP, B_YPP) = range(23)
# Integer work rows: the iteration state of a row, its status, the law's, the interpolated state's.
I_LIVE, I_STAT, I_LSTAT, _I_CSTAT, _I_CONV, _I_PICK = range(6)


@njit(cache=True)
def soa_pad(n):
    """Row stride (in rows) of a column-major state of n rows: at least n, a multiple of 8 and not
    within 16 rows of a multiple of 512, so that the columns of one row do not fall into the same
    L1 cache sets (4 KiB aliasing made the batch loops 3x slower)."""
    stride = n + 8 - n % 8
    while stride % 512 < 16 or stride % 512 > 496:
        stride += 8
    return stride


@njit(inline="always", error_model="numpy")
def select_rows(pick, b_, a_, c_, out_, n):
    """out_[i] = b_[i], a_[i] or c_[i] for pick[i] = 0, 1, 2 (i < n); all three are read, so the loop vectorises."""
    for i in range(n):
        b = b_[i]
        a = a_[i]
        c = c_[i]
        k = pick[i]
        out_[i] = a if k == 1 else (c if k == 2 else b)


@njit(inline="always", error_model="numpy")
def views(S, P, force, lo, hi):
    """The block's columns as 1-D views, in the order of the ``B_*`` indices."""
    return (S[T, lo:hi], S[X, lo:hi], S[V, lo:hi], S[VI, lo:hi], S[YP, lo:hi], S[R, lo:hi], S[Q, lo:hi],
            S[QS, lo:hi], S[PHI0, lo:hi], P[M, lo:hi], P[K, lo:hi], P[C, lo:hi], P[L, lo:hi], P[QC, lo:hi],
            force[lo:hi], S[NS, lo:hi], S[XP, lo:hi], S[RP, lo:hi], S[SP, lo:hi], S[EP, lo:hi], S[FP, lo:hi],
            S[FPP, lo:hi], S[YPP, lo:hi])


@njit(inline="always", error_model="numpy")
def solve_rows(S, lo, n, h, lh, W, B, out, advance, nodes, am3):
    """The solve at W[W_Q1] of every row of the block: (x1, v1, r1, gi1) into the four arrays of ``out``.

    Three loops over rows (coefficients, the mode sum by Horner's rule over the modes
    with the rows innermost, then :func:`.trapezoid.solve_lane` or, with ``am3``,
    :func:`.am3.am3_solve_lane`), each free of calls and branches. With ``advance`` the modes
    are first moved from t_n to t_{n+1} in the same pass as the sum: add [t_{n-1}, t_n]
    with y_n = W[W_YN], y_{n-1} = the ``YP`` column (:func:`.trapezoid.advance_modes`), or with
    am3 also y3 = W[W_Y3] (:func:`.am3.add_interval` with the ``quad`` coefficients).
    """
    decay = nodes[NODE_DECAY]
    cnew = nodes[NODE_NEW]
    cold = nodes[NODE_OLD]
    quad0 = nodes[NODE_QUAD0]
    quad1 = nodes[NODE_QUAD1]
    quad2 = nodes[NODE_QUAD2]
    qpar = nodes[NODE_QPAR]
    xo_, vo_, ro_, go_ = out
    yp_ = B[B_YP]
    nm = S.shape[0] - PHI
    q1_ = W[W_Q1]
    rr_ = W[_W_R]
    aa_ = W[_W_A]
    ab_ = W[_W_AB]
    be_ = W[_W_BETA]
    sum_ = W[_W_SUM]
    du, u0, lq = qpar[0], qpar[1], qpar[2]
    for i in range(n):
        rr_[i], aa_[i], ab_[i], go_[i], be_[i] = order_coefs(du, u0, lq, q1_[i])
    if advance and am3:
        yn_ = W[W_YN]
        y3_ = W[W_Y3]
        d, c1, c2, c3 = decay[nm - 1], quad0[nm - 1], quad1[nm - 1], quad2[nm - 1]
        pj = S[PHI + nm - 1, lo:lo + n]
        for i in range(n):
            pj[i] = d * pj[i] + c1 * yn_[i] + c2 * yp_[i] + c3 * y3_[i]
            sum_[i] = pj[i]
        for j in range(nm - 2, -1, -1):
            pj = S[PHI + j, lo:lo + n]
            d, c1, c2, c3 = decay[j], quad0[j], quad1[j], quad2[j]
            for i in range(n):
                pj[i] = d * pj[i] + c1 * yn_[i] + c2 * yp_[i] + c3 * y3_[i]
                sum_[i] = sum_[i] * rr_[i] + pj[i]
    elif advance:
        yn_ = W[W_YN]
        pj = S[PHI + nm - 1, lo:lo + n]
        d, cn, co = decay[nm - 1], cnew[nm - 1], cold[nm - 1]
        for i in range(n):
            pj[i] = d * pj[i] + cn * yn_[i] + co * yp_[i]
            sum_[i] = pj[i]
        for j in range(nm - 2, -1, -1):
            pj = S[PHI + j, lo:lo + n]
            d, cn, co = decay[j], cnew[j], cold[j]
            for i in range(n):
                pj[i] = d * pj[i] + cn * yn_[i] + co * yp_[i]
                sum_[i] = sum_[i] * rr_[i] + pj[i]
    else:
        pj = S[PHI + nm - 1, lo:lo + n]
        for i in range(n):
            sum_[i] = pj[i]
        for j in range(nm - 2, -1, -1):
            pj = S[PHI + j, lo:lo + n]
            for i in range(n):
                sum_[i] = sum_[i] * rr_[i] + pj[i]
    m_, k_, c_, t_, p0_, vi_ = B[B_M], B[B_K], B[B_C], B[B_T], B[B_P0], B[B_VI]
    if am3:
        lt1_ = W[W_LT1]
        jump_ = W[W_JUMP]
        ww_ = W[W_WW]
        x0_ = W[W_X0]
        base_ = W[W_BASE]
        yn_ = W[W_YN]
        ns_ = B[B_NS]
        for i in range(n):
            xo_[i], vo_[i], ro_[i] = am3_scheme.am3_solve_lane(
                ns_[i], t_[i], lt1_[i], vi_[i], yn_[i], yp_[i], jump_[i], ww_[i], x0_[i], base_[i], m_[i], k_[i],
                c_[i], h, q1_[i], aa_[i], ab_[i], go_[i], be_[i], sum_[i], p0_[i])
        return
    f_, x_, v_, r_ = B[B_F], B[B_X], B[B_V], B[B_R]
    lt_ = W[W_LT]
    l1p_ = W[W_L1P]
    i0_ = W[W_I0]
    for i in range(n):
        xo_[i], vo_[i], ro_[i] = trapezoid.solve_lane(m_[i], k_[i], c_[i], h, lh, f_[i], t_[i], x_[i], v_[i], vi_[i],
                                                      r_[i], lt_[i], l1p_[i], i0_[i], q1_[i], aa_[i], ab_[i], go_[i],
                                                      be_[i], sum_[i], p0_[i])
