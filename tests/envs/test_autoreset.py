"""Gymnasium's three autoreset modes on the native vector env, against SyncVectorEnv of single envs.

For each mode the native env (``gym.make_vec(..., vectorization_mode="vector_entry_point",
autoreset_mode=mode)``) and ``SyncVectorEnv`` of the same single envs with the same mode are stepped
with the same actions over many episode ends (terminations and truncations, observation noise on), and
every observation, reward and flag, and in SAME_STEP every final observation, must be identical; in
DISABLED the ended envs are reset with ``options={"reset_mask": ...}`` in both.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import fracdamp_env  # noqa: F401

ENV_ID = "FracVarOrderPrecision-v0"
KW = {"guide_length": 0.3, "x0_range": (-0.28, 0.28), "v0_range": (-0.8, 0.8), "obs_noise_std": 0.01}
N, MAX_STEPS, STEPS = 4, 40, 300


def _pair(mode: AutoresetMode):
    native = gym.make_vec(ENV_ID, num_envs=N, vectorization_mode="vector_entry_point", autoreset_mode=mode,
                          max_episode_steps=MAX_STEPS, **KW)
    sync = SyncVectorEnv([lambda: gym.make(ENV_ID, max_episode_steps=MAX_STEPS, **KW) for _ in range(N)],
                         autoreset_mode=mode)
    return native, sync


def _numeric(info: dict, where: str = "info") -> None:
    """Every value of a native vector env's ``info`` is a numeric (N,) array, ``final_info``'s values included;
    only Gymnasium's own ``final_obs`` is an object array."""
    for key, value in info.items():
        if key == "final_info":
            _numeric(value, "final_info")
        elif key != "final_obs":
            assert isinstance(value, np.ndarray) and value.dtype.kind in "biuf" and value.shape == (N,), \
                (where, key, value)


@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_info_holds_only_numeric_arrays_in_every_mode(mode):
    """In each autoreset mode, over 300 steps crossing terminations and truncations, every info value of reset and
    step is a numeric array (``final_info`` included): no object array for TorchRL's specs to trip on. The
    termination code is nonzero exactly where the env terminated in that step, and the reason's name is
    ``TERMINATION_REASONS[code]``."""
    from fracdamp_env.envs.config import TERMINATION_REASONS

    native, _ = _pair(mode)
    _, info = native.reset(seed=3)
    _numeric(info)
    rng = np.random.default_rng(1)
    codes = set()
    for _ in range(STEPS):
        _, _, term, trunc, info = native.step(rng.uniform(-1.5, 1.5, (N, 1)).astype(np.float32))
        _numeric(info)
        ended = info["final_info"] if mode == AutoresetMode.SAME_STEP and "final_info" in info else info
        if mode == AutoresetMode.SAME_STEP and "final_info" in info:
            assert not info["_termination_code"].any()  # the reset rows' info: nothing terminated there
        mask = ended["_termination_code"] & info.get("_final_info", np.ones(N, bool))
        np.testing.assert_array_equal(mask, term)
        np.testing.assert_array_equal(ended["termination_code"] != 0, term)
        codes.update(int(c) for c in ended["termination_code"][term])
        if mode == AutoresetMode.DISABLED and (term | trunc).any():
            _, info = native.reset(options={"reset_mask": term | trunc})
            _numeric(info)
    assert codes and all(TERMINATION_REASONS[c] for c in codes), codes


@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_each_autoreset_mode_matches_sync_vector_env_step_for_step(mode):
    """For each mode the native env reports that mode and, over 300 steps, its observations, rewards, terminated and
    truncated equal SyncVectorEnv's (SAME_STEP: final observations and costs; DISABLED: masked resets), crossing at
    least 3 terminations and 3 truncations."""
    native, sync = _pair(mode)
    assert native.autoreset_mode == mode and native.metadata["autoreset_mode"] == mode
    o1, _ = native.reset(seed=7)
    o2, _ = sync.reset(seed=7)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(0)
    n_term = n_trunc = 0
    for _ in range(STEPS):
        a = rng.uniform(-1.5, 1.5, (N, 1)).astype(np.float32)
        r1 = native.step(a)
        r2 = sync.step(a)
        for x1, x2 in zip(r1[:4], r2[:4], strict=True):  # observations, rewards, terminated, truncated
            np.testing.assert_array_equal(x1, x2)
        term, trunc, i1, i2 = r1[2], r1[3], r1[4], r2[4]
        n_term += int(term.sum())
        n_trunc += int((trunc & ~term).sum())
        done = term | trunc
        if mode == AutoresetMode.SAME_STEP:
            assert ("final_obs" in i1) == done.any() == ("final_obs" in i2)
            if done.any():
                np.testing.assert_array_equal(i1["_final_obs"], i2["_final_obs"])
                for k in np.flatnonzero(done):
                    np.testing.assert_array_equal(i1["final_obs"][k], i2["final_obs"][k])
                    assert i1["final_info"]["cost"][k] == i2["final_info"]["cost"][k]
        if mode == AutoresetMode.DISABLED and done.any():
            o1, _ = native.reset(options={"reset_mask": done.copy()})
            o2, _ = sync.reset(options={"reset_mask": done.copy()})
            np.testing.assert_array_equal(o1, o2)
    assert n_term >= 3 and n_trunc >= 3, (n_term, n_trunc)  # both kinds of episode end were crossed


def test_modes_by_name_and_bad_modes():
    """``autoreset_mode="same_step"`` gives SAME_STEP in the instance's metadata while the class's stays NEXT_STEP; an
    unknown name raises ValueError and an int TypeError, both naming autoreset_mode."""
    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", autoreset_mode="same_step")
    assert venv.autoreset_mode == AutoresetMode.SAME_STEP == venv.metadata["autoreset_mode"]
    assert type(venv).metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP  # per instance, not the class's
    with pytest.raises(ValueError, match="autoreset_mode"):
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", autoreset_mode="sometimes")
    with pytest.raises(TypeError, match="autoreset_mode"):
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", autoreset_mode=1)


def test_disabled_refuses_to_step_an_ended_env_and_checks_the_mask():
    """In DISABLED mode a step after truncation raises ResetNeeded (naming reset_mask) with the solver state kept; bad
    masks are refused; a masked reset resets env 0 only (env 1's state kept, info["_t"] [True, False]) and stepping
    still raises ResetNeeded."""
    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                        autoreset_mode=AutoresetMode.DISABLED, max_episode_steps=3)
    venv.reset(seed=0)
    for _ in range(3):
        *_, trunc, _ = venv.step(np.zeros((2, 1), np.float32))
    assert trunc.all()
    state = venv.unwrapped.solver.get_state()
    with pytest.raises(ResetNeeded, match="reset_mask"):
        venv.step(np.zeros((2, 1), np.float32))
    np.testing.assert_array_equal(venv.unwrapped.solver.get_state(), state)
    for bad, err in ((np.array([1, 0]), TypeError), (np.array([True]), ValueError),
                     (np.array([False, False]), ValueError), ([True, False], TypeError)):
        with pytest.raises(err, match="reset_mask"):
            venv.reset(options={"reset_mask": bad})
    obs_before = venv.unwrapped.solver.get_state()[1].copy()
    obs, info = venv.reset(options={"reset_mask": np.array([True, False])})
    np.testing.assert_array_equal(venv.unwrapped.solver.get_state()[1], obs_before)  # env 1 kept its state
    assert info["_t"].tolist() == [True, False]
    with pytest.raises(ResetNeeded):  # env 1 still ended
        venv.step(np.zeros((2, 1), np.float32))


def test_single_env_info_values_are_numpy_scalars():
    """Every info value of the single env's reset and first step, except 'termination', is an ``np.float64``."""
    env = gym.make(ENV_ID)
    _, info = env.reset(seed=0)
    _, _, _, _, info2 = env.step(np.zeros(1, np.float32))
    for d in (info, info2):
        assert all(isinstance(v, np.float64) for k, v in d.items() if k != "termination"), d


def test_single_env_info_keys_are_the_step_functions():
    """The single env's literal info dict has exactly the keys of ``INFO_KEYS``, in order, with the values of the
    vector env's info for the same episode."""
    from fracdamp_env.envs.step_layout import INFO_KEYS

    env = gym.make(ENV_ID)
    venv = gym.make_vec(ENV_ID, num_envs=1, vectorization_mode="vector_entry_point")
    env.reset(seed=4)
    venv.reset(seed=4)
    _, _, _, _, info = env.step(np.array([0.3], np.float32))
    _, _, _, _, vinfo = venv.step(np.array([[0.3]], np.float32))
    assert tuple(info) == INFO_KEYS
    assert all(info[k] == vinfo[k][0] for k in INFO_KEYS)
