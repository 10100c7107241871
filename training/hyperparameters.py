"""Hyperparameters in RL-Zoo format: load, override and resolve into SB3 constructor kwargs.

Files live in ``training/hyperparams/<algo>.yml`` keyed by env id and are read with
``yaml.safe_load``; they are plain rl_zoo3 entries (``python -m rl_zoo3.train --conf-file
training/hyperparams/<algo>.yml`` reads them as they are). ``policy_kwargs`` is a YAML mapping
(never a string to ``eval``); an ``activation_fn`` is given by name ("tanh", "relu", "elu",
"leaky_relu"). Keys that are not SB3 constructor arguments, as in RL Zoo: ``n_timesteps``,
``n_envs``, ``normalize`` (VecNormalize of observations and rewards), ``noise_type``/``noise_std``
(action noise for TD3/DDPG), ``frame_stack`` (the policy sees the last k observations, SB3's
``VecFrameStack`` after ``VecNormalize``, as RL Zoo applies it), ``env_kwargs`` (``gym.make`` keyword
arguments the agent is trained and evaluated with; the command line's ``--env-kwargs`` override them).

What only this project reads lives in ``training/hyperparams/project.yml`` (rl_zoo3 would pass
it to the model constructor): keyed by the file's stem, then env id or ``default``,
``residual_scale``/``residual_repeat`` (residual agents, see :mod:`agents.residual`; files
``<algo>_<base>.yml``), ``eval_freq``/``eval_episodes``/``select_best`` (the periodic evaluation
during training and the choice of the checkpoint with the best return on fixed validation
episodes, see :func:`training.train.train`). :func:`load_hyperparams` returns both merged.
"""

from __future__ import annotations

import copy
import numbers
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
"""Held-out episodes no agent saw in training, selection or the tables (500_000...; tests/agents/test_pretrained.py).
The PD tuning uses seeds from 1_000_000 (agents.classical.TRAIN_SEED_BASE)."""

CLASSICAL = ("passive", "pd", "fopid", "lqr", "mpc", "optimal")
"""The classical controllers of every benchmark table (``agents.make_controller`` names), in the tables' order;
the other rows are agents (:mod:`training.benchmark`, :mod:`training.suite`)."""


def validation_seeds(n: int) -> list[int]:
    """The seeds of the ``n`` validation episodes (:data:`VALIDATION_SEED_BASE` on)."""
    return [VALIDATION_SEED_BASE + i for i in range(int(n))]


def train_env_seed(seed: int) -> int:
    """The seed of the first training env of a run with seed ``seed`` (:data:`TRAIN_SEED_BASE`)."""
    return TRAIN_SEED_BASE + 1000 * int(seed)
ON_POLICY = ("ppo", "a2c", "recurrentppo")
PROJECT_KEYS = ("residual_scale", "residual_repeat", "eval_freq", "eval_episodes", "select_best")
"""Keys of ``project.yml``: read by :func:`training.train.train`, unknown to rl_zoo3."""
_META_KEYS = ("n_timesteps", "n_envs", "normalize", "noise_type", "noise_std", "frame_stack", "env_kwargs",
              *PROJECT_KEYS)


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


def _file(name: str, path: Path) -> str:
    return f"{name} = {str(path)!r}" if name else repr(str(path))


def read_yaml(path: str | Path, name: str = "'conf_file'") -> Any:
    """The YAML document in ``path`` (``yaml.safe_load``); ValueError naming ``name`` and the file when it is
    missing, unreadable, not UTF-8 text (a binary file) or not valid YAML (with the line and column)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{_file(name, path)} is not a file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{_file(name, path)} is not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise ValueError(f"{_file(name, path)} cannot be read ({exc.strerror})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        what = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ValueError(f"{_file(name, path)} is not valid YAML{at}: {what}") from None


def read_zoo_table(path: str | Path, name: str = "'conf_file'") -> dict[str, dict[str, Any]]:
    """An RL-Zoo file as {env id: entry} (:func:`read_yaml`); TypeError naming ``name`` unless the file maps
    string ids to mappings whose keys are strings (keyword arguments)."""
    path = Path(path)
    table = read_yaml(path, name)
    if not isinstance(table, dict):
        raise TypeError(f"{_file(name, path)} must map env ids to entries, got {type(table).__name__} {table!r:.60}")
    for key, entry in table.items():
        if not isinstance(key, str):
            raise TypeError(f"{_file(name, path)}: the env ids must be strings, got {key!r} ({type(key).__name__})")
        if not isinstance(entry, dict):
            raise TypeError(f"{_file(name, path)}: the entry of {key!r} must be a mapping, got {entry!r:.60}")
        bad = [k for k in entry if not isinstance(k, str)]
        if bad:
            raise TypeError(f"{_file(name, path)}: the keys of {key!r} must be strings, got {bad[0]!r} "
                            f"({type(bad[0]).__name__})")
    return table


def read_zoo_entry(path: str | Path, env_id: str, name: str = "'conf_file'") -> dict[str, Any]:
    """The entry of ``env_id`` in the RL-Zoo file ``path`` (a deep copy; ValueError / TypeError naming 'env'
    or ``name`` and the file, :func:`read_zoo_table`)."""
    path = Path(path)
    table = read_zoo_table(path, name)
    if env_id not in table:
        raise ValueError(f"'env' = {env_id!r} has no entry in {path.name}; known: {sorted(table)}")
    return copy.deepcopy(table[env_id])


def count(name: str, value: object) -> int:
    """``value`` as an int >= 1 (a whole float such as YAML's ``!!float 2e4`` too), else TypeError / ValueError
    naming ``name``."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"'{name}' must be an integer >= 1, got {value!r} ({type(value).__name__})")
    if value < 1:
        raise ValueError(f"'{name}' must be an integer >= 1, got {value!r}")
    return int(value)


MAX_SEED = 2**32 - 1
"""The largest training seed: numpy's legacy ``np.random.seed``, which SB3's ``set_random_seed`` calls, takes
0..2**32 - 1."""


def seed_arg(name: str, value: object) -> int:
    """``value`` as an int in [0, :data:`MAX_SEED`], else TypeError / ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"'{name}' must be an integer in [0, {MAX_SEED}], got {value!r} ({type(value).__name__})")
    if not 0 <= value <= MAX_SEED:
        raise ValueError(f"'{name}' must be an integer in [0, {MAX_SEED}] (2**32 - 1), got {value!r}")
    return int(value)


def check_meta(meta: dict[str, Any]) -> dict[str, Any]:
    """The non-SB3 keys of an entry (:data:`_META_KEYS`), type-checked; TypeError / ValueError naming the key.

    Counts (``n_timesteps``, ``n_envs``, ``eval_freq``, ``eval_episodes``, ``residual_repeat``,
    ``frame_stack``) are integers >= 1, ``residual_scale`` and ``noise_std`` finite numbers > 0, ``select_best`` a bool
    and ``env_kwargs`` a mapping with string keys.
    """
    from fracdamp_env.util.validation import positive

    out = dict(meta)
    for key in ("n_timesteps", "n_envs", "eval_freq", "eval_episodes", "residual_repeat", "frame_stack"):
        if key in out:
            out[key] = count(key, out[key])
    for key in ("residual_scale", "noise_std"):
        if key in out:
            out[key] = positive(key, out[key])
    if "select_best" in out and not isinstance(out["select_best"], bool):
        raise TypeError(f"'select_best' must be true or false, got {out['select_best']!r}")
    kw = out.get("env_kwargs", {})
    if not isinstance(kw, dict) or not all(isinstance(k, str) for k in kw):
        raise TypeError(f"'env_kwargs' must be a mapping of keyword arguments, got {kw!r}")
    return out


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
    """Split into (meta, SB3 kwargs), resolving activation names and action noise; the meta keys are checked
    (:func:`check_meta`)."""
    import numpy as np
    import torch.nn as nn

    hp = copy.deepcopy(hp)
    meta = check_meta({k: hp.pop(k) for k in _META_KEYS if k in hp})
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
