"""The memory ladder (issue 27, item 2): how much of the classical full-state-vs-memoryless gap an agent closes
with more memory.

    python -m benchmarks.ladder [--env FracVarOrderMemory-v0] [--rungs mlp framestack recurrent full]
        [--seeds 0 1 2] [--frame-stack 4] [--timesteps N] [--episodes 20] [--runs-dir runs/ladder]
        [--out docs/benchmark] [--reuse] [--update-pretrained]

One algorithm family, one budget, the rungs differing in what the policy sees or remembers only
(:data:`RUNGS`; the hyperparameters of ``training/hyperparams/ppo.yml`` and ``recurrentppo.yml`` for the id):

* ``mlp``: PPO, MLP on the default observation (x, v, q), the id's ppo.yml entry (memoryless);
* ``framestack``: the same PPO on the last k observations (``frame_stack: k``, SB3's ``VecFrameStack``
  after ``VecNormalize``, RL Zoo's key; Gymnasium's ``FrameStackObservation(k, padding_type="zero")``
  on the normalised observations, which :class:`agents.pretrained.PretrainedAgent` replays in evaluation);
* ``recurrent``: sb3-contrib's RecurrentPPO (an LSTM of 64 cells before the same heads) on (x, v, q),
  its LSTM state carried through every evaluation episode;
* ``full``: the same PPO on ``observation="full"`` (the solver's memory modes: Markov), the oracle rung.

Every run is :func:`training.train.train` (one torch thread) under ``<runs-dir>/<rung>/models``
(``--reuse`` evaluates runs found there; the ``mlp`` rung's runs are those of ``training.benchmark``'s PPO
when linked there). Then, with the project's harness (:func:`training.evaluate.evaluate`):

* S of every seed on the evaluation episodes 0..``episodes - 1`` (mean ± std over the seeds, per seed);
* the shipped seed of each rung: the best mean S on the validation episodes 10_000... (the final models
  re-evaluated; :func:`training.benchmark.select_seed`), and its S on the held-out episodes 500_000...;
* the classical reference on the same evaluation episodes (:func:`benchmarks.memory_gap.measure`): the
  memoryless S_m = max(tuned PD, tuned linear law in (x, v, q)) and the full-state S_f = max(LQR, MPC);
  each rung's fraction of the gap closed, (S_rung − S_m) / (S_f − S_m), of its mean over the seeds.

Writes ``<out>/<env_id>_ladder.md`` and ``.csv``; ``--update-pretrained`` ships the recurrent rung's chosen seed
as ``agents/pretrained/recurrentppo_<env_id>.zip`` (with its ``.yml`` and ``.obs_norm.json``).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import shutil
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

import fracdamp_env  # noqa: F401  (registers the ids)
from training.hyperparameters import EVAL_SEED, HELDOUT_SEED, VALIDATION_SEED_BASE

LADDER_ENV = "FracVarOrderMemory-v0"
RUNGS: dict[str, tuple[str, str]] = {
    "mlp": ("ppo", "PPO, MLP on (x, v, q)"),
    "framestack": ("ppo", "PPO, MLP on the last k observations (frame stack)"),
    "recurrent": ("recurrentppo", "RecurrentPPO, LSTM on (x, v, q)"),
    "full": ("ppo", "PPO, MLP on observation=\"full\" (the solver state)"),
}
"""Rung -> (algorithm, description); the order is the ladder's."""
DEFAULT_FRAME_STACK = 4
"""Observations stacked on the frame-stack rung: 0.2 s of history at dt = 0.05 s."""


def rung_overrides(rung: str, frame_stack: int = DEFAULT_FRAME_STACK) -> dict[str, Any]:
    """The hyperparameters a rung changes on top of its algorithm's yml entry (ValueError naming 'rung')."""
    if rung not in RUNGS:
        raise ValueError(f"'rung' must be one of {tuple(RUNGS)}, got {rung!r}")
    if rung == "framestack":
        return {"frame_stack": int(frame_stack)}
    if rung == "full":
        return {"env_kwargs": {"observation": "full"}}
    return {}


def gap_closed(s_rung: float, s_memoryless: float, s_full_state: float) -> float:
    """(S_rung − S_memoryless) / (S_full_state − S_memoryless): 0 at the best memoryless law, 1 at the best
    full-state controller (ValueError naming 's_full_state' unless the gap is positive)."""
    gap = float(s_full_state) - float(s_memoryless)
    if not gap > 0.0:
        raise ValueError(f"'s_full_state' ({s_full_state}) must exceed 's_memoryless' ({s_memoryless})")
    return (float(s_rung) - float(s_memoryless)) / gap


def classical_reference(env_id: str, episodes: int, cache: Path | None = None) -> dict[str, Any]:
    """The memory-gap row of ``env_id`` on the evaluation episodes (:func:`benchmarks.memory_gap.measure`, the
    MPC at the id's horizon), read from ``cache`` (JSON) when it holds that id and count, else measured there."""
    from agents.mpc import TUNED

    from .memory_gap import measure

    if cache is not None and cache.exists():
        row = json.loads(cache.read_text())
        if row.get("env_id") == env_id and row.get("episodes") == episodes:
            return row
    horizon = TUNED.get(env_id, (3.0, 3))
    row = measure("classical", env_id, {}, episodes, mpc_horizon_s=horizon[0], mpc_iter=horizon[1], seed=EVAL_SEED)
    row["episodes"] = episodes
    row["S_memoryless"] = max(row["S_pd"], row["S_linear"])
    row["S_full_state"] = max(row["S_lqr"], row["S_mpc"])
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        cache.write_text(json.dumps(row, indent=1, default=str))
    return row


def _train_rung(rung: str, env_id: str, seeds: Sequence[int], runs_dir: Path, timesteps: int | None,
                frame_stack: int, reuse: bool) -> list[dict[str, Any]]:
    """Train (or, with ``reuse``, find) every seed of one rung; returns the runs (seed, dir, info)."""
    from training.train import train

    algo = RUNGS[rung][0]
    models = runs_dir / rung / "models"
    out = []
    for seed in seeds:
        run_dir = models / f"{algo}_{env_id}_s{seed}"
        if reuse and (run_dir / "model.zip").exists() and (run_dir / "config.yml").exists():
            info = yaml.safe_load((run_dir / "config.yml").read_text())
            print(f"{rung} seed {seed}: reusing {run_dir}", flush=True)
        else:
            _, run_dir, info = train(algo, env_id, seed=seed, timesteps=timesteps,
                                     hyperparams=rung_overrides(rung, frame_stack), save_dir=models, log_dir=None,
                                     progress_bar=False)
            print(f"{rung} seed {seed}: {info['timesteps']} steps in {info['wall_clock_s']} s", flush=True)
        out.append({"seed": int(seed), "dir": Path(run_dir), "info": info, "algo": algo})
    return out


def _agent(r: dict[str, Any]) -> Any:
    from agents.pretrained import load_model

    return load_model(r["algo"], r["dir"] / "model.zip", r["dir"] / "obs_norm.json",
                      frame_stack=r["info"].get("frame_stack"))


def _scores(env_id: str, runs: dict[str, list[dict[str, Any]]], episodes: int, seed: int,
            only: dict[str, int] | None = None) -> dict[tuple[str, int], float]:
    """Mean S of each (rung, seed) on the episodes ``seed``..., one evaluation per observation configuration
    (``only``: one seed per rung)."""
    from training.evaluate import evaluate

    groups: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    for rung, rs in runs.items():
        for r in rs:
            if only is None or only[rung] == r["seed"]:
                groups.setdefault(yaml.safe_dump(r["info"]["env_kwargs"]), []).append((rung, r))
    out = {}
    for kw_text, items in groups.items():
        res = evaluate(env_id, [(f"{rung}-s{r['seed']}", _agent(r)) for rung, r in items], n_episodes=episodes,
                       seed=seed, env_kwargs=yaml.safe_load(kw_text), out_dir=None, plot=False, progress=False,
                       verbose=False)
        by = {row["controller"]: row for row in res.summary}
        for rung, r in items:
            out[rung, r["seed"]] = float(by[f"{rung}-s{r['seed']}"]["S_mean"])
    return out


def ladder(env_id: str = LADDER_ENV, rungs: Sequence[str] = tuple(RUNGS), seeds: Sequence[int] = (0, 1, 2), *,
           frame_stack: int = DEFAULT_FRAME_STACK, timesteps: int | None = None, episodes: int = 20,
           runs_dir: str | Path = "runs/ladder", out: str | Path = "docs/benchmark", reuse: bool = False,
           update_pretrained: bool = False) -> list[dict[str, Any]]:
    """Train, evaluate and tabulate the ladder (see the module docstring); returns the table rows."""
    from training.benchmark import select_seed

    for r in rungs:
        rung_overrides(r, frame_stack)
    runs_dir, out = Path(runs_dir), Path(out)
    t0 = time.perf_counter()
    runs = {rung: _train_rung(rung, env_id, seeds, runs_dir, timesteps, frame_stack, reuse) for rung in rungs}
    ref = classical_reference(env_id, episodes, runs_dir / f"classical_{env_id}.json")
    table = _scores(env_id, runs, episodes, EVAL_SEED)
    val = _scores(env_id, runs, episodes, VALIDATION_SEED_BASE)
    chosen = {rung: rs[select_seed([r["seed"] for r in rs], [val[rung, r["seed"]] for r in rs])]["seed"]
              for rung, rs in runs.items()}
    held = _scores(env_id, runs, episodes, HELDOUT_SEED, only=chosen)
    s_m, s_f = ref["S_memoryless"], ref["S_full_state"]
    rows = []
    for rung, rs in runs.items():
        ss = np.array([table[rung, r["seed"]] for r in rs])
        c = chosen[rung]
        rows.append({"rung": rung, "what": RUNGS[rung][1] if rung != "framestack" else
                     f"PPO, MLP on the last {frame_stack} observations (frame stack)",
                     "S_mean": float(ss.mean()), "S_std": float(ss.std()),
                     "S_per_seed": " ".join(f"{s:.3f}" for s in ss),
                     "gap_closed": gap_closed(ss.mean(), s_m, s_f),
                     "gap_closed_per_seed": " ".join(f"{gap_closed(s, s_m, s_f):+.2f}" for s in ss),
                     "shipped_seed": c, "S_validation": val[rung, c], "S_table_shipped": table[rung, c],
                     "S_heldout": held[rung, c],
                     "timesteps": rs[0]["info"]["timesteps"],
                     "wall_clock_s": float(np.mean([r["info"]["wall_clock_s"] for r in rs])), "seeds": len(rs)})
    out.mkdir(parents=True, exist_ok=True)
    _write(out, env_id, rows, ref, episodes, time.perf_counter() - t0)
    if update_pretrained and "recurrent" in runs:
        _ship(env_id, next(r for r in runs["recurrent"] if r["seed"] == chosen["recurrent"]),
              next(x for x in rows if x["rung"] == "recurrent"), episodes)
    return rows


def _ship(env_id: str, run: dict[str, Any], row: dict[str, Any], episodes: int) -> None:
    """Copy the recurrent rung's chosen seed to agents/pretrained/ with the benchmark's yml record."""
    from agents.pretrained import PRETRAINED_DIR
    from training.benchmark import SELECTION
    from training.evaluate import evaluate

    agent = _agent(run)
    kw = run["info"]["env_kwargs"]
    res = {}
    for name, seed in (("evaluation", EVAL_SEED), ("heldout", HELDOUT_SEED)):
        r = evaluate(env_id, [("agent", agent)], n_episodes=episodes, seed=seed, env_kwargs=kw, out_dir=None,
                     plot=False, progress=False, verbose=False)
        row_ = next(x for x in r.summary if x["controller"] == "agent")
        res[name] = {"episodes": episodes, "seed": seed, "mean_return": float(row_["return_mean"]),
                     "S": float(row_["S_mean"])}
    stem = PRETRAINED_DIR / f"{run['algo']}_{env_id}"
    for suffix in (".zip", ".obs_norm.json"):
        stem.with_suffix(suffix).unlink(missing_ok=True)
    shutil.copy(run["dir"] / "model.zip", stem.with_suffix(".zip"))
    if (run["dir"] / "obs_norm.json").exists():
        shutil.copy(run["dir"] / "obs_norm.json", stem.with_suffix(".obs_norm.json"))
    meta = {"algo": run["algo"], "env_id": env_id, "seed": run["seed"], "residual": None,
            "env_kwargs": kw, "config": run["info"],
            "selection": f"the seed with {SELECTION} (seeds {VALIDATION_SEED_BASE}.."
                         f"{VALIDATION_SEED_BASE + episodes - 1}; benchmarks/ladder.py)",
            "validation": {"episodes": episodes, "seed": VALIDATION_SEED_BASE, "S": row["S_validation"]},
            **res}
    stem.with_suffix(".yml").write_text(yaml.safe_dump(meta, sort_keys=False))


def _write(out: Path, env_id: str, rows: list[dict[str, Any]], ref: dict[str, Any], episodes: int,
           seconds: float) -> None:
    s_m, s_f = ref["S_memoryless"], ref["S_full_state"]
    ev = f"seeds {EVAL_SEED}..{EVAL_SEED + episodes - 1}"
    lines = [f"**{env_id}: the memory ladder** — S on the {episodes} evaluation episodes ({ev}), "
             f"{platform.machine()} with {len(os.sched_getaffinity(0))} CPU cores, no GPU, one torch thread per run. "
             "Rungs: mean ± std over the training seeds of each seed's mean over the episodes; gap closed = "
             "(S_rung − S_memoryless) / (S_full-state − S_memoryless) of the rung's mean (per seed: of each seed's S).",
             "",
             f"Classical reference on the same episodes (`benchmarks.memory_gap`): memoryless S = "
             f"max(PD {ref['S_pd']:.3f}, linear law in (x, v, q) {ref['S_linear']:.3f}) = {s_m:.3f}; full state "
             f"S = max(LQR {ref['S_lqr']:.3f}, MPC {ref['S_mpc']:.3f}) = {s_f:.3f}; gap {s_f - s_m:.3f}.", "",
             "| rung | policy | S | S per seed | gap closed | gap closed per seed | timesteps | wall-clock [s] "
             "| seeds |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['rung']} | {r['what']} | {r['S_mean']:.3f} ± {r['S_std']:.3f} | {r['S_per_seed']} "
                     f"| {r['gap_closed']:+.2f} | {r['gap_closed_per_seed']} | {r['timesteps']} "
                     f"| {r['wall_clock_s']:.0f} | {r['seeds']} |")
    lines += ["", f"Shipped seed of each rung: the best mean S on {episodes} validation episodes (seeds "
              f"{VALIDATION_SEED_BASE}..{VALIDATION_SEED_BASE + episodes - 1}, the final models re-evaluated; the "
              f"table's episodes take no part), on those, on the table episodes and on {episodes} held-out episodes "
              f"(seeds {HELDOUT_SEED}..{HELDOUT_SEED + episodes - 1}):", "",
              "| rung | seed | S, validation | S, table episodes | S, held-out | held-out − table |",
              "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['rung']} | {r['shipped_seed']} | {r['S_validation']:.3f} | {r['S_table_shipped']:.3f} "
                     f"| {r['S_heldout']:.3f} | {r['S_heldout'] - r['S_table_shipped']:+.3f} |")
    lines += ["", f"Wall-clock of this command (training of the runs not reused, the evaluations and the classical "
              f"reference unless cached): {seconds:.0f} s."]
    (out / f"{env_id}_ladder.md").write_text("\n".join(lines) + "\n")
    with open(out / f"{env_id}_ladder.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    print("\n".join(lines))


def main(argv: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Command-line entry point (see the module docstring)."""
    from training.cli import env_id, existing_dir_or_new, positive_int, seed_int

    ap = argparse.ArgumentParser(prog="python -m benchmarks.ladder", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default=LADDER_ENV, type=env_id)
    ap.add_argument("--rungs", nargs="+", default=list(RUNGS), choices=list(RUNGS))
    ap.add_argument("--seeds", nargs="+", type=seed_int, default=[0, 1, 2])
    ap.add_argument("--frame-stack", type=positive_int, default=DEFAULT_FRAME_STACK)
    ap.add_argument("--timesteps", type=positive_int, default=None, help="override the yml budgets")
    ap.add_argument("--episodes", type=positive_int, default=20)
    ap.add_argument("--runs-dir", default="runs/ladder", type=existing_dir_or_new)
    ap.add_argument("--out", default="docs/benchmark", type=existing_dir_or_new)
    ap.add_argument("--reuse", action="store_true", help="evaluate runs already trained under RUNS_DIR/<rung>/models")
    ap.add_argument("--update-pretrained", action="store_true",
                    help="ship the recurrent rung's chosen seed to agents/pretrained/")
    a = ap.parse_args(argv)
    for flag, values in (("--rungs", a.rungs), ("--seeds", a.seeds)):
        if len(set(values)) != len(values):
            ap.error(f"argument {flag}: repeated entries: {values}")
    return ladder(a.env, a.rungs, a.seeds, frame_stack=a.frame_stack, timesteps=a.timesteps, episodes=a.episodes,
                  runs_dir=a.runs_dir, out=a.out, reuse=a.reuse, update_pretrained=a.update_pretrained)


if __name__ == "__main__":
    main()
