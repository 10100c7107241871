"""The hyperparameter files: RL-Zoo entries plus project.yml give training.train exactly its settings of
before the split, and --conf-file reads another RL-Zoo file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from training.config import HYPERPARAMS_DIR, PROJECT_KEYS, load_hyperparams, read_zoo_entry

SNAPSHOT = Path(__file__).with_name("data") / "effective_hyperparams.json"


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
    for path in sorted(HYPERPARAMS_DIR.glob("*.yml")):
        if path.name == "project.yml":
            continue
        table = yaml.safe_load(path.read_text())
        for env_id, entry in table.items():
            assert not set(entry) & set(PROJECT_KEYS), (path.name, env_id)
            assert isinstance(entry.get("policy_kwargs", {}), dict)  # a mapping, as rl_zoo3 passes it through


def test_a_conf_file_replaces_the_zoo_entry_and_keeps_the_project_keys(tmp_path):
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
