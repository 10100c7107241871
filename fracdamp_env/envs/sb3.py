"""The native vector env as a Stable-Baselines3 ``VecEnv`` (needs the ``train`` extra).

SB3 is imported when :class:`SB3VecEnv` is first used, not when ``fracdamp_env`` is, so
the core package stays light: ``from fracdamp_env.envs.sb3 import SB3VecEnv``.

SB3 expects SAME_STEP autoreset: a finished env is reset inside the step that finished
it, its final observation goes to ``info["terminal_observation"]`` and
``info["TimeLimit.truncated"]`` tells truncation from termination (for bootstrapping).
The adapter puts the vector env in Gymnasium's SAME_STEP autoreset mode (its public
``autoreset_mode``) and reads the last observation of a finished env from ``info["final_obs"]``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from ..util.extras import require_extra
from . import starts
from .config import TERMINATION_REASONS
from .step_layout import action_array
from .vector import FracVarOrderOscillatorVectorEnv


def _vecenv_base():
    require_extra("train", "SB3VecEnv")
    from stable_baselines3.common.vec_env import VecEnv

    return VecEnv


def __getattr__(name: str):
    if name == "SB3VecEnv":
        cls = _make_class()
        globals()["SB3VecEnv"] = cls
        return cls
    raise AttributeError(f"module 'fracdamp_env.envs.sb3' has no attribute {name!r}")


def make_sb3_vec_env(env_id: str = "FracVarOrderOscillator-v0", num_envs: int = 8, seed: int | None = None,
                     **kwargs: Any):
    """``gym.make_vec(env_id, num_envs, vectorization_mode="vector_entry_point", **kwargs)`` wrapped for SB3."""
    import gymnasium as gym

    venv = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    sb3_env = __getattr__("SB3VecEnv")(venv)
    if seed is not None:
        sb3_env.seed(seed)
    return sb3_env


def _make_class():
    VecEnv = _vecenv_base()

    class SB3VecEnv(VecEnv):
        """A :class:`FracVarOrderOscillatorVectorEnv` seen by SB3 as a ``VecEnv`` (SAME_STEP autoreset).

        Args:
            venv: the Gymnasium vector env (``gym.make_vec(..., vectorization_mode="vector_entry_point")``).

        ``seed(s)`` makes the next ``reset()`` seed env i with s + i, as the vector env does;
        ``set_options([{"x0": a0}, {"x0": a1}, ...])`` starts env i of the next ``reset()`` from its own
        options (one dict: the same for every env). The N envs are reset in one call of the vector
        env, so every env must set the same keys; a list that does not is refused by ``set_options``.
        ``step_async`` takes actions of shape (N, 1) or (N,). Attribute access
        (``get_attr``/``set_attr``/``env_method``) reaches the one vector env object, which holds all
        N plants.
        """

        def __init__(self, venv: Any) -> None:
            base = venv.unwrapped
            if not isinstance(base, FracVarOrderOscillatorVectorEnv):
                raise TypeError(f"'venv' must be a FracVarOrderOscillatorVectorEnv, got {type(base).__name__}")
            self.venv = base
            base.autoreset_mode = AutoresetMode.SAME_STEP  # SB3 resets in the step that ends an episode
            super().__init__(base.num_envs, base.single_observation_space, base.single_action_space)
            self.render_mode = base.render_mode
            self._actions: np.ndarray | None = None

        def _batched_options(self, options: object) -> dict[str, Any] | None:
            """Per-env option dicts as the vector env's ``reset`` options, {key: (N,) values} (None: none set).

            TypeError / ValueError naming 'options' for a list of the wrong length, an entry that is
            not a dict, envs that set different keys, or values the vector env refuses.
            """
            n = self.num_envs
            if not isinstance(options, (list, tuple)) or len(options) != n:
                raise ValueError(f"'options' must be a dict or a list of {n} dicts (one per env), got {options!r}")
            per_env = [{} if o is None else o for o in options]
            for i, o in enumerate(per_env):
                if not isinstance(o, Mapping):
                    raise TypeError(f"'options' entry {i} must be a dict or None, got {o!r}")
            keys = [set(o) for o in per_env]
            if any(k != keys[0] for k in keys):
                raise ValueError(f"'options': the {n} envs are reset in one call and must set the same keys, got "
                                 f"{[sorted(k, key=str) for k in keys]!r}")
            if not keys[0]:
                return None
            batched = {k: [o[k] for o in per_env] for k in per_env[0]}
            return starts.check_options(self.venv.config, batched, n)

        def set_options(self, options: list[dict] | dict | None = None) -> None:
            """Options of the next ``reset()``: one dict for every env, or a list of one dict per env.

            Checked here (see :meth:`_batched_options`); a refused call keeps the options set before.
            """
            before = self._options
            super().set_options(options)
            try:
                self._batched_options(self._options)
            except (TypeError, ValueError):
                self._options = before
                raise

        def reset(self) -> np.ndarray:
            seed = self._seeds[0] if self._seeds and self._seeds[0] is not None else None
            options = self._batched_options(self._options) if self._options else None
            obs, self.reset_infos_dict = self.venv.reset(seed=seed, options=options)
            self.reset_infos = [{} for _ in range(self.num_envs)]
            self._reset_seeds()
            self._reset_options()
            return obs

        def step_async(self, actions: np.ndarray) -> None:
            """Keep ``actions`` (shape (N, 1) or (N,), finite) for :meth:`step_wait`; TypeError / ValueError naming
            'actions' otherwise (no reshape of another shape of N numbers), checked before they are kept."""
            n = self.num_envs
            a = action_array("actions", actions, ((n, 1), (n,)))
            if not np.isfinite(a).all():
                raise ValueError(f"'actions' must be finite, got {actions!r}")
            self._actions = np.asarray(a, dtype=np.float32).reshape(n, 1)

        def step_wait(self):
            obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
            dones = terminated | truncated
            infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
            if dones.any():  # the vector env reset them in this step (SAME_STEP): SB3's convention
                final_obs, final_info = info["final_obs"], info["final_info"]
                for i in np.flatnonzero(dones):
                    infos[i] = {"terminal_observation": final_obs[i],
                                "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                                "termination": TERMINATION_REASONS.get(int(final_info["termination_code"][i]), "")}
            return obs, rewards.astype(np.float32), dones, infos

        def close(self) -> None:
            self.venv.close()

        def get_attr(self, attr_name: str, indices=None) -> list[Any]:
            return [getattr(self.venv, attr_name) for _ in self._get_indices(indices)]

        def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
            setattr(self.venv, attr_name, value)

        def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
            method = getattr(self.venv, method_name)
            return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

        def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
            return [False for _ in self._get_indices(indices)]

        def get_images(self):
            frames = self.venv.render()
            return [None] * self.num_envs if frames is None else frames

    return SB3VecEnv
