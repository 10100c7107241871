"""Statistics over the whole suite (issue 27, item 5): rliable's aggregate IQM of S over every (id, training seed,
episode) with its stratified-bootstrap interval, performance profiles, and the probability of improvement of each
agent over each classical controller (the ``tune`` extra).

    python -m training.suite [--dir docs/benchmark] [--offline-dir docs/offline] [--out docs/benchmark]

reads the per-episode scores ``<dir>/<env_id>_episodes.csv`` that :mod:`training.benchmark` writes for every id
(columns ``env_id, algo, seed, episode, S``; one row per controller or training seed and evaluation episode), and
those of the offline baselines, ``<offline-dir>/<env_id>_episodes.csv`` (:mod:`training.offline`, the same
columns and episodes; their group ``offline``: the behaviour policy, BC, TD3+BC and the distilled MPC, the MPC
expert's and the classical controllers' rows left out as the benchmark's score the same episodes), and writes
``<out>/suite.md``, ``<out>/suite.csv`` and the figure ``<out>/suite.png``, with each algorithm's group
(classical, online, offline).

The scores follow rliable (Agarwal et al., 2021): S is already normalised per episode (0 passive, 1 the
clairvoyant optimum), so the episodes of every id are the *tasks* of rliable, a matrix (runs, tasks) per
algorithm with the training seeds as runs (a classical controller is one deterministic run). The IQM pools every
entry; the bootstrap resamples the runs within each task (stratified), 50,000 times from a generator seeded with
0. The probability of improvement P(X > Y) is, per task, the Mann-Whitney probability that a run of X scores above
a run of Y (ties half), averaged over the tasks; an id missing from one of the two is left out of their pair. Its
interval resamples the runs of X and of Y independently within each task (rliable's stratified independent
bootstrap), as many times, vectorised here (:func:`improvement_samples`).
"""

from __future__ import annotations

import argparse
import csv
import math
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fracdamp_env.util.extras import require_extra

from .hyperparameters import CLASSICAL
from .iqm import IQM_REPS

PROFILE_TAUS = np.linspace(0.0, 1.0, 41)
"""The thresholds tau of the performance profiles: the fraction of (run, task) scores with S > tau."""


GROUPS = ("classical", "online", "offline")
"""The groups of the suite's table and figure: the classical controllers (:data:`CLASSICAL`), the online agents
of :mod:`training.benchmark` and the offline baselines of :mod:`training.offline`."""
OFFLINE_LEFT_OUT = ("mpc (expert)", *CLASSICAL)
"""Offline rows not pooled: the expert MPC is the benchmark's ``mpc`` on the same episodes, and the classical
controllers the offline evaluation scores (the passive one, for S) are the benchmark's rows."""


def read_episode_scores(folder: str | Path, group: str | None = None) -> list[dict[str, Any]]:
    """The rows of every ``<folder>/*_episodes.csv`` (env_id, algo, seed, episode, S), S as float, seed as str,
    and each row's ``group`` (:data:`GROUPS`): ``group`` where given (then the algorithms of
    :data:`OFFLINE_LEFT_OUT` are left out when it is ``offline``), else classical or online."""
    if group is not None and group not in GROUPS:
        raise ValueError(f"'group' must be one of {GROUPS} or None, got {group!r}")
    rows: list[dict[str, Any]] = []
    for path in sorted(Path(folder).glob("*_episodes.csv")):
        with path.open() as f:
            for r in csv.DictReader(f):
                if group == "offline" and r["algo"] in OFFLINE_LEFT_OUT:
                    continue
                g = group or ("classical" if r["algo"] in CLASSICAL else "online")
                rows.append({"env_id": r["env_id"], "algo": r["algo"], "seed": r["seed"],
                             "episode": int(r["episode"]), "S": float(r["S"]), "group": g})
    return rows


def score_matrices(rows: list[dict[str, Any]]) -> tuple[dict[str, np.ndarray], dict[str, list[tuple[str, int]]]]:
    """Per algorithm, the (runs, tasks) matrix of S and the (env_id, episode) of each task column.

    An algorithm's runs are its training seeds (one run for a classical controller); its tasks are the
    (env_id, episode) pairs it was scored on, in sorted order. Every run must have scored every task
    (ValueError otherwise), so that the rows of the matrix are complete."""
    by_algo: dict[str, dict[str, dict[tuple[str, int], float]]] = {}
    for r in rows:
        if not math.isfinite(r["S"]):
            raise ValueError(f"S of {r['algo']!r} seed {r['seed']!r} on {r['env_id']} episode {r['episode']} is "
                             f"not finite: {r['S']!r}")
        by_algo.setdefault(r["algo"], {}).setdefault(str(r["seed"]), {})[(r["env_id"], r["episode"])] = r["S"]
    mats: dict[str, np.ndarray] = {}
    tasks: dict[str, list[tuple[str, int]]] = {}
    for algo, runs in by_algo.items():
        cols = sorted(set().union(*[set(d) for d in runs.values()]))
        for seed, d in runs.items():
            if set(d) != set(cols):
                raise ValueError(f"run {seed!r} of {algo!r} lacks the tasks {sorted(set(cols) - set(d))[:3]!r}")
        mats[algo] = np.array([[runs[s][c] for c in cols] for s in sorted(runs)])
        tasks[algo] = cols
    return mats, tasks


def _seeded(fn: Any) -> Any:
    """``fn()`` with numpy's global generator seeded with 0 (rliable 1.2 draws its bootstrap indices there) and
    put back afterwards; arch's FutureWarning about ``random_state`` silenced."""
    state = np.random.get_state()
    try:
        np.random.seed(0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            return fn()
    finally:
        np.random.set_state(state)


def improvement_samples(x: np.ndarray, y: np.ndarray, reps: int, seed: int = 0) -> np.ndarray:
    """``reps`` bootstrap replicates of the probability of improvement P(X > Y) of the (runs, tasks) matrices
    ``x`` and ``y`` (same tasks, any numbers of runs), vectorised.

    The resampling is rliable's ``StratifiedIndependentBootstrap``: in every replicate the runs of ``x`` and,
    independently, those of ``y`` are drawn with replacement within each task; the statistic is rliable's
    ``probability_of_improvement``, per task the Mann-Whitney fraction of (run of X, run of Y) pairs with X above
    (ties half), averaged over the tasks. rliable evaluates it with one scipy call per task and replicate (about
    85 ms per replicate on 120 tasks here, 45 min for the suite's 16 pairs at 2000 replicates); this draws every
    replicate's indices at once from ``numpy.random.default_rng(seed)`` and compares the arrays directly, so the
    replicates are not rliable's random numbers but have the same distribution (``tests/training/test_suite.py``)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim != 2 or y.ndim != 2 or x.shape[1] != y.shape[1] or x.size == 0 or y.size == 0:
        raise ValueError(f"'x' and 'y' must be (runs, tasks) matrices with the same tasks, got {x.shape} and {y.shape}")
    if int(reps) < 1:
        raise ValueError(f"'reps' must be >= 1, got {reps!r}")
    rng = np.random.default_rng(seed)
    (n_x, n_tasks), n_y = x.shape, y.shape[0]
    cols = np.arange(n_tasks)
    out = np.empty(int(reps))
    chunk = max(1, 4_000_000 // (n_x * n_y * n_tasks))
    for start in range(0, int(reps), chunk):
        r = min(chunk, int(reps) - start)
        xb = x[rng.integers(n_x, size=(r, n_x, n_tasks)), cols]  # (r, runs of X, tasks)
        yb = y[rng.integers(n_y, size=(r, n_y, n_tasks)), cols]
        d = xb[:, :, None, :] - yb[:, None, :, :]
        out[start:start + r] = ((d > 0) + 0.5 * (d == 0)).mean(axis=(1, 2, 3))
    return out


def improvement_interval(x: np.ndarray, y: np.ndarray, reps: int, size: float = 0.95) -> tuple[float, float]:
    """The percentile interval (rliable's default method) of :func:`improvement_samples` of coverage ``size``."""
    s = improvement_samples(x, y, reps)
    low, high = np.percentile(s, [50.0 * (1.0 - size), 50.0 * (1.0 + size)])
    return float(low), float(high)


def suite_statistics(rows: list[dict[str, Any]], reps: int = IQM_REPS) -> dict[str, Any]:
    """The suite's statistics from the per-episode scores ``rows`` (see the module docstring).

    Returns ``{"iqm": {algo: (IQM, low, high)}, "profiles": {algo: (fractions, low, high)} over
    :data:`PROFILE_TAUS`, "improvement": {(agent, classical): (P, low, high)}, "tasks": {algo: n_tasks},
    "runs": {algo: n_runs}, "ids": {algo: [env ids]}, "groups": {algo: group}}``, the algorithms ordered by
    group (:data:`GROUPS`; a row without ``group`` is classical or online by its name); the agents are the
    algorithms not in :data:`training.hyperparameters.CLASSICAL`. An algorithm in two groups is refused."""
    require_extra("tune", "training.suite (rliable)")
    from rliable import library as rly
    from rliable import metrics
    groups: dict[str, str] = {}
    for r in rows:
        g = r.get("group") or ("classical" if r["algo"] in CLASSICAL else "online")
        if groups.setdefault(r["algo"], g) != g:
            raise ValueError(f"algorithm {r['algo']!r} is in the groups {groups[r['algo']]!r} and {g!r}: rename one")
    mats, tasks = score_matrices(rows)
    order = sorted(mats, key=lambda a: GROUPS.index(groups[a]))  # (stable: each group keeps its order)
    mats = {a: mats[a] for a in order}
    out: dict[str, Any] = {"groups": {a: groups[a] for a in order}, "iqm": {}, "profiles": {}, "improvement": {},
                           "tasks": {a: m.shape[1] for a, m in mats.items()},
                           "runs": {a: m.shape[0] for a, m in mats.items()},
                           "ids": {a: sorted({t[0] for t in tasks[a]}) for a in mats}}
    for algo, m in mats.items():
        point, ci = _seeded(lambda m=m, algo=algo: rly.get_interval_estimates(
            {algo: m}, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=int(reps),
            random_state=np.random.RandomState(0)))
        out["iqm"][algo] = (float(point[algo][0]), float(ci[algo][0, 0]), float(ci[algo][1, 0]))
        prof, prof_ci = _seeded(lambda m=m, algo=algo: rly.create_performance_profile(
            {algo: m}, PROFILE_TAUS, reps=min(int(reps), 2000)))
        out["profiles"][algo] = (prof[algo], prof_ci[algo][0], prof_ci[algo][1])
    agents = [a for a in mats if a not in CLASSICAL]
    for agent in agents:
        for ref in (c for c in CLASSICAL if c in mats and c not in ("passive", "optimal")):
            common = sorted(set(tasks[agent]) & set(tasks[ref]))
            if not common:
                continue
            x = mats[agent][:, [tasks[agent].index(t) for t in common]]
            y = mats[ref][:, [tasks[ref].index(t) for t in common]]
            point = float(metrics.probability_of_improvement(x, y))
            low, high = improvement_interval(x, y, reps=int(reps))
            out["improvement"][(agent, ref)] = (point, low, high)
    return out


def write_suite(stats: dict[str, Any], out: str | Path) -> dict[str, Path]:
    """``<out>/suite.md`` (the tables), ``suite.csv`` (IQM rows) and ``suite.png`` (IQM intervals and performance
    profiles, rliable's plots)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    algos = list(stats["iqm"])
    lines = ["# The suite: statistics over every task", "",
             "rliable over every (id, training seed, evaluation episode): S per episode (0 passive, 1 the clairvoyant "
             "optimum), the IQM with its 95 % stratified-bootstrap interval (runs resampled within each task, 50,000 "
             "times), and the probability that a run of the agent scores above the classical controller's on a task, "
             "averaged over the tasks both were scored on, with its interval from the runs of both resampled "
             "independently within each task, as many times (`python -m training.suite`).", "",
             "A classical controller is one deterministic run, so its interval has no width: the intervals are "
             "the spread over training seeds, not over episodes. An algorithm scored on fewer ids (the `ids` "
             "column) is pooled over other tasks than the rest; compare it through P(agent > controller), which "
             "uses only the tasks both have.", "",
             "The group `offline` holds the baselines trained on the Minari datasets (`python -m training.offline`, "
             "[docs/datasets.md](../datasets.md)): `medium (behaviour)` is the policy that collected their `medium` "
             "dataset, `distill` the distilled MPC.", "",
             "| controller | group | IQM of S | 95 % interval | runs | tasks (episodes) | ids |",
             "|---|---|---|---|---|---|---|"]
    groups = stats.get("groups", {})
    for a in algos:
        p, lo, hi = stats["iqm"][a]
        lines.append(f"| {a} | {groups.get(a, '')} | {p:.3f} | [{lo:.3f}, {hi:.3f}] | {stats['runs'][a]} | "
                     f"{stats['tasks'][a]} | {len(stats['ids'][a])} |")
    if stats["improvement"]:
        lines += ["", "| P(agent > controller) | value | 95 % interval |", "|---|---|---|"]
        for (agent, ref), (p, lo, hi) in stats["improvement"].items():
            lines.append(f"| {agent} > {ref} | {p:.3f} | [{lo:.3f}, {hi:.3f}] |")
    paths = {"markdown": out / "suite.md", "csv": out / "suite.csv", "png": out / "suite.png"}
    paths["markdown"].write_text("\n".join(lines) + "\n")
    with paths["csv"].open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["algo", "group", "S_IQM", "S_IQM_low", "S_IQM_high", "runs", "tasks"])
        for a in algos:
            w.writerow([a, groups.get(a, ""), *stats["iqm"][a], stats["runs"][a], stats["tasks"][a]])
    _plot(stats, paths["png"])
    return paths


def _plot(stats: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    algos = [a for a in stats["iqm"] if a != "passive"]
    groups = stats.get("groups", {})
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 0.45 * len(algos) + 2.2))
    # the axis starts at 0.5 where every interval but a few lies above it; the few are marked at its left edge
    left = 0.5 if sum(stats["iqm"][a][1] >= 0.5 for a in algos) > len(algos) / 2 else None
    for k, a in enumerate(algos):
        p, lo, hi = stats["iqm"][a]
        if left is not None and lo < left:
            ax1.annotate(f"IQM {p:.3f}, off the axis", (left, k), xytext=(8, -3), textcoords="offset points",
                         fontsize=8)
            ax1.plot([left], [k], "k<", ms=6)
            continue
        ax1.plot([lo, hi], [k, k], lw=6, alpha=0.5)
        ax1.plot([p], [k], "k|", ms=14)
        if k and groups.get(a) != groups.get(algos[k - 1]):  # (a rule between the groups)
            ax1.axhline(k - 0.5, color="0.6", lw=0.8)
    ax1.set_yticks(range(len(algos)), [f"{a} ({groups[a]})" if a in groups else a for a in algos])
    ax1.invert_yaxis()
    if left is not None:
        ax1.set_xlim(left, 1.02)
    ax1.set_xlabel("IQM of S over every id, seed and episode (95 % CI)")
    for a in algos:
        frac, lo, hi = stats["profiles"][a]
        ax2.plot(PROFILE_TAUS, frac, label=a, ls="--" if groups.get(a) == "offline" else "-")
        ax2.fill_between(PROFILE_TAUS, lo, hi, alpha=0.15)
    ax2.set_xlabel("tau")
    ax2.set_ylabel("fraction of scores with S > tau")
    ax2.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> dict[str, Path]:
    """The command line of the module docstring."""
    p = argparse.ArgumentParser(prog="python -m training.suite", description=__doc__.split("\n\n")[0])
    p.add_argument("--dir", default="docs/benchmark", help="folder of the <env_id>_episodes.csv files")
    p.add_argument("--offline-dir", default="docs/offline",
                   help="folder of the offline baselines' <env_id>_episodes.csv (the group offline; '' for none)")
    p.add_argument("--out", default=None, help="output folder (default: --dir)")
    a = p.parse_args(argv)
    rows = read_episode_scores(a.dir)
    if not rows:
        p.error(f"no *_episodes.csv in {a.dir!r}: run python -m training.benchmark first")
    if a.offline_dir:
        rows += read_episode_scores(a.offline_dir, group="offline")
    paths = write_suite(suite_statistics(rows), a.out or a.dir)
    print(paths["markdown"].read_text())
    return paths


if __name__ == "__main__":
    main()
