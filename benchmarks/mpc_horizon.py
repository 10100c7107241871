"""The MPC's horizon H and iteration budget k: S against the wall-clock per decision, on validation episodes.

    python -m benchmarks.mpc_horizon --env FracVarOrderHarmonic-v0 --episodes 3 --grid 10x5 20x5 40x10

For every (H, k) of the grid (H control steps planned, k L-BFGS-B iterations per decision) it runs
:class:`agents.MPCController` through :func:`training.evaluate.evaluate` on the validation episodes
``reset(seed=10_000 + i)`` (never the evaluation seeds 0..19), with the passive and optimal
references on the same episodes, and prints one markdown row per setting: mean S over the episodes,
the mean and median wall-clock per decision (ms; the whole ``predict``: plant read, solve) and the
mean iterations used. Timings are of this machine under its load at the time: compare rows of one run.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

from agents import MPCController
from training.evaluate import evaluate
from training.hyperparameters import validation_seeds


def measure(env_id: str, grid: list[tuple[int, int]], episodes: int) -> list[dict[str, float]]:
    """One dict per (H, k): S_mean, S_std, ms_mean, ms_median, iters (mean), on ``episodes`` validation episodes."""
    env = gym.make(env_id)
    ctrls = {f"mpc H={h} k={k}": MPCController(env, horizon=h, max_iter=k) for h, k in grid}
    seed = validation_seeds(episodes)[0]
    res = evaluate(env_id, list(ctrls.items()), n_episodes=episodes, seed=seed, out_dir=None, plot=False,
                   progress=False, verbose=False)
    rows = []
    for (h, k), (lab, c) in zip(grid, ctrls.items(), strict=True):
        s = next(r for r in res.summary if r["controller"] == lab)
        ms = 1e3 * np.array(c.decision_times)
        rows.append({"H": h, "k": k, "S_mean": s["S_mean"], "S_std": s["S_std"], "ms_mean": float(ms.mean()),
                     "ms_median": float(np.median(ms)), "iters": float(np.mean(c.n_iters))})
    return rows


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", nargs="+", required=True)
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--grid", nargs="+", required=True, help="HxK settings, e.g. 20x5")
    a = ap.parse_args(argv)
    if a.episodes < 1:
        ap.error(f"argument --episodes: must be an integer >= 1, got {a.episodes!r}")
    grid = []
    for g in a.grid:
        h, _, k = g.partition("x")
        if not (h.isdigit() and k.isdigit() and int(h) >= 1 and int(k) >= 1):
            ap.error(f"argument --grid: entries must be HxK with integers >= 1, got {g!r}")
        grid.append((int(h), int(k)))
    for env_id in a.env:
        print(f"**{env_id}**, {a.episodes} validation episodes (seeds {validation_seeds(a.episodes)[0]}...)\n")
        print("| H [steps] | k [iterations] | S | ms per decision (mean / median) | iterations used |")
        print("|---|---|---|---|---|")
        for r in measure(env_id, grid, a.episodes):
            print(f"| {r['H']} | {r['k']} | {r['S_mean']:.4f} ± {r['S_std']:.4f} | {r['ms_mean']:.1f} / "
                  f"{r['ms_median']:.1f} | {r['iters']:.1f} |", flush=True)
        print()


if __name__ == "__main__":
    main()
