"""The sensors' noise (issue 42, item 7): with ``obs_noise_draw="shared"`` (``FracVarOrderSeismic-v1``) one seed
gives x, v and q the same noise in either observation mode, in the single and the vector env, so controllers that
observe differently are compared on the same noise; ``FracVarOrderSeismic-v0`` keeps its per-entry draws."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import fracdamp_env  # noqa: F401
from fracdamp_env.envs.sensor_noise import SHARED

V1, V0 = "FracVarOrderSeismic-v1", "FracVarOrderSeismic-v0"
STEPS = 90  # with max_episode_steps=40: two resets inside the run


def _make(env_id, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # Gymnasium's note that v0 is out of date
        return gym.make(env_id, max_episode_steps=40, **kw)


ACTIONS = np.random.default_rng(0).uniform(-1.0, 1.0, (40, 1)).astype(np.float32)
"""The action of each step of an episode (by its step count), the same in every run."""


def _single_run(env_id, observation, seed=3, **kw):
    """Observations (each reset's included) and rewards of the single env under :data:`ACTIONS`."""
    env = _make(env_id, observation=observation, **kw)
    obs, _ = env.reset(seed=seed)
    rows, rewards, k = [obs], [], 0
    for _ in range(STEPS):
        obs, r, term, trunc, _ = env.step(ACTIONS[k])
        rows.append(obs)
        rewards.append(r)
        k += 1
        if term or trunc:
            obs, _ = env.reset()
            rows.append(obs)
            k = 0
    return np.array(rows), np.array(rewards)


def _true_run(env_id, observation, seed=3):
    """The same run without noise: what the noise is added to (in the first episode; the noise's draws move the
    ground motions of the later ones)."""
    return _single_run(env_id, observation, seed, obs_noise_std=0.0)[0]


def test_one_seed_gives_x_v_q_the_same_noise_in_either_mode():
    """On v1, the default and the full observation carry the same noise on x, v and q at every step over two
    resets (the noise is really there: it differs from the noiseless run by about its 0.01 std), and the full
    observation's other entries are noisy too; the rewards do not depend on the observation."""
    d, rd = _single_run(V1, "default")
    f, rf = _single_run(V1, "full")
    np.testing.assert_array_equal(d[:, :SHARED], f[:, :SHARED])
    np.testing.assert_array_equal(rd, rf)
    first = slice(0, 41)  # the first episode (the noise draws move the later episodes' ground motions)
    noise = d[first, :2] - _true_run(V1, "default")[first, :2]
    assert 0.007 < noise.std() < 0.013, noise.std()
    extra = f[first, 3:8] - _true_run(V1, "full")[first, 3:8]  # D^q x, the clock, v0, the previous velocity, phi_0
    assert np.all(np.abs(extra).max(axis=0) > 0.0)


def test_v0_keeps_its_per_entry_draws_and_equals_v1_in_the_default_observation():
    """v0 draws every observed entry in turn, so its modes part after the first step (the defect); in the default
    observation v0 and v1 give the same numbers, and v1's full observation differs from v0's only after the first
    step's shared entries."""
    d0, r0 = _single_run(V0, "default")
    f0, _ = _single_run(V0, "full")
    d1, r1 = _single_run(V1, "default")
    f1, _ = _single_run(V1, "full")
    assert np.abs(d0[:, :SHARED] - f0[:, :SHARED]).max() > 0.01
    np.testing.assert_array_equal(d0, d1)
    np.testing.assert_array_equal(r0, r1)
    np.testing.assert_array_equal(f0[0, :SHARED], f1[0, :SHARED])
    assert not np.array_equal(f0, f1)


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_the_vector_env_draws_as_the_single_env(mode):
    """Env i of the vector env reset with seeds (3, 4) sees the single env's observations and rewards with seed
    3 + i in the full observation, across its autoresets (both autoreset modes): the shared draws and the episode
    generators are per env."""
    kw = {"observation": "full", "max_episode_steps": 40, "autoreset_mode": mode}
    venv = gym.make_vec(V1, num_envs=2, vectorization_mode="vector_entry_point", **kw)
    obs, _ = venv.reset(seed=[3, 4])
    rows, rewards, k, resetting = [obs], [], 0, False
    for _ in range(STEPS):
        obs, r, term, trunc, _ = venv.step(np.tile(ACTIONS[k], (2, 1)))  # (a reset step ignores its action)
        rows.append(obs)
        rewards.append(r)
        k = 0 if resetting else k + 1
        resetting = False
        if trunc.any():  # both envs end together: one TimeLimit, and nothing terminates at these forces
            assert trunc.all() and not term.any()
            k, resetting = 0, mode == "next_step"
    rows, rewards = np.array(rows), np.array(rewards)
    for i in range(2):
        single, sr = _single_run(V1, "full", seed=3 + i)
        if mode == "same_step":  # the step that ends shows the reset's observation in place of the final one
            expect = np.delete(single, [40, 81], axis=0)
            np.testing.assert_array_equal(rewards[:, i], sr)
        else:  # the step after an end is the reset: the single env's reset row, reward 0
            expect = single
            np.testing.assert_array_equal(np.delete(rewards[:, i], [40, 81]), sr[:STEPS - 2])
        assert len(rows) == STEPS + 1
        np.testing.assert_array_equal(rows[:, i], expect[:STEPS + 1])


def test_a_bad_noise_draw_is_refused_naming_it():
    """``obs_noise_draw`` other than "shared" or "per_entry" raises ValueError naming it and its value."""
    with pytest.raises(ValueError, match=r"'obs_noise_draw' must be one of \('shared', 'per_entry'\), got 'x'"):
        gym.make(V1, obs_noise_draw="x")
