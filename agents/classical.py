"""Passive and PD controllers; the PD gains are tuned per env configuration.

``PassiveController`` applies no force (u = 0): the paper's uncontrolled oscillator.

``PDController`` applies u = sat(-k_p x - k_d v) with |u| <= max_force (N), reading
x (m) and v (m/s) from the first two observation entries (so it works with both the
default (x, v, q) and the ``"full"`` observation). With ``gains="tune"`` (the default)
k_p (N/m) and k_d (N s/m) minimise the mean episode cost

    J(k_p, k_d) = mean_i sum_n dt (w_x x_{n+1}^2 + w_v (v_{n+1}/omega_n)^2 + c_a a_n^2)

over a training set of initial states drawn by ``env.reset(seed=s)`` for the seeds
``TRAIN_SEED_BASE + i`` (disjoint from the evaluation seeds, which start at 0), by
Nelder-Mead. The closed loops of all training episodes are simulated together by the
compiled kernel (:func:`fracdamp_env.solver.compiled.step_rows`), so a tuning takes about a second.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from scipy.optimize import minimize

from fracdamp_env.envs.reward import stage_cost
from fracdamp_env.model.layout import OK, V, X
from fracdamp_env.solver.compiled import step_rows

from .base import Controller, Plant, plant_from_env

TRAIN_SEED_BASE = 1_000_000
FAIL_PENALTY = 1e3  # cost added to a training episode whose closed loop leaves the order law's domain


@njit(cache=True)
def add_stage_costs(st, status, act, alive, cost, wx, wv, ca, dt, wn):
    """After a closed-loop step of a batch of training episodes: add each live row's stage cost
    (:func:`fracdamp_env.envs.reward.stage_cost`), or :data:`FAIL_PENALTY` once to a row whose step failed
    (it is then dead). Shared by the PD's and the FOPID's tuning rollouts."""
    for i in range(st.shape[0]):
        if not alive[i]:
            continue
        if status[i] != OK:
            alive[i] = False
            cost[i] += FAIL_PENALTY
            continue
        cost[i] += stage_cost(st[i, X], st[i, V], act[i], wx, wv, ca, dt, wn)


@njit(cache=True)
def delayed_actions(queue, act):
    """An actuator delay of d = ``queue.shape[1]`` steps on a batch of rows: ``act`` (the actions just decided)
    becomes the actions that act now (the oldest of each row's queue, oldest first, zeros at the start) and
    joins the queue. Nothing happens for d = 0. Shared by the PD's and the FOPID's tuning rollouts."""
    d = queue.shape[1]
    if d == 0:
        return
    for i in range(act.shape[0]):
        a = act[i]
        act[i] = queue[i, 0]
        for k in range(d - 1):
            queue[i, k] = queue[i, k + 1]
        queue[i, d - 1] = a


class PassiveController(Controller):
    """u = 0: the uncontrolled oscillator (observation ignored)."""

    name = "passive"

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Always a = 0."""
        return np.zeros(1)


@njit(cache=True)
def _pd_costs(states, params, law, f0, kp, kd, umax, nsub, h, nodes, dt, wx, wv, ca, wn, delay):
    """Episode cost of u = sat(-kp x - kd v) for every row of ``states`` (copied, not changed); ``f0`` (rows,
    steps) the external force of each row's steps, ``delay`` the actuator delay in steps."""
    st = states.copy()
    nrow = st.shape[0]
    cost = np.zeros(nrow)
    alive = np.ones(nrow, dtype=np.bool_)
    force = np.empty(nrow)
    act = np.empty(nrow)
    status = np.zeros(nrow, dtype=np.int64)
    queue = np.zeros((nrow, delay))
    for n in range(f0.shape[1]):
        for i in range(nrow):
            a = (-kp * st[i, X] - kd * st[i, V]) / umax
            act[i] = min(1.0, max(-1.0, a))
        delayed_actions(queue, act)
        for i in range(nrow):
            force[i] = f0[i, n] + umax * act[i]
        step_rows(st, params, force, law, nsub, h, nodes, status)
        add_stage_costs(st, status, act, alive, cost, wx, wv, ca, dt, wn)
    return cost


def pd_episode_costs(plant: Plant, states: np.ndarray, params: np.ndarray, kp: float, kd: float,
                     forcing: np.ndarray | None = None) -> np.ndarray:
    """Episode costs J of the saturated PD law from each solver row of ``states`` (rows of ``params``), under the
    plant's actuator delay; ``forcing`` (rows, steps): each episode's external force (default: the plant's, for
    every row; a random ground motion differs between episodes, :func:`training_episodes`)."""
    return _pd_costs(np.ascontiguousarray(states), np.ascontiguousarray(params), plant.law_code,
                     episode_forcing(plant, len(states), forcing), float(kp), float(kd), plant.max_force,
                     plant.substeps, plant.h, plant.nodes.arrays, plant.dt, plant.position_weight,
                     plant.velocity_weight, plant.action_cost, plant.omega_n, int(plant.delay))


def episode_forcing(plant: Plant, n_rows: int, forcing: np.ndarray | None) -> np.ndarray:
    """The external force (rows, steps) of a batch of episodes: ``forcing`` checked, or the plant's on every row."""
    if forcing is None:
        return np.ascontiguousarray(np.tile(plant.forcing, (n_rows, 1)))
    f = np.ascontiguousarray(forcing, dtype=np.float64)
    if f.shape != (n_rows, plant.horizon):
        raise ValueError(f"'forcing' must have shape {(n_rows, plant.horizon)}, got {f.shape}")
    return f


def training_set(env: Any, n: int, seed_base: int = TRAIN_SEED_BASE) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Initial solver rows and parameter rows of ``n`` episodes reset with seeds seed_base + i."""
    states, params, _, seeds = training_episodes(env, n, seed_base)
    return states, params, seeds


def training_episodes(env: Any, n: int, seed_base: int = TRAIN_SEED_BASE
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[int]]:
    """(initial solver rows, parameter rows, external forces (n, steps) F0(t_k + dt/2), seeds) of ``n`` episodes
    reset with seeds seed_base + i: what the tuning of a memoryless law replays."""
    seeds = [seed_base + i for i in range(n)]
    rows, params, forcing = [], [], []
    for s in seeds:
        env.reset(seed=s)
        solver = env.unwrapped.solver
        rows.append(solver.state[0].copy())
        params.append(solver.params[0].copy())
        forcing.append(plant_from_env(env).forcing)
    return np.array(rows), np.array(params), np.array(forcing), seeds


class PDController(Controller):
    """Saturated PD law u = clip(-k_p x - k_d v, -max_force, max_force).

    Args:
        env: the made env; its configuration (and its reset distribution, for tuning) is read.
        kp: the position gain in N/m; with ``kd`` given too, no tuning is done.
        kd: the velocity gain in N s/m.
        n_train: training episodes for the tuning.
        seed_base: first training seed (default 1,000,000, disjoint from evaluation seeds).
        x0: starting gains of Nelder-Mead.

    Attributes:
        kp: the position gain in use (N/m).
        kd: the velocity gain in use (N s/m).
        tuning: the tuning report when tuned: mean training J, passive training J, seeds, iterations.
    """

    name = "pd"

    def __init__(
        self,
        env: Any = None,
        kp: float | None = None,
        kd: float | None = None,
        *,
        n_train: int = 16,
        seed_base: int = TRAIN_SEED_BASE,
        x0: tuple[float, float] = (1.0, 1.0),
    ) -> None:
        super().__init__(env)
        self.max_force = 1.0
        self.tuning: dict[str, Any] | None = None
        self.train_seeds: list[int] = []
        if env is not None:
            self.max_force = float(env.unwrapped.config.actuator.max_force)
        if kp is not None and kd is not None:
            self.kp, self.kd = float(kp), float(kd)
            for nm, g in (("kp", self.kp), ("kd", self.kd)):
                if not math.isfinite(g):
                    raise ValueError(f"'{nm}' must be finite, got {g!r}")
            return
        if env is None:
            raise ValueError("PDController needs 'env' to tune its gains (or both 'kp' and 'kd')")
        self.kp, self.kd = self.tune(env, n_train=n_train, seed_base=seed_base, x0=x0)

    def tune(self, env: Any, *, n_train: int = 16, seed_base: int = TRAIN_SEED_BASE,
             x0: tuple[float, float] = (1.0, 1.0)) -> tuple[float, float]:
        """Minimise the mean training-episode cost over (k_p, k_d) by Nelder-Mead; returns the gains."""
        if n_train < 1:
            raise ValueError(f"'n_train' must be >= 1, got {n_train!r}")
        states, params, forcing, seeds = training_episodes(env, n_train, seed_base)
        plant = plant_from_env(env)
        self.train_seeds = seeds

        def mean_cost(k: np.ndarray) -> float:
            return float(np.mean(pd_episode_costs(plant, states, params, k[0], k[1], forcing)))

        res = minimize(mean_cost, np.asarray(x0, dtype=float), method="Nelder-Mead",
                       options={"xatol": 1e-4, "fatol": 1e-10, "maxiter": 400})
        kp, kd = (float(v) for v in res.x)
        self.tuning = {
            "kp": kp, "kd": kd, "train_cost": float(res.fun), "passive_train_cost": mean_cost(np.zeros(2)),
            "n_train": n_train, "seeds": (seeds[0], seeds[-1]), "n_iter": int(res.nit), "success": bool(res.success),
        }
        return kp, kd

    def act(self, obs: np.ndarray) -> np.ndarray:
        """a = clip((-k_p x - k_d v) / max_force, -1, 1) with (x, v) = obs[0:2]."""
        if obs.shape[-1] < 2:
            raise ValueError(f"PDController needs (x, v) in the observation, got shape {obs.shape}")
        u = -self.kp * float(obs[0]) - self.kd * float(obs[1])
        return np.array([np.clip(u / self.max_force, -1.0, 1.0)])

    def gains(self) -> dict[str, float]:
        """The gains: k_p (N/m) and k_d (N s/m)."""
        return {"kp": self.kp, "kd": self.kd}
