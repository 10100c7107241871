"""CleanRL-style loops and Stable-Baselines3's ``make_vec_env``: Gymnasium's own vector wrappers over the single and
the native vector env, and an id made by string in a process that never imported the package."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from _compat import ENV, KW, N, native, push, single
from _extras import need
from gymnasium.wrappers.vector import RecordEpisodeStatistics

pytestmark = pytest.mark.slow
STEPS = 200


def _episode_stats(venv) -> tuple[list, list]:
    """(recorded, true): the (env, return, length) that ``RecordEpisodeStatistics`` reports at each episode end of
    ``venv`` (NEXT_STEP) under :func:`_compat.push`, and the ones summed from the rewards."""
    env = RecordEpisodeStatistics(venv)
    obs, _ = env.reset(seed=3)
    acc, length = np.zeros(N), np.zeros(N, int)
    recorded, true = [], []
    skip = np.zeros(N, bool)  # NEXT_STEP: the step after an end is the reset step, not part of an episode
    for _ in range(STEPS):
        obs, r, term, trunc, info = env.step(push(obs))
        acc[~skip] += r[~skip]
        length[~skip] += 1
        done = (term | trunc) & ~skip
        if "episode" in info:
            for i in np.flatnonzero(info["_episode"]):
                recorded.append((int(i), float(info["episode"]["r"][i]), int(info["episode"]["l"][i])))
        for i in np.flatnonzero(done):
            true.append((int(i), float(acc[i]), int(length[i])))
            acc[i], length[i] = 0.0, 0
        skip = done
    return recorded, true


@pytest.mark.parametrize("kind", ["sync", "native"])
def test_record_episode_statistics_reports_every_episode_truly(kind):
    """Gymnasium's ``RecordEpisodeStatistics`` (what CleanRL logs) over ``SyncVectorEnv`` of single envs or the
    native vector env reports every episode end (at least 10, staggered) with the env's own return (to 1e-9) and
    length."""
    venv = gym.vector.SyncVectorEnv([single for _ in range(N)]) if kind == "sync" else native("next_step")
    recorded, true = _episode_stats(venv)
    assert len(true) >= 10 and len(recorded) == len(true), (len(recorded), len(true))
    for (i, r, n), (j, r2, n2) in zip(sorted(recorded), sorted(true), strict=True):
        assert (i, n) == (j, n2) and r == pytest.approx(r2, rel=1e-9)


def test_an_id_by_string_in_a_fresh_process_needs_no_import():
    """``gym.make("fracdamp_env:FracVarOrderOscillator-v0")`` in a fresh interpreter that has not imported the
    package (a CleanRL script, an RLlib or Tianshou worker) makes and steps the env."""
    code = ("import sys, numpy as np, gymnasium as gym; assert 'fracdamp_env' not in sys.modules; "
            "env = gym.make('fracdamp_env:FracVarOrderOscillator-v0'); env.reset(seed=0); "
            "print(env.step(np.zeros(1, np.float32))[1])")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert np.isfinite(float(res.stdout.strip().splitlines()[-1]))


def test_sb3_make_vec_env_trains_ppo_and_monitors_true_episodes():
    """SB3's ``make_vec_env`` of the id (2 envs, its Monitor) trains PPO for 512 steps; every episode its Monitor
    recorded has the registered length (40 steps here, or fewer where it terminated) and a finite return."""
    need("stable_baselines3", "train")
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env(ENV, n_envs=2, seed=0, env_kwargs=KW)
    model = PPO("MlpPolicy", venv, n_steps=128, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(512)
    eps = list(model.ep_info_buffer)
    assert len(eps) >= 10 and all(0 < e["l"] <= 40 and np.isfinite(e["r"]) for e in eps), eps
