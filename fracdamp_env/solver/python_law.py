"""The step for an order law given as a Python callable q(x, v): the compiled scheme, the law from Python.

A Python function cannot be called from compiled code, so for a callable law
:class:`fracdamp_env.BatchSolver` runs the row loop of :func:`fracdamp_env.kernel.rows._step_row` in
Python: the scheme's compiled ``begin``, ``solve`` and ``commit`` (:mod:`fracdamp_env.kernel.trapezoid`,
:mod:`fracdamp_env.kernel.am3`) and the same order iteration, :func:`fracdamp_env.kernel.iteration.solve_order`,
run as Python (its ``py_func``) with the law evaluated by :meth:`fracdamp_env.solver.laws.OrderLaw.checked`. It
is slow (tens of microseconds per step) but computes what the compiled paths compute.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..kernel import am3, trapezoid
from ..kernel.iteration import solve_order
from ..kernel.special import order_coefs
from ..model.layout import LEFT_GUIDE, NODE_QPAR, OK, ORDER_RANGE, QS, Q
from .laws import LeftGuideError, OrderLaw, OrderRangeError


def callable_law_value(law: OrderLaw, x: float, v: float) -> tuple[float, int]:
    """(q, status) of a callable (Python) law at (x, v): the order iteration's ``law`` argument for the Python
    path, as :func:`fracdamp_env.kernel.iteration.law_value` is for a compiled (named or constant) law, which a
    Python callable cannot be. The law's LeftGuideError / OrderRangeError become the LEFT_GUIDE / ORDER_RANGE
    statuses."""
    try:
        return law.checked(float(x), float(v)), OK
    except LeftGuideError:
        return math.nan, LEFT_GUIDE
    except OrderRangeError:
        return math.nan, ORDER_RANGE


def step_row(scheme: Any, row: np.ndarray, p: np.ndarray, f: float, law: OrderLaw, nsub: int, h: float,
             nodes: tuple) -> int:
    """Advance one state ``row`` by ``nsub`` steps of ``scheme`` (a kernel scheme module); returns the status."""
    qpar = nodes[NODE_QPAR]
    gi0 = order_coefs(qpar[0], qpar[1], qpar[2], row[Q])[3]
    slope = row[QS]
    st = OK
    for sub in range(nsub):
        ctx, xp, vp = scheme.begin(row, p, f, h, nodes, gi0, sub == 0)
        qn, lst = callable_law_value(law, xp, vp)
        q1 = qn if lst == OK else row[Q]
        st, q1, sol, slope = solve_order.py_func(scheme.solve, ctx, callable_law_value, law, 0, q1, 0.0, 0.0,
                                                 math.inf, (0.0, 0.0, 0.0, 0.0), slope)
        if st != OK:
            return st
        scheme.commit(ctx, sol, q1, f, h)
        row[QS] = slope
        gi0 = sol[3]
    return st


def step_python_law(solver: Any, force: np.ndarray) -> None:
    """One control interval of every row of a :class:`fracdamp_env.BatchSolver` with a callable law."""
    scheme = am3 if solver.scheme == "am3" else trapezoid
    nodes = solver.nodes.arrays
    for i in range(solver.num):
        row = solver.state[i].copy()
        st = step_row(scheme, row, solver.params[i].copy(), float(force[i]), solver.law, solver.substeps, solver.h,
                      nodes)
        if st == OK:
            solver.state[i] = row
        solver.last_status[i] = st
