"""The functions of the order q and of time that a solver step needs, in compiled, vectorisable form.

* :func:`order_coefs` / :func:`order_coefs_of`: the order-only coefficients of a step (the memory
  weights, 1/Gamma(3-q), the last interval's weight) from the memory nodes' parameters;
* :func:`singular_at`, :func:`singular_integral`: the part v0 t^(1-q)/Gamma(2-q) of D^q x that the
  initial velocity contributes, and its exact time integral over a step;
* :func:`mode_sum`: the memory sum sum_j r^j Phi_j by Horner's rule;
* :func:`digamma`, :func:`singular_integral_dq`, :func:`memory_weights_dq`, :func:`memory_vjp`,
  :func:`last_interval_dq`: derivatives of the same quantities, for the adjoint of
  :mod:`agents.optimal`.

Everything that runs inside the batch loops is written with the branch-free routines of
:mod:`.vmath`, so that a loop over rows vectorises.
"""

from __future__ import annotations

import math

from numba import njit

from ..model.layout import PHI, PHI0
from .vmath import vexp, vexpm1, vlog, vlog1p, vrgamma3, vsinpi

_INV_PI = 1.0 / math.pi


@njit(cache=True, forceinline=True, error_model="numpy")
def order_coefs(du, u0, lh, q):
    """The order-only coefficients of a step at order q (0 < q <= 1), branch-free.

    Returns (r, a, ab, gi, beta) = (e^{q du}, sin(pi q)/pi du e^{q u0}, a / (e^{q du} - 1),
    1/Gamma(3-q), h^(1-q)/Gamma(3-q)) for the memory nodes' du, u0 and lh = log h
    (``MemoryNodes.qpar``, :func:`order_coefs_of`): r is the Horner variable of the memory sum, a r^j the weight
    of mode j, ab that of the lumped mode Phi_0, beta the weight of the last interval;
    at q = 1 the exact viscous values (1, 0, 0, 1, 1). Evaluated with the functions of
    :mod:`.vmath`, so a loop over rows vectorises; within 8 ulp of the
    special functions beyond the conditioning |q u0|, |(1-q) log h| ulps of the two
    exponentials (tests/solver/test_solver.py). Needs q du <= 1.4 (``vexpm1``'s range).
    """
    em = vexpm1(q * du)
    a = vsinpi(q) * _INV_PI * du * vexp(q * u0)
    gi = vrgamma3(q)
    beta = vexp((1.0 - q) * lh) * gi
    one = q >= 1.0
    return (1.0 if one else 1.0 + em), (0.0 if one else a), (0.0 if one else a / em), (1.0 if one else gi), (
        1.0 if one else beta)


@njit(cache=True, forceinline=True, error_model="numpy")
def order_coefs_of(qpar, q):
    """:func:`order_coefs` with qpar = (du, u0, log h) (``MemoryNodes.qpar``)."""
    return order_coefs(qpar[0], qpar[1], qpar[2], q)


@njit(cache=True, forceinline=True, error_model="numpy")
def singular_at(t, q, v0, gi, lt):
    """D^q of the v0 t part of x, v0 t^(1-q)/Gamma(2-q) = v0 t^(1-q) (2-q) gi (v0 at q = 1, 0 at t = 0).

    gi = 1/Gamma(3-q) (from :func:`order_coefs_of`) and lt = log t are given by the caller. Branch-free.
    """
    s = v0 * vexp((1.0 - q) * lt) * (2.0 - q) * gi if t > 0.0 else 0.0
    return v0 if q >= 1.0 else s


@njit(cache=True, error_model="numpy")
def singular(t, q, v0):
    """D^q of the v0 t part of x: v0 t^(1-q) / Gamma(2-q) (v0 at q = 1), special functions direct."""
    return singular_at(t, q, v0, 1.0 / math.gamma(3.0 - q), vlog(t) if t > 0.0 else 0.0)


@njit(cache=True, forceinline=True, error_model="numpy")
def caputo_derivative(t, q, v0, r, qpar):
    """D^q x of a state row at its time t (s), in m/s^q: the singular part v0 t^(1-q)/Gamma(2-q) of the
    v0 t term plus the regular part ``r`` (the R column, carried by the memory). 1/Gamma(3-q) from
    :func:`order_coefs_of` at the memory nodes' ``qpar``, so a loop over rows vectorises. The one definition of
    D^q x of the solver (:meth:`fracdamp_env.BatchSolver.derivative`) and of the envs' ``info["derivative"]``
    and full observation; the reference method of :mod:`fracdamp_env.reference.direct` keeps its own
    (:func:`singular`, the special functions direct), being an independent check."""
    gi = order_coefs_of(qpar, q)[3]
    return singular_at(t, q, v0, gi, vlog(t) if t > 0.0 else 0.0) + r


@njit(cache=True, forceinline=True, error_model="numpy")
def time_logs(t, h):
    """(log t, log1p(h/t)) for :func:`_power_step` (zeros at t = 0); branch-free."""
    pos = t > 0.0
    return (vlog(t) if pos else 0.0), (vlog1p(h / t) if pos else 0.0)


@njit(cache=True, forceinline=True, error_model="numpy")
def _power_step(t, h, lh, a, lt, l1p):
    """(t + h)^a - t^a without cancellation at t >> h (0 < a <= 2, h <= t or t = 0).

    lh = log h; lt, l1p from :func:`time_logs`. Branch-free.
    """
    return vexp(a * lt) * vexpm1(a * l1p) if t > 0.0 else vexp(a * lh)


@njit(cache=True, forceinline=True, error_model="numpy")
def singular_integral(t, h, lh, q, v0, gi, lt, l1p):
    """v0 [(t+h)^(2-q) - t^(2-q)] gi: the time integral over [t, t+h] of v0 t^(1-q)/Gamma(2-q).

    ``gi`` = 1/Gamma(3-q), lh = log h, lt and l1p from :func:`time_logs`. Branch-free.
    """
    return v0 * h if q >= 1.0 else v0 * _power_step(t, h, lh, 2.0 - q, lt, l1p) * gi


@njit(cache=True)
def last_interval_coefs(q, h):
    """(gi, beta) = (1/Gamma(3-q), h^(1-q)/Gamma(3-q)) of :func:`order_coefs_of`, from the special functions."""
    gi = 1.0 / math.gamma(3.0 - q)
    if q >= 1.0:
        return gi, 1.0
    return gi, h ** (1.0 - q) * gi


@njit(cache=True, forceinline=True, error_model="numpy")
def mode_sum(row, r):
    """sum_j r^j Phi_j over the explicit modes of one row, by Horner's rule from the top mode.

    The same summation order as the batch loops of :mod:`.block`, so the two agree bit
    for bit.
    """
    nm = row.shape[0] - PHI
    acc = row[PHI + nm - 1]
    for j in range(nm - 2, -1, -1):
        acc = acc * r + row[PHI + j]
    return acc


@njit(cache=True)
def digamma(x):
    """psi(x) for x > 0: recurrence up to x >= 6, then the asymptotic series (error < 1e-13)."""
    r = 0.0
    while x < 6.0:
        r -= 1.0 / x
        x += 1.0
    f = 1.0 / (x * x)
    return r + math.log(x) - 0.5 / x - f * (1.0 / 12 - f * (1.0 / 120 - f * (1.0 / 252 - f * (1.0 / 240 - f / 132))))


@njit(cache=True)
def singular_integral_dq(t, h, q, v0):
    """d/dq of I(q) = v0 ((t+h)^(2-q) - t^(2-q)) / Gamma(3-q)."""
    if v0 == 0.0:
        return 0.0
    b = 2.0 - q
    g = math.gamma(3.0 - q)
    if t <= 0.0:
        ps = h**b
        dps = math.log(h) * ps
    else:
        ps = (t + h) ** b - t**b
        dps = math.log(t + h) * (t + h) ** b - math.log(t) * t**b
    return v0 * (-dps / g + ps / g * digamma(3.0 - q))


@njit(cache=True, forceinline=True)
def memory_weights_dq(row, q, du, u0):
    """(S, r, E, dhist): the memory part of D^q w at order q < 1 as S (sum_j r^j Phi_j + E Phi_0), and its q-derivative.

    S = sin(pi q)/pi du e^{q u0}, r = e^{q du}, E = 1/expm1(q du) (the weights of :func:`order_coefs`:
    a = S, ab = S E), from the special functions directly, for the adjoint of
    :mod:`agents.optimal`; dhist = dS/dq P + S dP/dq with P the bracket.
    """
    ex = math.exp(q * u0)
    S = math.sin(math.pi * q) / math.pi * du * ex
    dS = math.cos(math.pi * q) * du * ex + S * u0
    r = math.exp(q * du)
    E = 1.0 / math.expm1(q * du)
    dE = -du * r * E * E
    pj = 0.0
    dpj = 0.0
    rp = 1.0
    for j in range(row.shape[0] - PHI):
        ph = row[PHI + j]
        pj += rp * ph
        dpj += j * du * rp * ph
        rp *= r
    P = pj + row[PHI0] * E
    dP = dpj + row[PHI0] * dE
    return S, r, E, dS * P + S * dP


@njit(cache=True, forceinline=True)
def memory_vjp(lam, lhist, S, r, E):
    """Add to ``lam`` the adjoint of the memory part S (sum_j r^j Phi_j + E Phi_0) for its adjoint ``lhist``."""
    rp = lhist * S
    for j in range(lam.shape[0] - PHI):
        lam[PHI + j] += rp
        rp *= r
    lam[PHI0] += lhist * S * E


@njit(cache=True, forceinline=True)
def last_interval_dq(q, h):
    """(beta, dbeta/dq) with beta = h^(1-q)/Gamma(3-q), the last interval's weight, from the special functions."""
    beta = h ** (1.0 - q) / math.gamma(3.0 - q)
    return beta, beta * (digamma(3.0 - q) - math.log(h))
