"""Search spaces of :mod:`training.tune` as data: ``training/hyperparams/spaces/<algo>.yml``, checked,
turned into Ray Tune domains and Optuna distributions, and applied to an RL-Zoo entry."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from .hyperparameters import HYPERPARAMS_DIR, read_yaml

SPACES_DIR = HYPERPARAMS_DIR / "spaces"
SPACE_TYPES = ("loguniform", "uniform", "int", "categorical")


# ----------------------------------------------------------------------------- search spaces (pure data)

def load_space(algo: str, env_id: str, path: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """The search space of ``algo`` on ``env_id``: the file's ``env_id`` entry, else its ``default`` one.

    Every parameter is checked (:func:`check_space`); ValueError naming the file or the parameter.
    """
    path = Path(path) if path is not None else SPACES_DIR / f"{algo}.yml"
    table = read_yaml(path, "'space'") or {}  # (ValueError naming 'space' for a missing, binary or bad YAML file)
    if not isinstance(table, dict):
        raise ValueError(f"'space' = {str(path)!r} must map env ids (or 'default') to parameters")
    space = table.get(env_id, table.get("default"))
    if not space:
        raise ValueError(f"'space' = {str(path)!r} has neither an entry {env_id!r} nor 'default'")
    return check_space(space)


def check_space(space: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Validate a space mapping (name -> {type, low/high or choices}); returns a deep copy."""
    if not isinstance(space, dict) or not space:
        raise ValueError(f"'space' must be a non-empty mapping of parameters, got {space!r}")
    out = copy.deepcopy(space)
    for name, spec in out.items():
        if not isinstance(spec, dict) or spec.get("type") not in SPACE_TYPES:
            raise ValueError(f"space parameter {name!r} must be a mapping with 'type' in {SPACE_TYPES}, got {spec!r}")
        if spec["type"] == "categorical":
            ch = spec.get("choices")
            if not isinstance(ch, (list, dict)) or not ch:
                raise ValueError(f"space parameter {name!r}: 'choices' must be a non-empty list or mapping, got {ch!r}")
            values = ch if isinstance(ch, list) else list(ch)
            bad = [v for v in values if not (v is None or isinstance(v, (bool, int, float, str)))]
            if bad:
                raise ValueError(f"space parameter {name!r}: choices must be scalars (use a mapping of names for "
                                 f"lists), got {bad!r}")
        else:
            lo, hi = spec.get("low"), spec.get("high")
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (lo, hi)) or not lo < hi:
                raise ValueError(f"space parameter {name!r}: needs numbers low < high, got low={lo!r} high={hi!r}")
            if spec["type"] == "loguniform" and lo <= 0:
                raise ValueError(f"space parameter {name!r}: a loguniform range needs low > 0, got {lo!r}")
            if spec["type"] == "int" and not (float(lo).is_integer() and float(hi).is_integer()):
                raise ValueError(f"space parameter {name!r}: an int range needs integer bounds, got {lo!r}, {hi!r}")
    return out


def tune_domains(space: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Ray Tune domains of the space (the names of a mapping of choices for a categorical)."""
    from ray import tune

    out: dict[str, Any] = {}
    for name, s in space.items():
        if s["type"] == "loguniform":
            out[name] = tune.loguniform(float(s["low"]), float(s["high"]))
        elif s["type"] == "uniform":
            out[name] = tune.uniform(float(s["low"]), float(s["high"]))
        elif s["type"] == "int":
            out[name] = tune.randint(int(s["low"]), int(s["high"]) + 1)
        else:
            out[name] = tune.choice(list(s["choices"]))
    return out


def optuna_distributions(space: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Optuna distributions of the space (for the parameter importances)."""
    import optuna.distributions as od

    out: dict[str, Any] = {}
    for name, s in space.items():
        if s["type"] == "loguniform":
            out[name] = od.FloatDistribution(float(s["low"]), float(s["high"]), log=True)
        elif s["type"] == "uniform":
            out[name] = od.FloatDistribution(float(s["low"]), float(s["high"]))
        elif s["type"] == "int":
            out[name] = od.IntDistribution(int(s["low"]), int(s["high"]))
        else:
            out[name] = od.CategoricalDistribution(list(s["choices"]))
    return out


def decode(point: dict[str, Any], space: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The sampled point in hyperparameter values (choice names of a mapping replaced by their values)."""
    out = {}
    for name, value in point.items():
        ch = space.get(name, {}).get("choices")
        out[name] = copy.deepcopy(ch[value]) if isinstance(ch, dict) else value
    return out


def baseline_point(entry: dict[str, Any], space: dict[str, dict[str, Any]]) -> dict[str, Any] | None:
    """The hand-tuned entry as a point of the space, or None when the space does not hold one of its values."""
    point: dict[str, Any] = {}
    for name, s in space.items():
        node: Any = entry
        for part in name.split("."):
            if not isinstance(node, dict) or part not in node:
                return None
            node = node[part]
        if s["type"] == "categorical":
            ch = s["choices"]
            names = [k for k, v in ch.items() if v == node] if isinstance(ch, dict) else [v for v in ch if v == node]
            if not names:
                return None
            point[name] = names[0]
        elif isinstance(node, (int, float)) and not isinstance(node, bool) and s["low"] <= node <= s["high"]:
            point[name] = int(node) if s["type"] == "int" else float(node)
        else:
            return None
    return point


def apply_point(entry: dict[str, Any], values: dict[str, Any]) -> dict[str, Any]:
    """A copy of the yml entry with the (dotted) keys set (:func:`training.search.apply_point`)."""
    from .search import apply_point as _apply

    return _apply(entry, values)
