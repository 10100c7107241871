"""The validation callback of :func:`training.train.train`: every ``eval_freq`` calls, the policy plays the
validation episodes and the best checkpoint is kept (SB3's EvalCallback on fixed seeds)."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np


@functools.cache
def validation_callback_class():
    """The callback class below (built on first use: SB3 is imported lazily)."""
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import sync_envs_normalization

    class ValidationCallback(BaseCallback):
        """Every ``eval_freq`` calls, play the validation episodes ``reset(seed=s)`` for s in ``seeds``.

        The policy acts deterministically on the validation env (with the training env's
        observation normalisation, rewards raw; a recurrent policy with its LSTM state carried from the
        episode's start), so every checkpoint is scored on the same episodes.
        ``log_path/evaluations.npz`` gets ``timesteps``, ``results`` (returns, one
        column per seed) and ``ep_lengths``, as SB3's EvalCallback writes them. With
        ``best_dir`` the checkpoint with the best mean return is saved there (model and
        normalisation) and its step kept in ``best_timestep``.
        """

        def __init__(self, eval_env: Any, seeds: list[int], eval_freq: int, log_path: Path,
                     best_dir: Path | None = None) -> None:
            super().__init__(verbose=0)
            self.eval_env = eval_env
            self.seeds = list(seeds)
            self.eval_freq = int(eval_freq)
            self.log_path = Path(log_path)
            self.best_dir = best_dir
            self.best_mean = -float("inf")
            self.best_timestep: int | None = None
            self.timesteps: list[int] = []
            self.results: list[list[float]] = []
            self.lengths: list[list[int]] = []

        def _episode(self, seed: int) -> tuple[float, int]:
            env = self.eval_env
            env.seed(seed)
            obs = env.reset()
            total, n = 0.0, 0
            state, start = None, np.ones((1,), dtype=bool)
            while True:  # (a recurrent policy's LSTM state is carried through the episode)
                action, state = self.model.predict(obs, state=state, episode_start=start, deterministic=True)
                start = np.zeros((1,), dtype=bool)
                obs, reward, done, _ = env.step(action)
                total += float(reward[0])
                n += 1
                if done[0]:
                    return total, n

        def _on_step(self) -> bool:
            if self.eval_freq <= 0 or self.n_calls % self.eval_freq:
                return True
            if self.model.get_vec_normalize_env() is not None:
                sync_envs_normalization(self.training_env, self.eval_env)
            runs = [self._episode(s) for s in self.seeds]
            self.timesteps.append(int(self.num_timesteps))
            self.results.append([r for r, _ in runs])
            self.lengths.append([n for _, n in runs])
            np.savez(self.log_path / "evaluations.npz", timesteps=np.array(self.timesteps),
                     results=np.array(self.results), ep_lengths=np.array(self.lengths))
            mean = float(np.mean(self.results[-1]))
            self.logger.record("eval/mean_reward", mean)
            if mean > self.best_mean:
                self.best_mean = mean
                if self.best_dir is not None:
                    self.best_dir.mkdir(parents=True, exist_ok=True)
                    self.model.save(self.best_dir / "model.zip")
                    vn = self.model.get_vec_normalize_env()
                    if vn is not None:
                        from agents.pretrained import save_obs_norm

                        vn.save(str(self.best_dir / "vecnormalize.pkl"))
                        save_obs_norm(vn, self.best_dir / "obs_norm.json")
                    self.best_timestep = int(self.num_timesteps)
            return True

    return ValidationCallback
