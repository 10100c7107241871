"""The shipped pretrained agents load fresh and reproduce the scores recorded with them."""

from __future__ import annotations

import pytest
import yaml

pytest.importorskip("stable_baselines3")

from agents import make_controller  # noqa: E402
from agents.pretrained import PRETRAINED_DIR, available, load_pretrained  # noqa: E402
from training.evaluate import evaluate  # noqa: E402

ENV = "FracVarOrderOscillator-v0"


def test_sac_is_shipped_for_the_default_env():
    assert ("sac", ENV) in available()


@pytest.mark.parametrize("algo,env_id", available())
def test_pretrained_agent_reproduces_its_table_score(algo, env_id):
    meta = yaml.safe_load((PRETRAINED_DIR / f"{algo}_{env_id}.yml").read_text())
    ev = meta["evaluation"]
    agent = load_pretrained(algo, env_id)
    res = evaluate(env_id, [("agent", agent)], n_episodes=ev["episodes"], seed=ev["seed"], out_dir=None,
                   env_kwargs=meta["env_kwargs"], plot=False, progress=False, verbose=False)
    row = next(r for r in res.summary if r["controller"] == "agent")
    assert row["return_mean"] == pytest.approx(ev["mean_return"], rel=0.01)
    assert row["S_mean"] == pytest.approx(ev["S"], rel=0.01, abs=0.005)


def test_factory_builds_pretrained_and_rejects_unknown():
    import gymnasium as gym

    meta = yaml.safe_load((PRETRAINED_DIR / f"sac_{ENV}.yml").read_text())
    env = gym.make(ENV, **meta["env_kwargs"])
    agent = make_controller("sac", env)
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs, deterministic=True)
    assert action.shape == (1,)
    with pytest.raises(ValueError, match="no pretrained model"):
        load_pretrained("ddpg", "FracVarOrderHarmonic-v0")
    if meta["env_kwargs"].get("observation") == "full":
        with pytest.raises(ValueError, match="env_kwargs"):
            make_controller("sac", gym.make(ENV))  # default (x, v, q) observation: wrong layout
