"""Smoke and determinism tests of the RL training code (tiny budgets; real training is in scripts)."""

from __future__ import annotations

import numpy as np
import pytest
from _extras import need

need("stable_baselines3", "train")

from training.hyperparameters import load_hyperparams, split_hyperparams  # noqa: E402
from training.train import parse_env_kwargs, train  # noqa: E402

ENV = "FracVarOrderOscillator-v0"
SMOKE = {
    "sac": {"learning_starts": 100, "batch_size": 32},
    "td3": {"learning_starts": 100, "batch_size": 32},
    "ppo": {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1},
}


@pytest.mark.parametrize("algo", sorted(SMOKE))
def test_each_algorithm_trains_a_few_hundred_steps(algo, tmp_path):
    """SAC, TD3 and PPO each train 300 steps into a run folder with model.zip and config.yml, report 300 timesteps,
    predict a (1, 1) action in [-1, 1] and record at least one evaluation."""
    model, run_dir, info = train(algo, ENV, timesteps=300, hyperparams=SMOKE[algo], save_dir=tmp_path,
                                 log_dir=None, progress_bar=False, eval_freq=200, eval_episodes=1)
    assert (run_dir / "model.zip").exists() and (run_dir / "config.yml").exists()
    assert info["timesteps"] == 300
    obs = np.zeros((1, *model.observation_space.shape), dtype=np.float32)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (1, 1) and np.all(np.abs(action) <= 1.0)
    evals = np.load(run_dir / "evaluations.npz")
    assert evals["results"].shape[0] >= 1  # the EvalCallback ran


def test_same_seed_gives_same_actions(tmp_path):
    """Two 300-step SAC runs with seed 7 give identical deterministic actions on the same 64 observations."""
    acts = []
    for k in range(2):
        model, _, _ = train("sac", ENV, seed=7, timesteps=300, hyperparams=SMOKE["sac"], save_dir=tmp_path / str(k),
                            log_dir=None, progress_bar=False, eval_freq=10**9)
        obs = np.random.default_rng(0).uniform(-1, 1, size=(64, *model.observation_space.shape)).astype(np.float32)
        acts.append(model.predict(obs, deterministic=True)[0])
    np.testing.assert_array_equal(acts[0], acts[1])


def test_hyperparams_are_data_not_code():
    """PPO's flagship entry splits into meta (n_envs >= 1, normalize, the default observation) and a policy_kwargs
    dict, the harmonic entry uses the full observation; an unknown env or algo and an activation_fn that is code are
    refused."""
    meta, kw = split_hyperparams(load_hyperparams("ppo", ENV))
    assert meta["n_envs"] >= 1 and meta["normalize"] is True
    assert meta["env_kwargs"] == {"observation": "default"}  # (x, v, q) learns best on the flagship (docs/search)
    assert load_hyperparams("ppo", "FracVarOrderHarmonic-v0")["env_kwargs"] == {"observation": "full"}
    assert isinstance(kw["policy_kwargs"], dict)
    with pytest.raises(ValueError, match="'env'"):
        load_hyperparams("sac", "NoSuchEnv-v0")
    with pytest.raises(ValueError, match="'algo'"):
        load_hyperparams("dqn", ENV)
    with pytest.raises(ValueError, match="activation_fn"):
        split_hyperparams({"policy_kwargs": {"activation_fn": "__import__('os')"}})


def test_env_kwargs_parsing():
    """``parse_env_kwargs`` turns key=value strings into a float, a string and a tuple, and refuses an entry without '='
    ("key=value")."""
    assert parse_env_kwargs(["eta=0.3", "order_law=viscoelastic", "eta_range=(0.1, 1.0)"]) == {
        "eta": 0.3, "order_law": "viscoelastic", "eta_range": (0.1, 1.0)}
    with pytest.raises(ValueError, match="key=value"):
        parse_env_kwargs(["eta"])


def test_residual_training_records_its_base(tmp_path):
    """A residual SAC run on the LQR records base lqr, scale 0.3, repeat 10 (sac_lqr.yml's), and its run folder name
    starts with sac+lqr_."""
    _, run_dir, info = train("sac", ENV, timesteps=200, hyperparams=SMOKE["sac"], save_dir=tmp_path, log_dir=None,
                             progress_bar=False, eval_freq=10**9, residual="lqr")
    assert info["residual"] == {"base": "lqr", "scale": 0.3, "repeat": 10}  # from sac_lqr.yml
    assert run_dir.name.startswith("sac+lqr_")


def test_select_best_keeps_the_best_validation_checkpoint(tmp_path):
    """select_best: every evaluation replays the same validation episodes; the best checkpoint is saved."""
    hp = {**SMOKE["sac"], "select_best": True, "eval_freq": 100, "eval_episodes": 1}
    _, run_dir, info = train("sac", ENV, timesteps=300, hyperparams=hp, save_dir=tmp_path, log_dir=None,
                             progress_bar=False, residual="lqr")
    evals = np.load(run_dir / "evaluations.npz")
    rets = evals["results"].mean(axis=1)
    assert list(evals["timesteps"]) == [100, 200, 300]
    assert info["selected_timestep"] == int(evals["timesteps"][int(np.argmax(rets))])
    assert (run_dir / "model.zip").exists() and (run_dir / "obs_norm.json").exists()


@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_training_episodes_are_not_evaluation_episodes(algo, tmp_path):
    """The first training states come from the training seeds 100_000 + 1000 seed + i, not from seed + i
    (SB3 re-seeds the env with the model's seed; train() seeds it again)."""
    import gymnasium as gym

    from training.hyperparameters import train_env_seed

    seed = 2
    model, _, info = train(algo, ENV, seed=seed, timesteps=64, hyperparams={**SMOKE[algo], "normalize": False},
                           save_dir=tmp_path, log_dir=None, progress_bar=False, eval_freq=10**9)
    env = gym.make(ENV, **info["env_kwargs"])
    want = env.reset(seed=train_env_seed(seed))[0]
    # the observation of the first training step of env 0 (PPO's buffer holds its one rollout)
    buf = model.replay_buffer if algo == "sac" else model.rollout_buffer
    obs = buf.observations  # (steps, envs, dim), or flattened to (steps * envs, dim) by PPO's update
    first = obs[0, 0] if obs.ndim == 3 else obs[0]
    np.testing.assert_array_equal(first, want)
    for s in range(3):
        assert not np.allclose(first, env.reset(seed=seed + s)[0], atol=1e-6)

