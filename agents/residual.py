"""Residual RL: a learned correction on top of a classical controller (Johannink et al. 2019).

The applied action is a = clip(a_base(obs) + scale * a_rl, -1, 1), where a_base comes from
a classical controller of :func:`agents.make_controller` (default: the LQR, which reads
the solver's memory from the env) and a_rl in [-1, 1] from the RL policy. The reward is
the env's own, computed on the applied action, so the agent optimises the true episode
cost; it only starts from the classical controller instead of from scratch.

With ``repeat = k > 1`` the correction is held for k control steps (the base controller
still acts every step) and the agent sees the summed reward of those k steps: the
decision interval becomes k dt, so a discount factor gamma covers k times more of the
episode. On the precision task (600 steps of 0.01 s) the episode cost is undiscounted over
600 steps; with gamma = 0.99 per decision and k = 10 the agent's horizon (~100 decisions)
spans the whole episode instead of 1 s.

:class:`ResidualActionWrapper` is the training env; :class:`ResidualAgent` is the
evaluated controller (SB3's ``predict`` signature, bound to the evaluation env).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from fracdamp_env.util.validation import positive, positive_int

from .base import check_action, check_observation, observation_shape
from .registry import make_controller


def _base_action(base: Any, obs: np.ndarray) -> np.ndarray:
    a, _ = base.predict(obs, deterministic=True)
    return check_action("base", a)


class ResidualActionWrapper(gym.Wrapper):
    """Env wrapper: the agent's action is a correction ``scale * a`` added to a base controller.

    Args:
        env: a made fracdamp_env env (single).
        base: controller name for :func:`agents.make_controller` ("lqr", "pd", ...).
        scale: largest correction, as a fraction of max_force (> 0).
    """

    def __init__(self, env: gym.Env, base: str = "lqr", scale: float = 0.3, repeat: int = 1) -> None:
        super().__init__(env)
        self.scale = positive("scale", scale)
        self.repeat = positive_int("repeat", repeat)
        self.base_name = base
        self.base = make_controller(base, env)
        self._obs: np.ndarray | None = None

    def reset(self, **kwargs: Any):
        """Reset the env and remember the observation the base controller acts on."""
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action: Any):
        """Apply clip(a_base + scale * clip(action), -1, 1) for ``repeat`` steps; rewards are summed.

        ValueError for a non-finite action (nothing is stepped then).
        """
        a_rl = np.asarray(action, dtype=np.float64).reshape(-1)
        if a_rl.shape != (1,) or not np.all(np.isfinite(a_rl)):
            raise ValueError(f"'action' must be one finite number, got {action!r}")
        corr = self.scale * np.clip(a_rl, -1.0, 1.0)
        total = 0.0
        for _ in range(self.repeat):
            a = np.clip(_base_action(self.base, self._obs) + corr, -1.0, 1.0)
            obs, r, term, trunc, info = self.env.step(a.astype(np.float32))
            self._obs = obs
            total += float(r)
            if term or trunc:
                break
        return obs, total, term, trunc, info


class ResidualAgent:
    """A trained residual policy plus its base controller, with SB3's ``predict``.

    Args:
        policy: anything with ``predict`` giving a_rl (e.g. :class:`agents.pretrained.PretrainedAgent`).
        base: controller name of the base.
        scale: the correction scale used in training.
    """

    def __init__(self, policy: Any, base: str = "lqr", scale: float = 0.3, repeat: int = 1) -> None:
        self.policy = policy
        self.base_name = base
        self.scale = positive("scale", scale)
        self.repeat = positive_int("repeat", repeat)
        self.base: Any = None
        self.env: Any = None
        self._corr = np.zeros(1)

    def bind(self, env: gym.Env) -> None:
        """Build the base controller for ``env`` (the harness calls this with its evaluation env)."""
        self.env = env
        self.base = make_controller(self.base_name, env)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """clip(a_base + scale * a_rl, -1, 1) for one observation; returns (action, state).

        a_rl is recomputed at control steps that are multiples of ``repeat`` (read from
        the bound env's solver time) and held in between, as in training. ValueError / TypeError naming
        'observation' for one that is not a single finite observation of the bound env's shape.
        """
        if self.base is None:
            raise ValueError("ResidualAgent is not bound to an env: call bind(env) first")
        check_observation(observation, observation_shape(self.env), batch=False)
        solver = self.env.unwrapped.solver
        step = int(round(float(solver.t[0]) / solver.dt))
        if step % self.repeat == 0:
            a_rl, _ = self.policy.predict(observation, deterministic=deterministic)
            self._corr = self.scale * np.clip(np.asarray(a_rl, dtype=np.float64).reshape(1), -1.0, 1.0)
        a = np.clip(_base_action(self.base, observation) + self._corr, -1.0, 1.0)
        return a.astype(np.float32), state
