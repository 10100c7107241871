"""The hyperparameter files: RL-Zoo entries plus project.yml give training.train exactly its settings of
before the split, the search spaces are valid, and the plain training path needs none of the tune extra."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from training.hyperparameters import HYPERPARAMS_DIR, PROJECT_KEYS, load_hyperparams, read_zoo_entry

ROOT = Path(__file__).resolve().parents[2]
SNAPSHOT = Path(__file__).resolve().parents[1] / "data" / "effective_hyperparams.json"
TUNE_EXTRA = ("ray", "optuna", "rl_zoo3", "rliable")


def test_effective_hyperparams_are_those_of_before_the_split():
    """tests/data/effective_hyperparams.json is load_hyperparams() of every (file, env id) on main before
    the project keys moved to project.yml (commit a58d594)."""
    snap = json.loads(SNAPSHOT.read_text())
    assert len(snap) == 16
    for key, want in snap.items():
        stem, env_id = key.split("/")
        algo, _, residual = stem.partition("_")
        assert load_hyperparams(algo, env_id, residual or None) == want, key


def test_zoo_entries_hold_no_project_keys():
    """No env entry of a zoo hyperparameter file (every yml but project.yml) holds a key of PROJECT_KEYS, and each
    entry's policy_kwargs, where given, is a mapping."""
    for path in sorted(HYPERPARAMS_DIR.glob("*.yml")):
        if path.name == "project.yml":
            continue
        table = yaml.safe_load(path.read_text())
        for env_id, entry in table.items():
            assert not set(entry) & set(PROJECT_KEYS), (path.name, env_id)
            assert isinstance(entry.get("policy_kwargs", {}), dict)  # a mapping, as rl_zoo3 passes it through


def test_a_conf_file_replaces_the_zoo_entry_and_keeps_the_project_keys(tmp_path):
    """A conf file replaces the zoo entry (learning_rate 3e-4) while eval_freq 2000 and eval_episodes 5 stay
    project.yml's; a project key in it is refused naming project.yml, a missing file naming 'conf_file', an env it lacks
    naming 'env'."""
    entry = read_zoo_entry(HYPERPARAMS_DIR / "sac.yml", "FracVarOrderOscillator-v0")
    conf = tmp_path / "best.yml"
    conf.write_text(yaml.safe_dump({"FracVarOrderOscillator-v0": {**entry, "learning_rate": 3e-4}}))
    hp = load_hyperparams("sac", "FracVarOrderOscillator-v0", conf_file=conf)
    assert hp["learning_rate"] == 3e-4 and hp["eval_freq"] == 2000 and hp["eval_episodes"] == 5
    conf.write_text(yaml.safe_dump({"FracVarOrderOscillator-v0": {**entry, "eval_freq": 5}}))
    with pytest.raises(ValueError, match="project.yml"):
        load_hyperparams("sac", "FracVarOrderOscillator-v0", conf_file=conf)
    with pytest.raises(ValueError, match="'conf_file'"):
        load_hyperparams("sac", "FracVarOrderOscillator-v0", conf_file=tmp_path / "missing.yml")
    with pytest.raises(ValueError, match="'env'"):
        load_hyperparams("sac", "FracVarOrderHarmonic-v0", conf_file=conf)


def test_search_spaces_are_valid_and_hold_the_hand_tuned_entries():
    """The spaces are ppo, sac and td3; each holds its hand-tuned flagship entry as a point over all its keys that
    decodes to the entry's net_arch; ``check_space`` refuses an unknown type, low >= high and non-scalar choices."""
    from training.tune import SPACES_DIR, baseline_point, check_space, decode, load_space

    algos = sorted(p.stem for p in SPACES_DIR.glob("*.yml"))
    assert algos == ["ppo", "sac", "td3"]
    for algo in algos:
        space = load_space(algo, "FracVarOrderOscillator-v0")
        entry = read_zoo_entry(HYPERPARAMS_DIR / f"{algo}.yml", "FracVarOrderOscillator-v0")
        point = baseline_point(entry, space)
        assert point is not None and set(point) == set(space), algo
        assert decode(point, space)["policy_kwargs.net_arch"] == entry["policy_kwargs"]["net_arch"]
    with pytest.raises(ValueError, match="'type'"):
        check_space({"gamma": {"type": "normal"}})
    with pytest.raises(ValueError, match="low < high"):
        check_space({"gamma": {"type": "uniform", "low": 0.99, "high": 0.9}})
    with pytest.raises(ValueError, match="scalars"):
        check_space({"net": {"type": "categorical", "choices": [[64, 64]]}})


@pytest.mark.slow
def test_core_and_plain_training_do_not_import_the_tune_extra(tmp_path):
    """fracdamp_env, agents and a real (tiny) training.train run import none of ray, optuna, rl_zoo3, rliable."""
    code = (
        "import sys\n"
        "import fracdamp_env, agents, training.hyperparameters, training.evaluate, training.train\n"
        "from training.train import train\n"
        f"train('sac', 'FracVarOrderOscillator-v0', timesteps=64, save_dir={str(tmp_path)!r}, log_dir=None,\n"
        "      progress_bar=False, hyperparams={'learning_starts': 32, 'batch_size': 16}, eval_freq=32,\n"
        "      eval_episodes=1)\n"
        f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {TUNE_EXTRA!r})\n"
        "sys.exit(f'the plain training path imported {bad}' if bad else 0)\n")
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]


@pytest.mark.parametrize(("name", "value"), [("trials", 0), ("trials", "4"), ("budget", -1), ("budget", 1.5),
                                             ("episodes", 0), ("reports", True), ("scheduler", "hyperband"),
                                             ("max_concurrent", 0), ("seed", -1)])
def test_tune_refuses_bad_arguments_by_name(name, value):
    """Checked before Ray or the references are touched (so it runs without the tune extra)."""
    from training.tune import search

    with pytest.raises((ValueError, TypeError), match=f"'{name}'"):
        search("sac", **{name: value})


def test_apg_entries_resolve_for_registered_ids():
    """training/hyperparams/apg.yml (not an RL-Zoo file: training.apg reads it): every entry is a registered id
    whose keys training.apg knows and checks, on the default observation env_rollout differentiates."""
    import gymnasium as gym

    import fracdamp_env  # noqa: F401  (registers the ids)
    from training.apg import APG_FILE, DEFAULTS, load_apg_hyperparams, resolve_apg

    table = yaml.safe_load(APG_FILE.read_text())
    assert "FracVarOrderOscillator-v0" in table
    for env_id, entry in table.items():
        assert env_id in gym.envs.registry, env_id
        assert set(entry) <= set(DEFAULTS), env_id
        hp = load_apg_hyperparams(env_id)
        plan = resolve_apg(env_id)
        assert plan["hp"] == hp and plan["env_kwargs"].get("observation", "default") == "default", env_id
        assert plan["iterations"] * hp["batch_size"] * plan["steps"] >= hp["n_timesteps"], env_id
