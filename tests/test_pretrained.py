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


def _groups() -> dict[tuple, list]:
    """The shipped agents grouped by evaluation configuration (one shared evaluation per group)."""
    by_config: dict[tuple, list] = {}
    for algo, env_id in available():
        meta = yaml.safe_load((PRETRAINED_DIR / f"{algo}_{env_id}.yml").read_text())
        ev = meta["evaluation"]
        key = (env_id, ev["episodes"], ev["seed"], yaml.safe_dump(meta["env_kwargs"]))
        by_config.setdefault(key, []).append((algo, meta))
    return by_config


_GROUPS = _groups()


def test_there_are_pretrained_groups():
    assert _GROUPS


@pytest.mark.parametrize("key", list(_GROUPS), ids=lambda k: f"{k[0]}-{k[1]}ep-seed{k[2]}-"
                         + ",".join(f"{a}={b}" for a, b in sorted(yaml.safe_load(k[3]).items())))
def test_pretrained_agents_reproduce_their_table_scores(key):
    """Every shipped agent, loaded fresh, scores within 1% of what its yml records (one shared evaluation
    per env id and configuration, so the groups spread over the test workers)."""
    env_id, episodes, seed, _ = key
    entries = _GROUPS[key]
    agents = [(algo, load_pretrained(algo, env_id)) for algo, _ in entries]
    res = evaluate(env_id, agents, n_episodes=episodes, seed=seed, out_dir=None,
                   env_kwargs=entries[0][1]["env_kwargs"], plot=False, progress=False, verbose=False)
    for algo, meta in entries:
        row = next(r for r in res.summary if r["controller"] == algo)
        assert row["return_mean"] == pytest.approx(meta["evaluation"]["mean_return"], rel=0.01), algo
        assert row["S_mean"] == pytest.approx(meta["evaluation"]["S"], rel=0.01, abs=0.005), algo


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
    assert meta["env_kwargs"] == {"observation": "default"}
    with pytest.raises(ValueError, match="env_kwargs"):
        make_controller("sac", gym.make(ENV, observation="full"))  # trained on (x, v, q): wrong layout
    harmonic = yaml.safe_load((PRETRAINED_DIR / "sac_FracVarOrderHarmonic-v0.yml").read_text())
    assert harmonic["env_kwargs"] == {"observation": "full"}  # the clock the harmonic task needs
    with pytest.raises(ValueError, match="env_kwargs"):
        make_controller("sac", gym.make("FracVarOrderHarmonic-v0"))


def test_every_registered_id_ships_sac_td3_and_ppo():
    from fracdamp_env.envs import ENV_IDS

    shipped = set(available())
    missing = [(a, e) for e in ENV_IDS for a in ("sac", "td3", "ppo") if (a, e) not in shipped]
    assert not missing, missing


def test_shipped_flagship_agents_score_the_same_on_held_out_episodes():
    """The flagship agents, chosen as the best of 3 seeds on the table episodes, score within 0.03 of S
    on 20 episodes no training, validation or selection saw (seeds 500_000...), and that score reproduces."""
    from training.hyperparameters import HELDOUT_SEED

    agents, metas = [], {}
    for algo in ("sac", "td3", "ppo"):
        meta = yaml.safe_load((PRETRAINED_DIR / f"{algo}_{ENV}.yml").read_text())
        assert meta["heldout"]["seed"] == HELDOUT_SEED and meta["heldout"]["episodes"] == 20
        assert abs(meta["heldout"]["S"] - meta["evaluation"]["S"]) <= 0.03, algo
        assert meta["evaluation"]["S"] >= 0.95, algo
        metas[algo] = meta
        agents.append((algo, load_pretrained(algo, ENV)))
    res = evaluate(ENV, agents, n_episodes=20, seed=HELDOUT_SEED, out_dir=None, plot=False, progress=False,
                   verbose=False, env_kwargs={"observation": "default"})
    for algo, meta in metas.items():
        row = next(r for r in res.summary if r["controller"] == algo)
        assert row["S_mean"] == pytest.approx(meta["heldout"]["S"], rel=0.01, abs=0.005), algo
