"""Reverse mode of one trapezoidal sub-step: the cotangents of the state, the force and the parameters.

The differentiable state of a row is s = (X, V, YP, R, Q, PHI0, PHI_1..J) (notation of
:mod:`fracdamp_env.model.layout`); T, XI and VI (= v0) are constants of the episode. A sub-step with
force F (:mod:`.trapezoid`) is

1. advance:  Phi'_j = d_j Phi_j + a_j y_n + b_j YP,  Phi0' = Phi0 + h/2 (y_n + YP),  y_n = V - v0;
2. the implicit step for a trial order q (Horner weights r = e^{q du}):
       H(q)  = S(q) (sum_j r^j Phi'_j + Phi0' / expm1(q du)),  S(q) = sin(pi q)/pi du e^{q u0}
       beta  = h^{1-q} / Gamma(3-q),   rg = H + beta (1-q) y_n
       I(q)  = v0 ((t+h)^{2-q} - t^{2-q}) / Gamma(3-q)
       A     = m + h^2 k/4 + c h beta/2
       v1    = [m V + h F - h k X - h^2 k V/4 - c h/2 (R + rg - beta v0) - c/2 (I(q0) + I(q))] / A
       x1    = X + h/2 (V + v1),   r1 = rg + beta (v1 - v0)
   and the order is the fixed point q1 = qlaw(x1(q1), v1(q1)) (the kernel's iteration converges to
   it to 1e-13);
3. commit: (X, V, YP, R, Q) <- (x1, v1, V - v0, r1, q1).

Implicit function theorem: with G(q, z) = q - qlaw(x1(q, z), v1(q, z)) = 0,
dq1/dz = (q_x dx1/dz + q_v dv1/dz) / D,  D = 1 - q_x dx1/dq - q_v dv1/dq. So in reverse mode, with
incoming cotangents (lx, lv, lr, lq) of (x1, v1, r1, q1),

    mu = lq + lx dx1/dq + lv dv1/dq + lr dr1/dq,     kappa = mu / D,
    lx <- lx + kappa q_x,   lv <- lv + kappa q_v,   lL += kappa q_L,

and then the explicit formulas are differentiated at fixed q = q1 (d beta/dq = beta (psi(3-q) - ln h),
dI/dq likewise with the digamma function psi, dH/dq from S'(q), the Horner sum with j du r^j, and
d/dq [1/expm1(q du)]). The parameters enter at fixed q through v1 only (x1 and r1 follow it): with
nu = lv + lr beta + lx h/2 the total cotangent of v1,

    l_m += nu (V - v1) / A,   l_k += nu (-h X - h^2 V/4 - h^2 v1/4) / A,
    l_c += nu (-h/2 (R + rg - beta v0) - (I(q0) + I(q1))/2 - h beta v1/2) / A,

the guide half-length L through the position laws' q (q_L = -+x^2/L^3), and a constant order
q1 = q_c directly (l_qc += mu, D = 1; NaN at q_c = 1, where only a one-sided derivative exists). The order
laws give (q_x, q_v) = (0, sech^2(v) sign(v)/2) for
``viscoelastic`` (sign(0) = 0 at v = 0, where |v| has no derivative: the mid-point of the one-sided
derivatives; v = 0 exactly has measure zero along a trajectory), (+-x/L^2, 0) for the position laws
and (0, 0) for a constant order. Checked against central finite differences in
``tests/gradients/test_gradients.py`` and ``tests/agents/test_controllers.py``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..model.layout import NODE_DECAY, NODE_NEW, NODE_OLD, OK, QC, VI, YP, C, K, L, M, Q, R, T, V, X
from .am3_adjoint import substep_vjp_am3
from .options import scheme_njit
from .orders import CONSTANT, order_grad, order_grad_guide
from .rows import copy_into, scalar_rows_am3, scalar_rows_trapezoid
from .special import (
    last_interval_coefs,
    last_interval_dq,
    memory_vjp,
    memory_weights_dq,
    singular_integral,
    singular_integral_dq,
    time_logs,
)
from .trapezoid import advance_modes_vjp, update_given_order_dq, update_given_order_vjp

N_PARAM_GRADS = 5
"""Length of the parameter cotangent of a row: the parameter columns (M, K, C, L, QC) of :mod:`..layout`."""


@njit(cache=True)
def substep_vjp(pre, post, p, law, h, u0, du, nodes, lam, lpar):
    """Reverse-mode sub-step: overwrite ``lam`` (cotangent of ``post``) by the cotangent of ``pre``; return dJ/dF.

    ``pre`` and ``post`` are the solver rows before and after the sub-step, ``p`` the parameter row;
    the cotangents of the parameter columns (M, K, C, L, QC) are added into ``lpar`` (length 5).
    Composed of the derivatives that stand next to the step itself: the q-derivatives of the memory
    part and of the last interval (:mod:`.special`), of the step (:func:`.trapezoid.update_given_order_dq`),
    the order law's gradients (:func:`.orders.order_grad`, :func:`.orders.order_grad_guide`, for the
    implicit function theorem), the step's reverse mode at a fixed order (``update_given_order_vjp``), the
    memory's (``memory_vjp``) and the mode advance's (``advance_modes_vjp``).
    """
    decay, cnew, cold = nodes[NODE_DECAY], nodes[NODE_NEW], nodes[NODE_OLD]
    m = p[M]
    k = p[K]
    c = p[C]
    v = pre[V]
    v0 = pre[VI]
    t = pre[T]
    q0 = pre[Q]
    v1 = post[V]
    x1 = post[X]
    q1 = post[Q]
    lx1 = lam[X]
    lv1 = lam[V]
    lr1 = lam[R]
    lq1 = lam[Q]
    lyp_out = lam[YP]
    # q-dependent coefficients and their q-derivatives at q1.
    if q1 >= 1.0:
        beta = 1.0
        dbeta = 0.0
        S = 0.0
        E = 0.0
        r = 1.0
        dhist = 0.0
    else:
        beta, dbeta = last_interval_dq(q1, h)
        S, r, E, dhist = memory_weights_dq(post, q1, du, u0)
    A, dx1, dv1, dr1 = update_given_order_dq(m, k, c, h, v, v0, v1, q1, beta, dbeta, dhist,
                                             singular_integral_dq(t, h, q1, v0))
    mu = lq1 + lx1 * dx1 + lv1 * dv1 + lr1 * dr1
    # Implicit function theorem for q1 = qlaw(x1, v1).
    qx, qv = order_grad(law, p, x1, v1)
    if qx != 0.0 or qv != 0.0:
        D = 1.0 - qx * dx1 - qv * dv1
        kap = mu / D
        lx1 += kap * qx
        lv1 += kap * qv
        lpar[L] += kap * order_grad_guide(law, p, x1, v1)
    elif law == CONSTANT:  # q1 = q_c: the constant order's own column (QC); at q_c = 1, the top of the
        lpar[QC] += mu if q1 < 1.0 else math.nan  # orders, only a one-sided derivative exists: NaN, not a guess
    # The parameters at fixed q1: they enter through v1 (x1 and r1 follow it).
    lt, l1p = time_logs(t, h)
    lh = math.log(h)
    gi0 = last_interval_coefs(q0, h)[0]
    gi1 = last_interval_coefs(q1, h)[0]
    i0 = singular_integral(t, h, lh, q0, v0, gi0, lt, l1p)
    i1 = singular_integral(t, h, lh, q1, v0, gi1, lt, l1p)
    rg = post[R] - beta * (v1 - v0)
    nu = lv1 + lr1 * beta + 0.5 * h * lx1
    lrhs = nu / A
    lpar[M] += lrhs * (v - v1)
    lpar[K] += lrhs * (-h * pre[X] - 0.25 * h * h * v - 0.25 * h * h * v1)
    lpar[C] += lrhs * (-0.5 * h * (pre[R] + rg - beta * v0) - 0.5 * (i0 + i1) - 0.5 * h * beta * v1)
    # The step at fixed q1, the memory part, the mode advance.
    lX, lV, lF, lR, lrg, li0 = update_given_order_vjp(m, k, c, h, q1, beta, A, lx1, lv1, lr1, lyp_out)
    lQ = li0 * singular_integral_dq(t, h, q0, v0)
    if q1 < 1.0:
        memory_vjp(lam, lrg, S, r, E)
    lV, lYP = advance_modes_vjp(lam, h, decay, cnew, cold, lV)
    lam[X] = lX
    lam[V] = lV
    lam[YP] = lYP
    lam[R] = lR
    lam[Q] = lQ
    return lF


def _interval_pair(am3: bool) -> tuple:
    """The rollout and the reverse mode of one scheme (a closure constant, so each compiles only its scheme's
    kernels: a runtime flag compiled both schemes' row kernels and adjoints into every caller)."""

    @scheme_njit(am3, cache=True)
    def rollout(state0, params, law, forces, nsub, h, nodes, traj):
        """Step one row under the interval forces ``forces`` (N,), storing every sub-step row in ``traj``.

        ``traj`` has shape (N nsub + 1, ncols). Returns (status, n): status 0 and n = N on success, else the
        kernel status and the interval that failed. Steps with the kernel's own row step of the scheme
        (``scalar_rows_trapezoid`` or ``scalar_rows_am3``; one sub-step a call), so the rollout is the solver's.
        """
        n_steps = forces.shape[0]
        copy_into(traj[0], state0)
        buf = np.empty((1, state0.shape[0]))
        p2 = params.reshape(1, params.shape[0])
        force = np.empty(1)
        st = np.zeros(1, dtype=np.int64)
        one = np.int64(1)  # not the literal 1: a literal would compile a second copy of the row kernels
        for n in range(n_steps):
            force[0] = forces[n]
            for s in range(nsub):
                kk = n * nsub + s
                copy_into(buf[0], traj[kk])
                if am3:
                    scalar_rows_am3(buf, p2, force, law, one, h, nodes, st)
                else:
                    scalar_rows_trapezoid(buf, p2, force, law, one, h, nodes, st)
                if st[0] != OK:
                    return st[0], n
                copy_into(traj[kk + 1], buf[0])
        return 0, n_steps

    @scheme_njit(am3, cache=True)
    def interval_vjp(traj, n, params, law, nsub, h, u0, du, nodes, lam, lpar):
        """Reverse mode of control interval ``n`` of the scheme's rollout (its ``nsub`` sub-steps,
        :func:`substep_vjp` or :func:`.am3_adjoint.substep_vjp_am3`): ``lam`` from the cotangent of the row after
        the interval to that of the row before it; returns dJ/dF of the interval."""
        gf = 0.0
        for s in range(nsub - 1, -1, -1):
            kk = n * nsub + s
            if am3:
                gf += substep_vjp_am3(traj[kk], traj[kk + 1], params, law, h, u0, du, nodes, lam, lpar)
            else:
                gf += substep_vjp(traj[kk], traj[kk + 1], params, law, h, u0, du, nodes, lam, lpar)
        return gf

    return rollout, interval_vjp


rollout_trapezoid, interval_vjp_trapezoid = _interval_pair(False)
rollout_am3, interval_vjp_am3 = _interval_pair(True)
ROLLOUT = {"trapezoid": rollout_trapezoid, "am3": rollout_am3}
"""The rollout of a row over control intervals, by scheme."""
INTERVAL_VJP = {"trapezoid": interval_vjp_trapezoid, "am3": interval_vjp_am3}
"""The reverse mode of one control interval of a rollout, by scheme."""
