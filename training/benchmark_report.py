"""What :mod:`training.benchmark` writes: the tables (``<env_id>.md``/``.csv``), the per-episode scores, the
learning curves and the trajectories (see its module docstring for the files)."""

from __future__ import annotations

import csv
import os
import platform
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from .hyperparameters import CLASSICAL, EVAL_SEED, HELDOUT_SEED, VALIDATION_SEED_BASE, validation_seeds
from .iqm import IQM_REPS

REFERENCES = ("passive", "pd", "lqr", "optimal")
"""The learning curves' reference lines (:func:`validation_references`)."""

SELECTION = "the best mean S on the validation episodes"
"""How the benchmark chooses the shipped seed of each algorithm (:func:`training.benchmark.select_seed`)."""


def summary_row(summary: list[dict[str, Any]], label: str) -> dict[str, Any]:
    """The row of controller ``label`` in an evaluation summary (:attr:`training.evaluate.EvalResult.summary`)."""
    return next(r for r in summary if r["controller"] == label)


def run_label_parts(label: str) -> tuple[str, str]:
    """The (algorithm, training seed) of an evaluation label: ``"sac-s2"`` gives ("sac", "2"); a classical
    controller or any label without a trailing ``-s<digits>`` gives (label, "")."""
    algo, sep, seed = label.rpartition("-s")
    if label in CLASSICAL or not sep or not algo or not seed.isdigit():
        return label, ""
    return algo, seed


def write_episode_scores(out: Path, env_id: str, episodes: list[dict[str, Any]]) -> Path:
    """``<out>/<env_id>_episodes.csv``: env_id, algo, seed, episode, S of every classical controller (seed empty)
    and every training seed of every algorithm on the table episodes (:func:`run_label_parts`), what
    :mod:`training.suite` pools."""
    path = out / f"{env_id}_episodes.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["env_id", "algo", "seed", "episode", "S"])
        for e in episodes:
            algo, seed = run_label_parts(e["controller"])
            w.writerow([env_id, algo, seed, e["episode"], repr(float(e["S"]))])
    return path


def structural_rows(summary: list[dict[str, Any]], runs: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """The seismic task's structural criteria per classical controller and per algorithm (mean over its seeds of
    each seed's mean over the episodes); empty for the other tasks."""
    from .report import STRUCTURAL

    if not summary or "peak_acc_rel_mean" not in summary[0]:
        return []
    out = [{"algo": lab, **{k: summary_row(summary, lab)[f"{k}_mean"] for k in STRUCTURAL}} for lab in CLASSICAL]
    for algo, rs in runs.items():
        out.append({"algo": algo, **{k: float(np.mean([summary_row(summary, f"{algo}-s{r['seed']}")[f"{k}_mean"]
                                                       for r in rs])) for k in STRUCTURAL}})
    return out


def deterministic_task(env_id: str, env_kwargs: dict | None = None) -> bool:
    """True if every seed gives ``env_id`` the same episode: the same solver state and parameters after
    ``reset(seed=0)`` and ``reset(seed=1)``, and no observation noise (e.g. the impulse task, which starts at rest)."""
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        u = env.unwrapped
        if u.config.sensors.noise_std > 0.0:
            return False
        env.reset(seed=0)
        s0, p0 = u.solver.get_state(), u.solver.params.copy()
        env.reset(seed=1)
        return bool(np.array_equal(s0, u.solver.get_state()) and np.array_equal(p0, u.solver.params))
    finally:
        env.close()


def write_table(out: Path, env_id: str, rows: list[dict[str, Any]], best: dict[str, dict[str, Any]],
                heldout: dict[str, dict[str, float]], episodes: int, check: dict[str, float],
                structural: list[dict[str, Any]] | None = None) -> None:
    """``<out>/<env_id>.md`` and ``.csv``: the table ``rows`` (return and S, per-seed S, IQM), the shipped agents
    ``best`` on the validation, table and ``heldout`` episodes, the seismic task's ``structural`` criteria and the
    optimal control's convergence ``check``; the markdown is printed too."""
    one = deterministic_task(env_id)
    what = (f"one deterministic episode (every seed gives the same start and the plant has no noise), scored as "
            f"the {episodes} evaluation episodes (seeds {EVAL_SEED}..{EVAL_SEED + episodes - 1})" if one else
            f"{episodes} evaluation episodes (seeds {EVAL_SEED}..{EVAL_SEED + episodes - 1})")
    lines = [f"**{env_id}** — {what}, "
             f"{platform.machine()} with {len(os.sched_getaffinity(0))} CPU cores, no GPU. RL rows: mean ± std over "
             "training seeds of each seed's mean over the episodes; classical rows: mean ± std over episodes.", "",
             "IQM of S: interquartile mean of the per-episode S of every (seed, episode), 95 % stratified-bootstrap "
             f"interval (rliable, {IQM_REPS} replications; seeds resampled within each episode).", "",
             "| algo | return | S | IQM of S [95 % CI] | S per seed | timesteps | wall-clock [s] | seeds |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        wall = f"{r['wall_clock_s']:.0f}" if r["wall_clock_s"] != "" else ""
        iqm = f"{r['S_IQM']:.3f} [{r['S_IQM_low']:.3f}, {r['S_IQM_high']:.3f}]" if r["S_IQM"] != "" else ""
        lines.append(f"| {r['algo']} | {r['return_mean']:.4f} ± {r['return_std']:.4f} "
                     f"| {r['S_mean']:.3f} ± {r['S_std']:.3f} | {iqm} | {r['S_per_seed']} | {r['timesteps']} | {wall} "
                     f"| {r['seeds']} |")
    held = (f"the seeds {HELDOUT_SEED}..{HELDOUT_SEED + episodes - 1}, which give that same episode again: the task "
            "has no unseen episodes, so the column repeats the table" if one else
            f"{episodes} held-out episodes (seeds {HELDOUT_SEED}..{HELDOUT_SEED + episodes - 1}), which no "
            "training, validation, search or selection used")
    val = f"seeds {VALIDATION_SEED_BASE}..{VALIDATION_SEED_BASE + episodes - 1}"
    lines += ["", f"Shipped agents: of each algorithm the seed with {SELECTION} ({episodes} episodes, {val}, "
              "the final models re-evaluated; the table's episodes take no part in the choice), on those, on the "
              f"table episodes and on {held}:", "",
              "| algo | seed | S, validation episodes | S, table episodes | S, held-out episodes | "
              "held-out − table |", "|---|---|---|---|---|---|"]
    for algo, b in best.items():
        h = heldout[algo]["S"]
        lines.append(f"| {algo} | {b['seed']} | {b['S_validation']:.3f} | {b['S']:.3f} | {h:.3f} "
                     f"| {h - b['S']:+.3f} |")
    if structural:
        lines += ["", "Structural criteria on the table episodes, each relative to the passive structure in the same "
                  "episode, then averaged (RL rows: mean over seeds); the optimum is clairvoyant:", "",
                  "| algo | peak drift / passive | RMS drift / passive | peak abs. acceleration / passive "
                  "| peak drift [m] | RMS drift [m] | peak abs. acceleration [m/s^2] | peak force [N] |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in structural:
            lines.append(f"| {r['algo']} | {r['peak_x_rel']:.3f} | {r['rms_x_rel']:.3f} | {r['peak_acc_rel']:.3f} "
                         f"| {r['peak_x']:.3f} | {r['rms_x']:.3f} | {r['peak_acc']:.3f} | {r['max_u']:.3f} |")
    if check:
        lines += ["", "Optimal-control convergence: " + ", ".join(f"{k} = {v:.3g}" for k, v in check.items())]
    (out / f"{env_id}.md").write_text("\n".join(lines) + "\n")
    with open(out / f"{env_id}.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[-1].keys()), extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    print("\n".join(lines))


def validation_references(env_id: str, env_kwargs: dict, n: int) -> dict[str, np.ndarray]:
    """Episode costs J of the classical controllers on the ``n`` validation episodes (seeds 10_000...)."""
    from .evaluate import evaluate

    seeds = validation_seeds(n)
    res = evaluate(env_id, list(REFERENCES), n_episodes=n, seed=seeds[0], env_kwargs=env_kwargs, out_dir=None,
                   plot=False, verbose=False, progress=False)
    return {c: res.costs(c) for c in REFERENCES}


def plot_curves(out: Path, env_id: str, runs: dict[str, list[dict[str, Any]]]) -> None:
    """S on the validation episodes against timesteps for every algorithm, PD and LQR as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4), dpi=90)
    ref = None
    for algo, rs in runs.items():
        curves = []
        for r in rs:
            e = np.load(r["dir"] / "evaluations.npz")
            if ref is None or ref["passive"].size != e["results"].shape[1]:
                ref = validation_references(env_id, r["info"]["env_kwargs"], e["results"].shape[1])
            jp, jo = ref["passive"], ref["optimal"]
            s = (jp - (-e["results"])) / (jp - jo)
            curves.append((e["timesteps"], s.mean(axis=1)))
        n = min(len(c[0]) for c in curves)
        ts = curves[0][0][:n]
        ys = np.array([c[1][:n] for c in curves])
        ax.plot(ts, ys.mean(0), label=f"{algo} ({len(rs)} seeds)")
        ax.fill_between(ts, ys.min(0), ys.max(0), alpha=0.2)
    if ref is not None:
        jp, jo = ref["passive"], ref["optimal"]
        for lab, style in (("pd", "--"), ("lqr", "-.")):
            ax.axhline(float(np.mean((jp - ref[lab]) / (jp - jo))), color="k", ls=style, lw=1, label=lab)
        ax.axhline(1.0, color="k", ls="-", lw=0.5, label="optimal")
    ax.set_ylim(max(-1.0, ax.get_ylim()[0]), 1.05)
    ax.set_xlabel("timesteps")
    ax.set_ylabel("S on the validation episodes")
    ax.set_title(env_id)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / f"{env_id}_learning_curves.png")
    plt.close(fig)


def plot_episode_trajectories(out: Path, env_id: str, best: dict[str, dict[str, Any]],
                              runs: dict[str, list[dict[str, Any]]], agent: Any) -> None:
    """x(t), q(t), u(t) of evaluation episode 0 for the classical controllers and the shipped agents."""
    import gymnasium as gym

    from .evaluate import build_controllers, rollout
    from .report import plot_trajectories

    records = []
    for algo, b in [("", None), *best.items()]:
        kw = b["info"]["env_kwargs"] if b else {}
        env = gym.make(env_id, **kw)
        ctrls = build_controllers(list(CLASSICAL), env) if b is None else {algo: agent(b)}
        for lab, c in ctrls.items():
            if hasattr(c, "bind") and b is not None:
                c.bind(env)
            records.append(rollout(env, lab, c, 0, EVAL_SEED))
        env.close()
    plot_trajectories(env_id, records, [r.controller for r in records], out / f"{env_id}_trajectories.png")
