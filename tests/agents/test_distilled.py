"""The shipped distilled MPCs (``agents/pretrained/mpc-distilled_<id>.npz``) load through ``make_controller`` and
reproduce the S their record gives on its evaluation episodes, to 0.001 (the evaluation is deterministic)."""

from __future__ import annotations

import gymnasium as gym
import pytest

import fracdamp_env  # noqa: F401
from agents import make_controller
from agents.pretrained import PRETRAINED_DIR

pytestmark = pytest.mark.slow

SHIPPED = sorted(p.stem.partition("_")[2] for p in PRETRAINED_DIR.glob("mpc-distilled_*.npz"))


def test_every_task_ships_a_distilled_mpc():
    """Every task of ``ENV_IDS`` ships a distilled MPC (the legacy ids need none)."""
    from fracdamp_env.envs import ENV_IDS

    assert sorted(ENV_IDS) == SHIPPED


@pytest.mark.parametrize("env_id", SHIPPED)
def test_the_shipped_distilled_mpc_scores_its_record(env_id):
    """``make_controller("mpc-distilled", env)`` scores its recorded evaluation S again (stored optimal costs),
    with the record's training seed chosen on validation episodes disjoint from the evaluation ones."""
    from training.evaluate import evaluate
    from training.references import stored_optimal_costs

    agent = make_controller("mpc-distilled", gym.make(env_id))
    meta = agent.meta
    n, seed = meta["evaluation_episodes"], meta["evaluation_seed"]
    res = evaluate(env_id, [("distilled", agent)], n_episodes=n, seed=seed, out_dir=None, plot=False,
                   progress=False, verbose=False, optimal_costs=stored_optimal_costs(env_id, seed, n))
    s = next(r["S_mean"] for r in res.summary if r["controller"] == "distilled")
    assert s == pytest.approx(meta["evaluation_S"], abs=1e-3)
    assert "validation episodes" in meta["selection"] and seed not in range(10_000, 10_000 + n)
