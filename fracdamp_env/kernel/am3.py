"""The am3 scheme (third order, opt-in with ``scheme="am3"``): the one place its equations stand.

Same splitting x = x0 + v0 t + w, memory and order iteration as the trapezoid
(:mod:`.trapezoid`); three changes raise the order (derivation below):
the two-step Adams-Moulton rule in time, quadratic product integration of the memory, and the
kinks that a piecewise-constant force puts into y' at step boundaries removed exactly. A step:

1. :func:`am3_interval` and :func:`add_interval` move the modes (y quadratic through three values);
2. :func:`am3_singular` and :func:`am3_start` give the order-independent parts and the predicted state;
3. for a trial order q1, :func:`am3_solve_lane` (:func:`solve` on a row) gives (x1, v1, r1);
4. :func:`am3_commit` shifts the previous-step columns (``XP`` ... ``NS`` of :mod:`fracdamp_env.model.layout`).

The refusal of steps the scheme does not resolve is :func:`fracdamp_env.model.params.check_am3_step`.

The derivation
--------------
Same splitting, memory and order iteration; three changes raise the order:

* time: the two-step Adams-Moulton rule, x_{n+1} = x_n + h/12 (5 v_{n+1} + 8 v_n - v_{n-1})
  and the same weights for m v' = F - k x - c R (the force integrated exactly, h F_n);
  the first step is trapezoidal;
* memory: y quadratic through three values, both in the mode update of [t_{n-1}, t_n]
  (through y_{n-2}, y_{n-1}, y_n) and on the last interval, integrated exactly against
  the kernel: with G = h^(1-q)/Gamma(4-q),
  (5-q)/2 G y_{n+1} + (1-q)(4-q) G y_n - (1-q)/2 G y_{n-1}
  (the Adams-Moulton weights at q = 0, y_{n+1} at q = 1);
* singular part: integrated exactly in time at the order q_n, plus its change with q,
  S(t, q(t)) - S(t, q_n), on the Adams-Moulton weights.

A zero-order-hold force jumps at step boundaries, so y' has a kink of (F_n - F_{n-1})/m
at t_n. The scheme removes it exactly where it would spoil a three-point formula: the
kink part J (t - t_n)_+ of y, its memory term J (t - t_n)^(2-q)/Gamma(3-q) and its
integrals. Measured on the cases of ``benchmarks/accuracy.py`` (free response):
worst error 4.4e-6 with 2 steps per dt (the default for am3; in a batch of 1024 on one
core about 0.9 us per env-step against 1.5 us for the trapezoid at 4), 2.0e-5 with one
step; the observed order is 2.1-3 (1.53 for the viscoelastic law at eta = 0.05), held
below 3 by the t^(2-q) term that v0 puts into y.
"""

from __future__ import annotations

import math

from numba import njit

from ..model.layout import (
    EP,
    FP,
    FPP,
    NODE_DECAY,
    NODE_QPAR,
    NODE_QUAD0,
    NODE_QUAD1,
    NODE_QUAD2,
    NS,
    PHI,
    PHI0,
    RP,
    SP,
    VI,
    XP,
    YP,
    YPP,
    C,
    K,
    M,
    Q,
    R,
    T,
    V,
    X,
)
from .special import mode_sum, order_coefs_of, singular_at, singular_integral, time_logs


@njit(cache=True)
def add_interval(row, decay, c1, c2, c3, w1, w2, w3, y1, y2, y3):
    """Phi_j <- decay_j Phi_j + c1_j y1 + c2_j y2 + c3_j y3 and Phi_0 += w1 y1 + w2 y2 + w3 y3.

    Kept free of branches so that the mode loop vectorises (a branch in the same
    function made it five times slower).
    """
    nm = row.shape[0] - PHI
    row[PHI0] += w1 * y1 + w2 * y2 + w3 * y3
    for j in range(nm):
        row[PHI + j] = decay[j] * row[PHI + j] + c1[j] * y1 + c2[j] * y2 + c3[j] * y3


@njit(cache=True, forceinline=True, error_model="numpy")
def am3_interval(n, m, h, y1, y2, ypp, fp, fpp):
    """(y3, w1, w2, w3): the values that move the modes of an am3 row from t_n to t_{n+1}.

    The interval [t_{n-1}, t_n] is added with y quadratic through y1 = y_n, y2 = y_{n-1}
    and y3 (:func:`add_interval` with the ``quad`` coefficients; Phi_0 gets w1 y1 + w2 y2
    + w3 y3). For n >= 2, y3 is y_{n-2} = ``ypp`` taken on the branch right of the kink
    that the force jump F_{n-1} - F_{n-2} put into y' at t_{n-1}, y_{n-2} - jump h; for
    n = 1 it is 2 y2 - y1, so that the quadratic is the line through y1 and y2 (the first
    interval is linear); for n = 0 there is no interval and all four are 0 (the caller
    passes y1 = y2 = 0 too). Branch-free, for the batch loops.
    """
    two = n >= 2.0
    one = n >= 1.0
    y3 = (ypp - (fp - fpp) / m * h) if two else (2.0 * y2 - y1 if one else 0.0)
    w1 = 5.0 * h / 12.0 if two else (0.5 * h if one else 0.0)
    w2 = 8.0 * h / 12.0 if two else (0.5 * h if one else 0.0)
    w3 = -h / 12.0 if two else 0.0
    return y3, w1, w2, w3


@njit(cache=True, forceinline=True, error_model="numpy")
def am3_singular(t, q0, v0, gi0, h, lh):
    """(lt, lt1, s0, s1q0, is0) of an am3 step from t: log t, log(t + h), the singular part
    S = v0 t^(1-q)/Gamma(2-q) at (t, q_n) and at (t + h, q_n), and its time integral over
    the step at q_n (gi0 = 1/Gamma(3-q_n), lh = log h). Branch-free."""
    lt, l1p = time_logs(t, h)
    lt1 = lt + l1p if t > 0.0 else lh
    s0 = singular_at(t, q0, v0, gi0, lt)
    s1q0 = singular_at(t + h, q0, v0, gi0, lt1)
    is0 = singular_integral(t, h, lh, q0, v0, gi0, lt, l1p)
    return lt, lt1, s0, s1q0, is0


@njit(cache=True, forceinline=True, error_model="numpy")
def am3_start(n, x, v, v0, r0, yp, xprev, rprev, sprev, eprev, fp, f, m, k, c, h, s0, s1q0, is0):
    """(jump, w, x0, base, xp, vp) of an am3 step from t, given :func:`am3_singular`'s s0, s1q0, is0.

    jump = (F_n - F_{n-1})/m, w the weight of v_{n+1} in x_{n+1} = x0 + w v_{n+1}, ``base``
    the order-free part of m v_{n+1}, and (xp, vp) the state predicted at t + h by
    Taylor's rule with the acceleration at t under the new force and its rate from the
    last step. The first step (n = 0) is trapezoidal. Branch-free.
    """
    g0 = -k * x - c * r0
    acc = (f + g0 - c * s0) / m
    one = n >= 1.0
    # two-step branch (n >= 1)
    jump_a = (f - fp) / m
    vp_ = yp + v0
    w_a = 5.0 * h / 12.0
    x0_a = x + h / 12.0 * (8.0 * v - vp_) + h * h * jump_a / 12.0
    gp = -k * xprev - c * rprev
    rest_a = h / 12.0 * (8.0 * g0 - gp) - c * (is0 - w_a * s1q0 - h / 12.0 * eprev)
    jerk_a = ((fp + g0 - c * s0) - (fp + gp - c * sprev)) / (m * h)
    # first step (n = 0): trapezoidal
    w_b = 0.5 * h
    x0_b = x + 0.5 * h * v
    rest_b = 0.5 * h * g0 - c * (is0 - w_b * s1q0)
    jump = jump_a if one else 0.0
    w = w_a if one else w_b
    x0 = x0_a if one else x0_b
    rest = rest_a if one else rest_b
    jerk = jerk_a if one else 0.0
    base = m * v + h * f - w * k * x0 + rest
    xp = x + h * v + 0.5 * h * h * acc + h * h * h * jerk / 6.0
    vp = v + h * acc + 0.5 * h * h * jerk
    return jump, w, x0, base, xp, vp


@njit(cache=True, forceinline=True, error_model="numpy")
def am3_solve_lane(n, t, lt1, v0, y, ym1, jump, w, x0, base, m, k, c, h, q1, a, ab, gi1, beta1, msum, phi0):
    """Candidate (x1, v1, r1) of an am3 step at t + h for the new order q1 (scalars of one row).

    (n, t, v0, y = y_n, ym1 = y_{n-1}) from the state, (lt1, jump, w, x0, base) from
    :func:`am3_singular` and :func:`am3_start`, (a, ab, gi1, beta1) the coefficients of :func:`order_coefs` at q1 and
    ``msum`` the mode sum at r = e^{q1 du} of the advanced modes (see :func:`_am3_solve`
    for the step). Branch-free.
    """
    hist = a * msum + ab * phi0 if q1 < 1.0 else 0.0
    s1 = singular_at(t + h, q1, v0, gi1, lt1)
    one = n >= 1.0
    g4 = beta1 / (3.0 - q1)
    cn_a = 0.5 * g4 * (5.0 - q1)
    ht_a = hist + cn_a * (-v0 - jump * h) + g4 * (1.0 - q1) * ((4.0 - q1) * y - 0.5 * ym1)
    extra_a = -c * jump * h * h * g4
    cn = cn_a if one else beta1
    ht = ht_a if one else hist - beta1 * v0
    extra = extra_a if one else 0.0
    v1 = (base - w * c * ht + extra - c * w * s1) / (m + w * (k * w + c * cn))
    x1 = x0 + w * v1
    r1 = ht + cn * v1 + jump * h * beta1
    return x1, v1, r1


@njit(cache=True, forceinline=True, error_model="numpy")
def _am3_setup(row, p, f, h, nodes):
    """Start an am3 step of row under force f: advance the modes, return the step's constants.

    Returns (c0, xp, vp): the tuple of the order-independent parts of the step (read by
    :func:`_am3_solve`) and the state predicted at t + h (:func:`am3_start`), whose law
    value starts the order iteration. The same functions as the batch loops of
    :mod:`.block`, so a row agrees with them bit for bit (the first interval is the
    quadratic through a line, :func:`am3_interval`, so the ``quad`` coefficients serve every step).
    """
    decay = nodes[NODE_DECAY]
    quad0 = nodes[NODE_QUAD0]
    quad1 = nodes[NODE_QUAD1]
    quad2 = nodes[NODE_QUAD2]
    qpar = nodes[NODE_QPAR]
    m = p[M]
    n = row[NS]
    y1 = row[V] - row[VI]  # y_n and y_{n-1}, both 0 at n = 0 (the state of a reset)
    y2 = row[YP]
    y3, w1, w2, w3 = am3_interval(n, m, h, y1, y2, row[YPP], row[FP], row[FPP])
    add_interval(row, decay, quad0, quad1, quad2, w1, w2, w3, y1, y2, y3)
    t = row[T]
    q0 = row[Q]
    gi0 = order_coefs_of(qpar, q0)[3]
    lt, lt1, s0, s1q0, is0 = am3_singular(t, q0, row[VI], gi0, h, math.log(h))
    jump, w, x0, base, xp, vp = am3_start(n, row[X], row[V], row[VI], row[R], row[YP], row[XP], row[RP], row[SP],
                                          row[EP], row[FP], f, m, p[K], p[C], h, s0, s1q0, is0)
    c0 = (n, t, lt, lt1, row[VI], row[V] - row[VI], row[YP], jump, w, x0, base, s0)
    return c0, xp, vp


@njit(cache=True, error_model="numpy")
def _am3_solve(row, p, h, qpar, c0, q1):
    """Candidate (x1, v1, r1, s1, gi1) at t + h for the new order q1 (after :func:`_am3_setup`).

    The step (derivation in this module's docstring), linear in v1 for a given q1:
    x1 = x0 + w v1 and m v1 = base + w g1 + (q1 terms), with g = -k x - c R~ on the
    Adams-Moulton weights (5, 8, -1) h/12 (trapezoid on the first step), R~ the regular
    part without the exact kink term of the force jump, and the singular part
    integrated exactly at q_n plus its change with q on the same weights
    (:func:`am3_solve_lane`).
    """
    n, t, lt, lt1, v0, y, ym1, jump, w, x0, base, s0 = c0
    r, a, ab, gi1, beta1 = order_coefs_of(qpar, q1)
    x1, v1, r1 = am3_solve_lane(n, t, lt1, v0, y, ym1, jump, w, x0, base, p[M], p[K], p[C], h, q1, a, ab, gi1,
                                beta1, mode_sum(row, r), row[PHI0])
    return x1, v1, r1, singular_at(t + h, q1, v0, gi1, lt1), gi1


@njit(cache=True, forceinline=True)
def am3_commit(row, c0, x1, v1, r1, q1, gi1, f, h):
    """Accept a solved am3 step: shift the previous-step columns, advance t and n."""
    n, t, lt, lt1, v0, y, ym1, jump, w, x0, base, s0 = c0
    row[EP] = s0 - singular_at(t, q1, v0, gi1, lt)
    row[SP] = s0
    row[XP] = row[X]
    row[RP] = row[R]
    row[YPP] = row[YP]
    row[YP] = y
    row[FPP] = row[FP]
    row[FP] = f
    row[T] = t + h
    row[NS] = n + 1.0
    row[X] = x1
    row[V] = v1
    row[R] = r1
    row[Q] = q1


@njit(cache=True, forceinline=True, error_model="numpy")
def begin(row, p, f, h, nodes, gi0, first):
    """Start an am3 step of one row (:func:`_am3_setup`); returns (ctx, xp, vp) like :func:`.trapezoid.begin`.

    ``gi0`` and ``first`` are not read: the am3 step takes its old-order coefficients from the row.
    """
    c0, xp, vp = _am3_setup(row, p, f, h, nodes)
    return (row, p, h, nodes[NODE_QPAR], c0), xp, vp


@njit(cache=True, forceinline=True, error_model="numpy")
def solve(ctx, q1):
    """The step's (x1, v1, r1, gi1) at the trial order q1 (``ctx`` from :func:`begin`)."""
    row, p, h, qpar, c0 = ctx
    x1, v1, r1, s1, gi1 = _am3_solve(row, p, h, qpar, c0, q1)
    return x1, v1, r1, gi1


@njit(cache=True, forceinline=True, error_model="numpy")
def commit(ctx, sol, q1, f, h):
    """Accept the solved step ``sol`` = (x1, v1, r1, gi1) at order q1 (:func:`am3_commit`)."""
    row, p, h_, qpar, c0 = ctx
    am3_commit(row, c0, sol[0], sol[1], sol[2], q1, sol[3], f, h)
