"""Discrete-time LQR on the solver's own linear model at a frozen order, with saturation.

The model
---------
At a constant order q and with the initial velocity folded into the memory (v0 = 0 in
the kernel's split x = x0 + v0 t + w, so that y = v and the memory modes are modes of
the velocity itself), one control interval of the solver (``substeps`` trapezoidal
sub-steps, force held) is an exactly linear map of the kernel state

    z = (X, V, YP, R, PHI0, PHI_1..PHI_J)      (position, velocity, previous sub-step
                                                velocity, regular part of D^q x, modes)

    z_{n+1} = A z_n + B u_n.

A and B are extracted by stepping the compiled kernel (:func:`fracdamp_env.solver.compiled.step_rows`) on unit vectors,
so the model is the simulator's discretisation, not an approximation of it. Two exact
reductions follow:

* the zero-frequency mode obeys the invariant PHI0 - X + h/2 (V + YP) = -x0 (it is the
  integral of the velocity); it is eliminated with c* = 0, which drops a constant force
  c w_tail(q) x0 of order 1e-3 x0 N from the model;
* at q = 1 the memory plays no part and R = V after each sub-step: the model is (X, V).

The order is frozen at q* = q(0, 0), the order law at the equilibrium: since the damper
force c D^q x vanishes at the equilibrium, the first-order variation of q does not
enter the linearisation, so this is the plant linearised about x = v = 0 (q* = 0.5 for
the viscoelastic and viscous-viscoelastic laws).

The cost is the env's reward on the *post-step* state, stage cost
l_n = dt (w_x x_{n+1}^2 + w_v (v_{n+1}/omega_n)^2 + c_a (u_n/u_max)^2), i.e. with
z_{n+1} = A z_n + B u_n the DARE is solved with Q = A' Qz A, R = dt c_a / u_max^2 + B' Qz B
and cross term S = A' Qz B (``scipy.linalg.solve_discrete_are``), u = -K z, and the
action is saturated to |u| <= u_max.

Reading the state
-----------------
The observation (x, v, q) is not a Markov state of the plant: the damper remembers.
The controller reads the true solver row from ``env.unwrapped.solver`` and maps it to the
model's coordinates (documented in :meth:`LQRController.model_state`): with the kernel's
y = v - v0, the velocity modes are PHI_j + v0 (e^{-w_j h} - e^{-w_j t}) / w_j, the
previous velocity is YP + v0 and R becomes D^q x = R + v0 t^{1-q}/Gamma(2-q).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla

from fracdamp_env.envs.reward import quadratic_weights
from fracdamp_env.model.layout import N_SCALARS, OK, PHI, PHI0, QC, VI, YP, Q, R, T, V, X
from fracdamp_env.solver.compiled import CONSTANT, law_order, singular_part, step_rows

from .base import Controller, Plant, plant_from_env


@dataclass(frozen=True)
class LinearModel:
    """z_{n+1} = A z_n + B u_n over one control interval, with ``names`` of the coordinates.

    Attributes:
        A: (d, d) state matrix; B: (d, 1) input matrix (per N of force).
        q: the frozen order.
        names: coordinate names, ("X", "V") at q = 1, else ("X", "V", "YP", "R", "PHI_1", ...).
    """

    A: np.ndarray
    B: np.ndarray
    q: float
    names: tuple[str, ...]

    @property
    def dim(self) -> int:
        """State dimension d."""
        return int(self.A.shape[0])


def _kernel_layout(plant: Plant, q: float) -> tuple[np.ndarray, np.ndarray]:
    """The embedding E (kernel row <- model state) and projection P (model state <- row)."""
    ncols = N_SCALARS + plant.nodes.n_modes
    h = plant.h
    if q >= 1.0:
        E = np.zeros((ncols, 2))
        E[X, 0] = 1.0
        E[V, 1] = 1.0
        E[YP, 1] = 1.0
        E[R, 1] = 1.0  # R = D^1 x - v0 = V at q = 1 with v0 = 0
        P = np.zeros((2, ncols))
        P[0, X] = 1.0
        P[1, V] = 1.0
        return E, P
    cols = [X, V, YP, R] + list(range(PHI, ncols))
    d = len(cols)
    E = np.zeros((ncols, d))
    P = np.zeros((d, ncols))
    for i, c in enumerate(cols):
        E[c, i] = 1.0
        P[i, c] = 1.0
    # PHI0 = X - h/2 (V + YP) on the invariant manifold c* = 0.
    E[PHI0, 0] = 1.0
    E[PHI0, 1] = -0.5 * h
    E[PHI0, 2] = -0.5 * h
    return E, P


def _step_row(plant: Plant, q: float, row: np.ndarray, force: float) -> np.ndarray:
    """One control interval of the kernel at constant order q (v0 = 0)."""
    nd = plant.nodes
    p = plant.params.copy()
    p[QC] = q
    st = row.reshape(1, -1).copy()
    status = np.zeros(1, dtype=np.int64)
    step_rows(st, p.reshape(1, -1), np.array([force]), CONSTANT, plant.substeps, plant.h, nd.arrays, status)
    if status[0] != OK:
        raise RuntimeError(f"kernel step failed with status {int(status[0])} while extracting the model")
    return st[0]


def linear_model(plant: Plant, q: float) -> LinearModel:
    """Extract (A, B) of one control interval at frozen order ``q`` in (0, 1] from the kernel.

    The map is linear in the kernel state when the order is constant and v0 = 0, so the
    columns of A are the steps of the unit vectors (zero force) and B is the step of
    the zero state under a unit force.
    """
    if not (0.0 < q <= 1.0):
        raise ValueError(f"'q' must lie in (0, 1], got {q!r}")
    E, P = _kernel_layout(plant, q)
    d = E.shape[1]
    base = np.zeros(E.shape[0])
    base[T] = 1.0  # any t > 0: with v0 = 0 the singular part vanishes
    base[Q] = q
    A = np.empty((d, d))
    for i in range(d):
        row = base.copy()
        row += E[:, i]
        row[T] = 1.0
        row[Q] = q
        A[:, i] = P @ _step_row(plant, q, row, 0.0)
    B = (P @ _step_row(plant, q, base, 1.0)).reshape(d, 1)
    if q >= 1.0:
        names: tuple[str, ...] = ("X", "V")
    else:
        names = ("X", "V", "YP", "R") + tuple(f"PHI_{j + 1}" for j in range(plant.nodes.n_modes))
    return LinearModel(A, B, float(q), names)


def dlqr_post_step(model: LinearModel, plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    """Gain K (1, d) and Riccati solution P of the env's cost on the model: u = -K z.

    Stage cost dt (w_x x_{n+1}^2 + w_v (v_{n+1}/omega_n)^2 + c_a (u_n/u_max)^2) with
    z_{n+1} = A z_n + B u_n, i.e. Q = A' Qz A, R = r + B' Qz B, S = A' Qz B.
    """
    A, B = model.A, model.B
    d = model.dim
    qx, qv, qa = quadratic_weights(plant.position_weight, plant.velocity_weight, plant.action_cost, plant.dt,
                                   plant.omega_n)  # the env's stage cost as a quadratic form
    Qz = np.zeros((d, d))
    Qz[0, 0] = qx
    Qz[1, 1] = qv
    r = qa / plant.max_force**2
    Q = A.T @ Qz @ A
    R = np.array([[r]]) + B.T @ Qz @ B
    S = A.T @ Qz @ B
    Q = 0.5 * (Q + Q.T)
    P = sla.solve_discrete_are(A, B, Q, R, s=S)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A + S.T)
    return K, P


def dlqr_delayed(model: LinearModel, plant: Plant) -> np.ndarray:
    """Gain K (1, d + D) of the env's cost on the model with an actuator delay of D = ``plant.delay`` steps:
    u_n = -K (z_n, f_1 .. f_D), f_1 the pending force that acts now, f_D the last one given.

    The state is augmented by the pending forces: z_{n+1} = A z_n + B f_1, f_k <- f_{k+1}, f_D <- u_n. The stage
    cost of z_{n+1} is a quadratic form of the augmented state (Q = M' Qz M with M = [A, B, 0]); each force's cost
    r u^2 is charged when it is decided (R = r) instead of when it acts, which changes no infinite-horizon sum.
    """
    A, B = model.A, model.B
    d, D = model.dim, int(plant.delay)
    qx, qv, qa = quadratic_weights(plant.position_weight, plant.velocity_weight, plant.action_cost, plant.dt,
                                   plant.omega_n)
    Qz = np.zeros((d, d))
    Qz[0, 0] = qx
    Qz[1, 1] = qv
    Aa = np.zeros((d + D, d + D))
    Aa[:d, :d] = A
    Aa[:d, d] = B[:, 0]
    for k in range(D - 1):
        Aa[d + k, d + k + 1] = 1.0
    Ba = np.zeros((d + D, 1))
    Ba[-1, 0] = 1.0
    Mz = Aa[:d]  # the augmented state to z_{n+1}
    Q = Mz.T @ Qz @ Mz
    Q = 0.5 * (Q + Q.T)
    R = np.array([[qa / plant.max_force**2]])
    P = sla.solve_discrete_are(Aa, Ba, Q, R)
    return np.linalg.solve(R + Ba.T @ P @ Ba, Ba.T @ P @ Aa)


def equilibrium_order(plant: Plant) -> float:
    """q* = q(0, 0): the order law at the equilibrium (the constant for a constant law)."""
    q, st = law_order(plant.law_code, plant.params, 0.0, 0.0)
    if st != OK:
        raise ValueError(f"the order law gives no valid order at the equilibrium (q = {q!r})")
    return float(q)


class LQRController(Controller):
    """Saturated discrete LQR u = sat(-K z) on the solver's linear model at a frozen order.

    The state z is read from ``env.unwrapped.solver`` (see the module docstring), not
    from the observation; with an actuator delay it is completed by the pending forces
    (:func:`dlqr_delayed`). The gain is designed for the episode's parameters and cached
    per parameter row.

    Args:
        env: the made env (single, not vectorised).
        q: frozen design order (default: the law's order at the equilibrium).
    """

    name = "lqr"
    needs_env = True

    def __init__(self, env: Any, q: float | None = None) -> None:
        super().__init__(env)
        self._q = q
        self._gains: dict[tuple, tuple[LinearModel, np.ndarray]] = {}
        self.design()

    def design(self, plant: Plant | None = None) -> tuple[LinearModel, np.ndarray]:
        """Model and gain for the env's current parameters (cached)."""
        plant = plant_from_env(self.env, horizon=1) if plant is None else plant
        q = equilibrium_order(plant) if self._q is None else float(self._q)
        key = (tuple(plant.params.tolist()), q, plant.dt, plant.substeps, plant.max_force, plant.action_cost,
               plant.position_weight, plant.velocity_weight, plant.omega_n, plant.delay)
        if key not in self._gains:
            model = linear_model(plant, q)
            K = dlqr_delayed(model, plant) if plant.delay else dlqr_post_step(model, plant)[0]
            self._gains[key] = (model, K)
        self.model, self.K = self._gains[key]
        self.plant = plant
        return self.model, self.K

    @staticmethod
    def model_state(row: np.ndarray, plant: Plant, model: LinearModel) -> np.ndarray:
        """Map a solver row to the model coordinates (velocity modes, D^q x; see module docstring)."""
        v0 = row[VI]
        t = row[T]
        if model.q >= 1.0:
            return np.array([row[X], row[V]])
        h = plant.h
        w = plant.nodes.omega
        phi = row[PHI:] + v0 * (np.exp(-w * h) - np.exp(-w * t)) / w
        r = row[R] + singular_part(t, row[Q], v0)
        return np.concatenate(([row[X], row[V], row[YP] + v0, r], phi))

    def act(self, obs: np.ndarray) -> np.ndarray:
        """a = clip(-K z / u_max, -1, 1) with z from the env's solver."""
        solver = self.env.unwrapped.solver
        row = solver.state[0]
        if not np.array_equal(solver.params[0], self.plant.params):
            self.design()
        z = self.model_state(row, self.plant, self.model)
        if self.plant.delay:  # the pending forces complete the state (dlqr_delayed)
            z = np.concatenate([z, self.plant.max_force * self.env.unwrapped.pending_actions])
        u = -float(self.K[0] @ z)
        return np.array([np.clip(u / self.plant.max_force, -1.0, 1.0)])

    def gains(self) -> dict[str, float]:
        """The gains on position (N/m) and velocity (N s/m), K on the (X, V) coordinates."""
        return {"k_x": float(self.K[0, 0]), "k_v": float(self.K[0, 1])}


def continuous_lqr_gain(plant: Plant) -> np.ndarray:
    """Continuous-time LQR gain of the integer-order oscillator (independent reference).

    A = [[0, 1], [-k/m, -c/m]], B = [[0], [1/m]], cost int (w_x x^2 + w_v (v/omega_n)^2
    + c_a (u/u_max)^2) dt, K = R^{-1} B' P with P from ``solve_continuous_are``.
    """
    m, k, c = plant.mass, plant.stiffness, plant.damping
    A = np.array([[0.0, 1.0], [-k / m, -c / m]])
    B = np.array([[0.0], [1.0 / m]])
    Q = np.diag([plant.position_weight, plant.velocity_weight / plant.omega_n**2])
    R = np.array([[plant.action_cost / plant.max_force**2]])
    P = sla.solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)
