"""Analytic policy gradients (APG): the trainer (:mod:`training.apg_method`, whose names this module also
exports), the scoring of a policy file with the standard harness and the APG benchmark:

    python -m training.apg --env ID [ID ...] [--seeds 0 1 2] [--out-dir runs/apg] [--update-pretrained] [--reuse]

One run is ``python -m training.train --algo apg`` (:mod:`training.apg_runs`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .apg_method import (  # noqa: F401  (the method's names, public here too)
    APG_FILE,
    DEFAULTS,
    check_apg_hyperparams,
    episode_cost,
    episode_steps,
    load_apg_hyperparams,
    make_policy,
    make_vector_env,
    observation_stats,
    resolve_apg,
    rollout_return,
    train_apg,
    validation_returns,
)
from .run_folder import copy_atomic, write_text_atomic

CHECK_EPISODES = 3
"""Evaluation episodes (seeds 0..2) whose scores a shipped policy's yml records for tests/training/test_apg.py."""


def evaluate_policy_file(env_id: str, model: str | Path, env_kwargs: dict, n_episodes: int = 20,
                         seed: int = 0) -> dict[str, Any]:
    """The standard harness (:func:`training.evaluate.evaluate`, passive and optimal references) on the APG
    policy file ``model``: {"episodes", "seed", "mean_return", "std_return", "S", "S_std", "S_episodes"} over
    the episodes ``reset(seed=seed + i)``, i < n_episodes (``S_episodes``: each episode's S in order)."""
    from agents.apg import load_apg

    from .evaluate import evaluate

    res = evaluate(env_id, [("apg", load_apg(model))], n_episodes=n_episodes, seed=seed, out_dir=None,
                   env_kwargs=env_kwargs, plot=False, progress=False, verbose=False)
    row = next(r for r in res.summary if r["controller"] == "apg")
    return {"episodes": int(n_episodes), "seed": int(seed), "mean_return": float(row["return_mean"]),
            "std_return": float(row["return_std"]), "S": float(row["S_mean"]), "S_std": float(row["S_std"]),
            "S_episodes": [float(r.metrics["S"]) for r in res.records if r.controller == "apg"]}


def benchmark_apg(env_id: str, seeds: list[int], *, out_dir: str | Path = "runs/apg", ship: bool = False,
                  reuse: bool = False, verbose: int = 1) -> dict[str, Any]:
    """Train APG on ``env_id`` once per seed (its ``apg.yml`` entry), score each run with the standard harness on
    the 20 evaluation episodes (seeds 0..19), and report per seed and over the seeds (mean +- std of each
    seed's mean S and return, wall-clock, env steps; the IQM of the seeds x episodes S with its 95 %
    stratified-bootstrap interval when rliable is installed, :mod:`training.iqm`). With ``reuse`` a seed
    whose run folder under ``out_dir/models`` holds a model is evaluated, not retrained. With ``ship`` the
    run with the best validation return (never the evaluation episodes) is copied to
    ``agents/pretrained/apg_<env_id>.pt`` with a ``.yml`` recording its configuration, its evaluation, its
    score on the first :data:`CHECK_EPISODES` evaluation episodes and on 20 held-out episodes (seeds
    500_000..). Writes ``out_dir/<env_id>.yml``."""

    import yaml

    from .hyperparameters import EVAL_SEED

    if not seeds:
        raise ValueError(f"'seeds' must name at least one seed, got {seeds!r}")
    out_dir = Path(out_dir)
    runs = []
    for s in seeds:
        run_dir = out_dir / "models" / f"apg_{env_id}_s{s}"
        if reuse and _complete(run_dir, env_id, s):
            info = yaml.safe_load((run_dir / "config.yml").read_text())
        else:
            _, run_dir, info = train_apg(env_id, seed=s, save_dir=out_dir / "models", verbose=0)
        ev = evaluate_policy_file(env_id, run_dir / "model.pt", info["env_kwargs"], 20, EVAL_SEED)
        runs.append({"seed": s, "run_dir": str(run_dir), "wall_clock_s": info["wall_clock_s"],
                     "env_steps": info["timesteps"], "iterations": info["iterations"],
                     "selected_iteration": info["selected_iteration"],
                     "best_validation_return": info["best_validation_return"], "evaluation": ev})
        if verbose:
            print(f"{env_id} seed {s}: S = {ev['S']:.4f} +- {ev['S_std']:.4f}, return {ev['mean_return']:.5f}, "
                  f"{info['wall_clock_s']} s, {info['timesteps']} env steps (validation "
                  f"{info['best_validation_return']:.5f} at iteration {info['selected_iteration']})", flush=True)
    S = np.array([r["evaluation"]["S"] for r in runs])
    R = np.array([r["evaluation"]["mean_return"] for r in runs])
    summary = {"env_id": env_id, "seeds": list(seeds), "S_mean": float(S.mean()), "S_std": float(S.std()),
               "return_mean": float(R.mean()), "return_std": float(R.std()),
               "wall_clock_s_mean": float(np.mean([r["wall_clock_s"] for r in runs])),
               "env_steps": int(runs[0]["env_steps"]), "runs": runs}
    try:
        from .iqm import iqm_intervals

        m = np.array([r["evaluation"]["S_episodes"] for r in runs])
        summary["S_iqm"] = [float(v) for v in iqm_intervals({"apg": m})["apg"]]
    except ImportError:
        pass
    if ship:
        summary["shipped"] = _ship_apg(env_id, runs)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out_dir / f"{env_id}.yml", yaml.safe_dump(summary, sort_keys=False))
    if verbose:
        print(f"{env_id}: S = {summary['S_mean']:.4f} +- {summary['S_std']:.4f} over seeds {list(seeds)} "
              f"(per seed {' '.join(f'{x:.4f}' for x in S)}), return {summary['return_mean']:.5f} +- "
              f"{summary['return_std']:.5f}, {summary['wall_clock_s_mean']:.1f} s, {summary['env_steps']} env steps"
              + (", IQM {:.4f} [{:.4f}, {:.4f}]".format(*summary["S_iqm"]) if "S_iqm" in summary else ""),
              flush=True)
    return summary


def _complete(run_dir: Path, env_id: str, seed: int) -> bool:
    """Whether ``run_dir`` holds a complete APG run of its entry's budget (else it is trained again, saying why
    where the folder exists)."""
    from .benchmark_runs import reusable

    return reusable(run_dir, "apg", env_id, seed, None, None) is not None


def _ship_apg(env_id: str, runs: list[dict[str, Any]]) -> dict[str, Any]:
    """:func:`benchmark_apg`'s ``ship``: the run with the best validation return copied to
    ``agents/pretrained/apg_<env_id>.pt`` with its ``.yml`` (configuration, evaluation, check and held-out
    scores, computed from the run's file before anything is copied); returns the shipped seed and its two
    scores."""
    import yaml

    from agents.apg import apg_path

    from .hyperparameters import EVAL_SEED, HELDOUT_SEED

    best = max(runs, key=lambda r: r["best_validation_return"])
    run_dir = Path(best["run_dir"])
    info = yaml.safe_load((run_dir / "config.yml").read_text())
    dest, model = apg_path(env_id), run_dir / "model.pt"
    meta = {"algo": "apg", "env_id": env_id, "seed": best["seed"], "residual": None,
            "env_kwargs": info["env_kwargs"], "config": info,
            "selected_by": "best mean validation return over the seeds (episodes 10000..)",
            "evaluation": best["evaluation"],
            "check": evaluate_policy_file(env_id, model, info["env_kwargs"], CHECK_EPISODES, EVAL_SEED),
            "heldout": evaluate_policy_file(env_id, model, info["env_kwargs"], 20, HELDOUT_SEED)}
    copy_atomic(model, dest)  # each file renamed into place (the pair is replaced model first, yml last)
    write_text_atomic(dest.with_suffix(".yml"), yaml.safe_dump(meta, sort_keys=False))
    return {"seed": best["seed"], "evaluation": meta["evaluation"], "heldout": meta["heldout"]}


def main(argv: list[str] | None = None) -> None:
    """``python -m training.apg --env ID [ID ...] [--seeds 0 1 2] [--out-dir runs/apg] [--update-pretrained]
    [--reuse]``: the APG benchmark of :func:`benchmark_apg`."""
    import argparse

    from .cli import env_id, existing_dir_or_new, seed_int

    ap = argparse.ArgumentParser(prog="python -m training.apg", description=benchmark_apg.__doc__)
    ap.add_argument("--env", required=True, type=env_id, nargs="+")
    ap.add_argument("--seeds", type=seed_int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--out-dir", type=existing_dir_or_new, default=Path("runs/apg"))
    ap.add_argument("--update-pretrained", action="store_true",
                    help="ship the run with the best validation return to agents/pretrained/apg_<id>.pt")
    ap.add_argument("--reuse", action="store_true", help="evaluate the runs already under --out-dir, do not retrain")
    args = ap.parse_args(argv)
    for e in args.env:
        try:
            load_apg_hyperparams(e)
        except (ValueError, TypeError) as exc:
            ap.error(f"argument --env: {exc}")
    import torch

    torch.set_num_threads(1)
    for e in args.env:
        benchmark_apg(e, args.seeds, out_dir=args.out_dir, ship=args.update_pretrained, reuse=args.reuse)


