"""Benchmark RL algorithms against the classical controllers and the optimal-control bound.

    python -m training.benchmark [--env FracVarOrderOscillator-v0 ... | --env all] [--algos sac td3 ppo]
        [--seeds 0 1 2] [--timesteps N] [--episodes 20] [--out docs/benchmark] [--runs-dir runs/benchmark]
        [--update-pretrained] [--reuse] [--ray | --address ADDR]

For every env id: trains every algorithm with every seed (:func:`training.train.train`, yml
budgets unless ``--timesteps``; models under ``<runs-dir>/models``), then evaluates all agents
and the passive / PD / FOPID / LQR / MPC / optimal controllers on the same evaluation episodes, reset with
seeds 0..19 (:mod:`training.evaluate`), and writes

* ``<out>/<env_id>.md`` and ``.csv``: algo | mean ± std return | S | per-seed S | timesteps |
  wall-clock | seeds, where the RL rows give mean ± std over training seeds of each seed's
  mean over the episodes, the classical rows mean ± std over the episodes, and
  S = (J_passive − J)/(J_passive − J_optimal) per episode, averaged over the episodes; then
  the shipped agent of each algorithm (the seed chosen on the validation episodes, below) on the
  validation episodes, the same table episodes and 20 held-out episodes (seeds 500_000..., never
  used in training, selection or the table; :data:`training.hyperparameters.HELDOUT_SEED`);
* ``<out>/<env_id>_learning_curves.png``: S on the validation episodes (seeds 10_000...,
  replayed at every checkpoint) against timesteps, mean over seeds with the min..max band,
  and the PD and LQR controllers' S on the same episodes as horizontal lines;
* ``<out>/<env_id>_trajectories.png``: x(t), q(t), u(t) of evaluation episode 0 for every
  controller (the shipped agent of each algorithm);
* ``<out>/<env_id>_episodes.csv``: the per-episode S of every classical controller and every training seed
  on the table episodes (:func:`write_episode_scores`); with ``--env all``, :mod:`training.suite` pools
  those of every id into ``<out>/suite.md``, ``suite.csv`` and ``suite.png`` (IQM over the suite,
  performance profiles, probability of improvement over each classical controller) and the whole
  benchmark's wall-clock is printed; on a seismic task the table adds the structural criteria;
* ``<out>/<env_id>_iqm.png``: the interquartile mean of S per algorithm with its 95 %
  stratified-bootstrap confidence interval (``rliable``, the ``tune`` extra; also in the table):
  the scores are the per-episode S of every (training seed, evaluation episode), the episodes
  are the strata (rliable's tasks) and the seeds are resampled within each
  (:func:`iqm_intervals`).

With ``--ray`` the runs are Ray tasks, one CPU each, on a local Ray instance sized to this
machine's cores; with ``--address`` (or ``RAY_ADDRESS``) on that running cluster. Each run is a
pure function of (algorithm, id, seed, configuration), with one torch thread as in the sequential
path, so the tables are the same but for the wall-clock column (docs/tuning.md).

The shipped seed of each algorithm is chosen on the validation episodes, never on the reported ones
(issue 27, item 4): every seed's final model (the saved one: the last, or the validation-best
checkpoint where ``select_best`` is set) is re-evaluated on ``episodes`` validation episodes (seeds
10_000..., :data:`training.hyperparameters.VALIDATION_SEED_BASE`, the episodes the training runs'
validation replays) and the seed with the best mean S there is shipped (:func:`select_seed`).
``--update-pretrained`` copies that seed of each algorithm to ``agents/pretrained/`` with a yml that
records its configuration and its three scores (validation, table, held-out), and the optimal control's
cost of every episode of those three blocks goes to ``agents/pretrained/optimal_costs.yml``
(:mod:`training.references`): each block is planned once per run of the benchmark, and the pretrained tests
score against it without planning again. An entry ``sac+lqr`` is a residual SAC on top of the LQR
(:mod:`agents.residual`); ``apg`` trains by analytic policy gradients through the plant (:mod:`training.apg`,
its policy shipped as ``agents/pretrained/apg_<env_id>.pt``) on the ids it can differentiate
(:func:`apg_unavailable`: with ``--env all`` it is left out, with a printed reason, where not); ``--reuse``
evaluates runs already trained under ``<runs-dir>/models`` (train them in parallel with
``python -m training.train --save-dir <runs-dir>/models``).
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import shutil
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

from .hyperparameters import CLASSICAL, EVAL_SEED, HELDOUT_SEED, VALIDATION_SEED_BASE, validation_seeds
from .iqm import IQM_REPS, iqm_intervals, plot_iqm  # noqa: F401  (IQM_REPS, iqm_intervals: public here too)
from .train import DEFAULT_ENV, train

REFERENCES = ("passive", "pd", "lqr", "optimal")  # the learning curves' lines (validation_references)


SELECTION = "the best mean S on the validation episodes"
"""How the benchmark chooses the shipped seed of each algorithm (:func:`select_seed`)."""


def _row(summary: list[dict[str, Any]], label: str) -> dict[str, Any]:
    return next(r for r in summary if r["controller"] == label)


def select_seed(seeds: list[int] | tuple[int, ...], validation_s: list[float] | np.ndarray) -> int:
    """The index of the seed to ship: the best mean S on the validation episodes (the first of equals).

    ``validation_s[i]`` is seed ``seeds[i]``'s mean S on the validation episodes; the scores on the
    table's (evaluation) episodes take no part. ValueError naming the argument for no seeds, a length
    mismatch or a score that is not a finite number.
    """
    if len(seeds) == 0:
        raise ValueError("'seeds' must name at least one seed")
    s = np.asarray(validation_s, dtype=np.float64)
    if s.shape != (len(seeds),):
        raise ValueError(f"'validation_s' must hold one score per seed ({len(seeds)}), got shape {s.shape}")
    if not np.all(np.isfinite(s)):
        raise ValueError(f"'validation_s' must be finite numbers, got {s.tolist()}")
    return int(np.argmax(s))


def train_run(label: str, env_id: str, seed: int, env_kwargs: dict | None, timesteps: int | None,
              runs_dir: str) -> tuple[str, dict[str, Any]]:
    """Train one (algorithm, id, seed) of the benchmark; returns (run directory, run info).

    A pure function of its arguments (the run's seeds, one torch thread): the unit of work of
    the sequential loop and of a Ray task alike.
    """
    algo, _, base = label.partition("+")
    _, run_dir, info = train(algo, env_id, env_kwargs=env_kwargs, seed=seed, timesteps=timesteps,
                             save_dir=Path(runs_dir) / "models", log_dir=Path(runs_dir) / "tb", residual=base or None,
                             progress_bar=False)
    return str(run_dir), info


def _train_on_ray(jobs: list[tuple[str, int]], env_id: str, env_kwargs: dict | None, timesteps: int | None,
                  runs_dir: str, address: str | None) -> list[tuple[str, dict[str, Any]]]:
    """The jobs as Ray tasks with one CPU each, results in the jobs' order (a failed run raises here)."""
    import ray

    from .tune import ray_init

    if not ray.is_initialized():
        ray_init(address, None)
    task = ray.remote(num_cpus=1, max_retries=0)(train_run)
    refs = [task.remote(label, env_id, seed, env_kwargs, timesteps, runs_dir) for label, seed in jobs]
    return ray.get(refs)


def check_benchmark_args(env_id: str, algos: tuple[str, ...], seeds: tuple[int, ...], timesteps: int | None,
                         episodes: int, address: str | None = None) -> None:
    """TypeError / ValueError naming the argument, before anything is trained: an unknown id, algorithm or
    residual base, no algorithm or seed (or a repeated one), a seed outside [0, 2**32 - 1], a count < 1,
    or an ``address`` where no Ray cluster answers (:func:`training.cli.check_ray_address`)."""
    import gymnasium as gym

    from agents import available_controllers
    from agents.pretrained import ALGOS

    from .cli import check_ray_address
    from .hyperparameters import count, seed_arg

    if not isinstance(env_id, str) or env_id not in gym.envs.registry:
        raise ValueError(f"'env_id' must be a registered id, got {env_id!r}")
    for name, values in (("algos", algos), ("seeds", seeds)):
        if isinstance(values, (str, bytes)) or not values or len(set(values)) != len(values):
            raise ValueError(f"'{name}' must be a non-empty sequence without repeats, got {values!r}")
    for label in algos:
        algo, plus, base = str(label).partition("+")
        if label != "apg" and (algo not in ALGOS or (plus and base not in available_controllers())):
            raise ValueError(f"'algos' entries must be one of {(*ALGOS, 'apg')} or <algo>+<controller>, "
                             f"got {label!r}")
        why = apg_unavailable(env_id) if label == "apg" else None
        if why:
            raise ValueError(f"'algos' entry 'apg' cannot run on {env_id}: {why}")
    for s in seeds:
        seed_arg("seeds", s)
    if timesteps is not None:
        count("timesteps", timesteps)
    count("episodes", episodes)
    if address:
        check_ray_address(address)


def benchmark(env_id: str = DEFAULT_ENV, algos: tuple[str, ...] = ("sac", "td3", "ppo"),
              seeds: tuple[int, ...] = (0, 1, 2), *, timesteps: int | None = None, episodes: int = 20,
              out: str | Path = "docs/benchmark", runs_dir: str | Path = "runs/benchmark",
              update_pretrained: bool = False, env_kwargs: dict | None = None,
              reuse: bool = False, use_ray: bool = False, address: str | None = None) -> list[dict[str, Any]]:
    """Train, evaluate and tabulate one env id (see the module docstring); returns the table rows.

    ``algos`` entries are SB3 names or ``"<algo>+<base>"`` for a residual agent on top of
    a classical controller. With ``reuse`` a run whose model and config already exist
    under ``<runs_dir>/models/`` is evaluated without retraining. With ``use_ray`` (or an
    ``address``) the runs to train are Ray tasks (:func:`train_run`), the rest is the same.
    """
    from agents.apg import apg_path, load_apg
    from agents.pretrained import PRETRAINED_DIR, load_model

    from .references import store_optimal_costs

    check_benchmark_args(env_id, algos, seeds, timesteps, episodes, address)
    out = Path(out)
    models = Path(runs_dir) / "models"
    done: dict[tuple[str, int], tuple[Path, dict[str, Any]]] = {}
    jobs = []
    for label in algos:
        for seed in seeds:
            run_dir = models / f"{label}_{env_id}_s{seed}"
            model_file = run_dir / ("model.pt" if label == "apg" else "model.zip")
            if reuse and model_file.exists() and (run_dir / "config.yml").exists():
                done[label, seed] = run_dir, yaml.safe_load((run_dir / "config.yml").read_text())
                print(f"{label} seed {seed}: reusing {run_dir}", flush=True)
            else:
                jobs.append((label, seed))
    if jobs and (use_ray or address):
        trained = _train_on_ray(jobs, env_id, env_kwargs, timesteps, str(Path(runs_dir).resolve()), address)
    else:
        trained = (train_run(label, env_id, seed, env_kwargs, timesteps, str(runs_dir)) for label, seed in jobs)
    for (label, seed), (run_dir, info) in zip(jobs, trained, strict=True):
        done[label, seed] = Path(run_dir), info
        print(f"{label} seed {seed}: {info['timesteps']} steps in {info['wall_clock_s']} s", flush=True)
    runs: dict[str, list[dict[str, Any]]] = {}
    for label in algos:
        for seed in seeds:
            run_dir, info = done[label, seed]
            runs.setdefault(label, []).append({"seed": seed, "dir": run_dir, "info": info,
                                               "algo": label.partition("+")[0]})

    def agent(r: dict[str, Any]) -> Any:
        if r["algo"] == "apg":
            return load_apg(r["dir"] / "model.pt")
        return load_model(r["algo"], r["dir"] / "model.zip", r["dir"] / "obs_norm.json",
                          residual=r["info"].get("residual"), frame_stack=r["info"].get("frame_stack"))

    def run_kwargs(rs: list[dict[str, Any]]) -> dict:
        kw = {yaml.safe_dump(r["info"]["env_kwargs"]) for r in rs}
        if len(kw) != 1:
            raise ValueError(f"the seeds of one algorithm must share one env configuration, got {kw}")
        return rs[0]["info"]["env_kwargs"]

    # Agents may observe differently (observation="default" or "full"): one evaluation per env configuration;
    # the classical controllers in one of their own on the registered configuration, since with sensor noise
    # (the seismic task) what a PD reads, so its cost, depends on the observation mode (the noise is drawn per
    # observed entry): they were scored in the first agent's configuration before 2026-12-21.
    groups: dict[str, list[str]] = {}
    for label, rs in runs.items():
        groups.setdefault(yaml.safe_dump(run_kwargs(rs)), []).append(label)
    summary: list[dict[str, Any]] = []
    validation: list[dict[str, Any]] = []
    episode_s: dict[str, list[float]] = {}
    episode_rows: list[dict[str, Any]] = []
    check: dict[str, float] = {}
    # J_optimal per block of episodes (first seed, the kwargs that change the plant or the task): planned once,
    # then passed to the other evaluations of the same episodes (the optimal control reads neither the observation
    # nor the agent)
    opt_costs: dict[tuple[int, str], list[float]] = {}
    res = evaluate_block(env_id, list(CLASSICAL), EVAL_SEED, episodes, None, opt_costs)
    summary += res.summary
    episode_rows += res.episodes
    check = res.optimal_check
    for kw_text, labels in groups.items():
        kw = yaml.safe_load(kw_text)
        agents = [(f"{a}-s{r['seed']}", agent(r)) for a in labels for r in runs[a]]
        res = evaluate_block(env_id, agents, EVAL_SEED, episodes, kw, opt_costs)
        summary += [r for r in res.summary if r["controller"] not in CLASSICAL]
        for e in res.episodes:
            episode_s.setdefault(e["controller"], []).append(float(e["S"]))
            if e["controller"] not in CLASSICAL:
                episode_rows.append(e)
        # the choice of the shipped seeds: the same models on the validation episodes (passive and optimal added)
        agents = [(f"{a}-s{r['seed']}", agent(r)) for a in labels for r in runs[a]]
        validation += evaluate_block(env_id, agents, VALIDATION_SEED_BASE, episodes, kw, opt_costs).summary
    rows: list[dict[str, Any]] = []
    for lab in CLASSICAL:
        r = _row(summary, lab)
        rows.append({"algo": lab, "env_id": env_id, "return_mean": r["return_mean"], "return_std": r["return_std"],
                     "S_mean": r["S_mean"], "S_std": r["S_std"], "S_per_seed": "", "timesteps": "",
                     "wall_clock_s": "", "seeds": "", "S_IQM": "", "S_IQM_low": "", "S_IQM_high": ""})
    iqm = iqm_intervals({algo: np.array([episode_s[f"{algo}-s{r['seed']}"] for r in rs]) for algo, rs in runs.items()})
    best: dict[str, dict[str, Any]] = {}
    for algo, rs in runs.items():
        rets = np.array([_row(summary, f"{algo}-s{r['seed']}")["return_mean"] for r in rs])
        ss = np.array([_row(summary, f"{algo}-s{r['seed']}")["S_mean"] for r in rs])
        vs = np.array([_row(validation, f"{algo}-s{r['seed']}")["S_mean"] for r in rs])
        k = select_seed([r["seed"] for r in rs], vs)
        best[algo] = {**rs[k], "S": float(ss[k]), "return": float(rets[k]), "S_validation": float(vs[k])}
        rows.append({"algo": algo, "env_id": env_id, "return_mean": float(rets.mean()), "return_std": float(rets.std()),
                     "S_mean": float(ss.mean()), "S_std": float(ss.std()),
                     "S_per_seed": " ".join(f"{s:.3f}" for s in ss),
                     "timesteps": rs[0]["info"]["timesteps"],
                     "wall_clock_s": float(np.mean([r["info"]["wall_clock_s"] for r in rs])), "seeds": len(rs),
                     "S_IQM": iqm[algo][0], "S_IQM_low": iqm[algo][1], "S_IQM_high": iqm[algo][2]})
    heldout = _heldout(env_id, best, runs, episodes, agent, opt_costs)
    out.mkdir(parents=True, exist_ok=True)  # (made once there is something to write: a failed run leaves none)
    _write_table(out, env_id, rows, best, heldout, episodes, check, _structural(summary, runs))
    write_episode_scores(out, env_id, episode_rows)
    _plot_curves(out, env_id, runs)
    plot_iqm(out, env_id, iqm, len(seeds), episodes)
    _plot_trajectories(out, env_id, best, runs, agent)
    if update_pretrained:
        PRETRAINED_DIR.mkdir(exist_ok=True)
        for (first, kw_text), costs in opt_costs.items():  # what tests/test_pretrained.py scores agents against
            if kw_text == cost_key(first, None)[1]:  # the registered task's plant (not a variant of it)
                store_optimal_costs(env_id, first, costs)
        for algo, b in best.items():
            stem = PRETRAINED_DIR / f"{algo}_{env_id}"
            if algo == "apg":  # a torch policy file (agents.apg), not an SB3 zip
                shutil.copy(b["dir"] / "model.pt", apg_path(env_id))
            else:
                for suffix in (".zip", ".obs_norm.json"):
                    stem.with_suffix(suffix).unlink(missing_ok=True)
                shutil.copy(b["dir"] / "model.zip", stem.with_suffix(".zip"))
                norm = b["dir"] / "obs_norm.json"
                if norm.exists():
                    shutil.copy(norm, stem.with_suffix(".obs_norm.json"))
            meta = {"algo": b["algo"], "env_id": env_id, "seed": b["seed"], "residual": b["info"].get("residual"),
                    "env_kwargs": b["info"]["env_kwargs"], "config": b["info"],
                    "selection": f"the seed with {SELECTION} (seeds {VALIDATION_SEED_BASE}.."
                                 f"{VALIDATION_SEED_BASE + episodes - 1})",
                    "validation": {"episodes": episodes, "seed": VALIDATION_SEED_BASE, "S": b["S_validation"]},
                    "evaluation": {"episodes": episodes, "seed": EVAL_SEED, "mean_return": b["return"], "S": b["S"]},
                    "heldout": {"episodes": episodes, "seed": HELDOUT_SEED, **heldout[algo]}}
            if algo == "apg":  # the first episodes' scores, which tests/test_apg.py replays
                from .apg import CHECK_EPISODES

                first = [e for e in episode_rows if e["controller"] == f"apg-s{b['seed']}"][:CHECK_EPISODES]
                meta["check"] = {"episodes": len(first), "seed": EVAL_SEED,
                                 "mean_return": float(np.mean([e["return"] for e in first])),
                                 "S": float(np.mean([e["S"] for e in first]))}
            stem.with_suffix(".yml").write_text(yaml.safe_dump(meta, sort_keys=False))
    return rows


def write_episode_scores(out: Path, env_id: str, episodes: list[dict[str, Any]]) -> Path:
    """``<out>/<env_id>_episodes.csv``: env_id, algo, seed, episode, S of every classical controller (seed empty)
    and every training seed of every algorithm on the table episodes, what :mod:`training.suite` pools."""
    path = out / f"{env_id}_episodes.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["env_id", "algo", "seed", "episode", "S"])
        for e in episodes:
            lab = e["controller"]
            algo, sep, seed = lab.rpartition("-s") if lab not in CLASSICAL else (lab, "", "")
            w.writerow([env_id, algo if sep else lab, seed, e["episode"], repr(float(e["S"]))])
    return path


def _structural(summary: list[dict[str, Any]], runs: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """The seismic task's structural criteria per classical controller and per algorithm (mean over its seeds of
    each seed's mean over the episodes); empty for the other tasks."""
    from .report import STRUCTURAL

    if not summary or "peak_acc_rel_mean" not in summary[0]:
        return []
    out = [{"algo": lab, **{k: _row(summary, lab)[f"{k}_mean"] for k in STRUCTURAL}} for lab in CLASSICAL]
    for algo, rs in runs.items():
        out.append({"algo": algo, **{k: float(np.mean([_row(summary, f"{algo}-s{r['seed']}")[f"{k}_mean"]
                                                       for r in rs])) for k in STRUCTURAL}})
    return out


def apg_unavailable(env_id: str) -> str | None:
    """Why analytic policy gradients (:mod:`training.apg`) cannot train on ``env_id``, or None when they can: it
    needs an entry in ``training/hyperparams/apg.yml`` and a plant :func:`fracdamp_env.gradients.env_rollout`
    differentiates (no actuator delay, no seismic record)."""
    from .apg import resolve_apg

    try:
        resolve_apg(env_id)
    except (ValueError, TypeError) as exc:
        return str(exc)
    return None


def evaluate_block(env_id: str, controllers: list, seed: int, episodes: int, env_kwargs: dict | None,
                   opt_costs: dict[tuple[int, str], list[float]]) -> Any:
    """:func:`training.evaluate.evaluate` of ``controllers`` on the ``episodes`` episodes from ``seed``, the optimal
    control planned only where ``opt_costs`` lacks the block's costs (:func:`cost_key`), which are then kept there
    for the other evaluations of the same episodes."""
    from .evaluate import evaluate
    from .references import optimal_costs_of

    key = cost_key(seed, env_kwargs)
    res = evaluate(env_id, controllers, n_episodes=episodes, seed=seed, env_kwargs=env_kwargs,
                   optimal_costs=opt_costs.get(key), out_dir=None, plot=False, verbose=False, progress=False)
    if key not in opt_costs:
        opt_costs[key] = optimal_costs_of(res.records)
    return res


def cost_key(seed: int, env_kwargs: dict | None) -> tuple[int, str]:
    """The key of a block of episodes' optimal costs: its first seed and the ``gym.make`` keywords that change
    the plant or the task (those of :data:`training.references.COST_NEUTRAL_KWARGS` left out)."""
    from .references import COST_NEUTRAL_KWARGS

    return int(seed), yaml.safe_dump({k: v for k, v in sorted((env_kwargs or {}).items())
                                      if k not in COST_NEUTRAL_KWARGS})


def _heldout(env_id: str, best: dict[str, dict[str, Any]], runs: dict[str, list[dict[str, Any]]], episodes: int,
             agent: Any, opt_costs: dict[tuple[int, str], list[float]]) -> dict[str, dict[str, float]]:
    """S and mean return of each shipped agent (chosen on validation) on the held-out episodes (HELDOUT_SEED...);
    the optimal costs of those episodes are planned once (:func:`evaluate_block`)."""
    out: dict[str, dict[str, float]] = {}
    for algo, b in best.items():
        res = evaluate_block(env_id, [(algo, agent(b))], HELDOUT_SEED, episodes, b["info"]["env_kwargs"], opt_costs)
        r = _row(res.summary, algo)
        out[algo] = {"mean_return": float(r["return_mean"]), "S": float(r["S_mean"])}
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


def _write_table(out: Path, env_id: str, rows: list[dict[str, Any]], best: dict[str, dict[str, Any]],
                 heldout: dict[str, dict[str, float]], episodes: int, check: dict[str, float],
                 structural: list[dict[str, Any]] | None = None) -> None:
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


def _plot_curves(out: Path, env_id: str, runs: dict[str, list[dict[str, Any]]]) -> None:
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


def _plot_trajectories(out: Path, env_id: str, best: dict[str, dict[str, Any]],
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


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point (see module docstring)."""
    from fracdamp_env.envs import ENV_IDS

    from .cli import agent_label, env_id_or_all, existing_dir_or_new, positive_int, preflight, ray_address, seed_int

    ap = argparse.ArgumentParser(prog="python -m training.benchmark", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", nargs="+", default=[DEFAULT_ENV], type=env_id_or_all, help="env ids, or 'all'")
    ap.add_argument("--algos", nargs="+", default=["sac", "td3", "ppo"], type=agent_label)
    ap.add_argument("--seeds", nargs="+", type=seed_int, default=[0, 1, 2])
    ap.add_argument("--timesteps", type=positive_int, default=None)
    ap.add_argument("--episodes", type=positive_int, default=20)
    ap.add_argument("--out", default="docs/benchmark", type=existing_dir_or_new)
    ap.add_argument("--runs-dir", default="runs/benchmark", type=existing_dir_or_new)
    ap.add_argument("--update-pretrained", action="store_true")
    ap.add_argument("--reuse", action="store_true", help="evaluate runs already trained under RUNS_DIR/models")
    ap.add_argument("--ray", action="store_true", help="train the runs as Ray tasks on a local Ray instance")
    ap.add_argument("--address", default=None, type=ray_address,
                    help="train the runs as Ray tasks on this running Ray cluster")
    a = ap.parse_args(argv)
    for flag, values in (("--algos", a.algos), ("--seeds", a.seeds)):
        if len(set(values)) != len(values):
            ap.error(f"argument {flag}: repeated entries: {values}")
    ids = list(ENV_IDS) if a.env == ["all"] else a.env
    algos = {env_id: tuple(a.algos) for env_id in ids}
    if a.env == ["all"] and "apg" in a.algos:  # every id: APG where it applies, said where it does not
        for env_id in ids:
            why = apg_unavailable(env_id)
            if why:
                algos[env_id] = tuple(x for x in a.algos if x != "apg")
                print(f"{env_id}: no apg ({why})", flush=True)
    for env_id in ids:
        preflight(ap, None, check_benchmark_args, env_id, algos[env_id], tuple(a.seeds), a.timesteps, a.episodes)
    t0 = time.perf_counter()
    for env_id in ids:
        benchmark(env_id, algos[env_id], tuple(a.seeds), timesteps=a.timesteps, episodes=a.episodes, out=a.out,
                  runs_dir=a.runs_dir, update_pretrained=a.update_pretrained, reuse=a.reuse, use_ray=a.ray,
                  address=a.address)
    if a.env == ["all"]:  # the statistics over the suite, from every id's per-episode scores
        from .suite import read_episode_scores, suite_statistics, write_suite

        write_suite(suite_statistics(read_episode_scores(a.out)), a.out)
        print(f"the whole benchmark: {time.perf_counter() - t0:.0f} s on {len(os.sched_getaffinity(0))} cores")


if __name__ == "__main__":
    main()
