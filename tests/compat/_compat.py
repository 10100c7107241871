"""Shared pieces of the compatibility tests (tests/compat): short episodes that end at staggered steps, a
deterministic policy that makes them end so, and the interpreter of the compatibility environment."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest
from _extras import REQUIRED

import fracdamp_env  # noqa: F401  (registers the ids)

ENV = "FracVarOrderPrecision-v0"
KW = {"guide_length": 0.3, "x0_range": (-0.28, 0.28), "v0_range": (-0.8, 0.8), "max_episode_steps": 40}
"""Episodes of at most 40 steps from starts near the guide's ends: truncations, and terminations where the policy
pushes the mass off the guide."""
N = 4


def native(mode, n: int = N):
    """The native vector env of :data:`ENV` with :data:`KW` in autoreset ``mode``."""
    return gym.make_vec(ENV, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **KW)


def single():
    """One single env of :data:`ENV` with :data:`KW`."""
    return gym.make(ENV, **KW)


def push(obs: np.ndarray) -> np.ndarray:
    """A deterministic policy for a batch of observations (N, dim) -> actions (N, 1) in [-1, 1]: even rows are
    pushed towards the guide's end they are nearest (they terminate, each at its own step), odd rows are held
    with a PD law (they are truncated at 40 steps). So episode ends are staggered across rows."""
    obs = np.asarray(obs, dtype=np.float64).reshape(len(obs), -1)
    rows = np.arange(len(obs))
    pd = np.clip(-3.0 * obs[:, 0] - 1.0 * obs[:, 1], -1.0, 1.0)
    out = np.where(rows % 2 == 0, np.where(obs[:, 0] >= 0.0, 1.0, -1.0), pd)
    return out.astype(np.float32).reshape(-1, 1)


def compat_python() -> str:
    """The interpreter of the compatibility environment built by ``bash .ci/compat-venv DIR`` (RLlib, the lowest
    supported versions, the project installed from its wheel), from FRACDAMP_COMPAT_PYTHON; skipped where it is
    not set (a failure under FRACDAMP_REQUIRE_EXTRAS, as in .ci/run)."""
    python = os.environ.get("FRACDAMP_COMPAT_PYTHON", "")
    if not python or not os.access(python, os.X_OK):
        msg = ("the compatibility environment is missing: build it with `bash .ci/compat-venv DIR` and set "
               f"FRACDAMP_COMPAT_PYTHON=DIR/bin/python (got {python!r})")
        if REQUIRED:
            pytest.fail(msg)
        pytest.skip(msg)
    return python
