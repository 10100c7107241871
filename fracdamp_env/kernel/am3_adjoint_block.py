"""The am3 scheme's reverse mode in the batch layout: :func:`.am3_adjoint.substep_vjp_am3` as loops over rows.

The equations are those of :mod:`.am3_adjoint` (derived there), written as loops over the rows of a column-major
batch that each write a few arrays, so that LLVM vectorises them, with the special functions of :mod:`.vmath`
and :func:`.vmath.vdigamma` (psi(2 - q) = psi(3 - q) - 1/(2 - q)). The interval driver is
:func:`.adjoint_block.interval_vjp_block` (its forward pass keeps the scalar columns, am3's previous-step
columns among them, and the mode sums). Agrees with the row path to rounding (tests/gradients/test_gradients.py).
"""

from __future__ import annotations

import math

from numba import njit

from ..model.layout import (
    EP,
    FP,
    FPP,
    NODE_DECAY,
    NODE_QUAD0,
    NODE_QUAD1,
    NODE_QUAD2,
    NS,
    PHI,
    PHI0,
    QC,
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
from .adjoint_block import order_weights, pass_old_order, singular_integral_dq_lane
from .am3 import am3_interval
from .orders import CONSTANT, order_grad_lane
from .special import singular_at, singular_integral, time_logs

_INV_PI = 1.0 / math.pi
N_WORK_AM3 = 46
"""Rows of the work space of :func:`substep_vjp_block_am3`."""


@njit(cache=True, nogil=True, error_model="numpy")
def substep_vjp_block_am3(pre, post, msum, dmsum, rq, pg, have, P, law, h, u0, du, nodes, lam, lpar, lf, n, w):
    """Reverse mode of one am3 sub-step for rows 0:n: the contract of :func:`.adjoint_block.substep_vjp_block`
    (``w`` (:data:`N_WORK_AM3`, n))."""
    decay, quad0, quad1, quad2 = nodes[NODE_DECAY], nodes[NODE_QUAD0], nodes[NODE_QUAD1], nodes[NODE_QUAD2]
    nm = lam.shape[0] - PHI
    lh = math.log(h)
    (S_, r_, E_, dS_, dE_, dh_, psi1_, gi1_, beta_, dbeta_, lt_, l1p_, lt1_, s0_, s1q0_, is0_, s1_, ds1_, dsq_,
     jump_, ww_, g4_, dg4_, cn_, dcn_, ht_, den_, dv1_, dr1_, mu_, kap_, lx1_, lv1_, lnum_, lden_, ljump_, lht_,
     ly1_, ly2_, ly3_, rp_, o1_, o2_, o3_, o4_, o5_) = (
        w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7], w[8], w[9], w[10], w[11], w[12], w[13], w[14], w[15],
        w[16], w[17], w[18], w[19], w[20], w[21], w[22], w[23], w[24], w[25], w[26], w[27], w[28], w[29], w[30],
        w[31], w[32], w[33], w[34], w[35], w[36], w[37], w[38], w[39], w[40], w[41], w[42], w[43], w[44], w[45])
    q1_, q0_, va_, v0_, t_, v1_, x1_, r1_ = post[Q], pre[Q], pre[V], pre[VI], pre[T], post[V], post[X], post[R]
    ns_, xa_, ra_, ypa_, f_, fp_, fpp_ = pre[NS], pre[X], pre[R], pre[YP], post[FP], pre[FP], pre[FPP]
    epa_, xpa_, rpa_ = pre[EP], pre[XP], pre[RP]
    m_, k_, c_, gl_ = P[M], P[K], P[C], P[L]
    lamx, lamv, lamr, lamq, lamyp, lamp0 = lam[X], lam[V], lam[R], lam[Q], lam[YP], lam[PHI0]
    lamxp, lamrp, lamypp, lamsp, lamep, lamfp, lamfpp = lam[XP], lam[RP], lam[YPP], lam[SP], lam[EP], lam[FP], lam[FPP]
    # the memory weights and the last interval at q1 (the trapezoid's), then psi and 1/Gamma at q0
    order_weights(q1_, post[PHI0], msum, dmsum, rq, pg, have, du, u0, lh, n, S_, r_, E_, dS_, dE_, dh_, psi1_, gi1_,
                  beta_, dbeta_)
    pass_old_order(q0_, pg, n)
    psi0_, gi0_ = pg[0], pg[1]
    for i in range(n):
        lt_[i], l1p_[i] = time_logs(t_[i], h)
    for i in range(n):
        lt1_[i] = lt_[i] + l1p_[i] if t_[i] > 0.0 else lh
    # the singular part at the old order (s0, s1q0, is0) and at the new one (s1, its q-derivatives)
    for i in range(n):
        s0_[i] = singular_at(t_[i], q0_[i], v0_[i], gi0_[i], lt_[i])
        s1q0_[i] = singular_at(t_[i] + h, q0_[i], v0_[i], gi0_[i], lt1_[i])
        is0_[i] = singular_integral(t_[i], h, lh, q0_[i], v0_[i], gi0_[i], lt_[i], l1p_[i])
    for i in range(n):
        q1 = q1_[i]
        p2 = psi1_[i] - 1.0 / (2.0 - min(q1, 1.0))  # psi(2 - q1)
        s1 = singular_at(t_[i] + h, q1, v0_[i], gi1_[i], lt1_[i])
        s1_[i] = s1
        ds1_[i] = s1 * (p2 - lt1_[i]) if q1 < 1.0 else 0.0
        sq = singular_at(t_[i], q1, v0_[i], gi1_[i], lt_[i])
        dsq_[i] = sq * (p2 - lt_[i]) if (t_[i] > 0.0 and q1 < 1.0) else 0.0
    # the two-step rule's order-free part and its q1-dependent weights
    for i in range(n):
        one = ns_[i] >= 1.0
        jump_[i] = (f_[i] - fp_[i]) / m_[i] if one else 0.0
        ww_[i] = 5.0 * h / 12.0 if one else 0.5 * h
    for i in range(n):
        q1 = q1_[i]
        g4 = beta_[i] / (3.0 - q1)
        g4_[i] = g4
        dg4_[i] = dbeta_[i] / (3.0 - q1) + beta_[i] / ((3.0 - q1) * (3.0 - q1))
    for i in range(n):
        one = ns_[i] >= 1.0
        q1 = q1_[i]
        cn_[i] = 0.5 * g4_[i] * (5.0 - q1) if one else beta_[i]
        dcn_[i] = 0.5 * dg4_[i] * (5.0 - q1) - 0.5 * g4_[i] if one else dbeta_[i]
    for i in range(n):
        ht_[i] = r1_[i] - cn_[i] * v1_[i] - jump_[i] * h * beta_[i]
        den_[i] = m_[i] + ww_[i] * (k_[i] * ww_[i] + c_[i] * cn_[i])
    for i in range(n):
        one = ns_[i] >= 1.0
        q1 = q1_[i]
        v0 = v0_[i]
        y = va_[i] - v0
        dg4 = dg4_[i]
        g4 = g4_[i]
        dht_one = (dh_[i] + dcn_[i] * (-v0 - jump_[i] * h) + (dg4 * (1.0 - q1) * (4.0 - q1) - g4 * (5.0 - 2.0 * q1)) * y
                   - 0.5 * (dg4 * (1.0 - q1) - g4) * ypa_[i])
        dht = dht_one if one else dh_[i] - dbeta_[i] * v0
        c = c_[i]
        wv = ww_[i]
        dv1 = ((-wv * c * dht - c * jump_[i] * h * h * dg4 - c * wv * ds1_[i]) - v1_[i] * wv * c * dcn_[i]) / den_[i]
        dv1_[i] = dv1
        dr1_[i] = dht + dcn_[i] * v1_[i] + cn_[i] * dv1 + jump_[i] * h * dbeta_[i]
    # the order's fixed point (implicit function theorem)
    for i in range(n):
        mu_[i] = lamq[i] + lamx[i] * ww_[i] * dv1_[i] + lamv[i] * dv1_[i] + lamr[i] * dr1_[i] - lamep[i] * dsq_[i]
    for i in range(n):
        qx, qv, _ = order_grad_lane(law, gl_[i], x1_[i], v1_[i])
        dx1 = ww_[i] * dv1_[i]
        kap = mu_[i] / (1.0 - qx * dx1 - qv * dv1_[i])
        kap_[i] = kap
        lx1_[i] = lamx[i] + kap * qx
        lv1_[i] = lamv[i] + kap * qv
    if law == CONSTANT:
        lqc = lpar[QC]
        for i in range(n):
            lqc[i] += mu_[i] if q1_[i] < 1.0 else math.nan
    else:
        lgl = lpar[L]
        for i in range(n):
            lgl[i] += kap_[i] * order_grad_lane(law, gl_[i], x1_[i], v1_[i])[2]
    # the step at fixed q1: v1 = num / den, x1 = x0 + w v1, r1 = ht + cn v1 + jump h beta1
    for i in range(n):
        nu = lv1_[i] + lamr[i] * cn_[i] + lx1_[i] * ww_[i]
        lnum_[i] = nu / den_[i]
        lden_[i] = -nu * v1_[i] / den_[i]
    for i in range(n):
        one = ns_[i] >= 1.0
        c = c_[i]
        lnum = lnum_[i]
        lht = lamr[i] - ww_[i] * c * lnum
        lht_[i] = lht
        lx0 = lx1_[i] - lnum * ww_[i] * k_[i]
        lj = lamr[i] * h * beta_[i]
        ljump_[i] = lj + ((lnum * (-c * h * h * g4_[i]) - lht * cn_[i] * h + h * h / 12.0 * lx0) if one else 0.0)
    lm, lk, lc = lpar[M], lpar[K], lpar[C]
    for i in range(n):
        one = ns_[i] >= 1.0
        lm[i] += lden_[i] + lnum_[i] * va_[i] - (ljump_[i] * jump_[i] / m_[i] if one else 0.0)
    for i in range(n):
        one = ns_[i] >= 1.0
        wv = ww_[i]
        lrest = lnum_[i]
        x0 = (xa_[i] + h / 12.0 * (8.0 * va_[i] - ypa_[i] - v0_[i]) + h * h * jump_[i] / 12.0) if one else (
            xa_[i] + 0.5 * h * va_[i])
        lg0 = lrest * (8.0 * h / 12.0 if one else 0.5 * h)
        lgp = -lrest * h / 12.0 if one else 0.0
        lk[i] += lden_[i] * wv * wv - lrest * wv * x0 - xa_[i] * lg0 - xpa_[i] * lgp
    for i in range(n):
        one = ns_[i] >= 1.0
        wv = ww_[i]
        lrest = lnum_[i]
        lg0 = lrest * (8.0 * h / 12.0 if one else 0.5 * h)
        lgp = -lrest * h / 12.0 if one else 0.0
        rest_c = (is0_[i] - wv * s1q0_[i] - (h / 12.0 * epa_[i] if one else 0.0))
        lc[i] += (lden_[i] * wv * cn_[i] + lrest * (-wv * ht_[i] - wv * s1_[i])
                  + (lrest * (-jump_[i] * h * h * g4_[i]) if one else 0.0) - lrest * rest_c - ra_[i] * lg0
                  - rpa_[i] * lgp)
    for i in range(n):
        one = ns_[i] >= 1.0
        lf[i] += lnum_[i] * h + (ljump_[i] / m_[i] if one else 0.0) + lamfp[i]
    # the old order q0 through s0 (SP' = s0, EP' = s0 - S(t, q1)), s1q0 and is0 (o1_: its cotangent)
    for i in range(n):
        q0 = q0_[i]
        c = c_[i]
        lrest = lnum_[i]
        p2 = psi0_[i] - 1.0 / (2.0 - min(q0, 1.0))
        ds0 = s0_[i] * (p2 - lt_[i]) if (t_[i] > 0.0 and q0 < 1.0) else 0.0
        ds1q0 = s1q0_[i] * (p2 - lt1_[i]) if q0 < 1.0 else 0.0
        dis0 = singular_integral_dq_lane(t_[i], h, lh, lt_[i], l1p_[i], q0, v0_[i], gi0_[i], psi0_[i])
        o1_[i] = (lamsp[i] + lamep[i]) * ds0 + c * ww_[i] * lrest * ds1q0 - c * lrest * dis0
    # the new values of the columns the commit copies and of v, y_{n-1} before the modes (o2_, o3_ ...)
    for i in range(n):
        one = ns_[i] >= 1.0
        q1 = q1_[i]
        lrest = lnum_[i]
        lx0 = lx1_[i] - lrest * ww_[i] * k_[i]
        lva = lrest * m_[i] + (lht_[i] * g4_[i] * (1.0 - q1) * (4.0 - q1) if one else 0.0)
        lva += (8.0 * h / 12.0 if one else 0.5 * h) * lx0 + lamyp[i]
        o2_[i] = lva
    for i in range(n):
        one = ns_[i] >= 1.0
        q1 = q1_[i]
        lrest = lnum_[i]
        lx0 = lx1_[i] - lrest * ww_[i] * k_[i]
        lyp = (-0.5 * lht_[i] * g4_[i] * (1.0 - q1) - h / 12.0 * lx0) if one else 0.0
        o3_[i] = lyp + lamypp[i]
    for i in range(n):
        one = ns_[i] >= 1.0
        lrest = lnum_[i]
        lg0 = lrest * (8.0 * h / 12.0 if one else 0.5 * h)
        lx0 = lx1_[i] - lrest * ww_[i] * k_[i]
        o4_[i] = -k_[i] * lg0 + lx0 + lamxp[i]
        o5_[i] = -c_[i] * lg0 + lamrp[i]
    # the memory part of ht (lht S r^j into mode j, lht S E into Phi0), then the mode advance's reverse with y
    # quadratic through (y, YP, y3): ly1, ly2, ly3 gathered over the modes
    for i in range(n):
        dS_[i] = lht_[i] * S_[i]
        lamp0[i] += dS_[i] * E_[i]
    for i in range(n):
        _, w1, w2, w3 = am3_interval(ns_[i], m_[i], h, 0.0, 0.0, 0.0, 0.0, 0.0)
        ly1_[i] = w1 * lamp0[i]
        ly2_[i] = w2 * lamp0[i]
        ly3_[i] = w3 * lamp0[i]
    for i in range(n):
        rp_[i] = 1.0
    for j in range(nm):
        lp_ = lam[PHI + j]
        for i in range(n):
            lp_[i] += dS_[i] * rp_[i]
            rp_[i] *= r_[i]
    for j in range(nm):
        a0 = quad0[j]
        a1 = quad1[j]
        lp_ = lam[PHI + j]
        for i in range(n):
            ly1_[i] += a0 * lp_[i]
            ly2_[i] += a1 * lp_[i]
    for j in range(nm):
        a2 = quad2[j]
        dj = decay[j]
        lp_ = lam[PHI + j]
        for i in range(n):
            ly3_[i] += a2 * lp_[i]
            lp_[i] *= dj
    # write the cotangent of the row before the step (the post columns were read above)
    for i in range(n):
        two = ns_[i] >= 2.0
        lpar[M, i] += ly3_[i] * (fp_[i] - fpp_[i]) * h / (m_[i] * m_[i]) if two else 0.0
    for i in range(n):
        one = ns_[i] >= 1.0
        two = ns_[i] >= 2.0
        n1 = one and not two
        lamv[i] = o2_[i] + ly1_[i] - (ly3_[i] if n1 else 0.0)
        lamyp[i] = o3_[i] + ly2_[i] + (2.0 * ly3_[i] if n1 else 0.0)
    for i in range(n):
        one = ns_[i] >= 1.0
        two = ns_[i] >= 2.0
        lrest = lnum_[i]
        lgp = -lrest * h / 12.0 if one else 0.0
        lamxp[i] = -k_[i] * lgp
        lamrp[i] = -c_[i] * lgp
        lamypp[i] = ly3_[i] if two else 0.0
    for i in range(n):
        one = ns_[i] >= 1.0
        two = ns_[i] >= 2.0
        lamfp[i] = (-ljump_[i] / m_[i] if one else 0.0) + lamfpp[i] + (-h / m_[i] * ly3_[i] if two else 0.0)
        lamfpp[i] = h / m_[i] * ly3_[i] if two else 0.0
    for i in range(n):
        one = ns_[i] >= 1.0
        lamep[i] = c_[i] * h / 12.0 * lnum_[i] if one else 0.0
        lamsp[i] = 0.0
    for i in range(n):
        lamx[i] = o4_[i]
        lamr[i] = o5_[i]
        lamq[i] = o1_[i]
