"""The controller interface shared by classical, optimal and learned controllers, and the plant data.

Every controller exposes Stable-Baselines3's ``predict(observation, state=None,
episode_start=None, deterministic=True) -> (action, state)``, so the evaluation
harness (:mod:`training.evaluate`) runs a PD law, an LQR, the optimal-control bound
and an SB3 model through the same loop. Actions are the env's normalised actions
a in [-1, 1]; the applied control force is u = a * max_force (N).

Controllers that need more than the observation (the LQR reads the damper's memory,
the optimal control plans from the true solver state) hold the env they were made
for and read ``env.unwrapped.solver``; :meth:`Controller.bind` points them at another
instance of the same configuration.

:class:`Plant` gathers, as plain data, what a model-based controller knows about one
episode: the order law, the physical parameter row, the memory nodes, the step
sizes, the reward weights and the known external force F0 on each control step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from fracdamp_env.envs.reward import ACTION_COST, POSITION_WEIGHT, VELOCITY_WEIGHT, stage_cost
from fracdamp_env.model.layout import C, K, M
from fracdamp_env.solver.batch import BatchSolver
from fracdamp_env.solver.memory import MemoryNodes

DEFAULT_HORIZON = 600


class ControllerError(ValueError):
    """A controller produced an invalid action (NaN, infinite, or of the wrong shape)."""


@dataclass(frozen=True)
class Plant:
    """What a model-based controller knows about one episode of the oscillator, as data.

    The plant is m x'' + c D^{q(x, v)} x + k x = F0(t) + u(t) stepped by the solver of
    :mod:`fracdamp_env.solver.batch` (``substeps`` steps of size h per control interval dt, force held over the
    interval), with episode cost

        J = sum_n dt * (position_weight x_{n+1}^2 + velocity_weight (v_{n+1}/omega_n)^2
                        + action_cost a_n^2),   u_n = a_n * max_force,  |a_n| <= 1.

    Attributes:
        law_code: kernel code of the order law (fracdamp_env.solver.laws constants).
        params: kernel parameter row (M, K, C, L, QC), shape (5,).
        nodes: the fixed memory nodes of the solver.
        dt: control interval (s).
        substeps: solver steps per control interval.
        max_force: force (N) of a full action a = 1.
        position_weight, velocity_weight, action_cost: reward weights (dimensionless).
        omega_n: the velocity scale of the reward (rad/s).
        forcing: known external force F0(t_n + dt/2) (N) on each of the ``horizon`` steps.
        scheme: the solver's scheme, ``"trapezoid"`` or ``"am3"``. The optimal control and the MPC step and
            differentiate it; the PD's, FOPID's and LQR's tuning models step the trapezoid whatever it is.
        delay: the env's actuator delay d (``action_delay``, control steps): the action decided at step n acts
            on step n + d; the actions a_n of the cost and the plans above are the ones that *act* on step n.
        pending: the actions already given that act on the first steps (at most ``delay``, clipped), fixed in
            every plan; empty without a delay.
    """

    law_code: int
    params: np.ndarray
    nodes: MemoryNodes
    dt: float
    substeps: int
    max_force: float = 1.0
    position_weight: float = POSITION_WEIGHT
    velocity_weight: float = VELOCITY_WEIGHT
    action_cost: float = ACTION_COST
    omega_n: float = 2.0
    forcing: np.ndarray = field(default_factory=lambda: np.zeros(DEFAULT_HORIZON))
    scheme: str = "trapezoid"
    delay: int = 0
    pending: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def h(self) -> float:
        """Solver step dt / substeps (s)."""
        return self.dt / self.substeps

    @property
    def horizon(self) -> int:
        """Number of control steps in the episode."""
        return int(self.forcing.size)

    @property
    def mass(self) -> float:
        """m (kg)."""
        return float(self.params[M])

    @property
    def stiffness(self) -> float:
        """k (N/m)."""
        return float(self.params[K])

    @property
    def damping(self) -> float:
        """c (N s^q / m)."""
        return float(self.params[C])

    def with_(self, **changes: Any) -> Plant:
        """A copy with some fields replaced (e.g. ``forcing`` for a shorter horizon)."""
        return replace(self, **changes)

    def stage_cost(self, x1: np.ndarray, v1: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Per-step cost dt (w_x x_{n+1}^2 + w_v (v_{n+1}/omega_n)^2 + c_a a_n^2) = -reward
        (:func:`fracdamp_env.envs.reward.stage_cost`, the env's own)."""
        return stage_cost(np.asarray(x1, dtype=np.float64), np.asarray(v1, dtype=np.float64),
                          np.asarray(a, dtype=np.float64), self.position_weight, self.velocity_weight,
                          self.action_cost, self.dt, self.omega_n)


def plant_from_solver(
    solver: BatchSolver,
    row: int = 0,
    *,
    horizon: int = DEFAULT_HORIZON,
    forcing: object = None,
    max_force: float = 1.0,
    position_weight: float = POSITION_WEIGHT,
    velocity_weight: float = VELOCITY_WEIGHT,
    action_cost: float = ACTION_COST,
    omega_n: float | None = None,
) -> Plant:
    """Build a :class:`Plant` from a :class:`BatchSolver` row and the reward weights.

    The plant keeps the solver's scheme (:attr:`Plant.scheme`): the optimal control and the MPC step it; the
    classical controllers' tuning steps the trapezoid on the same nodes and steps, a model of an am3 solver.

    ``forcing`` is None (no external force), a callable F0(t) evaluated at the
    mid-points t_n + dt/2 (the env's convention), or an array of ``horizon`` values (N).
    ``omega_n`` defaults to sqrt(k/m) of the row.
    """
    if solver.law.is_callable:
        raise TypeError("'solver' uses a Python order law; model-based controllers need a named or constant law")
    p = solver.params[row].copy()
    if forcing is None:
        f0 = np.zeros(horizon)
    elif callable(forcing):
        t = solver.dt * (np.arange(horizon) + 0.5)
        f0 = np.array([float(forcing(ti)) for ti in t])
    else:
        f0 = np.asarray(forcing, dtype=float).copy()
        if f0.shape != (horizon,):
            raise ValueError(f"'forcing' must hold {horizon} values, got shape {f0.shape}")
    if not np.all(np.isfinite(f0)):
        raise ValueError("'forcing' must be finite")
    wn = math.sqrt(p[K] / p[M]) if omega_n is None else float(omega_n)
    return Plant(law_code=int(solver.law.code), params=p, nodes=solver.nodes, dt=solver.dt,
                 substeps=solver.substeps, max_force=float(max_force), position_weight=float(position_weight),
                 velocity_weight=float(velocity_weight), action_cost=float(action_cost), omega_n=wn, forcing=f0,
                 scheme=str(solver.scheme))


def episode_horizon(env: Any) -> int:
    """Control steps of one episode: the TimeLimit's ``max_episode_steps``, else the config's horizon / dt."""
    spec = getattr(env, "spec", None)
    n = getattr(spec, "max_episode_steps", None) if spec is not None else None
    if n:
        return int(n)
    cfg = getattr(env.unwrapped, "config", None)
    return int(round(cfg.horizon / cfg.stepping.dt)) if cfg is not None else DEFAULT_HORIZON


def plant_from_env(env: Any, horizon: int | None = None) -> Plant:
    """The :class:`Plant` of the episode an env is in, from its current time on.

    Reads ``env.unwrapped.config`` (reward weights, max_force), ``env.unwrapped.solver``
    (law, parameter row of the episode, nodes, step sizes) and
    ``env.unwrapped.external_force(t)``; the forcing array starts at the solver's
    current time t, with F0 taken at the step mid-points t + n dt + dt/2. ``horizon``
    defaults to the steps left in the episode. With an actuator delay the plant carries it and the
    env's pending actions (:attr:`Plant.delay`, :attr:`Plant.pending`).
    """
    u = env.unwrapped
    cfg = u.config
    solver = u.solver
    t = float(solver.t[0])
    n_done = int(round(t / solver.dt))
    if horizon is None:
        horizon = max(episode_horizon(env) - n_done, 0)
    ts = t + solver.dt * (np.arange(horizon) + 0.5)
    f0 = np.array([float(u.external_force(ti)) for ti in ts])
    wn = float(cfg.plant.omega_n)  # the nominal one: the cost's reference frequency (envs/step.py)
    plant = plant_from_solver(solver, 0, horizon=horizon, forcing=f0, max_force=cfg.actuator.max_force,
                              position_weight=cfg.reward.position_weight, velocity_weight=cfg.reward.velocity_weight,
                              action_cost=cfg.reward.action_cost, omega_n=wn)
    delay = int(cfg.actuator.delay)
    if not delay:
        return plant
    return plant.with_(delay=delay, pending=np.asarray(u.pending_actions, dtype=np.float64)[:horizon].copy())


class Controller:
    """Base class: SB3's ``predict`` over a per-observation :meth:`act`.

    Subclasses implement ``act(obs) -> a`` for one observation (a float or an array
    of shape (1,)); batched observations of shape (n, obs_dim) are handled here for
    controllers that only read the observation (``needs_env = False``).
    """

    name = "controller"
    needs_env = False

    def __init__(self, env: Any = None) -> None:
        self.env = env

    def bind(self, env: Any) -> Controller:
        """Use ``env`` (same configuration) as the plant to read; returns self."""
        self.env = env
        return self

    def reset(self) -> None:
        """Forget anything kept from the previous episode."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The normalised action in [-1, 1], shape (1,), for one observation."""
        raise NotImplementedError

    @property
    def observation_shape(self) -> tuple[int, ...] | None:
        """The shape of one observation: the bound env's (its single env's for a vector env); None unbound."""
        return observation_shape(self.env)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """SB3-compatible: action(s) of shape (1,) or (n, 1) as float32, and ``state`` unchanged.

        ValueError / TypeError naming 'observation' for a non-numeric or non-finite one, or one whose
        shape is neither :attr:`observation_shape` nor a batch (n, *observation_shape).
        """
        obs = check_observation(observation, self.observation_shape)
        if episode_start is not None and np.any(episode_start):
            self.reset()
        if obs.ndim == 2:
            if self.needs_env and obs.shape[0] != 1:
                raise ValueError(f"{type(self).__name__} reads the env's solver and takes one observation, "
                                 f"got a batch of shape {obs.shape}")
            out = np.stack([np.asarray(self.act(o), dtype=np.float64).reshape(1) for o in obs])
        else:
            out = np.asarray(self.act(obs), dtype=np.float64).reshape(1)
        return np.clip(out, -1.0, 1.0).astype(np.float32), state


def observation_shape(source: Any) -> tuple[int, ...] | None:
    """The shape of one observation of ``source``: an env (a vector env's single env), an SB3 model, or a
    gymnasium space; None when it has none (then only the rank of an observation can be checked)."""
    space = getattr(source, "single_observation_space", None)
    if space is None:
        space = getattr(source, "observation_space", source)
    shape = getattr(space, "shape", None)
    return tuple(int(d) for d in shape) if shape is not None else None


def check_observation(observation: object, shape: tuple[int, ...] | None = None, *,
                      batch: bool = True) -> np.ndarray:
    """``observation`` as a float64 array, or TypeError / ValueError naming 'observation'.

    Every controller's ``predict`` checks its input here, so that a NaN observation gives an error,
    not a NaN action, and one of another shape an error, not a broadcast or a reshape. With
    ``shape`` (one observation's shape, :func:`observation_shape`) the observation must have that
    shape or, if ``batch``, (n, *shape) with n >= 1; without it, one or two dimensions.
    """
    try:
        obs = np.asarray(observation, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"'observation' must be an array of numbers, got {observation!r}") from None
    if shape is None:
        if obs.ndim not in (1, 2) or obs.size == 0:
            raise ValueError(f"'observation' must have shape (obs_dim,) or (n, obs_dim), got shape {obs.shape}")
    elif obs.shape != shape and not (batch and obs.ndim == len(shape) + 1 and obs.shape[1:] == shape
                                     and obs.shape[0] >= 1):
        want = f"{shape} or (n, {', '.join(map(str, shape))})" if batch else f"{shape}"
        raise ValueError(f"'observation' must have shape {want}, got shape {obs.shape}")
    if not np.all(np.isfinite(obs)):
        raise ValueError(f"'observation' must be finite, got {obs.tolist()!r}")
    return obs


def check_env(env: Any, who: str) -> Any:
    """``env`` if it is a single fracdamp_env environment (``gym.make``), else TypeError naming 'env'."""
    import gymnasium as gym

    if isinstance(env, gym.vector.VectorEnv) or hasattr(env, "num_envs"):
        raise TypeError(f"{who} needs a single environment (gym.make), got the vector env {env!r}: build one "
                        "controller per env of gym.make(id, ...)")
    if not isinstance(env, gym.Env) or getattr(env.unwrapped, "config", None) is None:
        raise TypeError(f"'env' must be a fracdamp_env environment made with gym.make, got {env!r}")
    return env


def check_action(name: str, action: object, shape: tuple[int, ...] = (1,)) -> np.ndarray:
    """Return ``action`` as a float64 array of ``shape``, raising ControllerError naming the controller.

    Raises ControllerError (a ValueError) for NaN/inf values or a wrong shape, and
    TypeError for a non-numeric action.
    """
    try:
        arr = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"controller {name!r} returned a non-numeric action {action!r}") from exc
    if arr.shape != shape:
        raise ControllerError(f"controller {name!r} returned an action of shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise ControllerError(f"controller {name!r} returned a non-finite action {arr.tolist()!r}")
    return arr
