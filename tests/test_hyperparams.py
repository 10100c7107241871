"""The hyperparameter files: RL-Zoo entries plus project.yml give training.train exactly its settings of
before the split."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from training.config import HYPERPARAMS_DIR, PROJECT_KEYS, load_hyperparams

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
