"""The optimal control's cost J_optimal of each benchmark episode, computed once and stored.

S = (J_passive − J)/(J_passive − J_optimal) needs, for every episode, the cost of the optimal control
(:mod:`agents.optimal`): an iterative plan over the whole episode, by far the most expensive part of an
evaluation (seconds per episode on the memory and seismic tasks, against milliseconds for a policy's rollout).
The benchmark computes it for the episode blocks it reports and stores it here, in
``agents/pretrained/optimal_costs.yml``::

    <env_id>:
      "<first seed>": [J_optimal of episode reset(seed=first), reset(seed=first + 1), ...]

so that a check of a shipped agent's scores (``tests/agents/test_pretrained.py``) reruns the agent and the passive
structure, not the optimum (:func:`training.evaluate.evaluate`'s ``optimal_costs``). The stored costs are
themselves checked: ``tests/training/test_references.py`` replans the first episode of every block and compares.

The costs depend on the plant, the task and the episode seeds only: not on the observation an agent is given
(``observation="default"`` or ``"full"``) or on its noise, which the optimal control never reads. A block is
used only for an agent whose ``env_kwargs`` change nothing else (:func:`stored_optimal_costs`).

``python -m training.references --env ID [ID ...] | all [--seeds 0 500000]`` recomputes and stores them.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from agents.pretrained import PRETRAINED_DIR

OPTIMAL_COSTS_FILE = PRETRAINED_DIR / "optimal_costs.yml"
COST_NEUTRAL_KWARGS = frozenset({"observation"})
"""``gym.make`` keywords that change what an agent sees but not the optimal control's cost."""


def read_optimal_costs(path: str | Path = OPTIMAL_COSTS_FILE) -> dict[str, dict[int, list[float]]]:
    """Every stored block: {env_id: {first seed: [J_optimal per episode]}} (empty when there is no file)."""
    path = Path(path)
    if not path.exists():
        return {}
    raw = yaml.safe_load(path.read_text()) or {}
    return {env_id: {int(s): [float(c) for c in costs] for s, costs in blocks.items()}
            for env_id, blocks in raw.items()}


def stored_optimal_costs(env_id: str, seed: int, episodes: int, env_kwargs: dict[str, Any] | None = None,
                         path: str | Path = OPTIMAL_COSTS_FILE) -> list[float] | None:
    """The stored J_optimal of the ``episodes`` episodes ``reset(seed=seed + i)`` of ``env_id``, or None where
    they are not stored (a shorter block, another first seed) or ``env_kwargs`` sets anything but the keys of
    :data:`COST_NEUTRAL_KWARGS` (the costs would not be the same plant's)."""
    if set(env_kwargs or {}) - COST_NEUTRAL_KWARGS:
        return None
    costs = read_optimal_costs(path).get(env_id, {}).get(int(seed))
    if costs is None or len(costs) < episodes:
        return None
    return costs[:episodes]


def store_optimal_costs(env_id: str, seed: int, costs: Sequence[float],
                        path: str | Path = OPTIMAL_COSTS_FILE) -> Path:
    """Write (or replace) the block of ``env_id`` that starts at episode seed ``seed``; the other blocks stay.
    ValueError naming 'costs' for an empty block or a non-finite or non-positive cost."""
    costs = [float(c) for c in costs]
    if not costs or not all(math.isfinite(c) and c > 0 for c in costs):
        raise ValueError(f"'costs' must be finite costs > 0, one per episode, got {costs!r}")
    path = Path(path)
    data = read_optimal_costs(path)
    data.setdefault(env_id, {})[int(seed)] = costs
    text = yaml.safe_dump({e: {str(s): data[e][s] for s in sorted(data[e])} for e in sorted(data)},
                          sort_keys=False, width=120)
    path.write_text("# J_optimal per episode (training/references.py): env id -> first episode seed -> costs\n"
                    + text)
    return path


def optimal_costs_of(records: Sequence[Any], label: str = "optimal") -> list[float]:
    """The costs of the ``label`` episodes of an evaluation's records (:class:`training.evaluate.EpisodeRecord`),
    in episode order."""
    return [r.cost for r in sorted((r for r in records if r.controller == label), key=lambda r: r.episode)]


def compute_optimal_costs(env_id: str, seed: int, episodes: int) -> list[float]:
    """Plan the optimal control (:mod:`agents.optimal`) on the episodes ``reset(seed=seed + i)``, i < episodes,
    through the standard harness, and return its cost per episode."""
    from .evaluate import evaluate

    res = evaluate(env_id, ["passive", "optimal"], n_episodes=episodes, seed=seed, out_dir=None, plot=False,
                   progress=False, verbose=False)
    return optimal_costs_of(res.records)


def main(argv: Sequence[str] | None = None) -> None:
    """Command-line entry point (see the module docstring)."""
    from fracdamp_env.envs import ENV_IDS

    from .cli import env_id_or_all, positive_int, seed_int
    from .hyperparameters import EVAL_SEED, HELDOUT_SEED, VALIDATION_SEED_BASE

    ap = argparse.ArgumentParser(prog="python -m training.references", description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", nargs="+", required=True, type=env_id_or_all, help="env ids, or 'all'")
    ap.add_argument("--seeds", nargs="+", type=seed_int, default=[EVAL_SEED, VALIDATION_SEED_BASE, HELDOUT_SEED],
                    help="first episode seed of each block")
    ap.add_argument("--episodes", type=positive_int, default=20)
    a = ap.parse_args(argv)
    for env_id in (list(ENV_IDS) if a.env == ["all"] else a.env):
        for s in a.seeds:
            costs = compute_optimal_costs(env_id, s, a.episodes)
            store_optimal_costs(env_id, s, costs)
            print(f"{env_id} seeds {s}..{s + a.episodes - 1}: J_optimal {min(costs):.6g}..{max(costs):.6g}",
                  flush=True)


if __name__ == "__main__":
    main()
