"""The FOPID law's compiled half: the fractional operators on the damper's memory, the law, and its tuning costs.

:class:`agents.fopid.FOPIDController` is the controller; its docstring gives the law and how each fractional
operator is the damper's kernel applied to a sampled signal. Here: the operators' one-step update
(:func:`fo_prepare`, :func:`fo_commit`, :func:`fo_apply`, the integral's and the derivative's), the law's force and
action (:func:`fopid_force`, :func:`fopid_actions`), and the costs of a gain vector over the tuning episodes
(:func:`fopid_costs`, stepping the plant with :func:`fracdamp_env.solver.compiled.step_rows`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fracdamp_env.model.layout import V, X
from fracdamp_env.solver.compiled import memory_coefs, step_rows
from fracdamp_env.solver.laws import MIN_ORDER

from .classical import add_stage_costs, delayed_actions

INTEGER_SNAP = MIN_ORDER
"""An order within this of 1 is taken as 1 (the kernel sum's weights are 0/0 at q = 0)."""
MEM_HEAD = 7
"""Memory row: (n, e_{n-1}, e_{n-2}, Phi_0, two channel slots, spare, Phi_1..Phi_J): for the integral the slots
hold y_{n-1} = I^1 of the input samples and the input i_{n-1}; for the derivative (mu > 1) Y_{n-1}, Y_{n-2}."""


@njit(cache=True)
def fo_prepare(mem, q, du, u0, lh, decay, cnew, cold, dt):
    """Advance ``mem`` to t_n and return (c0, c1): Int_0^{t_n} (t_n - s)^(-q)/Gamma(1-q) e(s) ds = c0 + c1 e_n.

    The operator is affine in the new sample e_n, so a caller can choose e_n after seeing it (anti-windup);
    :func:`fo_commit` then stores e_n. ``mem`` = (n, e_{n-1}, e_{n-2}, Phi_0, .., Phi_1..Phi_J) (zeros at t = 0);
    q in (0, 1]; q = 1 gives e_n.
    """
    n = int(mem[0])
    nm = decay.shape[0]
    if n >= 2:  # the interval [t_{n-2}, t_{n-1}] enters the modes
        e1 = mem[1]
        e2 = mem[2]
        for j in range(nm):
            mem[MEM_HEAD + j] = decay[j] * mem[MEM_HEAD + j] + cnew[j] * e1 + cold[j] * e2
        mem[3] += 0.5 * dt * (e1 + e2)
    if q >= 1.0:
        return 0.0, 1.0
    if n == 0:
        return 0.0, 0.0
    r, a, ab, _, beta = memory_coefs(du, u0, lh, q)
    acc = mem[MEM_HEAD + nm - 1]
    for j in range(nm - 2, -1, -1):
        acc = acc * r + mem[MEM_HEAD + j]
    return a * acc + ab * mem[3] + beta * (1.0 - q) * mem[1], beta


@njit(cache=True)
def fo_commit(mem, e):
    """Store the sample e_n chosen after :func:`fo_prepare`: the next call is at t_{n+1}."""
    mem[2] = mem[1]
    mem[1] = e
    mem[0] = mem[0] + 1.0


@njit(cache=True)
def fo_apply(mem, e, q, du, u0, lh, decay, cnew, cold, dt):
    """Int_0^{t_n} (t_n - s)^(-q)/Gamma(1-q) e(s) ds = I^(1-q) e (t_n) for the new sample e = e(t_n).

    Advances ``mem``.
    """
    c0, c1 = fo_prepare(mem, q, du, u0, lh, decay, cnew, cold, dt)
    fo_commit(mem, e)
    return c0 + c1 * e


@njit(cache=True)
def integral_prepare(mx, lam, du, u0, lh, decay, cnew, cold, dt):
    """(c0, c1) with I^lambda of the integrator's input samples at t_n = c0 + c1 i_n; advances ``mx``.

    lambda < 1: q = 1 - lambda on i; lambda = 1: y = the trapezoidal integral of i; lambda > 1: q = 2 - lambda on y.
    """
    if lam < 1.0 - INTEGER_SNAP:
        return fo_prepare(mx, 1.0 - lam, du, u0, lh, decay, cnew, cold, dt)
    y0, y1 = (0.0, 0.0) if mx[0] == 0.0 else (mx[4] + 0.5 * dt * mx[5], 0.5 * dt)
    if lam <= 1.0 + INTEGER_SNAP:
        return y0, y1
    c0, c1 = fo_prepare(mx, 2.0 - lam, du, u0, lh, decay, cnew, cold, dt)
    return c0 + c1 * y0, c1 * y1


@njit(cache=True)
def integral_commit(mx, lam, i, dt):
    """Store the integrator's input sample i_n chosen after :func:`integral_prepare`."""
    if lam < 1.0 - INTEGER_SNAP:
        fo_commit(mx, i)
        return
    y = 0.0 if mx[0] == 0.0 else mx[4] + 0.5 * dt * mx[5] + 0.5 * dt * i
    mx[4] = y
    mx[5] = i
    fo_commit(mx, y)


@njit(cache=True)
def derivative_apply(mv, mu, v, du, u0, lh, decay, cnew, cold, dt):
    """D^mu x at t_n from the new velocity sample v = x'(t_n) (module docstring); advances ``mv``."""
    if mu < 1.0 - INTEGER_SNAP:
        return fo_apply(mv, v, mu, du, u0, lh, decay, cnew, cold, dt)
    if mu <= 1.0 + INTEGER_SNAP:
        return v
    n = int(mv[0])
    y = fo_apply(mv, v, mu - 1.0, du, u0, lh, decay, cnew, cold, dt)  # Y = I^(2-mu) v
    if n == 0:
        d = 0.0
    elif n == 1:
        d = (y - mv[4]) / dt
    else:
        d = (3.0 * y - 4.0 * mv[4] + mv[5]) / (2.0 * dt)
    mv[5] = mv[4]
    mv[4] = y
    return d


@njit(cache=True)
def fopid_force(mx, mv, x, v, g, umax, aw, du, u0, lh, decay, cnew, cold, dt):
    """-(k_p x + k_i I^lambda x + k_d D^mu x) (N), unsaturated, for g = (k_p, k_i, k_d, lambda, mu); advances mx, mv.

    With ``aw`` (anti-windup) the integrator's input sample is 0 instead of x when |u| > umax and the sample
    would push the integral term further towards the limit (sign(-k_i x) = sign(u)).
    """
    d = derivative_apply(mv, g[4], v, du, u0, lh, decay, cnew, cold, dt)
    c0, c1 = integral_prepare(mx, g[3], du, u0, lh, decay, cnew, cold, dt)
    i = x
    u = -(g[0] * x + g[1] * (c0 + c1 * i) + g[2] * d)
    if aw and abs(u) > umax and -g[1] * x * u > 0.0:
        i = 0.0
        u = -(g[0] * x + g[1] * (c0 + c1 * i) + g[2] * d)
    integral_commit(mx, g[3], i, dt)
    return u


@njit(cache=True)
def fopid_actions(mx, mv, obs, g, umax, aw, du, u0, lh, decay, cnew, cold, dt):
    """Normalised actions clip(u / umax, -1, 1) for a batch of observations (rows of mx, mv); advances them."""
    out = np.empty(obs.shape[0])
    for i in range(obs.shape[0]):
        u = fopid_force(mx[i], mv[i], obs[i, 0], obs[i, 1], g, umax, aw, du, u0, lh, decay, cnew, cold, dt)
        out[i] = min(1.0, max(-1.0, u / umax))
    return out


@njit(cache=True)
def fopid_costs(states, params, law, f0, g, umax, aw, nsub, h, nodes, dt, fo, wx, wv, ca, wn, delay):
    """Episode cost of the saturated FOPID from every row of ``states`` (copied, not changed); ``f0`` (rows,
    steps) each row's external force, ``delay`` the actuator delay in steps."""
    du, u0, lh, decay, cnew, cold = fo
    st = states.copy()
    nrow = st.shape[0]
    mx = np.zeros((nrow, MEM_HEAD + decay.shape[0]))
    mv = np.zeros_like(mx)
    cost = np.zeros(nrow)
    alive = np.ones(nrow, dtype=np.bool_)
    force = np.empty(nrow)
    act = np.empty(nrow)
    status = np.zeros(nrow, dtype=np.int64)
    queue = np.zeros((nrow, delay))
    for n in range(f0.shape[1]):
        for i in range(nrow):
            u = fopid_force(mx[i], mv[i], st[i, X], st[i, V], g, umax, aw, du, u0, lh, decay, cnew, cold, dt)
            act[i] = min(1.0, max(-1.0, u / umax))
        delayed_actions(queue, act)
        for i in range(nrow):
            force[i] = f0[i, n] + umax * act[i]
        step_rows(st, params, force, law, nsub, h, nodes, status)
        add_stage_costs(st, status, act, alive, cost, wx, wv, ca, dt, wn)
    return cost
