"""What :mod:`training.tune` writes: the best entry as an RL-Zoo yml, the trials table (md, csv) and the
plot of the search with Optuna's parameter importances."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .hyperparameters import SEARCH_SEED
from .spaces import apply_point, decode, optuna_distributions

STATUSES = ("completed", "pruned", "failed", "interrupted")
"""The states a trial ends in, in the order the trials table ranks them."""


def _importances(rows: list[dict[str, Any]], space: dict[str, dict[str, Any]]) -> dict[str, float]:
    """Optuna's PED-ANOVA importances of the parameters, on the score at the first report (the first rung,
    which every trial that did not fail reached, pruned or not: one budget for all). Empty when too few."""
    done = [{**r, "score": r["history"][0][1]} for r in rows
            if r["status"] != "failed" and r["history"] and math.isfinite(r["history"][0][1])]
    if len(done) < 3:
        return {}
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    dists = optuna_distributions(space)
    study = optuna.create_study(direction="maximize")
    for r in done:
        params = {k: v for k, v in r["config"].items() if k in dists}
        study.add_trial(optuna.trial.create_trial(params=params, distributions={k: dists[k] for k in params},
                                                  value=r["score"]))
    try:
        # PED-ANOVA (Watanabe et al. 2023): numpy only, where fANOVA would need scikit-learn; "good" trials are
        # the best quarter.
        ev = optuna.importance.PedAnovaImportanceEvaluator(target_quantile=0.25)
        return {k: float(v) for k, v in optuna.importance.get_param_importances(study, evaluator=ev).items()}
    except (RuntimeError, ValueError, ZeroDivisionError):  # e.g. every completed trial with the same score
        return {}


def write_outputs(out: Path, algo: str, env_id: str, rows: list[dict[str, Any]], base: dict[str, Any],
                  space: dict[str, dict[str, Any]], budget: int, command: str, reports: int) -> dict[str, Path]:
    """The best entry as RL-Zoo yml, the trials table (md, csv) and the search figure; returns the paths."""
    stem = f"{algo}_{env_id}"
    paths = {"csv": out / f"trials_{stem}.csv", "md": out / f"trials_{stem}.md", "png": out / f"search_{stem}.png"}
    ranked = sorted(rows, key=lambda r: (STATUSES.index(r["status"]), -(r["score"] if math.isfinite(r["score"])
                                                                         else -math.inf)))
    with paths["csv"].open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["trial", "status", "score", "timesteps", "wall_clock_s", "error", "config"])
        w.writeheader()
        for r in ranked:
            w.writerow({**{k: r[k] for k in ("trial", "status", "timesteps", "wall_clock_s", "error")},
                        "score": round(r["score"], 5), "config": json.dumps(r["config"], sort_keys=True)})
    counts = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    imp = _importances(rows, space)
    lines = [f"**Search: {algo} on {env_id}**, {len(rows)} trials ({counts['completed']} completed, "
             f"{counts['pruned']} pruned, {counts['failed']} failed, {counts['interrupted']} interrupted), budget "
             f"{budget} steps. Score: S on the search "
             f"episodes (seeds {SEARCH_SEED}...), disjoint from the evaluation seeds 0..19; completed first, best "
             "first.",
             "", "| trial | status | S | timesteps | wall-clock [s] | configuration | error |",
             "|---|---|---|---|---|---|---|"]
    for r in ranked:
        cfg = ", ".join(f"{k}={v}" for k, v in sorted(r["config"].items()))
        s = f"{r['score']:.4f}" if math.isfinite(r["score"]) else ""
        lines.append(f"| {r['trial']} | {r['status']} | {s} | {r['timesteps']} | {r['wall_clock_s']} | {cfg} "
                     f"| {r['error']} |")
    if imp:
        lines += ["", f"Parameter importances (Optuna PED-ANOVA on S at the first report, {budget // reports} steps, "
                  "of every trial that did not fail; the best quarter as good): "
                  + ", ".join(f"{k} {v:.2f}" for k, v in imp.items())]
    best = next((r for r in ranked if r["status"] == "completed" and math.isfinite(r["score"])), None)
    if best is not None:
        entry = apply_point(base, decode(best["config"], space))
        entry["n_timesteps"] = int(budget)
        paths["yml"] = out / f"best_{stem}.yml"
        head = (f"# Best of {len(rows)} trials of `{command}`: S = {best['score']:.4f} on the search episodes "
                f"{SEARCH_SEED}.. at {budget} steps (trial {best['trial']}).\n# An RL-Zoo entry: python -m "
                f"training.train --algo {algo} --env {env_id} --conf-file {paths['yml'].name}\n")
        paths["yml"].write_text(head + yaml.safe_dump({env_id: entry}, sort_keys=False))
        lines += ["", f"Best: trial {best['trial']}, S = {best['score']:.4f}; entry in `{paths['yml'].name}`."]
    lines += ["", "Command:", "", f"    {command}"]
    paths["md"].write_text("\n".join(lines) + "\n")
    _plot(paths["png"], algo, env_id, rows, imp)
    return paths


def _plot(path: Path, algo: str, env_id: str, rows: list[dict[str, Any]], imp: dict[str, float]) -> None:
    """Left: every report's score against the time since the first report, one line per trial; right: importances."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), dpi=90, gridspec_kw={"width_ratios": [3, 2]})
    firsts = [r["history"][0][0] for r in rows if r["history"]]
    t0 = min(firsts) if firsts else 0.0
    colors = {"completed": "tab:blue", "pruned": "tab:gray", "failed": "tab:red", "interrupted": "tab:orange"}
    for r in rows:
        if r["history"]:
            t, s = zip(*r["history"], strict=True)
            axes[0].plot((np.array(t) - t0) / 60, np.clip(s, -1, None), "-o", ms=3, color=colors[r["status"]],
                         alpha=0.8)
    for status, c in colors.items():
        axes[0].plot([], [], color=c, label=f"{status} ({sum(r['status'] == status for r in rows)})")
    axes[0].set_xlabel("time since the first report of the search [min]")
    axes[0].set_ylabel("S on the search episodes (clipped at -1)")
    axes[0].set_title(f"{algo} on {env_id}: every trial's reports")
    axes[0].legend(fontsize=8, loc="lower right")
    axes[0].grid(alpha=0.3)
    if imp:
        names = list(imp)[::-1]
        axes[1].barh(names, [imp[n] for n in names])
        axes[1].set_title("importance for S at the first report (PED-ANOVA)", fontsize=9)
    else:
        axes[1].text(0.5, 0.5, "too few trials\nfor importances", ha="center", va="center")
        axes[1].set_axis_off()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
