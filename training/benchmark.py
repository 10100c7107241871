"""Benchmark RL algorithms against the classical controllers and the optimal-control bound.

    python -m training.benchmark [--env FracVarOrderOscillator-v0] [--algos sac td3 ppo]
        [--seeds 0 1 2] [--timesteps N] [--episodes 20] [--out docs/benchmark] [--update-pretrained]

Trains every algorithm with every seed (``training.train``, yml budgets unless
``--timesteps``), then evaluates all agents and the passive / PD / LQR / optimal
controllers on the same seeded evaluation episodes (``training.evaluate``), and writes

* ``<out>/<env_id>.md`` and ``.csv``: algo | env id | mean ± std return | S | timesteps |
  wall-clock | seeds, where mean ± std are over seeds of each seed's mean over episodes,
  and S = (J_passive − J)/(J_passive − J_optimal) per episode, averaged over episodes;
* ``<out>/<env_id>_learning_curves.png``: EvalCallback returns against timesteps (mean
  over seeds, band = min..max), the classical controllers' mean evaluation return as
  horizontal lines (EvalCallback uses its own episodes, so the lines are a guide);
* ``<out>/<env_id>_trajectories.png``: x(t), q(t), u(t) of one episode for every
  controller (best seed of each algorithm).

``--update-pretrained`` copies the best seed of each algorithm to ``agents/pretrained/``
with a yml that records its configuration and evaluation score. An entry ``sac+lqr`` is
a residual SAC on top of the LQR (:mod:`agents.residual`); ``--reuse`` evaluates runs
already trained under ``<out>/models`` (train them in parallel with ``training.train``).
"""

from __future__ import annotations

import argparse
import csv
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .train import DEFAULT_ENV, train

CLASSICAL = ("passive", "pd", "lqr", "optimal")


def _row(summary: list[dict[str, Any]], label: str) -> dict[str, Any]:
    return next(r for r in summary if r["controller"] == label)


def benchmark(env_id: str = DEFAULT_ENV, algos: tuple[str, ...] = ("sac", "td3", "ppo"),
              seeds: tuple[int, ...] = (0, 1, 2), *, timesteps: int | None = None, episodes: int = 20,
              eval_seed: int = 0, out: str | Path = "docs/benchmark", update_pretrained: bool = False,
              env_kwargs: dict | None = None, reuse: bool = False) -> list[dict[str, Any]]:
    """Train, evaluate and tabulate (see module docstring); returns the table rows.

    ``algos`` entries are SB3 names or ``"<algo>+<base>"`` for a residual agent on top of
    a classical controller. With ``reuse`` a run whose model and config already exist
    under ``<out>/models/`` is evaluated without retraining (so runs can be trained in
    parallel processes with ``python -m training.train --save-dir <out>/models``).
    """
    from agents.pretrained import PRETRAINED_DIR, load_model

    from .evaluate import evaluate

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runs: dict[str, list[dict[str, Any]]] = {}
    for label in algos:
        algo, _, base = label.partition("+")
        for seed in seeds:
            run_dir = out / "models" / f"{label}_{env_id}_s{seed}"
            if reuse and (run_dir / "model.zip").exists() and (run_dir / "config.yml").exists():
                info = yaml.safe_load((run_dir / "config.yml").read_text())
                print(f"{label} seed {seed}: reusing {run_dir}", flush=True)
            else:
                _, run_dir, info = train(algo, env_id, env_kwargs=env_kwargs, seed=seed, timesteps=timesteps,
                                         save_dir=out / "models", log_dir=out / "tb", residual=base or None)
            print(f"{label} seed {seed}: {info['timesteps']} steps in {info['wall_clock_s']} s", flush=True)
            runs.setdefault(label, []).append({"seed": seed, "dir": run_dir, "info": info, "algo": algo})
    kwargs_set = {yaml.safe_dump(r["info"]["env_kwargs"]) for rs in runs.values() for r in rs}
    if len(kwargs_set) != 1:
        raise ValueError(f"all runs must share one env configuration to be ranked together, got {kwargs_set}")
    env_kwargs = next(iter(runs.values()))[0]["info"]["env_kwargs"]

    def agent(r: dict[str, Any]) -> Any:
        return load_model(r["algo"], r["dir"] / "model.zip", r["dir"] / "obs_norm.json",
                          residual=r["info"].get("residual"))

    agents = [(f"{a}-s{r['seed']}", agent(r)) for a, rs in runs.items() for r in rs]
    res = evaluate(env_id, [*CLASSICAL, *agents], n_episodes=episodes, seed=eval_seed, env_kwargs=env_kwargs,
                   out_dir=None, plot=False, verbose=False, progress=False)
    rows: list[dict[str, Any]] = []
    for lab in CLASSICAL:
        r = _row(res.summary, lab)
        rows.append({"algo": lab, "env_id": env_id, "return_mean": r["return_mean"], "return_std": r["return_std"],
                     "S_mean": r["S_mean"], "S_std": r["S_std"], "timesteps": "", "wall_clock_s": "", "seeds": ""})
    best: dict[str, dict[str, Any]] = {}
    for algo, rs in runs.items():
        rets = np.array([_row(res.summary, f"{algo}-s{r['seed']}")["return_mean"] for r in rs])
        ss = np.array([_row(res.summary, f"{algo}-s{r['seed']}")["S_mean"] for r in rs])
        k = int(np.argmax(ss))
        best[algo] = {**rs[k], "S": float(ss[k]), "return": float(rets[k])}
        rows.append({"algo": algo, "env_id": env_id, "return_mean": float(rets.mean()), "return_std": float(rets.std()),
                     "S_mean": float(ss.mean()), "S_std": float(ss.std()),
                     "S_per_seed": [round(float(s), 4) for s in ss],
                     "timesteps": rs[0]["info"]["timesteps"],
                     "wall_clock_s": float(np.mean([r["info"]["wall_clock_s"] for r in rs])), "seeds": len(rs)})
    _write_table(out, env_id, rows, episodes, eval_seed, res.optimal_check)
    _plot_curves(out, env_id, runs, res.summary)
    evaluate(env_id, [*CLASSICAL, *[(a, agent(b)) for a, b in best.items()]],
             n_episodes=1, seed=eval_seed, env_kwargs=env_kwargs, out_dir=out / "trajectories", plot=True,
             verbose=False, progress=False)
    traj = out / "trajectories" / env_id / "trajectories.png"
    if traj.exists():
        shutil.copy(traj, out / f"{env_id}_trajectories.png")
    if update_pretrained:
        PRETRAINED_DIR.mkdir(exist_ok=True)
        for algo, b in best.items():
            stem = PRETRAINED_DIR / f"{algo}_{env_id}"
            shutil.copy(b["dir"] / "model.zip", stem.with_suffix(".zip"))
            norm = b["dir"] / "obs_norm.json"
            if norm.exists():
                shutil.copy(norm, stem.with_suffix(".obs_norm.json"))
            meta = {"algo": b["algo"], "env_id": env_id, "seed": b["seed"], "residual": b["info"].get("residual"),
                    "env_kwargs": env_kwargs, "config": b["info"],
                    "evaluation": {"episodes": episodes, "seed": eval_seed, "mean_return": b["return"], "S": b["S"]}}
            stem.with_suffix(".yml").write_text(yaml.safe_dump(meta, sort_keys=False))
    return rows


def _write_table(out: Path, env_id: str, rows: list[dict[str, Any]], episodes: int, eval_seed: int,
                 check: dict[str, float]) -> None:
    import os
    import platform

    lines = [f"**{env_id}** — {episodes} evaluation episodes (seeds {eval_seed}..{eval_seed + episodes - 1}), "
             f"{platform.machine()} with {len(os.sched_getaffinity(0))} CPU cores, no GPU. RL rows: mean ± std over "
             "training seeds of each seed's mean over the episodes; classical rows: mean ± std over episodes.", "",
             "| algo | env id | return | S | timesteps | wall-clock [s] | seeds |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        wall = f"{r['wall_clock_s']:.0f}" if r["wall_clock_s"] != "" else ""
        lines.append(f"| {r['algo']} | {r['env_id']} | {r['return_mean']:.4f} ± {r['return_std']:.4f} "
                     f"| {r['S_mean']:.3f} ± {r['S_std']:.3f} | {r['timesteps']} | {wall} | {r['seeds']} |")
    if check:
        lines += ["", "Optimal-control convergence: " + ", ".join(f"{k} = {v:.3g}" for k, v in check.items())]
    (out / f"{env_id}.md").write_text("\n".join(lines) + "\n")
    with open(out / f"{env_id}.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[-1].keys()), extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    print("\n".join(lines))


def _plot_curves(out: Path, env_id: str, runs: dict[str, list[dict[str, Any]]], summary: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4), dpi=90)
    for algo, rs in runs.items():
        curves = []
        for r in rs:
            e = np.load(r["dir"] / "evaluations.npz")
            curves.append((e["timesteps"], e["results"].mean(axis=1)))
        n = min(len(c[0]) for c in curves)
        ts = curves[0][0][:n]
        ys = np.array([c[1][:n] for c in curves])
        ax.plot(ts, ys.mean(0), label=f"{algo} ({len(rs)} seeds)")
        ax.fill_between(ts, ys.min(0), ys.max(0), alpha=0.2)
    for lab, style in zip(CLASSICAL, (":", "--", "-.", "-"), strict=True):
        ax.axhline(_row(summary, lab)["return_mean"], color="k", ls=style, lw=1, label=lab)
    ax.set_xlabel("timesteps")
    ax.set_ylabel("evaluation return")
    ax.set_title(env_id)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / f"{env_id}_learning_curves.png")
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point (see module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default=DEFAULT_ENV)
    ap.add_argument("--algos", nargs="+", default=["sac", "td3", "ppo"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--timesteps", type=int, default=None)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--out", default="docs/benchmark")
    ap.add_argument("--update-pretrained", action="store_true")
    ap.add_argument("--reuse", action="store_true", help="evaluate runs already trained under OUT/models")
    a = ap.parse_args(argv)
    benchmark(a.env, tuple(a.algos), tuple(a.seeds), timesteps=a.timesteps, episodes=a.episodes, out=a.out,
              update_pretrained=a.update_pretrained, reuse=a.reuse)


if __name__ == "__main__":
    main()
