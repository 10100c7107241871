"""Reverse mode of one am3 sub-step (:mod:`.am3`): the cotangents of the state, the force and the parameters.

The am3 step (derivation in :mod:`.am3`) reads, besides the trapezoid's (X, V, YP, R, Q, PHI0, PHI_j),
the previous-step columns XP, RP, YPP, EP, FP, FPP (SP only for its predictor), and writes all of them;
T, XI, VI and NS are constants of the step. With n = NS, t = T, v0 = VI, y = V - v0 and the force f
(stored by the step as FP of the row after it), one sub-step is

1. modes: Phi0' = Phi0 + w1 y + w2 YP + w3 y3, Phi'_j = d_j Phi_j + q0_j y + q1_j YP + q2_j y3 (the
   ``quad`` coefficients), y3 = YPP - (FP - FPP) h/m (n >= 2), 2 YP - y (n = 1), 0 (n = 0);
2. the order-free part: jump = (f - FP)/m, w = 5h/12, x0 = X + h/12 (8 V - YP - v0) + h^2 jump/12,
   rest = h/12 (8 g0 - gp) - c (is0 - w s1q0 - h/12 EP), g0 = -k X - c R, gp = -k XP - c RP
   (n = 0: jump = 0, w = h/2, x0 = X + h/2 V, rest = h/2 g0 - c (is0 - w s1q0)), with the singular
   part s0 = S(t, q0), s1q0 = S(t + h, q0) and its step integral is0 at the old order q0 = Q, and
   base = m V + h f - w k x0 + rest;
3. at the new order q1 (weights a, ab, r, beta1 of ``order_coefs``, g4 = beta1/(3 - q1)):
   hist = a sum_j r^j Phi'_j + ab Phi0', cn = g4 (5 - q1)/2,
   ht = hist + cn (-v0 - jump h) + g4 (1 - q1) ((4 - q1) y - YP/2), extra = -c jump h^2 g4
   (n = 0: cn = beta1, ht = hist - beta1 v0, extra = 0), s1 = S(t + h, q1),
   v1 = (base - w c ht + extra - c w s1) / (m + w (k w + c cn)), x1 = x0 + w v1,
   r1 = ht + cn v1 + jump h beta1, and q1 the fixed point of the law at (x1, v1);
4. commit: (X, V, R, Q) <- (x1, v1, r1, q1), EP <- s0 - S(t, q1), SP <- s0, XP <- X, RP <- R,
   YPP <- YP, YP <- y, FPP <- FP, FP <- f.

The reverse sweep is the trapezoid's (:mod:`.adjoint`): the order's fixed point by the implicit function
theorem (mu = lq + lx dx1/dq + lv dv1/dq + lr dr1/dq - lEP dS(t, q1)/dq, kappa = mu / D), then the explicit
formulas above at fixed q1, transposed line by line, with dS/dq = S (psi(2 - q) - log t) (psi the digamma
function) and the q-derivatives of beta1, g4, cn and hist. At q1 = 1 (the top of the orders, where the
weights switch to their viscous values) the q-derivatives are the one-sided ones of that branch (0 for
beta1, hist and S), as in the trapezoid. Checked against central finite differences of the am3 step in
``tests/gradients/test_gradients.py``.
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
from .am3 import am3_interval
from .orders import CONSTANT, order_grad, order_grad_guide
from .special import (
    digamma,
    last_interval_dq,
    memory_vjp,
    memory_weights_dq,
    singular_at,
    singular_integral,
    singular_integral_dq,
    time_logs,
)


@njit(cache=True, forceinline=True)
def _singular_dq(s, q, lt, t):
    """d/dq of S(t, q) = v0 t^(1-q)/Gamma(2-q) given its value s: s (psi(2-q) - log t); 0 at t = 0 or q >= 1."""
    return s * (digamma(2.0 - q) - lt) if (t > 0.0 and q < 1.0) else 0.0


@njit(cache=True)
def substep_vjp_am3(pre, post, p, law, h, u0, du, nodes, lam, lpar):
    """Reverse-mode am3 sub-step: overwrite ``lam`` (cotangent of ``post``) by the cotangent of ``pre``; return dJ/dF.

    Same contract as :func:`.adjoint.substep_vjp` (``lpar`` receives the parameter cotangents (M, K, C, L, QC));
    the equations are in the module docstring.
    """
    decay, quad0, quad1, quad2 = nodes[NODE_DECAY], nodes[NODE_QUAD0], nodes[NODE_QUAD1], nodes[NODE_QUAD2]
    m = p[M]
    k = p[K]
    c = p[C]
    n = pre[NS]
    t = pre[T]
    q0 = pre[Q]
    v0 = pre[VI]
    xa = pre[X]
    va = pre[V]
    ra = pre[R]
    ypa = pre[YP]
    f = post[FP]
    v1 = post[V]
    x1 = post[X]
    q1 = post[Q]
    one = n >= 1.0
    two = n >= 2.0
    lh = math.log(h)
    lt, l1p = time_logs(t, h)
    lt1 = lt + l1p if t > 0.0 else lh
    y = va - v0
    w = 5.0 * h / 12.0 if one else 0.5 * h
    jump = (f - pre[FP]) / m if one else 0.0
    x0 = xa + h / 12.0 * (8.0 * va - ypa - v0) + h * h * jump / 12.0 if one else xa + 0.5 * h * va
    gi0 = 1.0 / math.gamma(3.0 - q0) if q0 < 1.0 else 1.0
    s0 = singular_at(t, q0, v0, gi0, lt)
    s1q0 = singular_at(t + h, q0, v0, gi0, lt1)
    is0 = singular_integral(t, h, lh, q0, v0, gi0, lt, l1p)
    # The new order's coefficients and their q-derivatives.
    if q1 >= 1.0:
        beta1 = 1.0
        dbeta1 = 0.0
        S = 0.0
        r = 1.0
        E = 0.0
        dhist = 0.0
        gi1 = 1.0
    else:
        beta1, dbeta1 = last_interval_dq(q1, h)
        S, r, E, dhist = memory_weights_dq(post, q1, du, u0)
        gi1 = 1.0 / math.gamma(3.0 - q1)
    g4 = beta1 / (3.0 - q1)
    dg4 = dbeta1 / (3.0 - q1) + beta1 / ((3.0 - q1) * (3.0 - q1))
    cn = 0.5 * g4 * (5.0 - q1) if one else beta1
    dcn = 0.5 * dg4 * (5.0 - q1) - 0.5 * g4 if one else dbeta1
    ht = post[R] - cn * v1 - jump * h * beta1
    s1 = singular_at(t + h, q1, v0, gi1, lt1)
    ds1 = _singular_dq(s1, q1, lt1, t + h)
    dsq1t = _singular_dq(singular_at(t, q1, v0, gi1, lt), q1, lt, t)
    den = m + w * (k * w + c * cn)
    if one:
        dht = (dhist + dcn * (-v0 - jump * h) + (dg4 * (1.0 - q1) * (4.0 - q1) - g4 * (5.0 - 2.0 * q1)) * y
               - 0.5 * (dg4 * (1.0 - q1) - g4) * ypa)
    else:
        dht = dhist - dbeta1 * v0
    dextra = -c * jump * h * h * dg4
    dv1 = ((-w * c * dht + dextra - c * w * ds1) - v1 * w * c * dcn) / den
    dx1 = w * dv1
    dr1 = dht + dcn * v1 + cn * dv1 + jump * h * dbeta1
    lx1 = lam[X]
    lv1 = lam[V]
    lr1 = lam[R]
    lep1 = lam[EP]
    mu = lam[Q] + lx1 * dx1 + lv1 * dv1 + lr1 * dr1 - lep1 * dsq1t
    # Implicit function theorem for q1 = qlaw(x1, v1).
    qx, qv = order_grad(law, p, x1, v1)
    if qx != 0.0 or qv != 0.0:
        kap = mu / (1.0 - qx * dx1 - qv * dv1)
        lx1 += kap * qx
        lv1 += kap * qv
        lpar[L] += kap * order_grad_guide(law, p, x1, v1)
    elif law == CONSTANT:
        lpar[QC] += mu if q1 < 1.0 else math.nan
    # The step at fixed q1.
    nu = lv1 + lr1 * cn + lx1 * w
    lnum = nu / den
    lden = -nu * v1 / den
    lm = lden
    lk = lden * w * w
    lc = lden * w * cn + lnum * (-w * ht - w * s1)
    lht = lr1 - w * c * lnum
    ljump = lr1 * h * beta1
    lx0 = lx1
    lyp = 0.0
    lva = 0.0
    if one:
        lc += lnum * (-jump * h * h * g4)
        ljump += lnum * (-c * h * h * g4) - lht * cn * h
        lva += lht * g4 * (1.0 - q1) * (4.0 - q1)
        lyp -= 0.5 * lht * g4 * (1.0 - q1)
    lbase = lnum
    lm += lbase * va
    lva += lbase * m
    lf = lbase * h
    lk -= lbase * w * x0
    lx0 -= lbase * w * k
    lrest = lbase
    if one:
        lg0 = lrest * 8.0 * h / 12.0
        lgp = -lrest * h / 12.0
        lc -= lrest * (is0 - w * s1q0 - h / 12.0 * pre[EP])
        lep = c * h / 12.0 * lrest
    else:
        lg0 = lrest * 0.5 * h
        lgp = 0.0
        lc -= lrest * (is0 - w * s1q0)
        lep = 0.0
    lis0 = -c * lrest
    ls1q0 = c * w * lrest
    lk -= xa * lg0 + pre[XP] * lgp
    lc -= ra * lg0 + pre[RP] * lgp
    lxa = -k * lg0 + lx0
    lra = -c * lg0
    lxp = -k * lgp
    lrp = -c * lgp
    if one:
        lva += 8.0 * h / 12.0 * lx0
        lyp -= h / 12.0 * lx0
        ljump += h * h / 12.0 * lx0
    else:
        lva += 0.5 * h * lx0
    lfp = 0.0
    if one:
        lf += ljump / m
        lfp -= ljump / m
        lm -= ljump * jump / m
    # The old order q0 through the singular part (SP' = s0, EP' = s0 - S(t, q1), s1q0, is0).
    ls0 = lam[SP] + lep1
    lq0 = (ls0 * _singular_dq(s0, q0, lt, t) + ls1q0 * _singular_dq(s1q0, q0, lt1, t + h)
           + lis0 * singular_integral_dq(t, h, q0, v0))
    # Columns the commit copies.
    lxa += lam[XP]
    lra += lam[RP]
    lyp += lam[YPP]
    lva += lam[YP]
    lfp += lam[FPP]
    lf += lam[FP]
    # The memory part of ht, then the mode advance with y quadratic through (y, YP, y3).
    if q1 < 1.0:
        memory_vjp(lam, lht, S, r, E)
    _, w1, w2, w3 = am3_interval(n, m, h, y, ypa, pre[YPP], pre[FP], pre[FPP])
    ly1 = w1 * lam[PHI0]
    ly2 = w2 * lam[PHI0]
    ly3 = w3 * lam[PHI0]
    for j in range(lam.shape[0] - PHI):
        lj = lam[PHI + j]
        ly1 += quad0[j] * lj
        ly2 += quad1[j] * lj
        ly3 += quad2[j] * lj
        lam[PHI + j] = decay[j] * lj
    lva += ly1
    lyp += ly2
    lypp = 0.0
    lfpp = 0.0
    if two:
        lypp = ly3
        lfp -= h / m * ly3
        lfpp = h / m * ly3
        lm += ly3 * (pre[FP] - pre[FPP]) * h / (m * m)
    elif one:
        lyp += 2.0 * ly3
        lva -= ly3
    lam[X] = lxa
    lam[V] = lva
    lam[R] = lra
    lam[Q] = lq0
    lam[YP] = lyp
    lam[XP] = lxp
    lam[RP] = lrp
    lam[YPP] = lypp
    lam[SP] = 0.0
    lam[EP] = lep
    lam[FP] = lfp
    lam[FPP] = lfpp
    lpar[M] += lm
    lpar[K] += lk
    lpar[C] += lc
    return lf
