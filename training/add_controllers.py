"""Add controller rows (FOPID, MPC) to the benchmark tables without retraining or touching existing rows.

    python -m training.add_controllers [--env all] [--controllers fopid mpc] [--out docs/benchmark]

For every id it evaluates the benchmark's classical controllers plus the new ones on the 20
evaluation episodes (seeds 0..19, :func:`training.evaluate.evaluate`), checks that every
existing classical row of ``<out>/<id>.csv`` is reproduced (to 1e-9 relative, RuntimeError if not: then
the new rows would not be comparable; the tables were written by an earlier build, whose episode costs
differ from today's in the last few bits), and inserts the new rows, in the format of
:func:`training.benchmark.write_table` (return and S as mean ± std over the episodes), into
``<id>.md`` and ``<id>.csv`` after the row named in :data:`AFTER` (FOPID after PD, MPC after
LQR). No existing line changes. It then redraws ``<id>_trajectories.png`` (episode 0) with the
classical controllers, the new ones and the shipped agents of ``agents/pretrained/`` (the best
seed of each algorithm, i.e. the agents the benchmark draws), and returns per id the
evaluation result, the FOPID tuning and the MPC's settings and wall-clock per decision.
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

from .evaluate import EvaluationResult, evaluate, rollout
from .hyperparameters import EVAL_SEED

BASE = ("passive", "pd", "lqr", "optimal")
AFTER = {"fopid": "pd", "mpc": "lqr"}
AGENTS = ("sac", "td3", "ppo")


def _md_row(label: str, r: dict[str, Any]) -> str:
    """A classical row of the benchmark table (as ``training.benchmark.write_table`` writes it)."""
    return (f"| {label} | {r['return_mean']:.4f} ± {r['return_std']:.4f} | {r['S_mean']:.3f} ± {r['S_std']:.3f} "
            "|  |  |  |  |  |")


def _csv_row(label: str, env_id: str, r: dict[str, Any]) -> dict[str, Any]:
    return {"algo": label, "env_id": env_id, "return_mean": r["return_mean"], "return_std": r["return_std"],
            "S_mean": r["S_mean"], "S_std": r["S_std"]}


def _insert(lines: list[str], key, new: dict[str, str]) -> list[str]:
    """``lines`` with new[label] inserted after the line whose key is AFTER[label] (replacing an old one)."""
    names = set(new)
    out = [ln for ln in lines if key(ln) not in names]
    for label, text in new.items():
        anchor = AFTER.get(label, "optimal")
        i = next(k for k, ln in enumerate(out) if key(ln) == anchor)
        while i + 1 < len(out) and key(out[i + 1]) in names and list(new).index(key(out[i + 1])) < list(
                new).index(label):
            i += 1
        out.insert(i + 1, text)
    return out


def update_tables(out: Path, env_id: str, res: EvaluationResult, labels: tuple[str, ...]) -> float:
    """Check the existing classical rows, then insert the rows of ``labels`` into ``<id>.md`` and ``.csv``.

    Returns the largest relative difference between the existing classical rows and today's evaluation.
    """
    csv_path, md_path = out / f"{env_id}.csv", out / f"{env_id}.md"
    text = csv_path.read_bytes().decode()  # keep its CRLF line ends
    rows = list(csv.DictReader(io.StringIO(text)))
    summ = {r["controller"]: r for r in res.summary}
    worst = 0.0
    for r in rows:
        if r["algo"] in BASE:
            for col in ("return_mean", "return_std", "S_mean", "S_std"):
                old, now = float(r[col]), float(summ[r["algo"]][col])
                rel = abs(now - old) / max(abs(old), 1e-6)  # std 0 may come back as 3e-17
                if rel > 1e-9:
                    raise RuntimeError(f"{env_id}: {r['algo']} {col} is {now!r} now, {old!r} in {csv_path}")
                worst = max(worst, rel)
    fields = list(rows[0].keys())
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, restval="", lineterminator="\r\n")
    new_csv = {}
    for lab in labels:
        buf.seek(0)
        buf.truncate()
        w.writerow(_csv_row(lab, env_id, summ[lab]))
        new_csv[lab] = buf.getvalue()
    csv_lines = text.splitlines(keepends=True)
    csv_path.write_bytes("".join(_insert(csv_lines, lambda ln: ln.split(",", 1)[0], new_csv)).encode())
    md_lines = md_path.read_text().split("\n")

    def md_key(ln: str) -> str:
        return ln.split("|")[1].strip() if ln.startswith("| ") and ln.count("|") == 9 else ""

    md_path.write_text("\n".join(_insert(md_lines, md_key, {lab: _md_row(lab, summ[lab]) for lab in labels})))
    return worst


def redraw_trajectories(out: Path, env_id: str, labels: tuple[str, ...]) -> None:
    """``<id>_trajectories.png``: episode 0 of the classical controllers, ``labels`` and the shipped agents."""
    from agents import make_controller
    from agents.pretrained import PRETRAINED_DIR, available, load_pretrained

    from .report import plot_trajectories

    records = []
    env = gym.make(env_id)
    order = [c for c in ("passive", "pd", "fopid", "lqr", "mpc", "optimal") if c in BASE or c in labels]
    for lab in order:
        records.append(rollout(env, lab, make_controller(lab, env), 0, EVAL_SEED))
    env.close()
    for algo in AGENTS:
        if (algo, env_id) not in available():
            continue
        meta = yaml.safe_load((PRETRAINED_DIR / f"{algo}_{env_id}.yml").read_text())
        env = gym.make(env_id, **(meta.get("env_kwargs") or {}))
        records.append(rollout(env, algo, load_pretrained(algo, env_id), 0, EVAL_SEED))
        env.close()
    plot_trajectories(env_id, records, [r.controller for r in records], out / f"{env_id}_trajectories.png")


def add_controllers(env_id: str, labels: tuple[str, ...] = ("fopid", "mpc"), out: str | Path = "docs/benchmark",
                    *, figure: bool = True) -> dict[str, Any]:
    """Evaluate, check, insert the rows and redraw the figure of one id; returns the numbers behind them."""
    from agents import make_controller

    out = Path(out)
    env = gym.make(env_id)
    ctrls = [(lab, make_controller(lab, env)) for lab in (*BASE[:2], *labels, *BASE[2:]) if lab != "optimal"]
    res = evaluate(env_id, ctrls, n_episodes=20, seed=EVAL_SEED, out_dir=None, plot=False, progress=False,
                   verbose=False)
    info: dict[str, Any] = {"result": res, "existing_rows_max_rel_diff": update_tables(out, env_id, res, labels)}
    if figure:
        redraw_trajectories(out, env_id, labels)
    for lab, c in ctrls:
        if hasattr(c, "tuning") and lab == "fopid":
            info["fopid"] = c.tuning
        if hasattr(c, "settings"):
            ms = 1e3 * np.array(c.decision_times)
            info["mpc"] = {**c.settings(), "ms_median": float(np.median(ms)), "ms_max": float(ms.max()),
                           "decisions": int(ms.size), "iters_mean": float(np.mean(c.n_iters))}
    return info


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point (see the module docstring)."""
    from fracdamp_env.envs import ENV_IDS

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", nargs="+", default=["all"])
    ap.add_argument("--controllers", nargs="+", default=["fopid", "mpc"])
    ap.add_argument("--out", default="docs/benchmark")
    ap.add_argument("--no-figure", action="store_true")
    a = ap.parse_args(argv)
    for env_id in (list(ENV_IDS) if a.env == ["all"] else a.env):
        info = add_controllers(env_id, tuple(a.controllers), a.out, figure=not a.no_figure)
        res = info.pop("result")
        print(f"{env_id}: wall {res.wall_time:.1f} s")
        for r in res.summary:
            print(f"  {r['controller']}: J {r['J_mean']:.6g} S {r['S_mean']:.4f} ± {r['S_std']:.4f}")
        for k, v in info.items():
            print(f"  {k}: {v}", flush=True)


if __name__ == "__main__":
    main()
