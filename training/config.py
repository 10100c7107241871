"""Hyperparameters in RL-Zoo format: load, override and resolve into SB3 constructor kwargs.

Files live in ``training/hyperparams/<algo>.yml`` keyed by env id and are read with
``yaml.safe_load``; they are plain rl_zoo3 entries (``python -m rl_zoo3.train --conf-file
training/hyperparams/<algo>.yml`` reads them as they are). ``policy_kwargs`` is a YAML mapping
(never a string to ``eval``); an ``activation_fn`` is given by name ("tanh", "relu", "elu",
"leaky_relu"). Keys that are not SB3 constructor arguments, as in RL Zoo: ``n_timesteps``,
``n_envs``, ``normalize`` (VecNormalize of observations and rewards), ``noise_type``/``noise_std``
(action noise for TD3/DDPG), ``env_kwargs`` (``gym.make`` keyword arguments the agent is trained
and evaluated with; the command line's ``--env-kwargs`` override them).

What only this project reads lives in ``training/hyperparams/project.yml`` (rl_zoo3 would pass
it to the model constructor): keyed by the file's stem, then env id or ``default``,
``residual_scale``/``residual_repeat`` (residual agents, see :mod:`agents.residual`; files
``<algo>_<base>.yml``), ``eval_freq``/``eval_episodes``/``select_best`` (the periodic evaluation
during training and the choice of the checkpoint with the best return on fixed validation
episodes, see :func:`training.train.train`). :func:`load_hyperparams` returns both merged.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

from agents.pretrained import ALGOS

HYPERPARAMS_DIR = Path(__file__).with_name("hyperparams")

# Episode seeds, disjoint by construction (env.reset(seed=...) draws the episode's start):
EVAL_SEED = 0
"""Evaluation episodes of the tables: seeds 0..19 (:mod:`training.evaluate`)."""
VALIDATION_SEED_BASE = 10_000
"""Validation episodes of every training run (learning curves, checkpoint selection): seeds 10_000, 10_001, ..."""
SEARCH_SEED = 20_000
"""Validation episodes on which :mod:`training.search` ranks configurations: 20_000..."""
TRAIN_SEED_BASE = 100_000
"""Training envs of a run with seed s: env i is reset with seed 100_000 + 1000 s + i, then continues its stream."""
HELDOUT_SEED = 500_000
"""Held-out episodes no agent saw in training, selection or the tables (500_000...; tests/test_pretrained.py).
The PD tuning uses seeds from 1_000_000 (agents.classical.TRAIN_SEED_BASE)."""


def validation_seeds(n: int) -> list[int]:
    """The seeds of the ``n`` validation episodes (:data:`VALIDATION_SEED_BASE` on)."""
    return [VALIDATION_SEED_BASE + i for i in range(int(n))]


def train_env_seed(seed: int) -> int:
    """The seed of the first training env of a run with seed ``seed`` (:data:`TRAIN_SEED_BASE`)."""
    return TRAIN_SEED_BASE + 1000 * int(seed)
ON_POLICY = ("ppo", "a2c")
PROJECT_KEYS = ("residual_scale", "residual_repeat", "eval_freq", "eval_episodes", "select_best")
"""Keys of ``project.yml``: read by :func:`training.train.train`, unknown to rl_zoo3."""
_META_KEYS = ("n_timesteps", "n_envs", "normalize", "noise_type", "noise_std", "env_kwargs", *PROJECT_KEYS)


def hyperparams_file(algo: str, residual: str | None = None) -> Path:
    """The RL-Zoo file of ``algo``: ``<algo>_<residual>.yml`` when ``residual`` is given and it exists, else
    ``<algo>.yml`` (ValueError naming 'algo' for an unknown algorithm or a missing file)."""
    if algo not in ALGOS:
        raise ValueError(f"'algo' must be one of {ALGOS}, got {algo!r}")
    path = HYPERPARAMS_DIR / f"{algo}.yml"
    if residual is not None and (HYPERPARAMS_DIR / f"{algo}_{residual}.yml").exists():
        path = HYPERPARAMS_DIR / f"{algo}_{residual}.yml"
    if not path.exists():
        raise ValueError(f"'algo' = {algo!r} has no hyperparameter file {path}")
    return path


def project_hyperparams(stem: str, env_id: str) -> dict[str, Any]:
    """The ``project.yml`` keys of the file ``<stem>.yml`` on ``env_id`` (its ``default`` entry, then the id's)."""
    table = yaml.safe_load((HYPERPARAMS_DIR / "project.yml").read_text()) or {}
    entries = table.get(stem) or {}
    out = {**(entries.get("default") or {}), **(entries.get(env_id) or {})}
    unknown = sorted(set(out) - set(PROJECT_KEYS))
    if unknown:
        raise ValueError(f"project.yml: {stem}/{env_id} has keys {unknown} that are not among {PROJECT_KEYS}")
    return copy.deepcopy(out)


def read_zoo_entry(path: str | Path, env_id: str) -> dict[str, Any]:
    """The entry of ``env_id`` in the RL-Zoo file ``path`` (a deep copy; ValueError naming 'env' or the file)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"'conf_file' = {str(path)!r} is not a file")
    table = yaml.safe_load(path.read_text())
    if not isinstance(table, dict) or env_id not in table:
        known = sorted(table) if isinstance(table, dict) else []
        raise ValueError(f"'env' = {env_id!r} has no entry in {path.name}; known: {known}")
    entry = table[env_id]
    if not isinstance(entry, dict):
        raise TypeError(f"the entry of {env_id!r} in {path.name} must be a mapping, got {entry!r}")
    return copy.deepcopy(entry)


def load_hyperparams(algo: str, env_id: str, residual: str | None = None,
                     conf_file: str | Path | None = None) -> dict[str, Any]:
    """The raw hyperparameter mapping for ``algo`` on ``env_id`` (a deep copy): the RL-Zoo entry merged with
    its ``project.yml`` keys.

    With ``residual`` (a base controller name) the file ``<algo>_<residual>.yml`` is used
    when it exists (its project keys may set ``residual_scale`` and ``residual_repeat``), else
    ``<algo>.yml``. ``conf_file`` replaces that RL-Zoo file by another (e.g. the best configuration
    of :mod:`training.tune`), with the project keys still those of the algorithm's file.
    """
    path = hyperparams_file(algo, residual)
    zoo = read_zoo_entry(conf_file if conf_file is not None else path, env_id)
    clash = sorted(set(zoo) & set(PROJECT_KEYS))
    if clash:
        raise ValueError(f"{Path(conf_file or path).name}: {env_id} sets {clash}, which belong in project.yml "
                         "(rl_zoo3 would pass them to the model constructor)")
    return {**zoo, **project_hyperparams(path.stem, env_id)}


def split_hyperparams(hp: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split into (meta, SB3 kwargs), resolving activation names and action noise."""
    import numpy as np
    import torch.nn as nn

    hp = copy.deepcopy(hp)
    meta = {k: hp.pop(k) for k in _META_KEYS if k in hp}
    pk = hp.get("policy_kwargs")
    if pk is not None:
        if not isinstance(pk, dict):
            raise TypeError(f"'policy_kwargs' must be a mapping, got {pk!r}")
        act = pk.get("activation_fn")
        if isinstance(act, str):
            acts = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
            if act not in acts:
                raise ValueError(f"'activation_fn' must be one of {sorted(acts)}, got {act!r}")
            pk["activation_fn"] = acts[act]
    if meta.get("noise_type"):
        from stable_baselines3.common.noise import NormalActionNoise

        if meta["noise_type"] != "normal":
            raise ValueError(f"'noise_type' must be 'normal', got {meta['noise_type']!r}")
        std = float(meta.get("noise_std", 0.1))
        hp["action_noise"] = NormalActionNoise(np.zeros(1), std * np.ones(1))
    return meta, hp
