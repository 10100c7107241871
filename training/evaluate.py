"""Evaluate controllers on a fixed, seeded set of episodes and rank them against the two references.

Usage::

    python -m training.evaluate                              # every registered id, 4 controllers, 20 episodes
    python -m training.evaluate --env FracVarOrderOscillator-v0 --controllers passive pd --episodes 5

Every controller runs the same episodes: episode i is ``env.reset(seed=seed + i)``
(seeds 0..19 by default; the PD tuning uses seeds from 1,000,000 on, and overlapping
seeds are refused). Per controller the harness reports mean +- std over episodes of

* return: sum of the env's rewards (termination penalties included);
* J: episode cost sum_n info["cost"] = -return without penalties (the ranking quantity);
* ISE, IAE, ITAE: sum_n dt x_{n+1}^2, sum_n dt |x_{n+1}|, sum_n dt t_{n+1} |x_{n+1}| (m^2 s, m s, m s^2);
* t_s: 2 % settling time, the first time after which |x| stays <= 0.02 A0 until the end
  of the episode, A0 = sqrt(x0^2 + (v0/omega_n)^2) the initial amplitude (the amplitude of
  the undamped oscillation with the initial energy); mean over the episodes that settle,
  with the count of those;
* peak |x| (m), RMS and max |u| (N) of the control force u = a max_force;
* on a seismic task, the structural-control criteria (:func:`structural_criteria`): peak and RMS
  relative displacement and peak absolute acceleration, each relative to the passive structure;
* S = (J_passive - J) / (J_passive - J_optimal): 0 for doing nothing, 1 for the
  per-episode optimum. S is computed per episode and averaged (mean +- std over
  episodes); "S of means" (ratio of mean costs) is given too. The two references are
  always run (added to the list when missing) so that S is defined.

For the optimal control it also reports the convergence evidence: the largest projected
gradient norm of the plans, the agreement of the plan's model cost with the env's cost,
and the largest relative spread of the local optima reached from its starting points
(zero and a seeded random sequence; the better one is used). Results go to ``out_dir/<env_id>/``: ``summary.md``,
``summary.csv`` (one row per controller), ``episodes.csv`` (one row per controller and
episode) and ``trajectories.png`` (x(t), q(t), u(t) of episode 0 for every controller).
"""

from __future__ import annotations

import argparse
import math
import numbers
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import fracdamp_env  # noqa: F401  (registers the ids)
from agents import make_controller
from agents.base import check_action
from fracdamp_env.util.validation import finite, seed_value
from training.metrics import (  # noqa: F401  (the criteria's names: public here too)
    SETTLING_FRACTION,
    absolute_acceleration,
    episode_metrics,
    settling_time,
    structural_criteria,
)
from training.report import report_markdown, summarise, write_outputs

DEFAULT_CONTROLLERS = ("passive", "pd", "lqr", "optimal")


def registered_ids() -> tuple[str, ...]:
    """The registered ids of this package (FracVarOrder*)."""
    from fracdamp_env.envs import ENV_IDS

    return tuple(ENV_IDS)


@dataclass
class EpisodeRecord:
    """One controller's rollout of one episode: arrays over the control instants t_0..t_N."""

    controller: str
    episode: int
    seed: int
    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    q: np.ndarray
    u: np.ndarray
    cost: float
    ret: float
    terminated: bool
    metrics: dict[str, float] = field(default_factory=dict)
    acc: np.ndarray | None = None  # the seismic task's absolute acceleration at t_1..t_N (m/s^2), else None
    ground: np.ndarray | None = None  # the seismic task's ground acceleration of each step (m/s^2), else None


@dataclass
class EvaluationResult:
    """What :func:`evaluate` computed and where it was written.

    Attributes:
        env_id, seeds: the env and the evaluation seeds.
        summary: one dict per controller (metric means and stds, ``settled`` count).
        episodes: one dict per (controller, episode) with every metric.
        optimal_check: convergence evidence of the optimal control (empty if not run).
        gains: tuned / designed gains per controller that has them.
        wall_time: seconds.
        paths: written files.
        markdown: the summary table.
    """

    env_id: str
    seeds: list[int]
    summary: list[dict[str, Any]]
    episodes: list[dict[str, Any]]
    optimal_check: dict[str, float]
    gains: dict[str, dict[str, float]]
    wall_time: float
    paths: dict[str, Path]
    markdown: str
    records: list[EpisodeRecord] = field(default_factory=list, repr=False)

    def costs(self, controller: str) -> np.ndarray:
        """Episode costs J of ``controller`` in episode order."""
        return np.array([e["J"] for e in self.episodes if e["controller"] == controller])


def _check_env_id(env_id: object) -> str:
    if not isinstance(env_id, str):
        raise TypeError(f"'env_id' must be a string, got {env_id!r} ({type(env_id).__name__})")
    if env_id not in gym.envs.registry:
        ours = ", ".join(registered_ids())
        raise ValueError(f"unknown env id {env_id!r}; this package registers: {ours}")
    return env_id


def _check_n_episodes(n: object) -> int:
    if isinstance(n, bool) or not isinstance(n, (numbers.Integral, np.integer)):
        raise TypeError(f"'n_episodes' must be an integer, got {n!r} ({type(n).__name__})")
    if int(n) < 1:
        raise ValueError(f"'n_episodes' must be >= 1, got {int(n)!r}")
    return int(n)


def _check_controller_names(controllers: object) -> None:
    """ValueError / TypeError for an unregistered name among ``controllers`` (before any is built or tuned)."""
    from agents import available_controllers

    items = [controllers] if isinstance(controllers, str) else (
        list(controllers) if not isinstance(controllers, Mapping) else [])
    for item in items:
        if isinstance(item, str) and item.lower() not in available_controllers():
            raise ValueError(f"unknown controller {item!r}; registered: {', '.join(available_controllers())}")


def build_controllers(controllers: object, env: Any, references: tuple[str, ...] = ("passive", "optimal")
                      ) -> dict[str, Any]:
    """Names -> made controllers; (label, controller) pairs and mappings are bound to ``env``; the
    ``references`` missing from them are added."""
    if isinstance(controllers, str):
        controllers = [controllers]
    items = list(controllers.items()) if isinstance(controllers, Mapping) else list(controllers)  # type: ignore[union-attr]
    if not items:
        raise ValueError("'controllers' must name at least one controller")
    out: dict[str, Any] = {}
    for item in items:
        if isinstance(item, str):
            label, ctrl = item, None
        elif isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str):
            label, ctrl = item
        else:
            raise TypeError(f"'controllers' entries must be names or (label, controller) pairs, got {item!r}")
        if label in out:
            raise ValueError(f"controller {label!r} is listed twice")
        if ctrl is None:
            ctrl = make_controller(label, env)
        elif not callable(getattr(ctrl, "predict", None)):
            raise TypeError(f"controller {label!r} has no predict(observation, ...) method")
        elif hasattr(ctrl, "bind"):
            ctrl.bind(env)
        out[label] = ctrl
    for ref in references:
        if ref not in out:
            out[ref] = make_controller(ref, env)
    return out


def rollout(env: Any, label: str, ctrl: Any, episode: int, seed: int) -> EpisodeRecord:
    """Run one episode of ``ctrl`` on ``env`` from ``reset(seed=seed)``, checking each action."""
    obs, _ = env.reset(seed=seed)
    if hasattr(ctrl, "reset"):
        ctrl.reset()
    u_env = env.unwrapped
    solver = u_env.solver
    cfg = u_env.config
    shape = env.action_space.shape
    xs, vs, qs, us = [solver.x[0]], [solver.v[0]], [solver.q[0]], []
    seismic = cfg.forcing.kind == "seismic"
    acc: list[float] = []
    ground: list[float] = []
    cost = ret = 0.0
    terminated = False
    state = None
    start = np.array([True])
    while True:
        action, state = ctrl.predict(obs, state=state, episode_start=start, deterministic=True)
        start = np.array([False])
        a = check_action(label, action, shape)
        obs, r, terminated, truncated, info = env.step(a.astype(np.float32))
        cost += float(info["cost"])
        ret += float(r)
        us.append(float(info["u"]))
        xs.append(solver.x[0])
        vs.append(solver.v[0])
        qs.append(solver.q[0])
        if seismic:
            acc.append(absolute_acceleration(u_env.params, solver.x[0], info))
            ground.append(float(info["ground_acceleration"]))
        if terminated or truncated:
            break
    n = len(us)
    t = cfg.stepping.dt * np.arange(n + 1)
    rec = EpisodeRecord(label, episode, seed, t, np.array(xs), np.array(vs), np.array(qs), np.array(us), cost, ret,
                        bool(terminated), acc=np.array(acc) if seismic else None,
                        ground=np.array(ground) if seismic else None)
    rec.metrics = episode_metrics(rec, cfg.stepping.dt, float(u_env.params.omega_n))
    return rec


def _check_optimal_costs(costs: Sequence[float] | None, n_episodes: int, controllers: object) -> list[float] | None:
    """``optimal_costs`` as a list of ``n_episodes`` finite costs > 0, or None; TypeError / ValueError naming it
    for another length or a bad cost, or when the controllers also name "optimal"."""
    if costs is None:
        return None
    if isinstance(costs, np.ndarray) and costs.ndim == 1:
        costs = costs.tolist()
    if isinstance(costs, (str, bytes)) or not isinstance(costs, Sequence):
        raise TypeError(f"'optimal_costs' must be a sequence of costs, one per episode, got {costs!r}")
    vals = [finite("optimal_costs", c) for c in costs]
    if len(vals) != n_episodes or not all(c > 0 for c in vals):
        raise ValueError(f"'optimal_costs' must hold {n_episodes} costs > 0 (one per episode), got {list(costs)!r}")
    names = [controllers] if isinstance(controllers, str) else (
        list(controllers) if isinstance(controllers, Mapping) else [c if isinstance(c, str) else c[0]
                                                                   for c in controllers])
    if "optimal" in names:
        raise ValueError("'optimal_costs' replaces the optimal control's plans: do not also list 'optimal' in "
                         "'controllers'")
    return vals


def _optimal_check(ctrl: Any, records: list[EpisodeRecord], label: str) -> dict[str, float]:
    """Convergence evidence of the optimal-control plans (see the module docstring)."""
    plans = getattr(ctrl, "plans", None)
    if not plans:
        return {}
    recs = [r for r in records if r.controller == label]
    out: dict[str, float] = {"max_pg_norm": max(p.pg_norm for p in plans),
                             "max_iterations": max(p.n_iter for p in plans), "n_plans": len(plans)}
    # The last plan belongs to the last episode: compare its model cost with the env's.
    out["plan_vs_env_cost_rel"] = abs(plans[-1].cost - recs[-1].cost) / abs(recs[-1].cost)
    out["max_start_spread"] = max(p.start_spread for p in plans)
    return out


def evaluate(
    env_id: str,
    controllers: Sequence[Any] | Mapping[str, Any] = DEFAULT_CONTROLLERS,
    n_episodes: int = 20,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    out_dir: str | Path | None = "results/evaluation",
    *,
    plot: bool = True,
    progress: bool = True,
    verbose: bool = True,
    optimal_costs: Sequence[float] | None = None,
) -> EvaluationResult:
    """Run ``controllers`` on episodes ``reset(seed=seed + i)``, i < n_episodes, of ``env_id``.

    Args:
        env_id: a registered Gymnasium id (ValueError naming it otherwise).
        controllers: names for :func:`agents.make_controller`, (label, controller) pairs
            or a mapping label -> controller (anything with SB3's ``predict``; objects with
            ``bind(env)`` are bound to the evaluation env). "passive" and "optimal" are
            added if missing (they define S).
        n_episodes: number of episodes (>= 1; ValueError otherwise).
        seed: seed of episode 0.
        env_kwargs: keyword arguments of ``gym.make``.
        out_dir: folder for the files (``out_dir/<env_id>/``); None writes nothing.
        plot: write ``trajectories.png``.
        progress: show a tqdm progress bar.
        verbose: print the markdown table.
        optimal_costs: J_optimal of each episode, computed before (:mod:`training.references`): the
            optimal control is then not planned again (S uses these costs) and has no row; "optimal" must
            not be among ``controllers``.

    Raises:
        ValueError: an unknown id or a bad episode count (TypeError for a wrong type), or a controller that
            returns a NaN or a wrongly shaped action (:class:`agents.ControllerError`).
    """
    env_id = _check_env_id(env_id)
    n_episodes = _check_n_episodes(n_episodes)
    if seed is None:
        raise TypeError("'seed' must be an integer >= 0, got None")
    seed = int(seed_value("seed", seed))  # (>= 0, as env.reset takes: refused here, not after the PD tuning)
    seeds = [seed + i for i in range(n_episodes)]
    _check_controller_names(controllers)
    stored = _check_optimal_costs(optimal_costs, n_episodes, controllers)
    t_start = time.perf_counter()
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        ctrls = build_controllers(controllers, env, ("passive",) if stored else ("passive", "optimal"))
        for lab, c in ctrls.items():
            overlap = set(getattr(c, "train_seeds", ())) & set(seeds)
            if overlap:
                raise ValueError(f"controller {lab!r} was tuned on evaluation seeds {sorted(overlap)[:5]!r}")
        labels = list(ctrls)
        from tqdm.auto import tqdm

        bar = tqdm(total=n_episodes * len(labels), desc=env_id, disable=not progress, leave=False)
        records: list[EpisodeRecord] = []
        for lab, c in ctrls.items():
            for i, s in enumerate(seeds):
                records.append(rollout(env, lab, c, i, s))
                bar.update()
        bar.close()
        jp = {r.episode: r.cost for r in records if r.controller == "passive"}
        jo = dict(enumerate(stored)) if stored else {r.episode: r.cost for r in records
                                                      if r.controller == "optimal"}
        for r in records:
            gap = jp[r.episode] - jo[r.episode]
            r.metrics["S"] = (jp[r.episode] - r.cost) / gap if gap > 0 else math.nan
        if records and records[0].acc is not None:
            structural_criteria(records)
        summary = summarise(labels, records, stored)
        episodes = [{"controller": r.controller, "episode": r.episode, "seed": r.seed,
                     "terminated": r.terminated, **r.metrics} for r in records]
        opt = _optimal_check(ctrls["optimal"], records, "optimal") if "optimal" in ctrls else {}
        gains = {lab: c.gains() for lab, c in ctrls.items() if callable(getattr(c, "gains", None))}
    finally:
        env.close()
    wall = time.perf_counter() - t_start
    md = report_markdown(env_id, summary, n_episodes, seeds, gains, opt, wall)
    paths = write_outputs(out_dir, env_id, md, summary, episodes, records, labels, plot)
    if verbose:
        print(md)
    return EvaluationResult(env_id, seeds, summary, episodes, opt, gains, wall, paths, md, records)


def main(argv: Sequence[str] | None = None) -> list[EvaluationResult]:
    """Command line entry point (see the module docstring)."""
    from .cli import controller_name, env_id_or_all, existing_dir_or_new, json_object, positive_int, preflight, seed_int

    ap = argparse.ArgumentParser(prog="python -m training.evaluate", description=__doc__.splitlines()[0])
    ap.add_argument("--env", nargs="+", default=["all"], type=env_id_or_all,
                    help="env ids, or 'all' (every registered FracVarOrder id)")
    ap.add_argument("--controllers", nargs="+", default=list(DEFAULT_CONTROLLERS), type=controller_name)
    ap.add_argument("--episodes", type=positive_int, default=20)
    ap.add_argument("--seed", type=seed_int, default=0)
    ap.add_argument("--env-kwargs", default=None, type=json_object, help="JSON object of gym.make keyword arguments")
    ap.add_argument("--out", default="results/evaluation", type=existing_dir_or_new)
    ap.add_argument("--no-plot", action="store_true")
    args = ap.parse_args(argv)
    ids = list(registered_ids()) if "all" in args.env else args.env
    kwargs = args.env_kwargs
    for e in ids:  # every env the run will make, before any controller is tuned
        preflight(ap, "--env-kwargs" if kwargs else "--env", lambda e=e: gym.make(e, **(kwargs or {})).close())
    t0 = time.perf_counter()
    out = [evaluate(e, args.controllers, args.episodes, args.seed, kwargs, args.out, plot=not args.no_plot)
           for e in ids]
    print(f"Total wall time {time.perf_counter() - t0:.1f} s")
    return out


if __name__ == "__main__":
    main()
