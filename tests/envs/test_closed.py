"""A closed env refuses to go on: ``reset`` and ``step`` after ``close()`` raise ``ClosedEnvironmentError``, as
Gymnasium's AsyncVectorEnv does, for the single env (through gym.make's wrappers) and the native vector env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ClosedEnvironmentError

import fracdamp_env  # noqa: F401

ENV = "FracVarOrderOscillator-v0"


def test_the_single_env_refuses_step_and_reset_after_close():
    """A stepped single env, closed: step and reset raise ClosedEnvironmentError naming the call; a second close
    is harmless."""
    env = gym.make(ENV)
    env.reset(seed=0)
    env.step(np.zeros(1, np.float32))
    env.close()
    with pytest.raises(ClosedEnvironmentError, match="step"):
        env.step(np.zeros(1, np.float32))
    with pytest.raises(ClosedEnvironmentError, match="reset"):
        env.reset(seed=0)
    env.close()


@pytest.mark.parametrize("mode", ["next_step", "same_step", "disabled"])
def test_the_vector_env_refuses_step_and_reset_after_close(mode):
    """The native vector env in each autoreset mode, closed: step and reset raise ClosedEnvironmentError, and
    ``closed`` is True."""
    venv = gym.make_vec(ENV, num_envs=3, vectorization_mode="vector_entry_point", autoreset_mode=mode)
    venv.reset(seed=0)
    venv.step(np.zeros((3, 1), np.float32))
    venv.close()
    assert venv.closed
    with pytest.raises(ClosedEnvironmentError, match="step"):
        venv.step(np.zeros((3, 1), np.float32))
    with pytest.raises(ClosedEnvironmentError, match="reset"):
        venv.reset(seed=0)


def test_an_env_that_was_never_reset_still_says_reset_needed():
    """Before any reset (and before close) step still raises ResetNeeded, not ClosedEnvironmentError."""
    from gymnasium.error import ResetNeeded

    env = gym.make(ENV).unwrapped
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(1, np.float32))
