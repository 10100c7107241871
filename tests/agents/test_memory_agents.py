"""Agents with memory at smoke size, no training (issue 27, item 2, the ladder): a frame-stacking agent stacks
as Gymnasium's FrameStackObservation (zero padding) and as the VecFrameStack it was trained behind; a
RecurrentPPO's LSTM state is carried through an episode by the harness and by the validation callback alike;
the memory task is registered with the chosen configuration."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import fracdamp_env  # noqa: F401

pytest.importorskip("sb3_contrib")

ENV = "FracVarOrderMemory-v0"


def test_memory_task_is_the_chosen_configuration():
    """docs/tasks.md, "The chosen configuration": the flagship with eta = sqrt(pi) and a 3 N actuator."""
    mem = gym.make(ENV).unwrapped.config
    ref = gym.make("FracVarOrderOscillator-v0", eta=math.sqrt(math.pi), max_force=3.0).unwrapped.config
    assert mem == ref and mem.plant.eta == math.sqrt(math.pi) and mem.actuator.max_force == 3.0


class _Recorder:
    """A stand-in SB3 model on 4 stacked (x, v, q): records what it is given, acts 0."""

    def __init__(self, k: int) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (3 * k,), np.float32)
        self.seen: list[np.ndarray] = []

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.seen.append(np.array(obs))
        return np.zeros((1,), np.float32), state


def test_frame_stack_agent_stacks_as_gymnasium_and_sb3():
    """Over two 6-step episodes, what a frame_stack=4 PretrainedAgent gives its model equals, exactly, Gymnasium's
    zero-padded FrameStackObservation and SB3's VecFrameStack; its observation space stays (3,) and frame_stack=5 for a
    12-input model is refused."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecFrameStack

    from agents.pretrained import PretrainedAgent
    from training.evaluate import rollout

    k = 4
    kw = {"max_episode_steps": 6}
    model = _Recorder(k)
    agent = PretrainedAgent(model, None, frame_stack=k)
    assert agent.observation_space.shape == (3,)
    env = gym.make(ENV, **kw)
    for seed in (3, 4):  # two episodes: the frames restart at the second
        rollout(env, "fs", agent, 0, seed)
    ref = gym.wrappers.FrameStackObservation(gym.make(ENV, **kw), k, padding_type="zero")
    vec = VecFrameStack(make_vec_env(ENV, n_envs=1, env_kwargs=kw), k)
    want, want_vec = [], []
    for seed in (3, 4):
        obs, _ = ref.reset(seed=seed)
        vec.seed(seed)
        vobs = vec.reset()
        for _ in range(6):
            want.append(np.asarray(obs, np.float32).reshape(-1))
            want_vec.append(vobs[0])
            obs, *_ = ref.step(np.zeros(1, np.float32))
            vobs, *_ = vec.step(np.zeros((1, 1), np.float32))
    assert len(model.seen) == 12
    np.testing.assert_array_equal(np.array(model.seen), np.array(want))
    np.testing.assert_array_equal(np.array(model.seen), np.array(want_vec))
    with pytest.raises(ValueError, match="frame_stack"):
        PretrainedAgent(model, None, frame_stack=5)  # 12 inputs are not 5 frames


def test_recurrent_ppo_state_is_carried_by_harness_and_validation(tmp_path):
    """An untrained RecurrentPPO (zip round trip): the harness's rollout and the validation callback play the
    same episode with the LSTM state carried (the same return), and not as a policy that forgets every step;
    the zip is recognised as RecurrentPPO's, not PPO's."""
    from sb3_contrib import RecurrentPPO
    from stable_baselines3.common.env_util import make_vec_env

    from agents.pretrained import check_model_zip, load_model
    from training.evaluate import rollout
    from training.validation import validation_callback_class

    kw = {"max_episode_steps": 40}
    venv = make_vec_env(ENV, n_envs=1, env_kwargs=kw)
    model = RecurrentPPO("MlpLstmPolicy", venv, n_steps=8, batch_size=8, seed=0, device="cpu",
                         policy_kwargs={"lstm_hidden_size": 8, "net_arch": [8]})
    model.save(tmp_path / "model.zip")
    check_model_zip(tmp_path / "model.zip", "recurrentppo")
    with pytest.raises(ValueError, match="algo"):
        check_model_zip(tmp_path / "model.zip", "ppo")
    agent = load_model("recurrentppo", tmp_path / "model.zip")
    env = gym.make(ENV, **kw)
    harness = rollout(env, "rppo", agent, 0, 10_000)

    class Forgetful:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return agent.predict(obs, state=None, episode_start=np.array([True]), deterministic=deterministic)

    forgetful = rollout(env, "forgetful", Forgetful(), 0, 10_000)
    assert not np.array_equal(harness.u, forgetful.u)
    cb = validation_callback_class()(make_vec_env(ENV, n_envs=1, env_kwargs=kw), [10_000], eval_freq=1,
                                     log_path=tmp_path)
    cb.init_callback(agent.model)
    ret, n = cb._episode(10_000)
    assert n == 40 and ret == pytest.approx(harness.ret, rel=1e-6, abs=0)


def test_ladder_rungs_and_gap_fraction():
    """benchmarks/ladder.py: each rung changes one thing on top of the yml entry; the fraction of the gap
    closed is 0 at the memoryless law and 1 at the full-state controller; bad input is refused by name."""
    from benchmarks.ladder import RUNGS, gap_closed, rung_overrides
    from training.train import resolve_run

    assert list(RUNGS) == ["mlp", "framestack", "recurrent", "full"]
    plans = {r: resolve_run(RUNGS[r][0], ENV, hyperparams=rung_overrides(r, 4)) for r in RUNGS}
    assert plans["framestack"]["frame_stack"] == 4 and plans["mlp"]["frame_stack"] is None
    assert plans["full"]["env_kwargs"] == {"observation": "full"} == {**plans["mlp"]["env_kwargs"],
                                                                       "observation": "full"}
    assert {r: p["timesteps"] for r, p in plans.items()} == dict.fromkeys(RUNGS, plans["mlp"]["timesteps"])
    same = ("n_steps", "batch_size", "gamma", "learning_rate", "n_epochs", "clip_range", "gae_lambda")
    assert all(plans[r]["kwargs"][k] == plans["mlp"]["kwargs"][k] for r in RUNGS for k in same)
    assert gap_closed(0.8, 0.8, 1.0) == 0.0 and gap_closed(1.0, 0.8, 1.0) == 1.0
    assert gap_closed(0.9, 0.8, 1.0) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="s_full_state"):
        gap_closed(0.9, 0.8, 0.8)
    with pytest.raises(ValueError, match="rung"):
        rung_overrides("lstm")
