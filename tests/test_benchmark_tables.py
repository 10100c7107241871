"""The benchmark table says when a task is one deterministic episode (issue 27, item 4): its "held-out" seeds
give that same episode again, so the table must not call them unseen."""

from __future__ import annotations

import pytest

import fracdamp_env  # noqa: F401
from training.benchmark import _write_table, deterministic_task


@pytest.mark.parametrize(("env_id", "kwargs", "one"), [
    ("FracVarOrderImpulse-v0", {}, True),
    ("FracVarOrderOscillator-v0", {}, False),
    ("FracVarOrderImpulse-v0", {"obs_noise_std": 0.01}, False),  # the same start, but noisy observations
    ("FracVarOrderImpulse-v0", {"eta_range": (0.4, 0.6)}, False),  # the same start, other plants
])
def test_deterministic_task(env_id, kwargs, one):
    assert deterministic_task(env_id, kwargs) is one


def test_table_wording_follows_the_task(tmp_path):
    row = {"algo": "sac", "env_id": "", "return_mean": -0.1, "return_std": 0.0, "S_mean": 0.9, "S_std": 0.0,
           "S_per_seed": "0.900", "timesteps": 10, "wall_clock_s": 1.0, "seeds": 1, "S_IQM": "", "S_IQM_low": "",
           "S_IQM_high": ""}
    best = {"sac": {"seed": 0, "S": 0.9}}
    held = {"sac": {"S": 0.9, "mean_return": -0.1}}
    for env_id, one in (("FracVarOrderImpulse-v0", True), ("FracVarOrderOscillator-v0", False)):
        _write_table(tmp_path, env_id, [dict(row, env_id=env_id)], best, held, 20, {})
        text = (tmp_path / f"{env_id}.md").read_text()
        assert ("one deterministic episode" in text) is one
        assert ("no unseen episodes" in text) is one
        assert ("which no training, validation, search or selection used" in text) is not one
