"""The order laws q(x, v) in compiled form, with their gradients (paper, eqs. 4.1.8 and 4.2.1).

The one definition of each law: :class:`fracdamp_env.solver.laws.OrderLaw` evaluates a named law
through :func:`order_at` (and decides where it is defined from its status), the solver steps
with it, and the adjoints take :func:`order_grad` (the row path, :mod:`agents.optimal`) and
:func:`order_grad_lane` (the batch layout).
The integer codes below name the laws in compiled code; :data:`NAMED` gives them their names.
Adding a law is an edit of this file alone: a code, its name in :data:`NAMED` (and in
:data:`GUIDED` if it has a guide), and a branch in :func:`order_at`, :func:`order_grad` (and
:func:`order_grad_guide` for a guided law), :func:`order_grad_lane` (the same gradients for the batch-layout
adjoint) and :func:`law_rows` (``tests/meta/test_one_definition.py`` does it on a copy of the package).
"""

from __future__ import annotations

import math

from numba import njit

from ..model.layout import LEFT_GUIDE, OK, ORDER_RANGE, QC, L
from .vmath import vexp

CONSTANT = 0
"""A constant order (the parameter column ``QC``)."""
VISCOELASTIC = 1
"""q = 0.5 + 0.5 tanh|v| (eq. 4.1.8)."""
VISCOUS_VISCOELASTIC = 2
"""q = (1 + (x/L)^2) / 2 on the guide |x| <= L (eq. 4.2.1)."""
VISCOELASTIC_VISCOUS = 3
"""q = (1 - (x/L)^2) / 2 inside the guide |x| < L (eq. 4.2.1)."""
CALLABLE = 4
"""A Python callable q(x, v): stepped through the Python path of :class:`fracdamp_env.BatchSolver`."""

NAMED = {
    "viscoelastic": VISCOELASTIC,
    "viscous-viscoelastic": VISCOUS_VISCOELASTIC,
    "viscoelastic-viscous": VISCOELASTIC_VISCOUS,
}
"""The paper's name of each named law -> its code (``fracdamp_env.LAW_NAMES`` are the keys)."""
GUIDED = frozenset({VISCOUS_VISCOELASTIC, VISCOELASTIC_VISCOUS})
"""Codes of the laws defined only on the guide (:func:`order_at` reports ``LEFT_GUIDE`` off it)."""
RANGES = {
    VISCOELASTIC: (0.5, 1.0),
    VISCOUS_VISCOELASTIC: (0.5, 1.0),
    VISCOELASTIC_VISCOUS: (0.0, 0.5),
}
"""The orders each named law can take (on its guide): the solver's default step is chosen for the stiffest of
them (:func:`fracdamp_env.model.params.resolved_substeps`); a law without an entry (a callable) may take any order in
(0, 1]."""


@njit(cache=True, forceinline=True, error_model="numpy")
def order_at(law, gl, qc, x, v):
    """Order q and a status code for law code ``law`` at (x, v); gl = guide half-length L, qc = constant order.

    Written without early returns so that a loop over rows with a fixed law vectorises.
    The viscoelastic law 0.5 + 0.5 tanh|v| (eq. 4.1.8) is evaluated as the equal
    1 - 1/(1 + e^{2|v|}), accurate to an ulp of q.
    """
    st = OK
    if law == CONSTANT:
        q = qc
    elif law == VISCOELASTIC:
        q = 1.0 - 1.0 / (1.0 + vexp(2.0 * abs(v)))
    elif law == VISCOUS_VISCOELASTIC:
        r = x / gl
        q = 0.5 * (1.0 + r * r)
        st = LEFT_GUIDE if abs(r) > 1.0 else OK
    elif law == VISCOELASTIC_VISCOUS:
        r = x / gl
        q = 0.5 * (1.0 - r * r)
        st = LEFT_GUIDE if abs(r) >= 1.0 else OK
    else:
        q = math.nan
        st = ORDER_RANGE
    if st == OK and not (q > 0.0 and q <= 1.0):
        st = ORDER_RANGE
    return q, st


@njit(cache=True, error_model="numpy")
def order(law, p, x, v):
    """Order q and a status code for law code ``law`` with parameter row ``p`` at (x, v) (:func:`order_at`)."""
    return order_at(law, p[L], p[QC], x, v)


@njit(cache=True)
def order_grad(law, p, x, v):
    """(dq/dx, dq/dv) of the order law at (x, v); sign(0) = 0 for the |v| of the viscoelastic law.

    q = 1/2 + tanh|v|/2 gives dq/dv = sech^2(v) sign(v)/2 (at v = 0, where |v| has no
    derivative, the mid-point of the one-sided derivatives); the position laws give +-x/L^2;
    a constant order 0.
    """
    if law == VISCOELASTIC:
        th = math.tanh(abs(v))
        s = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
        return 0.0, 0.5 * (1.0 - th * th) * s
    if law == VISCOUS_VISCOELASTIC:
        return x / (p[L] * p[L]), 0.0
    if law == VISCOELASTIC_VISCOUS:
        return -x / (p[L] * p[L]), 0.0
    return 0.0, 0.0


@njit(cache=True)
def order_grad_guide(law, p, x, v):
    """dq/dL of the order law at (x, v) for the guide half-length L: -+x^2/L^3 for the position laws
    q = (1 +- (x/L)^2)/2, 0 for the others (the plant's gradient in L, :mod:`fracdamp_env.gradients.vjp`)."""
    if law == VISCOUS_VISCOELASTIC:
        return -x * x / (p[L] * p[L] * p[L])
    if law == VISCOELASTIC_VISCOUS:
        return x * x / (p[L] * p[L] * p[L])
    return 0.0


@njit(cache=True, forceinline=True, error_model="numpy")
def order_grad_lane(law, gl, x, v):
    """(dq/dx, dq/dv, dq/dL) of the order law at (x, v) with guide half-length ``gl``: :func:`order_grad` and
    :func:`order_grad_guide` in one branch-free function per law, for the vectorised loops of the batch-layout
    reverse mode (:mod:`.adjoint_block`, :mod:`.am3_adjoint_block`); sech^2|v| = 4 e^{-2|v|} / (1 + e^{-2|v|})^2,
    so it agrees with :func:`order_grad` to rounding. A constant order (and any code without a branch) has
    gradient 0."""
    if law == VISCOELASTIC:
        e = vexp(-2.0 * abs(v))
        s = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
        return 0.0, 2.0 * e / ((1.0 + e) * (1.0 + e)) * s, 0.0
    if law == VISCOUS_VISCOELASTIC:
        return x / (gl * gl), 0.0, -x * x / (gl * gl * gl)
    if law == VISCOELASTIC_VISCOUS:
        return -x / (gl * gl), 0.0, x * x / (gl * gl * gl)
    return 0.0, 0.0, 0.0


@njit(inline="always", error_model="numpy")
def law_rows(law, gl_, qc_, x_, v_, q_, st_, n):
    """q_[i], st_[i] = :func:`order_at` at (x_[i], v_[i]) for i < n: one loop per law, so each vectorises."""
    if law == CONSTANT:
        for i in range(n):
            q_[i], st_[i] = order_at(CONSTANT, gl_[i], qc_[i], x_[i], v_[i])
    elif law == VISCOELASTIC:
        for i in range(n):
            q_[i], st_[i] = order_at(VISCOELASTIC, gl_[i], qc_[i], x_[i], v_[i])
    elif law == VISCOUS_VISCOELASTIC:
        for i in range(n):
            q_[i], st_[i] = order_at(VISCOUS_VISCOELASTIC, gl_[i], qc_[i], x_[i], v_[i])
    elif law == VISCOELASTIC_VISCOUS:
        for i in range(n):
            q_[i], st_[i] = order_at(VISCOELASTIC_VISCOUS, gl_[i], qc_[i], x_[i], v_[i])
    else:
        for i in range(n):
            q_[i] = math.nan
            st_[i] = ORDER_RANGE
