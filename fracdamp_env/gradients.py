"""The plant's gradients: the exact reverse mode (vector-Jacobian product) of a control interval.

:func:`step_vjp` takes a batch of solver rows, their forces and a cotangent of the rows after one
control interval (``substeps`` trapezoidal sub-steps) and returns the cotangents of the rows before it
(every memory mode included), of the forces and of the physical parameters. It is exact for the discrete
solver (the same steps the environments take; the derivation is in :mod:`fracdamp_env.kernel.adjoint`,
with the order's fixed point differentiated by the implicit function theorem), for every named law and a
constant order. The optimal controller (:mod:`agents.optimal`) and the MPC build their gradients on the
same kernel functions (:func:`fracdamp_env.kernel.adjoint.rollout` and ``interval_vjp``).

Limits, refused with an error naming the argument: the am3 scheme (its adjoint is not written yet:
``scheme``), and callable order laws (their derivatives are unknown: ``law``). Columns T, XI and VI
(the clock, x0 and v0) are constants of an episode and are not differentiated: their cotangents come
back as NaN (:data:`DIFFERENTIABLE` lists the columns that are). The env's stage cost and its gradient
are :func:`fracdamp_env.envs.reward.stage_cost` and
``stage_cost_grad``; the action a enters the force as F = F0 + max_force a.

A torch interface built on this is :mod:`fracdamp_env.torch_plant` (needs torch).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ._validation import as_array, finite_array
from .kernel.adjoint import N_PARAM_GRADS, interval_vjp, rollout
from .kernel.orders import CALLABLE
from .layout import PHI0, QC, QS, VI, XI, YP, C, K, L, M, Q, R, T, V, X

NOT_DIFFERENTIATED = (T, XI, VI)
"""State columns whose cotangent is not computed (NaN in :attr:`StepVJP.state`): the clock, x0 and v0, constants
of an episode."""
DIFFERENTIABLE = (X, V, YP, R, Q, PHI0)
"""The state columns the trapezoidal step is differentiated in, with every memory mode after ``PHI0``. Of the
others, QS (the order iteration's measured slope) changes no converged result (its cotangent is 0) and the am3
columns are not touched by the trapezoid (their cotangents pass through)."""


@dataclass(frozen=True)
class StepVJP:
    """Cotangents of one control interval's inputs (:func:`step_vjp`).

    Attributes:
        state: (N, ncols): the cotangent of the rows before the interval in the columns of
            :data:`DIFFERENTIABLE` and the memory modes (NaN in T, XI and VI, see :data:`NOT_DIFFERENTIATED`;
            0 in QS; the am3 columns pass through).
        force: (N,): of the interval's force F in N.
        params: (N, 5): of the parameter columns (mass m, stiffness k, damping c, guide half-length L,
            constant order q_c) of :mod:`fracdamp_env.layout`, at fixed other columns.
        status: (N,) int: 0, or the solver status of a row whose interval failed (its cotangents are NaN).
    """

    state: np.ndarray
    force: np.ndarray
    params: np.ndarray
    status: np.ndarray

    def physical(self, params: np.ndarray) -> dict[str, np.ndarray]:
        """The cotangents of (mass, eta, omega_n, guide_length, order) for the parameter rows ``params``
        (``solver.params``), through k = m omega_n^2 and c = 2 eta m omega_n^1.5 (paper, section 6)."""
        p = np.asarray(params, dtype=np.float64)
        m, k, c = p[:, M], p[:, K], p[:, C]
        w = np.sqrt(k / m)
        eta = c / (2.0 * m * w**1.5)
        lm, lk, lc = self.params[:, M], self.params[:, K], self.params[:, C]
        return {
            "mass": lm + lk * w * w + lc * 2.0 * eta * w**1.5,
            "eta": lc * 2.0 * m * w**1.5,
            "omega_n": lk * 2.0 * m * w + lc * 3.0 * eta * m * np.sqrt(w),
            "guide_length": self.params[:, L].copy(),
            "order": self.params[:, QC].copy(),
        }


@njit(cache=True)
def _rows_vjp(states, params, law, forces, nsub, h, u0, du, nodes, cot, out_state, out_force, out_par, status,
              after):
    """Per row: the interval's rollout, then its reverse mode (``after`` receives the rows after the interval)."""
    n, ncols = states.shape
    traj = np.empty((nsub + 1, ncols))
    f = np.empty(1)
    lam = np.empty(ncols)
    lpar = np.empty(N_PARAM_GRADS)
    for i in range(n):
        f[0] = forces[i]
        st, _ = rollout(states[i], params[i], law, f, nsub, h, nodes, traj)
        status[i] = st
        if st != 0:
            out_state[i, :] = np.nan
            out_force[i] = np.nan
            out_par[i, :] = np.nan
            after[i, :] = np.nan
            continue
        after[i, :] = traj[nsub]
        lam[:] = cot[i]
        lpar[:] = 0.0
        out_force[i] = interval_vjp(traj, 0, params[i], law, nsub, h, u0, du, nodes, lam, lpar)
        out_state[i, :] = lam
        out_par[i, :] = lpar


def check_differentiable(solver: object) -> None:
    """ValueError naming 'scheme' or 'law' if the plant's gradients do not cover ``solver``."""
    if getattr(solver, "scheme", None) != "trapezoid":
        raise ValueError(f"'scheme' = {getattr(solver, 'scheme', None)!r}: the plant's gradients are written for the "
                         "trapezoidal step only (the am3 adjoint is not written yet); make the solver or env with "
                         "scheme='trapezoid'")
    if solver.law.code == CALLABLE:  # type: ignore[attr-defined]
        raise ValueError("'law' is a callable, whose derivatives dq/dx, dq/dv are unknown: the plant's gradients "
                         "take a named law or a constant order")


def step_vjp(solver: object, force: object, cotangent: object, state: object = None) -> StepVJP:
    """Cotangents of the inputs of one control interval of ``solver`` (a :class:`fracdamp_env.BatchSolver`).

    Args:
        solver: the batch solver (its law, parameters, memory nodes, dt and sub-steps; trapezoidal scheme).
        force: (N,) forces in N held over the interval.
        cotangent: (N, ncols) cotangent of the rows after the interval (e.g. dJ/d(state_{n+1})).
        state: (N, ncols) rows before the interval; default the solver's current state. The solver itself
            is not changed.

    Returns:
        :class:`StepVJP` with the cotangents of the state, the forces and the parameters.
    """
    check_differentiable(solver)
    n = solver.num  # type: ignore[attr-defined]
    ncols = solver.state.shape[1]  # type: ignore[attr-defined]
    states = solver.get_state() if state is None else finite_array("state", state, (n, ncols))  # type: ignore
    forces = as_array("force", force, (n,))
    cot = finite_array("cotangent", cotangent, (n, ncols))
    out = vjp_arrays(solver, states, forces, cot)
    return out[0]


def vjp_arrays(solver: object, states: np.ndarray, forces: np.ndarray, cot: np.ndarray,
         params: np.ndarray | None = None) -> tuple[StepVJP, np.ndarray]:
    """(:class:`StepVJP`, the rows after the interval) for validated arrays; ``params`` (N, 5) replaces the
    solver's parameter rows (the solver is never changed)."""
    params = solver.params if params is None else params  # type: ignore[attr-defined]
    n, ncols = states.shape
    nd = solver.nodes  # type: ignore[attr-defined]
    out_state = np.empty((n, ncols))
    out_force = np.empty(n)
    out_par = np.empty((n, N_PARAM_GRADS))
    status = np.zeros(n, dtype=np.int64)
    after = np.empty((n, ncols))
    _rows_vjp(np.ascontiguousarray(states), np.ascontiguousarray(params, dtype=np.float64), solver.law.code,  # type: ignore
              np.ascontiguousarray(forces), solver.substeps, solver.h, nd.u0, nd.du, nd.arrays,  # type: ignore
              np.ascontiguousarray(cot), out_state, out_force, out_par, status, after)
    out_state[:, list(NOT_DIFFERENTIATED)] = np.nan
    out_state[:, QS] = 0.0
    return StepVJP(out_state, out_force, out_par, status), after


def step_rows(solver: object, force: object, state: object = None) -> tuple[np.ndarray, np.ndarray]:
    """(rows after one control interval, status) from ``state`` (default: the solver's) under ``force``, without
    changing the solver: the forward pass of :func:`step_vjp`, through the same kernel functions."""
    check_differentiable(solver)
    n = solver.num  # type: ignore[attr-defined]
    ncols = solver.state.shape[1]  # type: ignore[attr-defined]
    states = solver.get_state() if state is None else finite_array("state", state, (n, ncols))  # type: ignore
    forces = as_array("force", force, (n,))
    after = np.empty((n, ncols))
    status = np.zeros(n, dtype=np.int64)
    _rows_forward(np.ascontiguousarray(states), np.ascontiguousarray(solver.params), solver.law.code,  # type: ignore
                  forces, solver.substeps, solver.h, solver.nodes.arrays, after, status)  # type: ignore
    return after, status


@njit(cache=True)
def _rows_forward(states, params, law, forces, nsub, h, nodes, after, status):
    """Per row, the interval's rollout: the rows after it into ``after`` (NaN where it failed)."""
    n, ncols = states.shape
    traj = np.empty((nsub + 1, ncols))
    f = np.empty(1)
    for i in range(n):
        f[0] = forces[i]
        st, _ = rollout(states[i], params[i], law, f, nsub, h, nodes, traj)
        status[i] = st
        if st == 0:
            after[i, :] = traj[nsub]
        else:
            after[i, :] = np.nan
