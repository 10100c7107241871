"""The actuator delay ``action_delay`` (issue 27, item 3): whole control steps, pending actions in the full
observation so that it stays Markov, delay 0 the env of before."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import fracdamp_env  # noqa: F401
from fracdamp_env.envs.task_config import make_config

ENV_ID = "FracVarOrderOscillator-v0"


def _actions(n: int, seed: int = 0) -> np.ndarray:
    """float32 actions, some beyond [-1, 1] (clipped when given), as a policy's would be."""
    return np.random.default_rng(seed).uniform(-1.4, 1.4, (n, 1)).astype(np.float32)


def _run(env, actions, seed):
    obs, _ = env.reset(seed=seed)
    out = [(obs, 0.0, 0.0)]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, info["u"]))
        assert not term
    return out


@pytest.mark.parametrize("delay", [1, 3])
def test_a_delay_of_d_steps_is_the_undelayed_env_under_the_actions_shifted_by_d(delay):
    """Step for step the delayed env is the plain env driven by a_{n-d} (0 for n < d): the same states,
    rewards (the cost's rho a^2 of the action that acts) and info["u"]; its full observation is the plain
    one followed by the d pending actions, the last d given, clipped."""
    acts = _actions(40)
    shifted = np.concatenate([np.zeros((delay, 1), np.float32), np.clip(acts[:-delay], -1.0, 1.0)])
    plain = _run(gym.make(ENV_ID, observation="full"), shifted, seed=5)
    env = gym.make(ENV_ID, observation="full", action_delay=delay)
    assert env.observation_space.shape[0] == gym.make(ENV_ID, observation="full").observation_space.shape[0] + delay
    delayed = _run(env, acts, seed=5)
    for k, ((o1, r1, u1), (o2, r2, u2)) in enumerate(zip(plain, delayed, strict=True)):
        np.testing.assert_array_equal(o1, o2[:-delay])
        assert r1 == r2 and u1 == u2
        given = np.clip(acts[max(k - delay, 0):k, 0], -1.0, 1.0)
        expect = np.concatenate([np.zeros(delay - given.size, np.float32), given])
        np.testing.assert_array_equal(o2[-delay:], expect)
    np.testing.assert_array_equal(env.unwrapped.pending_actions, np.clip(acts[-delay:, 0], -1.0, 1.0))
    assert env.observation_space.contains(delayed[-1][0])


def test_delay_zero_is_the_env_of_before_and_the_default_observation_does_not_grow():
    """The default delay is 0; ``action_delay=0`` gives the default env's observation space and, over 30 actions,
    identical observations, rewards and info["u"], with no pending actions; with delay 2 the default observation stays
    (3,)."""
    cfg = make_config()
    assert cfg.actuator.delay == 0
    a, b = gym.make(ENV_ID), gym.make(ENV_ID, action_delay=0)
    assert a.observation_space == b.observation_space
    acts = _actions(30, seed=1)
    for (o1, r1, u1), (o2, r2, u2) in zip(_run(a, acts, 2), _run(b, acts, 2), strict=True):
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2 and u1 == u2
    assert b.unwrapped.pending_actions.shape == (0,)
    d = gym.make(ENV_ID, action_delay=2)  # the default observation (x, v, q) is not Markov anyway
    assert d.observation_space.shape == (3,)


def test_the_full_observation_with_a_delay_is_markov():
    """An env rebuilt from what the full observation holds (the solver's state and the pending actions) steps
    exactly as the original: nothing else carries over between steps."""
    acts = _actions(60, seed=3)
    env = gym.make(ENV_ID, observation="full", action_delay=2)
    env.reset(seed=11)
    for a in acts[:25]:
        obs, *_ = env.step(a)
    other = gym.make(ENV_ID, observation="full", action_delay=2)
    other.reset(seed=999)  # another episode, then set to the first one's state
    u, w = env.unwrapped, other.unwrapped
    w.solver.set_params([u.params])
    w.solver.set_state(u.solver.get_state())
    w.step_function.steps[:] = u.step_function.steps
    w.step_function.pending[0] = obs[-2:]  # the pending actions, read from the observation
    for a in acts[25:]:
        o1, r1, t1, _, i1 = env.step(a)
        o2, r2, t2, _, i2 = other.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2 and t1 == t2 and i1["u"] == i2["u"]


def test_a_refused_action_leaves_the_pending_actions_as_they_were():
    """A NaN action to a delay-2 env raises ValueError naming 'action' and leaves its pending actions and the solver's
    state as they were."""
    env = gym.make(ENV_ID, observation="full", action_delay=2)
    env.reset(seed=0)
    env.step(np.array([0.3], np.float32))
    before = env.unwrapped.pending_actions
    state = env.unwrapped.solver.get_state()
    with pytest.raises(ValueError, match="'action'"):
        env.step(np.array([np.nan]))
    np.testing.assert_array_equal(env.unwrapped.pending_actions, before)
    np.testing.assert_array_equal(env.unwrapped.solver.get_state(), state)


@pytest.mark.parametrize("bad, err", [(-1, ValueError), (1.5, TypeError), (True, TypeError), ("1", TypeError),
                                      (200, ValueError), (10**6, ValueError)])
def test_bad_action_delay_is_refused_naming_it(bad, err):
    """A negative, non-integer, bool or string ``action_delay``, or one of 200 steps or more, raises the given
    ValueError/TypeError naming 'action_delay'."""
    with pytest.raises(err, match="'action_delay'"):
        gym.make(ENV_ID, action_delay=bad)  # 200 steps of 0.05 s: the whole 10 s episode


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_the_vector_env_delays_as_single_envs_do_across_autoresets(mode):
    """The native vector env with a delay and observation noise matches SyncVectorEnv of single envs over
    episode ends: an autoreset empties the reset env's pending actions."""
    kw = {"observation": "full", "action_delay": 2, "obs_noise_std": 0.01, "max_episode_steps": 15}
    native = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kw)
    sync = SyncVectorEnv([lambda: gym.make(ENV_ID, **kw) for _ in range(3)], autoreset_mode=mode)
    o1, _ = native.reset(seed=4)
    o2, _ = sync.reset(seed=4)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(1)
    for _ in range(50):
        a = rng.uniform(-1.2, 1.2, (3, 1)).astype(np.float32)
        s1, s2 = native.step(a), sync.step(a)
        for x, y in zip(s1[:4], s2[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(s1[4]["u"], s2[4]["u"])


def _episode_cost(env, ctrl, seed):
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    J, done = 0.0, False
    while not done:
        a, _ = ctrl.predict(obs, deterministic=True)
        obs, _, term, trunc, info = env.step(a)
        J += info["cost"]
        done = term or trunc
    return J


def test_the_controllers_model_the_delay():
    """The optimal plan holds the pending actions fixed and its cost is the delayed env's episode cost; the PD's
    tuning model is the delayed env's closed loop; the LQR on the state completed by the pending forces beats the
    same LQR that ignores the delay (3 episodes); on this episode the delayed optimum costs more than the
    undelayed one."""
    from agents import make_controller
    from agents.base import plant_from_env
    from agents.classical import pd_episode_costs, training_episodes
    from agents.lqr import LQRController

    kw = {"max_episode_steps": 60}
    env = gym.make(ENV_ID, action_delay=2, **kw)
    opt = make_controller("optimal", env)
    J = _episode_cost(env, opt, seed=0)
    plan = opt.plans[-1]
    np.testing.assert_array_equal(plan.actions[:2], [0.0, 0.0])
    assert abs(plan.cost - J) <= 1e-6 * J
    plain = gym.make(ENV_ID, **kw)
    J_plain = _episode_cost(plain, make_controller("optimal", plain), seed=0)
    assert J_plain < J

    pd = make_controller("pd", env, kp=1.3, kd=0.7)
    states, params, forcing, _ = training_episodes(env, 1)
    model = pd_episode_costs(plant_from_env(env), states, params, 1.3, 0.7, forcing)[0]
    assert abs(model - _episode_cost(env, pd, seed=1_000_000)) <= 1e-6 * model  # float32 observations

    lqr = make_controller("lqr", env)
    blind = LQRController(gym.make(ENV_ID, **kw))
    blind.env = env  # the gain designed without the delay, acting on the delayed env
    J_lqr = np.mean([_episode_cost(env, lqr, s) for s in range(3)])
    J_blind = np.mean([_episode_cost(env, blind, s) for s in range(3)])
    assert J_lqr < J_blind
