"""Residual RL: the applied action is the base controller's plus a bounded correction."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import fracdamp_env  # noqa: F401
from agents import make_controller
from agents.residual import ResidualActionWrapper, ResidualAgent

ENV = "FracVarOrderOscillator-v0"


class _Const:
    def __init__(self, a: float) -> None:
        self.a = a

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.array([self.a], dtype=np.float32), state


def _rollout(env, policy, seed=3, n=200):
    obs, _ = env.reset(seed=seed)
    xs = []
    for _ in range(n):
        a, _ = policy.predict(obs)
        obs, *_ = env.step(a)
        xs.append(obs[0])
    return np.array(xs)


def test_zero_correction_is_the_base_controller():
    """A zero correction through ``ResidualActionWrapper`` and through ``ResidualAgent`` (base lqr) gives exactly the
    positions of the plain LQR over 200 steps."""
    base_env = gym.make(ENV)
    lqr = make_controller("lqr", base_env)
    ref = _rollout(base_env, lqr)
    wrapped = ResidualActionWrapper(gym.make(ENV), base="lqr", scale=0.3)
    got = _rollout(wrapped, _Const(0.0))
    np.testing.assert_array_equal(ref, got)
    agent = ResidualAgent(_Const(0.0), base="lqr", scale=0.3)
    env = gym.make(ENV)
    agent.bind(env)
    np.testing.assert_array_equal(ref, _rollout(env, agent))


def test_correction_is_scaled_and_clipped():
    """A correction of 5 on the passive base with scale 0.25 is clipped to 1 and scaled: the action is (1,) and 0.25."""
    env = gym.make(ENV)
    agent = ResidualAgent(_Const(5.0), base="passive", scale=0.25)
    agent.bind(env)
    obs, _ = env.reset(seed=0)
    a, _ = agent.predict(obs)
    assert a.shape == (1,) and a[0] == pytest.approx(0.25)


def test_bad_input():
    """A scale of 0 is refused naming 'scale', a NaN action to the wrapper naming 'action', and an unbound agent's
    ``predict`` with a ValueError mentioning bind."""
    with pytest.raises(ValueError, match="'scale'"):
        ResidualActionWrapper(gym.make(ENV), scale=0.0)
    w = ResidualActionWrapper(gym.make(ENV))
    w.reset(seed=0)
    with pytest.raises(ValueError, match="'action'"):
        w.step(np.array([np.nan]))
    with pytest.raises(ValueError, match="bind"):
        ResidualAgent(_Const(0.0)).predict(np.zeros(3))
