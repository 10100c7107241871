"""RL Zoo itself trains on the package's envs with the project's yml, and the result loads with agents' loader
and plays with rl_zoo3's enjoy."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _extras import need

pytestmark = pytest.mark.slow  # every test here is slow by design (see pyproject.toml)

ROOT = Path(__file__).resolve().parents[2]
ENV = "FracVarOrderOscillator-v0"
need("rl_zoo3")


def _run(args: list[str], cwd: Path) -> str:
    res = subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return res.stdout


def test_rl_zoo3_trains_with_the_project_yml_and_the_result_loads_and_plays(tmp_path):
    """rl_zoo3.train with ppo.yml writes the model and vecnormalize.pkl and saves the yml's use_sde, policy_kwargs and
    env_kwargs; ``load_model``'s agent acts as PPO on VecNormalize's observations (atol 1e-6); rl_zoo3.enjoy plays
    200-step episodes."""
    logs = tmp_path / "logs"
    _run(["rl_zoo3.train", "--algo", "ppo", "--env", ENV, "--gym-packages", "fracdamp_env",
          "--conf-file", str(ROOT / "training" / "hyperparams" / "ppo.yml"), "-n", "300", "--seed", "0",
          "--hyperparams", "n_envs:2", "n_steps:64", "batch_size:64", "n_epochs:1",
          "--eval-freq", "-1", "--device", "cpu", "-f", str(logs), "--num-threads", "1"], tmp_path)
    run = logs / "ppo" / f"{ENV}_1"
    zip_path, pkl = run / f"{ENV}.zip", run / ENV / "vecnormalize.pkl"
    assert zip_path.exists() and pkl.exists()  # normalize: true reached rl_zoo3 from the yml
    import yaml

    saved = dict(yaml.unsafe_load((run / ENV / "config.yml").read_text()))
    assert saved["use_sde"] is True and saved["policy_kwargs"] == {"net_arch": [64, 64], "log_std_init": -1.0}
    assert saved["env_kwargs"] == {"observation": "default"}

    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.pretrained import load_model

    agent = load_model("ppo", zip_path, pkl)  # the project's loader, with RL Zoo's normalisation
    env = gym.make(ENV)
    obs = np.stack([env.reset(seed=s)[0] for s in range(8)])
    vn = VecNormalize.load(str(pkl), DummyVecEnv([lambda: gym.make(ENV)]))
    want = PPO.load(str(zip_path), device="cpu").predict(vn.normalize_obs(obs), deterministic=True)[0]
    got = agent.predict(obs, deterministic=True)[0]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)

    out = _run(["rl_zoo3.enjoy", "--algo", "ppo", "--env", ENV, "--gym-packages", "fracdamp_env", "-f", str(logs),
                "--exp-id", "1", "-n", "250", "--no-render", "--deterministic", "--device", "cpu"], tmp_path)
    assert "Episode Reward" in out and "Episode Length 200" in out, out[-2000:]
