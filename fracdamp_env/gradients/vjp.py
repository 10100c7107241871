"""The plant's gradients: the exact reverse mode (vector-Jacobian product) of a control interval.

:func:`step_vjp` takes a batch of solver rows, their forces and a cotangent of the rows after one
control interval (``substeps`` sub-steps of either scheme) and returns the cotangents of the rows before it
(every memory mode included), of the forces and of the physical parameters. It is exact for the discrete
solver (the same steps the environments take; the derivations are in :mod:`fracdamp_env.kernel.adjoint`
for the trapezoid and :mod:`fracdamp_env.kernel.am3_adjoint` for am3, with the order's fixed point
differentiated by the implicit function theorem), for every named law and a constant order. The optimal
controller (:mod:`agents.optimal`) and the MPC build their gradients on the
same kernel functions (:func:`fracdamp_env.kernel.adjoint.rollout` and ``interval_vjp``).

Limit, refused with an error naming the argument: callable order laws (their derivatives are unknown:
``law``). Columns T, XI and VI (the clock, x0 and v0), and NS (am3's step count) are constants of an episode
and are not differentiated: their cotangents come back as NaN (:data:`DIFFERENTIABLE` and
:data:`DIFFERENTIABLE_AM3` list the columns that are). The env's stage cost and its gradient
are :func:`fracdamp_env.envs.reward.stage_cost` and
``stage_cost_grad``; the action a enters the force as F = F0 + max_force a.

A torch interface built on this is :mod:`fracdamp_env.gradients.torch_plant` (needs torch).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from ..kernel.adjoint import N_PARAM_GRADS, interval_vjp_am3, interval_vjp_trapezoid, rollout_am3, rollout_trapezoid
from ..kernel.block_work import soa_pad
from ..kernel.options import scheme_njit
from ..kernel.orders import CALLABLE
from ..kernel.rows import SMALL_BATCH, copy_into
from ..kernel.vjp_block import interval_vjp_block, workspace
from ..model.layout import EP, FP, FPP, NS, PHI0, QC, QS, RP, SP, VI, XI, XP, YP, YPP, C, K, L, M, Q, R, T, V, X
from ..util.validation import as_array, finite_array

NOT_DIFFERENTIATED = (T, XI, VI)
"""State columns whose cotangent is not computed (NaN in :attr:`StepVJP.state`): the clock, x0 and v0, constants
of an episode (and NS, the step count, for am3)."""
DIFFERENTIABLE = (X, V, YP, R, Q, PHI0)
"""The state columns the trapezoidal step is differentiated in, with every memory mode after ``PHI0``. Of the
others, QS (the order iteration's measured slope) changes no converged result (its cotangent is 0) and the am3
columns are not touched by the trapezoid (their cotangents pass through)."""
DIFFERENTIABLE_AM3 = (X, V, YP, R, Q, XP, RP, YPP, SP, EP, FP, FPP, PHI0)
"""The state columns the am3 step is differentiated in, with every memory mode after ``PHI0``: the trapezoid's
and the previous-step columns (SP's cotangent is 0: only the order iteration's predictor reads it)."""


@dataclass(frozen=True)
class StepVJP:
    """Cotangents of one control interval's inputs (:func:`step_vjp`).

    Attributes:
        state: (N, ncols): the cotangent of the rows before the interval in the columns of
            :data:`DIFFERENTIABLE` (:data:`DIFFERENTIABLE_AM3` for am3) and the memory modes (NaN in T, XI and VI,
            see :data:`NOT_DIFFERENTIATED`, and in NS for am3; 0 in QS; for the trapezoid the am3 columns pass
            through).
        force: (N,): of the interval's force F in N.
        params: (N, 5): of the parameter columns (mass m, stiffness k, damping c, guide half-length L,
            constant order q_c) of :mod:`fracdamp_env.model.layout`, at fixed other columns.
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


def _rows_pair(am3: bool) -> tuple:
    """The row-path forward and reverse sweeps of one scheme, each compiled with that scheme's code only (``am3``
    is a closure constant; the scheme's rollout and reverse mode are module globals chosen by it, since a compiled
    function passed in or captured would give the cache a key no later process finds)."""

    @scheme_njit(am3, cache=True)
    def rows_vjp(states, params, law, forces, nsub, h, u0, du, nodes, cot, out_state, out_force, out_par, status,
                 after):
        """Per row: the interval's rollout, then its reverse mode (``after`` receives the rows after the
        interval)."""
        n, ncols = states.shape
        traj = np.empty((nsub + 1, ncols))
        f = np.empty(1)
        lam = np.empty(ncols)
        lpar = np.empty(N_PARAM_GRADS)
        zero = np.int64(0)  # not the literal 0, which would compile a second interval_vjp
        for i in range(n):
            f[0] = forces[i]
            if am3:
                st, _ = rollout_am3(states[i], params[i], law, f, nsub, h, nodes, traj)
            else:
                st, _ = rollout_trapezoid(states[i], params[i], law, f, nsub, h, nodes, traj)
            status[i] = st
            if st != 0:
                out_state[i, :] = np.nan
                out_force[i] = np.nan
                out_par[i, :] = np.nan
                after[i, :] = np.nan
                continue
            copy_into(after[i], traj[nsub])
            copy_into(lam, cot[i])
            lpar[:] = 0.0
            if am3:
                out_force[i] = interval_vjp_am3(traj, zero, params[i], law, nsub, h, u0, du, nodes, lam, lpar)
            else:
                out_force[i] = interval_vjp_trapezoid(traj, zero, params[i], law, nsub, h, u0, du, nodes, lam, lpar)
            copy_into(out_state[i], lam)
            copy_into(out_par[i], lpar)

    @scheme_njit(am3, cache=True)
    def rows_forward(states, params, law, forces, nsub, h, nodes, after, status):
        """Per row, the interval's rollout: the rows after it into ``after`` (NaN where it failed)."""
        n, ncols = states.shape
        traj = np.empty((nsub + 1, ncols))
        f = np.empty(1)
        for i in range(n):
            f[0] = forces[i]
            if am3:
                st, _ = rollout_am3(states[i], params[i], law, f, nsub, h, nodes, traj)
            else:
                st, _ = rollout_trapezoid(states[i], params[i], law, f, nsub, h, nodes, traj)
            status[i] = st
            if st == 0:
                copy_into(after[i], traj[nsub])
            else:
                after[i, :] = np.nan

    return rows_vjp, rows_forward


_ROWS = {"trapezoid": _rows_pair(False), "am3": _rows_pair(True)}
"""The row path's (reverse sweep, forward pass) by scheme."""


def check_differentiable(solver: object) -> None:
    """ValueError naming 'scheme' or 'law' if the plant's gradients do not cover ``solver``."""
    if getattr(solver, "scheme", None) not in ("trapezoid", "am3"):
        raise ValueError(f"'scheme' = {getattr(solver, 'scheme', None)!r}: the plant's gradients are written for the "
                         "'trapezoid' and 'am3' schemes")
    if solver.law.code == CALLABLE:  # type: ignore[attr-defined]
        raise ValueError("'law' is a callable, whose derivatives dq/dx, dq/dv are unknown: the plant's gradients "
                         "take a named law or a constant order")


def step_vjp(solver: object, force: object, cotangent: object, state: object = None) -> StepVJP:
    """Cotangents of the inputs of one control interval of ``solver`` (a :class:`fracdamp_env.BatchSolver`).

    Args:
        solver: the batch solver (its law, parameters, memory nodes, dt, sub-steps and scheme).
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
    # the solver's state is read, never written (the kernels copy it into their work arrays)
    states = solver.state if state is None else finite_array("state", state, (n, ncols))  # type: ignore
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
    if n > SMALL_BATCH:
        _block_vjp(solver, states, forces, cot, params, out_state, out_force, out_par, status, after)
    else:
        rows_vjp = _ROWS[solver.scheme][0]  # type: ignore[attr-defined]
        rows_vjp(np.ascontiguousarray(states), np.ascontiguousarray(params, dtype=np.float64), solver.law.code,
                 np.ascontiguousarray(forces), solver.substeps, solver.h, nd.u0, nd.du, nd.arrays,  # type: ignore
                 np.ascontiguousarray(cot), out_state, out_force, out_par, status, after)
    out_state[:, list(NOT_DIFFERENTIATED)] = np.nan
    if solver.scheme == "am3":  # type: ignore[attr-defined]
        out_state[:, NS] = np.nan
    out_state[:, QS] = 0.0
    return StepVJP(out_state, out_force, out_par, status), after


_WORK = threading.local()
"""Per thread, the work arrays of the last batch-layout VJP (:func:`fracdamp_env.kernel.vjp_block.workspace`),
kept for the next call of the same sizes (a VJP per decision of a training loop)."""


def _block_vjp(solver: object, states: np.ndarray, forces: np.ndarray, cot: np.ndarray, params: np.ndarray,
               out_state: np.ndarray, out_force: np.ndarray, out_par: np.ndarray, status: np.ndarray,
               after: np.ndarray) -> None:
    """:func:`vjp_arrays`'s work for a batch of more than SMALL_BATCH rows, in the batch layout
    (:func:`fracdamp_env.kernel.vjp_block.interval_vjp_block`)."""
    n, ncols = states.shape
    nsub = solver.substeps  # type: ignore[attr-defined]
    key = (n, ncols, nsub)
    if getattr(_WORK, "key", None) != key:
        _WORK.key, _WORK.arrays = key, workspace(n, ncols, nsub, soa_pad(n))
    nd = solver.nodes  # type: ignore[attr-defined]
    # column-major inputs: for the solver's own state and parameters (views of its column storage) a row copy
    interval_vjp_block(np.ascontiguousarray(states.T), np.ascontiguousarray(params.T, dtype=np.float64),
                       np.ascontiguousarray(forces), solver.law.code, nsub, solver.h, nd.u0, nd.du,  # type: ignore
                       nd.arrays, np.ascontiguousarray(cot), out_state, out_par, out_force, status, after,
                       solver.scheme == "am3", _WORK.arrays)  # type: ignore[attr-defined]


def step_rows(solver: object, force: object, state: object = None) -> tuple[np.ndarray, np.ndarray]:
    """(rows after one control interval, status) from ``state`` (default: the solver's) under ``force``, without
    changing the solver: the forward pass of :func:`step_vjp`, through the same kernel functions."""
    check_differentiable(solver)
    n = solver.num  # type: ignore[attr-defined]
    ncols = solver.state.shape[1]  # type: ignore[attr-defined]
    # the solver's state is read, never written (the kernels copy it into their work arrays)
    states = solver.state if state is None else finite_array("state", state, (n, ncols))  # type: ignore
    forces = as_array("force", force, (n,))
    return forward_arrays(solver, states, forces)


def forward_arrays(solver: object, states: np.ndarray, forces: np.ndarray,
                   params: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(rows after the interval, status) for validated arrays, as :func:`step_rows`; ``params`` (N, 5) replaces the
    solver's parameter rows (the solver is never changed). The forward pass alone: :func:`vjp_arrays` without the
    reverse sweep."""
    params = solver.params if params is None else params  # type: ignore[attr-defined]
    after = np.empty(states.shape)
    status = np.zeros(states.shape[0], dtype=np.int64)
    rows_forward = _ROWS[solver.scheme][1]  # type: ignore[attr-defined]
    rows_forward(np.ascontiguousarray(states), np.ascontiguousarray(params, dtype=np.float64), solver.law.code,
                 np.ascontiguousarray(forces), solver.substeps, solver.h, solver.nodes.arrays,  # type: ignore
                 after, status)
    return after, status


