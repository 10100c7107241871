"""The trapezoid's reverse sub-step in the batch layout, and the vectorised special functions it shares with am3's.

:func:`substep_vjp_block` is :func:`.adjoint.substep_vjp` for rows 0:n of a column-major batch (the layout of
:mod:`.block`): the equations derived in :mod:`.adjoint`, as loops over rows that each write a few arrays, so
that LLVM vectorises them, with the mode adjoint as loops over modes outside and rows inside and the special
functions through :mod:`.vmath` (``vexp``, ``vlog``, ``vsinpi``, ``vrgamma3``) and :func:`.vmath.vdigamma`. The shared
pieces are the same inline functions (:func:`.trapezoid.update_given_order_dq`, ``update_given_order_vjp``,
:func:`.special.singular_integral`); the special functions differ from the row path's ``math`` ones by a few
ulp, so the two agree to rounding, not bit for bit (tests/gradients/test_gradients.py checks 1e-10 relative against the
row path and central differences against the plant). The interval driver is :mod:`.vjp_block`.
"""

from __future__ import annotations

import math

from numba import njit

from ..model.layout import NODE_DECAY, NODE_NEW, NODE_OLD, PHI, PHI0, QC, VI, YP, C, K, L, M, Q, R, T, V, X
from .orders import CONSTANT, order_grad_lane
from .special import singular_integral, time_logs
from .trapezoid import update_given_order_dq, update_given_order_vjp
from .vmath import vdigamma, vexp, vexpm1, vrgamma3, vsinpi

_INV_PI = 1.0 / math.pi
@njit(cache=True, forceinline=True, error_model="numpy")
def singular_integral_dq_lane(t, h, lh, lt, l1p, q, v0, gi, psi):
    """d/dq of v0 ((t+h)^(2-q) - t^(2-q)) gi with gi = 1/Gamma(3-q) and psi = psi(3-q)
    (:func:`.special.singular_integral_dq`)."""
    b = 2.0 - q
    pos = t > 0.0
    lt1 = lt + l1p
    p1 = vexp(b * lt1) if pos else vexp(b * lh)
    p0 = vexp(b * lt) if pos else 0.0
    ps = p1 - p0
    dps = (lt1 * p1 - lt * p0) if pos else lh * p1
    return v0 * gi * (ps * psi - dps)


@njit(cache=True, forceinline=True, error_model="numpy")
def _order_specials(q_, psi_, gi_, n):
    """psi_[i], gi_[i] = psi(3 - q), 1/Gamma(3 - q) of the orders q_[i] (capped at 1) for rows i < n."""
    for i in range(n):
        psi_[i] = vdigamma(3.0 - min(q_[i], 1.0))
    for i in range(n):
        gi_[i] = vrgamma3(min(q_[i], 1.0))


@njit(cache=True, nogil=True, error_model="numpy")
def order_weights(q1_, p0_, msum, dmsum, rq, pg, have, du, u0, lh, n, S_, r_, E_, dS_, dE_, dh_, psi1_, gi1_, beta_,
                  dbeta_):
    """The q1-dependent weights of a reverse sub-step of either scheme, for rows i < n, into the given arrays:
    the memory weights S, r, E (:func:`.special.memory_weights_dq`; 0, 1, 0 at q1 = 1, the viscous top of the
    orders) with dS/dq, dE/dq and dhist/dq (from the mode sums ``msum``, ``dmsum`` and Phi_0 = ``p0_``),
    psi(3 - q1), 1/Gamma(3 - q1) and the last interval's beta = h^(1-q1)/Gamma(3-q1) with d beta/dq (lh = log h).

    ``rq`` (n,) is e^{q1 du} as :func:`.vjp_block.mode_sums` computed it for these rows (e^{du/2} at q1 = 1).
    With ``have``, ``pg`` (2, n) already holds psi(3 - q1) and 1/Gamma(3 - q1): the reverse sub-step after this
    one in time computed them at its old order, which is this one's new order (:func:`pass_old_order`); the
    same functions of the same numbers, so reusing them changes no bit. Each loop writes a few arrays, so that
    it vectorises."""
    for i in range(n):
        q1 = q1_[i]
        qq = q1 if q1 < 1.0 else 0.5
        r_[i] = rq[i] if q1 < 1.0 else 1.0
        E_[i] = 1.0 / vexpm1(qq * du) if q1 < 1.0 else 0.0
    for i in range(n):
        q1 = q1_[i]
        qq = q1 if q1 < 1.0 else 0.5
        ex = vexp(qq * u0)
        s = vsinpi(qq) * _INV_PI * du * ex
        cs = vsinpi(abs(0.5 - qq)) * (1.0 if qq <= 0.5 else -1.0)  # cos(pi q)
        S_[i] = s if q1 < 1.0 else 0.0
        dS_[i] = (cs * du * ex + s * u0) if q1 < 1.0 else 0.0
    for i in range(n):
        dE_[i] = -du * r_[i] * E_[i] * E_[i]
    for i in range(n):
        dh_[i] = dS_[i] * (msum[i] + p0_[i] * E_[i]) + S_[i] * (dmsum[i] + p0_[i] * dE_[i])
    if have:
        for i in range(n):
            psi1_[i] = pg[0, i]
            gi1_[i] = pg[1, i]
    else:
        _order_specials(q1_, psi1_, gi1_, n)
    for i in range(n):
        q1 = q1_[i]
        beta = vexp((1.0 - q1) * lh) * gi1_[i]
        beta_[i] = beta if q1 < 1.0 else 1.0
        dbeta_[i] = beta * (psi1_[i] - lh) if q1 < 1.0 else 0.0


@njit(cache=True, forceinline=True, error_model="numpy")
def pass_old_order(q0_, pg, n):
    """pg[0], pg[1] = psi(3 - q0), 1/Gamma(3 - q0) for rows i < n: the old order's special functions, by the
    function :func:`order_weights` uses at q1, which the reverse sub-step before this one in time takes as its
    new order's (``have``)."""
    _order_specials(q0_, pg[0], pg[1], n)


_N_WORK = 24
"""Rows of the work space of :func:`substep_vjp_block`."""


@njit(cache=True, nogil=True, error_model="numpy")
def substep_vjp_block(pre, post, msum, dmsum, rq, pg, have, P, law, h, u0, du, nodes, lam, lpar, lf, n, w):
    """Reverse mode of one trapezoidal sub-step for rows 0:n of column-major ``pre``/``post`` (their scalar columns,
    (>= PHI, >= n); the modes are not read: ``msum``, ``dmsum`` (n,) are sum_j r^j Phi_j and sum_j j du r^j Phi_j
    of ``post``'s modes at r = e^{q1 du}, and ``rq`` that r, :func:`mode_sums`). ``pg`` (2, n): psi(3 - q1) and
    1/Gamma(3 - q1) in where ``have`` (:func:`order_weights`), psi(3 - q0) and 1/Gamma(3 - q0) out, for the
    sub-step before this one.

    ``lam`` (ncols, n): the cotangent of ``post`` in, that of ``pre`` out; ``lpar`` (5, n) and ``lf`` (n,) gather
    the parameters' and the force's. ``w`` is work space (:data:`_N_WORK`, n). The equations of
    :func:`.adjoint.substep_vjp`, as loops over rows that each write a few arrays (a loop that writes many
    does not vectorise: LLVM's alias checks).
    """
    decay, cnew, cold = nodes[NODE_DECAY], nodes[NODE_NEW], nodes[NODE_OLD]
    nm = lam.shape[0] - PHI
    lh = math.log(h)
    S_, r_, E_, dS_, dE_, P_, dP_, rp_ = w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7]
    psi1_, gi1_, beta_, dbeta_, dh_, lt_, l1p_, di1_ = w[8], w[9], w[10], w[11], w[12], w[13], w[14], w[15]
    A_, dx1_, dv1_, dr1_, mu_, kap_, lx1_, lv1_ = w[16], w[17], w[18], w[19], w[20], w[21], w[22], w[23]
    q1_, q0_, v_, v0_, t_, v1_, x1_ = post[Q], pre[Q], pre[V], pre[VI], pre[T], post[V], post[X]
    m_, k_, c_, gl_ = P[M], P[K], P[C], P[L]
    lamx, lamv, lamr, lamq, lamyp, lamp0 = lam[X], lam[V], lam[R], lam[Q], lam[YP], lam[PHI0]
    order_weights(q1_, post[PHI0], msum, dmsum, rq, pg, have, du, u0, lh, n, S_, r_, E_, dS_, dE_, dh_, psi1_, gi1_,
                  beta_, dbeta_)
    pass_old_order(q0_, pg, n)
    for i in range(n):
        lt_[i], l1p_[i] = time_logs(t_[i], h)
    for i in range(n):
        di1_[i] = singular_integral_dq_lane(t_[i], h, lh, lt_[i], l1p_[i], q1_[i], v0_[i], gi1_[i], psi1_[i])
    # the step's q-derivatives, then the fixed point of the order (implicit function theorem)
    for i in range(n):
        A_[i], dx1_[i], dv1_[i], dr1_[i] = update_given_order_dq(m_[i], k_[i], c_[i], h, v_[i], v0_[i], v1_[i],
                                                                 q1_[i], beta_[i], dbeta_[i], dh_[i], di1_[i])
    for i in range(n):
        mu_[i] = lamq[i] + lamx[i] * dx1_[i] + lamv[i] * dv1_[i] + lamr[i] * dr1_[i]
    for i in range(n):
        qx, qv, _ = order_grad_lane(law, gl_[i], x1_[i], v1_[i])
        kap = mu_[i] / (1.0 - qx * dx1_[i] - qv * dv1_[i])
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
    # the parameters at fixed q1 (through v1); i0, i1 into dx1_, dv1_ (no longer needed)
    gi0_ = pg[1]
    for i in range(n):
        dx1_[i] = singular_integral(t_[i], h, lh, q0_[i], v0_[i], gi0_[i], lt_[i], l1p_[i])
        dv1_[i] = singular_integral(t_[i], h, lh, q1_[i], v0_[i], gi1_[i], lt_[i], l1p_[i])
    lm, lk, lc = lpar[M], lpar[K], lpar[C]
    ra_, xa_, r1_ = pre[R], pre[X], post[R]
    for i in range(n):
        beta = beta_[i]
        lrhs = (lv1_[i] + lamr[i] * beta + 0.5 * h * lx1_[i]) / A_[i]
        v = v_[i]
        v1 = v1_[i]
        rg = r1_[i] - beta * (v1 - v0_[i])
        lm[i] += lrhs * (v - v1)
        lk[i] += lrhs * (-h * xa_[i] - 0.25 * h * h * v - 0.25 * h * h * v1)
        lc[i] += lrhs * (-0.5 * h * (ra_[i] + rg - beta * v0_[i]) - 0.5 * (dx1_[i] + dv1_[i]) - 0.5 * h * beta * v1)
    # the step's reverse mode at fixed q1 (the old order through i0); lam's X, R, Q last: the others read them
    for i in range(n):
        lX, lV, lF, lR, lrg, li0 = update_given_order_vjp(m_[i], k_[i], c_[i], h, q1_[i], beta_[i], A_[i],
                                                          lx1_[i], lv1_[i], lamr[i], lamyp[i])
        dS_[i] = lrg * S_[i]  # the memory part's adjoint: lrg S r^j into mode j, lrg S E into Phi0
        dE_[i] = li0
    for i in range(n):
        lX, lV, lF, lR, lrg, li0 = update_given_order_vjp(m_[i], k_[i], c_[i], h, q1_[i], beta_[i], A_[i],
                                                          lx1_[i], lv1_[i], lamr[i], lamyp[i])
        lamp0[i] += dS_[i] * E_[i]
        P_[i] = lV + 0.5 * h * lamp0[i]  # the adjoint of v, then of y_{n-1}, gathered over the modes
        dP_[i] = 0.5 * h * lamp0[i]
    for i in range(n):
        lX, lV, lF, lR, lrg, li0 = update_given_order_vjp(m_[i], k_[i], c_[i], h, q1_[i], beta_[i], A_[i],
                                                          lx1_[i], lv1_[i], lamr[i], lamyp[i])
        lf[i] += lF
        psi1_[i] = lX
        gi1_[i] = lR
    psi0_ = pg[0]
    for i in range(n):
        lamq[i] = dE_[i] * singular_integral_dq_lane(t_[i], h, lh, lt_[i], l1p_[i], q0_[i], v0_[i], gi0_[i],
                                                 psi0_[i])
        rp_[i] = 1.0
    for i in range(n):
        lamx[i] = psi1_[i]
        lamr[i] = gi1_[i]
    # three passes over the modes, each writing at most two arrays (one writing four did not vectorise)
    for j in range(nm):
        lp_ = lam[PHI + j]
        for i in range(n):
            lp_[i] += dS_[i] * rp_[i]
            rp_[i] *= r_[i]
    for j in range(nm):
        cn = cnew[j]
        co = cold[j]
        lp_ = lam[PHI + j]
        for i in range(n):
            P_[i] += cn * lp_[i]
            dP_[i] += co * lp_[i]
    for j in range(nm):
        dj = decay[j]
        lp_ = lam[PHI + j]
        for i in range(n):
            lp_[i] *= dj
    for i in range(n):
        lamv[i] = P_[i]
        lamyp[i] = dP_[i]
