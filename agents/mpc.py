"""Receding-horizon model-predictive control on the optimal-control machinery of :mod:`agents.optimal`.

At every decision n the controller reads the env's full solver state
z_n = ``env.unwrapped.solver.get_state()[0]`` (the Markov state: position, velocity, D^q x, the
order, every memory mode), the plant (:func:`agents.base.plant_from_env`: the order law, the
parameter row of the episode, the reward weights) and the known external force F0 on the next
H control steps, and solves the truncated-horizon problem

    min over |a_k| <= 1 of  sum_{k<H} dt (w_x x_{n+k+1}^2 + w_v (v_{n+k+1}/omega_n)^2 + c_a a_k^2)

with :func:`agents.optimal.solve_episode` (L-BFGS-B with the exact discrete adjoint gradient
of the solver's step, trapezoid or am3), at most ``max_iter`` iterations, warm-started from the
previous decision's plan shifted by one step (its last action repeated). It applies a_0 and
plans again at the next decision. There is no terminal cost: the horizon H is chosen long
enough (docs/controllers.md, the measurement of S against the wall-clock per decision). The
horizon shrinks to the steps left at the end of an episode. H = the whole episode and an
unlimited budget at the first step reproduce the open-loop optimum of :class:`OptimalControl`.

It models the env's scheme (trapezoid or am3) with a named or constant order law; an env with a Python order
law is refused at construction.
"""

from __future__ import annotations

import ctypes
import functools
import numbers
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from fracdamp_env.model.layout import T

from .base import Controller, ControllerError, check_env, episode_horizon, plant_from_env
from .optimal import solve_episode

# Chosen per id on validation episodes (benchmarks/mpc_horizon.py, docs/controllers.md): the cheapest
# (H, k) of the grid whose S is within 0.001 of the grid's best. H in seconds (H / dt steps).
TUNED: dict[str, tuple[float, int]] = {
    "FracVarOrderOscillator-v0": (2.0, 3),
    "FracVarOrderHarmonic-v0": (3.0, 3),
    "FracVarOrderImpulse-v0": (2.0, 3),
    "FracVarOrderPrecision-v0": (1.5, 3),
    "FracVarOrderMemory-v0": (3.0, 3),  # the horizon of the memory-gap measurement (docs/tasks.md), not the grid's
}
DEFAULT_HORIZON_S = 2.0  # other ids
DEFAULT_MAX_ITER = 3  # L-BFGS-B iterations per decision


@functools.cache
def _scipy_openblas() -> Any:
    """The OpenBLAS that scipy's L-BFGS-B calls (the wheel's ``scipy.libs/libscipy_openblas*``), or None."""
    import scipy

    for path in sorted((Path(scipy.__file__).parent.parent / "scipy.libs").glob("libscipy_openblas*.so*")):
        try:
            lib = ctypes.CDLL(str(path))
            lib.scipy_openblas_get_num_threads.restype = ctypes.c_int
            lib.scipy_openblas_set_num_threads.argtypes = [ctypes.c_int]
            return lib
        except (OSError, AttributeError):
            continue
    return None


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the block with scipy's OpenBLAS on one thread, restoring its thread count after.

    L-BFGS-B's small dense algebra (n <= a few hundred, 2 maxcor = 60) is slowed about tenfold by OpenBLAS's
    thread hand-offs on a loaded 2-core machine. A no-op where the library is not found (another scipy
    build).
    """
    lib = _scipy_openblas()
    if lib is None:
        yield
        return
    n = lib.scipy_openblas_get_num_threads()
    lib.scipy_openblas_set_num_threads(1)
    try:
        yield
    finally:
        lib.scipy_openblas_set_num_threads(n)


def _positive_int(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        raise TypeError(f"'{name}' must be an integer, got {value!r} ({type(value).__name__})")
    if int(value) < 1:
        raise ValueError(f"'{name}' must be >= 1, got {int(value)!r}")
    return int(value)


def causal_ground_forecast(env: Any, n: int) -> np.ndarray:
    """The MPC's forecast of a random ground motion's force F0 = -m a_g over its next ``n`` steps, from the present
    alone: -m a_g(t_n) (the measured ground acceleration, ``env.unwrapped.ground_acceleration``) on the first step,
    then 0, the process's mean (its correlation time 1 / (zeta_g omega_g), 0.11 s on the seismic task, is about two
    control steps). It never reads the episode's record: only the optimal control is clairvoyant."""
    u = env.unwrapped
    f = np.zeros(n)
    if n:
        f[0] = -u.config.plant.mass * u.ground_acceleration
    return f


class MPCController(Controller):
    """Receding-horizon optimal control over H steps from the true solver state, warm-started.

    Args:
        env: the made env (single, either scheme, named or constant order law).
        horizon: H, control steps planned at every decision (>= 1); None: the id's measured choice
            (:data:`TUNED`, H seconds / dt), 2 s / dt for other ids.
        max_iter: k, L-BFGS-B iterations per decision (>= 1); None: the id's choice, else 3.
        pgtol: stop a decision's solve early when the projected-gradient max-norm is below it (> 0).

    Attributes:
        decision_times: wall-clock (s) of every decision since construction (plant read,
            solve); ``n_iters``: the L-BFGS-B iterations of each.
    """

    name = "mpc"
    needs_env = True

    def __init__(self, env: Any, *, horizon: int | None = None, max_iter: int | None = None,
                 pgtol: float = 1e-8) -> None:
        check_env(env, "MPCController")
        spec = getattr(env, "spec", None)
        h_s, k = TUNED.get(getattr(spec, "id", None), (DEFAULT_HORIZON_S, DEFAULT_MAX_ITER))
        dt = float(env.unwrapped.config.stepping.dt)
        self.horizon = max(1, round(h_s / dt)) if horizon is None else _positive_int("horizon", horizon)
        self.max_iter = k if max_iter is None else _positive_int("max_iter", max_iter)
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
        """TypeError for a Python order law (the adjoint needs the law's derivatives)."""
        plant_from_env(env, horizon=1)  # TypeError for a callable order law

    def bind(self, env: Any) -> MPCController:
        """Plan on ``env`` (same kind of configuration) from now on; refused like the constructor."""
        self._check_plant(check_env(env, "MPCController"))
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
        if self.env.unwrapped.config.forcing.kind == "seismic":
            plant = plant.with_(forcing=causal_ground_forecast(self.env, n))
        with single_blas_thread():
            res = solve_episode(plant, state0, self._warm_start(n_now, n), max_iter=self.max_iter,
                                pgtol=self.pgtol)
        if not np.all(np.isfinite(res.actions)):
            raise ControllerError(f"MPC plan at step {n_now} is not finite")
        self._plan = res.actions
        self._next_step = n_now + 1
        self.decision_times.append(time.perf_counter() - t0)
        self.n_iters.append(res.n_iter)
        d = plant.delay  # the plan's a_k act on step now + k; the action given now acts d steps later
        return np.array([res.actions[d]]) if d < n else np.zeros(1)

    def settings(self) -> dict[str, float]:
        """H (steps), k (iterations per decision) and the mean wall-clock per decision so far (ms)."""
        ms = 1e3 * float(np.mean(self.decision_times)) if self.decision_times else float("nan")
        return {"H": float(self.horizon), "k": float(self.max_iter), "ms_per_decision": ms}
