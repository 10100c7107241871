"""The shipped pretrained agents load fresh and reproduce the scores recorded with them.

To 0.001 in S, as the README quotes the held-out scores ("the same, to 0.001"), and 0.1 % in the return:
the evaluation is deterministic, and on the machine that recorded them the scores reproduce to 2.2e-14 in S
and 3.3e-16 in the return (measured for issue 28, every shipped agent).

The agents and the passive structure are rerun; the optimal control's cost of each episode, which S also
needs, is the one the benchmark stored (``agents/pretrained/optimal_costs.yml``, :mod:`training.references`),
not planned again: ``tests/training/test_references.py`` checks those stored costs against a fresh plan.
"""

from __future__ import annotations

import pytest
import yaml
from _extras import need

need("stable_baselines3", "train")

from agents import make_controller  # noqa: E402
from agents.pretrained import PRETRAINED_DIR, available, load_pretrained  # noqa: E402
from training.evaluate import evaluate  # noqa: E402
from training.references import stored_optimal_costs  # noqa: E402

pytestmark = pytest.mark.slow  # every test here is slow by design (see pyproject.toml)

ENV = "FracVarOrderOscillator-v0"


def test_sac_is_shipped_for_the_default_env():
    """``available()`` lists a SAC agent for FracVarOrderOscillator-v0."""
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
    """The shipped agents form at least one evaluation group: ``_GROUPS`` is not empty."""
    assert _GROUPS


@pytest.mark.parametrize("key", list(_GROUPS), ids=lambda k: f"{k[0]}-{k[1]}ep-seed{k[2]}-"
                         + ",".join(f"{a}={b}" for a, b in sorted(yaml.safe_load(k[3]).items())))
def test_pretrained_agents_reproduce_their_table_scores(key):
    """Every shipped agent, loaded fresh, scores what its yml records, S to 0.001 and the return to 0.1 % (one
    shared evaluation per env id and configuration, so the groups spread over the test workers)."""
    env_id, episodes, seed, _ = key
    entries = _GROUPS[key]
    agents = [(algo, load_pretrained(algo, env_id)) for algo, _ in entries]
    kw = entries[0][1]["env_kwargs"]
    res = evaluate(env_id, agents, n_episodes=episodes, seed=seed, out_dir=None, env_kwargs=kw, plot=False,
                   progress=False, verbose=False, optimal_costs=stored_optimal_costs(env_id, seed, episodes, kw))
    for algo, meta in entries:
        row = next(r for r in res.summary if r["controller"] == algo)
        assert row["return_mean"] == pytest.approx(meta["evaluation"]["mean_return"], rel=1e-3, abs=0), algo
        assert row["S_mean"] == pytest.approx(meta["evaluation"]["S"], rel=0, abs=1e-3), algo


def test_factory_builds_pretrained_and_rejects_unknown():
    """``make_controller("sac", env)`` builds the shipped agent, acting with shape (1,); ``load_pretrained("ddpg",
    ...)`` raises "no pretrained model"; the flagship SAC records the default observation and the harmonic one the full
    one, and each refuses an env of the other layout naming env_kwargs."""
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
    """Every registered env id has a shipped SAC, TD3 and PPO agent in ``available()`` (the message lists the missing
    ones)."""
    from fracdamp_env.envs import ENV_IDS

    shipped = set(available())
    missing = [(a, e) for e in ENV_IDS for a in ("sac", "td3", "ppo") if (a, e) not in shipped]
    assert not missing, missing


def test_shipped_flagship_agents_score_the_same_on_held_out_episodes():
    """The flagship agents, each the best of 3 seeds on the validation episodes, score S >= 0.99 on 20 episodes no
    training, validation or selection saw (seeds 500_000...), as the README says (0.996, 0.996, 0.996 measured),
    and that score reproduces to 0.001. (While the shipped seed was the best on the table episodes, this test
    asserted held-out = table to 0.001; chosen on validation, PPO's seed 2 scores 0.9944 on the table and 0.9960
    held out, and the README no longer claims the equality.)"""
    from training.hyperparameters import HELDOUT_SEED

    agents, metas = [], {}
    for algo in ("sac", "td3", "ppo"):
        meta = yaml.safe_load((PRETRAINED_DIR / f"{algo}_{ENV}.yml").read_text())
        assert meta["heldout"]["seed"] == HELDOUT_SEED and meta["heldout"]["episodes"] == 20
        assert meta["heldout"]["S"] >= 0.99 and meta["evaluation"]["S"] >= 0.95, algo
        metas[algo] = meta
        agents.append((algo, load_pretrained(algo, ENV)))
    kw = {"observation": "default"}
    res = evaluate(ENV, agents, n_episodes=20, seed=HELDOUT_SEED, out_dir=None, plot=False, progress=False,
                   verbose=False, env_kwargs=kw, optimal_costs=stored_optimal_costs(ENV, HELDOUT_SEED, 20, kw))
    for algo, meta in metas.items():
        row = next(r for r in res.summary if r["controller"] == algo)
        assert row["S_mean"] == pytest.approx(meta["heldout"]["S"], rel=0, abs=1e-3), algo
        assert row["return_mean"] == pytest.approx(meta["heldout"]["mean_return"], rel=1e-3, abs=0), algo
