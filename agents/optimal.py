"""Open-loop optimal control of one episode: the per-episode lower bound on the episode cost.

For a known initial solver state, known plant (order law included) and known external
force F0, the force sequence a_0..a_{N-1} (N control steps of the episode, |a_n| <= 1) that
minimises the episode cost

    J(a) = sum_n dt * (w_x x_{n+1}^2 + w_v (v_{n+1}/omega_n)^2 + c_a a_n^2)

is found by L-BFGS-B with the exact gradient of the discrete solver, of either scheme: the plant's own reverse
mode (:mod:`fracdamp_env.kernel.adjoint` and :mod:`fracdamp_env.kernel.am3_adjoint`, derived there; the public
batched form is
:func:`fracdamp_env.gradients.vjp.step_vjp`), pulled back from the stage cost's gradient. Because the plant is
deterministic and the plan knows everything a controller could know (and more: the
whole future), no controller can reach a lower J on that episode than the global
minimum. L-BFGS-B finds a local minimum; for a constant order the problem is a convex
quadratic program, for the state-dependent orders it is mildly non-convex, and the
tests and the evaluation check that two different starting points agree. The action
gradient is max_force * dJ/dF + 2 dt c_a a (F = F0 + max_force a); it is checked against
central finite differences in ``tests/agents/test_controllers.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize

from fracdamp_env.envs.reward import stage_cost_grad
from fracdamp_env.gradients.rollout import N_PARAM_GRADS, ROLLOUT, interval_vjp_am3, interval_vjp_trapezoid
from fracdamp_env.model.layout import OK, T, V, X
from fracdamp_env.solver.compiled import scheme_njit

from .base import Controller, Plant, plant_from_env

FAIL_PENALTY = 1e3  # cost (per unit of episode fraction left) of a trial plan whose rollout fails


def _backward_of(am3: bool):
    """The episode cost's gradient of one scheme, compiled with that scheme's reverse mode only (``am3`` a closure
    constant; the reverse mode a module global chosen by it)."""

    @scheme_njit(am3, cache=True)
    def backward(traj, params, law, a, umax, nsub, h, u0, du, nodes, dt, wx, wv, ca, wn, grad):
        """Gradient dJ/da of the episode cost (exact for the discrete solver) into ``grad``: the stage cost's
        gradient (:func:`fracdamp_env.envs.reward.stage_cost_grad`) pulled back through the plant's reverse mode
        of each control interval (:data:`fracdamp_env.gradients.rollout.INTERVAL_VJP`)."""
        n_steps = a.shape[0]
        lam = np.zeros(traj.shape[1])
        lpar = np.zeros(N_PARAM_GRADS)  # the parameters' cotangents: not needed here
        for n in range(n_steps - 1, -1, -1):
            post = traj[(n + 1) * nsub]
            gx, gv, ga = stage_cost_grad(post[X], post[V], a[n], wx, wv, ca, dt, wn)
            lam[X] += gx
            lam[V] += gv
            if am3:
                gf = interval_vjp_am3(traj, n, params, law, nsub, h, u0, du, nodes, lam, lpar)
            else:
                gf = interval_vjp_trapezoid(traj, n, params, law, nsub, h, u0, du, nodes, lam, lpar)
            grad[n] = umax * gf + ga

    return backward


_BACKWARD = {"trapezoid": _backward_of(False), "am3": _backward_of(True)}
"""The episode cost's gradient by scheme (:func:`_backward_of`)."""


class EpisodeProblem:
    """The episode cost J(a) of a :class:`Plant` from a solver state, with its exact gradient.

    Args:
        plant: the plant (law, parameters, nodes, weights, forcing of the N steps).
        state0: full solver row (``BatchSolver.get_state()[0]``) at the first step.
    """

    def __init__(self, plant: Plant, state0: np.ndarray) -> None:
        self.plant = plant
        self.state0 = np.array(state0, dtype=np.float64)
        n = plant.horizon
        self.traj = np.empty((n * plant.substeps + 1, self.state0.size))
        self.n_evals = 0

    def rollout(self, a: np.ndarray) -> tuple[int, int]:
        """Simulate under ``a`` (N,); returns (status, steps done) and fills ``self.traj``."""
        pl = self.plant
        nd = pl.nodes
        forces = pl.forcing + pl.max_force * np.ascontiguousarray(a, dtype=np.float64)
        return ROLLOUT[pl.scheme](self.state0, pl.params, pl.law_code, forces, pl.substeps, pl.h, nd.arrays,
                                  self.traj)

    def states(self) -> np.ndarray:
        """Solver rows at the control instants t_0..t_N of the last rollout, shape (N+1, ncols)."""
        return self.traj[:: self.plant.substeps]

    def cost(self, a: np.ndarray) -> float:
        """Episode cost J(a); inf if the rollout fails (order law off its guide, ...)."""
        st, _ = self.rollout(a)
        if st != OK:
            return math.inf
        s = self.states()
        return float(np.sum(self.plant.stage_cost(s[1:, X], s[1:, V], a)))

    def value_and_grad(self, a: np.ndarray) -> tuple[float, np.ndarray]:
        """(J(a), dJ/da) with the adjoint gradient; a failed rollout gets a large finite penalty."""
        self.n_evals += 1
        pl = self.plant
        nd = pl.nodes
        a = np.ascontiguousarray(a, dtype=np.float64)
        st, n_ok = self.rollout(a)
        if st != OK:
            return FAIL_PENALTY * (1.0 + (pl.horizon - n_ok) / pl.horizon), np.zeros_like(a)
        s = self.states()
        J = float(np.sum(pl.stage_cost(s[1:, X], s[1:, V], a)))
        g = np.empty_like(a)
        _BACKWARD[pl.scheme](self.traj, pl.params, pl.law_code, a, pl.max_force, pl.substeps, pl.h, nd.u0,
                             nd.du, nd.arrays, pl.dt, pl.position_weight, pl.velocity_weight, pl.action_cost,
                             pl.omega_n, g)
        return J, g


def projected_gradient_norm(a: np.ndarray, g: np.ndarray) -> float:
    """max_n |P(a - g) - a| with P the projection on [-1, 1]: zero exactly at a KKT point."""
    return float(np.max(np.abs(np.clip(a - g, -1.0, 1.0) - a))) if a.size else 0.0


@dataclass
class OptimalPlan:
    """The result of one open-loop optimisation (the best of its starting points).

    Attributes:
        actions: the optimal normalised actions a_n in [-1, 1], shape (N,).
        cost: J of the plan on the plant model (equal to the env's J up to float32 action rounding).
        pg_norm: max-norm of the projected gradient at the solution (first-order optimality).
        n_iter, n_evals: L-BFGS-B iterations and function/gradient evaluations (all starts).
        success, message: the optimiser's report for the best start.
        start_costs: the local optimum J reached from each starting point, in order.
    """

    actions: np.ndarray
    cost: float
    pg_norm: float
    n_iter: int
    n_evals: int
    success: bool
    message: str
    start_costs: tuple[float, ...] = ()

    @property
    def start_spread(self) -> float:
        """(max - min) / min of the starts' costs: how well the starting points agree."""
        if len(self.start_costs) < 2:
            return 0.0
        lo = min(self.start_costs)
        return (max(self.start_costs) - lo) / lo if lo > 0 else 0.0


def _start_point(a0: np.ndarray | str, n: int, seed: int) -> np.ndarray:
    if isinstance(a0, str):
        if a0 == "zero":
            return np.zeros(n)
        if a0 == "random":
            return np.random.default_rng(seed).uniform(-1.0, 1.0, n)
        raise ValueError(f"a starting point must be 'zero', 'random' or an array, got {a0!r}")
    start = np.asarray(a0, dtype=np.float64)
    if start.shape != (n,):
        raise ValueError(f"a starting point array must have shape ({n},), got {start.shape}")
    return np.clip(start, -1.0, 1.0)


def solve_episode(
    plant: Plant,
    state0: np.ndarray,
    a0: object = "zero",
    *,
    max_iter: int = 3000,
    pgtol: float = 1e-10,
    seed: int = 0,
) -> OptimalPlan:
    """Minimise J(a) over |a_n| <= 1 by L-BFGS-B with the adjoint gradient.

    Args:
        plant: the plant of the episode (see :func:`agents.base.plant_from_env`).
        state0: the solver row at the first step.
        a0: a starting point (``"zero"``, ``"random"``: uniform in [-1, 1] from ``seed``, the
            k-th random start of a list from ``seed + k``, or an array of N actions) or a
            list of them; the best local optimum is kept.
        max_iter: L-BFGS-B iteration limit per start.
        pgtol: stop when the projected gradient max-norm is below this.

    With an actuator delay the first actions are the plant's pending ones (:attr:`agents.base.Plant.pending`),
    held fixed (bounds of zero width): the plan's a_n is the action that acts on step n.
    """
    n = plant.horizon
    starts = list(a0) if isinstance(a0, (list, tuple)) else [a0]
    if not starts:
        raise ValueError("'a0' must hold at least one starting point")
    if n == 0:
        return OptimalPlan(np.zeros(0), 0.0, 0.0, 0, 0, True, "empty horizon", (0.0,))
    prob = EpisodeProblem(plant, state0)
    fixed = np.asarray(plant.pending, dtype=np.float64)[:n]  # an actuator delay's actions already given
    bounds = [(float(f), float(f)) for f in fixed] + [(-1.0, 1.0)] * (n - fixed.size)
    if fixed.size == n:  # nothing left to choose: the delay's pending actions fill the horizon
        J = prob.cost(fixed)
        return OptimalPlan(fixed.copy(), J, 0.0, 0, 1, True, "every action fixed by the delay", (J,))
    best = None
    costs = []
    n_iter = 0
    n_random = 0
    for st in starts:
        start = _start_point(st, n, seed + n_random)
        start[:fixed.size] = fixed
        n_random += isinstance(st, str) and st == "random"
        res = minimize(prob.value_and_grad, start, jac=True, method="L-BFGS-B", bounds=bounds,
                       options={"maxiter": max_iter, "maxcor": 30, "ftol": 1e-15, "gtol": pgtol, "maxls": 40})
        a = np.clip(res.x, -1.0, 1.0)
        a[:fixed.size] = fixed
        J, g = prob.value_and_grad(a)
        g[:fixed.size] = 0.0  # fixed, so not a direction of the problem
        costs.append(J)
        n_iter += int(res.nit)
        if best is None or J < best[1]:
            best = (a, J, projected_gradient_norm(a, g), bool(res.success), str(res.message))
    a, J, pg, ok, msg = best  # type: ignore[misc]
    return OptimalPlan(a, J, pg, n_iter, prob.n_evals, ok, msg, tuple(costs))


class OptimalControl(Controller):
    """The per-episode optimal open-loop force sequence, replayed as a controller.

    At the first step of an episode (solver time t = 0, or the first call) it reads the
    env's true solver state (``env.unwrapped.solver.get_state()``) and plant
    (:func:`agents.base.plant_from_env`, F0 included), solves :func:`solve_episode`,
    and then returns the planned action of the current step, indexed by the solver's
    time. It never looks at the observation. Plans are kept in ``self.plans``
    (one :class:`OptimalPlan` per episode) as convergence evidence.

    Args:
        env: the made env (single, not vectorised).
        starts: starting points of L-BFGS-B (see :func:`solve_episode`); the problem is
            mildly non-convex for the state-dependent orders, so the default runs two
            (zero and a seeded random sequence) and keeps the better local optimum.
        max_iter: the optimiser's iteration limit (see :func:`solve_episode`).
        pgtol: the optimiser's projected-gradient tolerance (see :func:`solve_episode`).
    """

    name = "optimal"
    needs_env = True

    def __init__(self, env: Any, *, starts: tuple = ("zero", "random"), max_iter: int = 3000,
                 pgtol: float = 1e-10) -> None:
        super().__init__(env)
        self.starts = tuple(starts)
        self.max_iter = max_iter
        self.pgtol = pgtol
        self.plans: list[OptimalPlan] = []
        self._plan: OptimalPlan | None = None
        self._first_step = 0
        self._state0: np.ndarray | None = None

    def reset(self) -> None:
        """Drop the current plan; the next call plans again."""
        self._plan = None
        self._state0 = None

    def plan(self) -> OptimalPlan:
        """Plan from the env's current state for the rest of its episode."""
        solver = self.env.unwrapped.solver
        state0 = solver.get_state()[0]
        plant = plant_from_env(self.env)
        result = solve_episode(plant, state0, list(self.starts), max_iter=self.max_iter, pgtol=self.pgtol)
        self._plan = result
        self._state0 = state0
        self._first_step = int(round(state0[T] / solver.dt))
        self.plans.append(result)
        return result

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The planned action of the current step (plans first if a new episode started)."""
        solver = self.env.unwrapped.solver
        row = solver.state[0]
        n_now = int(round(row[T] / solver.dt))
        fresh = n_now == 0 and (self._state0 is None or not np.array_equal(row, self._state0))
        if self._plan is None or fresh or n_now < self._first_step:
            self.plan()
        i = n_now - self._first_step + int(self.env.unwrapped.config.actuator.delay)
        plan = self._plan  # its a_n act on step n: with a delay d the action given now is the plan's a_{now+d}
        if plan is None or i >= plan.actions.size:
            return np.zeros(1)
        return np.array([plan.actions[i]])
