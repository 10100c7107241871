"""Hyperparameters in RL-Zoo format: load, override and resolve into SB3 constructor kwargs.

Files live in ``training/hyperparams/<algo>.yml`` keyed by env id and are read with
``yaml.safe_load``. ``policy_kwargs`` is a YAML mapping (never a string to ``eval``);
an ``activation_fn`` is given by name ("tanh", "relu", "elu", "leaky_relu").
Keys that are not SB3 constructor arguments: ``n_timesteps``, ``n_envs``, ``normalize``
(VecNormalize of observations and rewards), ``noise_type``/``noise_std`` (action noise
for TD3/DDPG), ``residual_scale``/``residual_repeat`` (residual agents, see
:mod:`agents.residual`; files ``<algo>_<base>.yml``), ``env_kwargs`` (``gym.make``
keyword arguments the agent is trained and evaluated with; the command line's
``--env-kwargs`` override them), ``eval_freq``/``eval_episodes``/``select_best`` (the
periodic evaluation during training and the choice of the checkpoint with the best return
on fixed validation episodes, see :func:`training.train.train`).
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
_META_KEYS = ("n_timesteps", "n_envs", "normalize", "noise_type", "noise_std", "residual_scale", "residual_repeat",
              "env_kwargs", "eval_freq", "eval_episodes", "select_best")


def load_hyperparams(algo: str, env_id: str, residual: str | None = None) -> dict[str, Any]:
    """The raw hyperparameter mapping for ``algo`` on ``env_id`` (a deep copy).

    With ``residual`` (a base controller name) the file ``<algo>_<residual>.yml`` is used
    when it exists (it may set ``residual_scale`` and ``residual_repeat``), else ``<algo>.yml``.
    """
    if algo not in ALGOS:
        raise ValueError(f"'algo' must be one of {ALGOS}, got {algo!r}")
    path = HYPERPARAMS_DIR / f"{algo}.yml"
    if residual is not None and (HYPERPARAMS_DIR / f"{algo}_{residual}.yml").exists():
        path = HYPERPARAMS_DIR / f"{algo}_{residual}.yml"
    if not path.exists():
        raise ValueError(f"'algo' = {algo!r} has no hyperparameter file {path}")
    table = yaml.safe_load(path.read_text())
    if env_id not in table:
        raise ValueError(f"'env' = {env_id!r} has no entry in {path.name}; known: {sorted(table)}")
    return copy.deepcopy(table[env_id])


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
