"""Receding-horizon model-predictive control on the optimal-control machinery of :mod:`agents.optimal`.

At every decision n the controller reads the env's full solver state
z_n = ``env.unwrapped.solver.get_state()[0]`` (the Markov state: position, velocity, D^q x, the
order, every memory mode), the plant (:func:`agents.base.plant_from_env`: the order law, the
parameter row of the episode, the reward weights) and the known external force F0 on the next
H control steps, and solves the truncated-horizon problem

    min over |a_k| <= 1 of  sum_{k<H} dt (w_x x_{n+k+1}^2 + w_v (v_{n+k+1}/omega_n)^2 + c_a a_k^2)

with :func:`agents.optimal.solve_episode` (L-BFGS-B with the exact discrete adjoint gradient
of the solver's trapezoidal step), at most ``max_iter`` iterations, warm-started from the
previous decision's plan shifted by one step (its last action repeated). It applies a_0 and
plans again at the next decision. There is no terminal cost: the horizon H is chosen long
enough (docs/controllers.md, the measurement of S against the wall-clock per decision). The
horizon shrinks to the steps left at the end of an episode. H = the whole episode and an
unlimited budget at the first step reproduce the open-loop optimum of :class:`OptimalControl`.

It models the trapezoidal scheme with a named or constant order law; an env with
``scheme="am3"`` or a Python order law is refused at construction.
"""

from __future__ import annotations

import numbers
import time
from typing import Any

import numpy as np

from fracdamp_env.layout import T

from .base import Controller, ControllerError, episode_horizon, plant_from_env
from .optimal import solve_episode

DEFAULT_HORIZON = 20  # control steps (1 s at dt = 0.05 s); chosen in docs/controllers.md
DEFAULT_MAX_ITER = 10  # L-BFGS-B iterations per decision


def _positive_int(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        raise TypeError(f"'{name}' must be an integer, got {value!r} ({type(value).__name__})")
    if int(value) < 1:
        raise ValueError(f"'{name}' must be >= 1, got {int(value)!r}")
    return int(value)


class MPCController(Controller):
    """Receding-horizon optimal control over H steps from the true solver state, warm-started.

    Args:
        env: the made env (single, trapezoidal scheme, named or constant order law).
        horizon: H, control steps planned at every decision (>= 1).
        max_iter: k, L-BFGS-B iterations per decision (>= 1).
        pgtol: stop a decision's solve early when the projected-gradient max-norm is below it (> 0).

    Attributes:
        decision_times: wall-clock (s) of every decision since construction (plant read,
            solve); ``n_iters``: the L-BFGS-B iterations of each.
    """

    name = "mpc"
    needs_env = True

    def __init__(self, env: Any, *, horizon: int = DEFAULT_HORIZON, max_iter: int = DEFAULT_MAX_ITER,
                 pgtol: float = 1e-8) -> None:
        self.horizon = _positive_int("horizon", horizon)
        self.max_iter = _positive_int("max_iter", max_iter)
        if isinstance(pgtol, bool) or not isinstance(pgtol, numbers.Real) or not pgtol > 0.0:
            raise ValueError(f"'pgtol' must be a positive number, got {pgtol!r}")
        self.pgtol = float(pgtol)
        self._check_plant(env)
        super().__init__(env)
        self.decision_times: list[float] = []
        self.n_iters: list[int] = []
        self.reset()

    @staticmethod
    def _check_plant(env: Any) -> None:
        """ValueError for an am3 env, TypeError for a Python order law (the adjoint covers neither)."""
        solver = env.unwrapped.solver
        if solver.scheme != "trapezoid":
            raise ValueError(f"'env' uses scheme={solver.scheme!r}; the MPC differentiates the trapezoidal step: "
                             "make the env with scheme='trapezoid'")
        plant_from_env(env, horizon=1)  # TypeError for a callable order law

    def bind(self, env: Any) -> MPCController:
        """Plan on ``env`` (same kind of configuration) from now on; refused like the constructor."""
        self._check_plant(env)
        self.env = env
        self.reset()
        return self

    def reset(self) -> None:
        """Drop the warm start: the next decision plans from zero actions."""
        self._plan: np.ndarray | None = None
        self._next_step = -1

    def _warm_start(self, n_now: int, n: int) -> np.ndarray:
        """The previous plan shifted by one step (last action repeated) if it was made at n_now - 1, else zeros."""
        if self._plan is None or n_now != self._next_step or self._plan.size < 2:
            return np.zeros(n)
        prev = self._plan[1:]
        return np.concatenate([prev, np.full(max(n - prev.size, 0), prev[-1])])[:n]

    def act(self, obs: np.ndarray) -> np.ndarray:
        """a_0 of the H-step plan from the env's current solver state (the observation is not read)."""
        t0 = time.perf_counter()
        solver = self.env.unwrapped.solver
        state0 = solver.get_state()[0]
        n_now = int(round(state0[T] / solver.dt))
        n = min(self.horizon, episode_horizon(self.env) - n_now)
        if n <= 0:
            return np.zeros(1)
        plant = plant_from_env(self.env, horizon=n)
        res = solve_episode(plant, state0, self._warm_start(n_now, n), max_iter=self.max_iter, pgtol=self.pgtol)
        if not np.all(np.isfinite(res.actions)):
            raise ControllerError(f"MPC plan at step {n_now} is not finite")
        self._plan = res.actions
        self._next_step = n_now + 1
        self.decision_times.append(time.perf_counter() - t0)
        self.n_iters.append(res.n_iter)
        return np.array([res.actions[0]])

    def settings(self) -> dict[str, float]:
        """H (steps), k (iterations per decision) and the mean wall-clock per decision so far (ms)."""
        ms = 1e3 * float(np.mean(self.decision_times)) if self.decision_times else float("nan")
        return {"H": float(self.horizon), "k": float(self.max_iter), "ms_per_decision": ms}
