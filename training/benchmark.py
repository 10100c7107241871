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
every seed's final model (the saved one: the last, or the validation-best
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
import os
import signal
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

from .benchmark_report import (  # noqa: F401  (the tables' and plots' names: public here too)
    REFERENCES,
    SELECTION,
    deterministic_task,
    plot_curves,
    plot_episode_trajectories,
    structural_rows,
    summary_row,
    validation_references,
    write_episode_scores,
    write_table,
)
from .benchmark_runs import collect_runs, run_agent, run_kwargs, train_on_ray, train_run  # noqa: F401
from .hyperparameters import CLASSICAL, EVAL_SEED, HELDOUT_SEED, VALIDATION_SEED_BASE
from .iqm import IQM_REPS, iqm_intervals, plot_iqm  # noqa: F401  (IQM_REPS, iqm_intervals: public here too)
from .offline_report import keep_section
from .run_folder import copy_atomic, interrupted_exit, staged_files, write_text_atomic
from .train import DEFAULT_ENV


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


def check_benchmark_args(env_id: str, algos: tuple[str, ...], seeds: tuple[int, ...], timesteps: int | None,
                         episodes: int, address: str | None = None) -> None:
    """TypeError / ValueError naming the argument, before anything is trained: an unknown id, algorithm or
    residual base, no algorithm or seed (or a repeated one), a seed outside [0, 2**32 - 1], a count < 1,
    or an ``address`` where no Ray cluster answers (:func:`training.cli.check_ray_address`)."""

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
        from .train import resolve_run

        for label in (x for x in algos if x != "apg"):  # a budget below the validation period: no curve
            algo, _, base = str(label).partition("+")
            period = resolve_run(algo, env_id, timesteps=timesteps, residual=base or None)["eval_freq"]
            if timesteps < period:
                raise ValueError(f"'timesteps' = {timesteps} is below {label}'s validation period (eval_freq = "
                                 f"{period} steps): its learning curve would have no point; use at least {period}")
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
    check_benchmark_args(env_id, algos, seeds, timesteps, episodes, address)
    out = Path(out)
    runs = collect_runs(env_id, algos, seeds, timesteps=timesteps, env_kwargs=env_kwargs, runs_dir=runs_dir,
                        reuse=reuse, use_ray=use_ray, address=address)
    # J_optimal per block of episodes (first seed, the kwargs that change the plant or the task): planned once,
    # then passed to the other evaluations of the same episodes (the optimal control reads neither the observation
    # nor the agent)
    opt_costs: dict[tuple[int, str], list[float]] = {}
    ev = _evaluate_runs(env_id, runs, episodes, opt_costs)
    rows, best, iqm = _tabulate(env_id, runs, ev)
    heldout = _heldout(env_id, best, episodes, opt_costs)
    out.mkdir(parents=True, exist_ok=True)  # (made once there is something to write: a failed run leaves none)
    with staged_files(out) as stage:  # tables, CSVs and figures: each renamed into place once all are written
        write_table(stage, env_id, rows, best, heldout, episodes, ev["check"], structural_rows(ev["summary"], runs))
        keep_section(out / f"{env_id}.md", stage / f"{env_id}.md")  # (training.offline's rows stay)
        write_episode_scores(stage, env_id, ev["episode_rows"])
        plot_curves(stage, env_id, runs)
        plot_iqm(stage, env_id, iqm, len(seeds), episodes)
        plot_episode_trajectories(stage, env_id, best, runs, run_agent)
    if update_pretrained:
        _ship_pretrained(env_id, best, heldout, opt_costs, ev["episode_rows"], episodes)
    return rows


def _evaluate_runs(env_id: str, runs: dict[str, list[dict[str, Any]]], episodes: int,
                   opt_costs: dict[tuple[int, str], list[float]]) -> dict[str, Any]:
    """The classical controllers and every run on the table episodes, and every run on the validation episodes:
    the summaries (``summary``, ``validation``), the per-episode S of each run (``episode_s``), the rows of the
    episodes' scores file (``episode_rows``) and the optimal control's convergence (``check``)."""
    # Agents may observe differently (observation="default" or "full"): one evaluation per env configuration;
    # the classical controllers in one of their own on the registered configuration, since an agent's env_kwargs
    # may change what a PD reads: with FracVarOrderSeismic-v0's noise, drawn per observed entry, the observation
    # mode alone does (v1 draws x, v and q alike in every mode).
    groups: dict[str, list[str]] = {}
    for label, rs in runs.items():
        groups.setdefault(yaml.safe_dump(run_kwargs(rs)), []).append(label)
    res = evaluate_block(env_id, list(CLASSICAL), EVAL_SEED, episodes, None, opt_costs)
    ev: dict[str, Any] = {"summary": list(res.summary), "validation": [], "episode_s": {},
                          "episode_rows": list(res.episodes), "check": res.optimal_check}
    for kw_text, labels in groups.items():
        kw = yaml.safe_load(kw_text)
        agents = [(f"{a}-s{r['seed']}", run_agent(r)) for a in labels for r in runs[a]]
        res = evaluate_block(env_id, agents, EVAL_SEED, episodes, kw, opt_costs)
        ev["summary"] += [r for r in res.summary if r["controller"] not in CLASSICAL]
        for e in res.episodes:
            ev["episode_s"].setdefault(e["controller"], []).append(float(e["S"]))
            if e["controller"] not in CLASSICAL:
                ev["episode_rows"].append(e)
        # the choice of the shipped seeds: the same models on the validation episodes (passive and optimal added)
        agents = [(f"{a}-s{r['seed']}", run_agent(r)) for a in labels for r in runs[a]]
        ev["validation"] += evaluate_block(env_id, agents, VALIDATION_SEED_BASE, episodes, kw, opt_costs).summary
    return ev


def _tabulate(env_id: str, runs: dict[str, list[dict[str, Any]]],
              ev: dict[str, Any]) -> tuple[list[dict[str, Any]], dict[str, dict[str, Any]], dict]:
    """The table rows (classical controllers, then each algorithm over its seeds), the shipped run of each
    algorithm (:func:`select_seed` on the validation episodes) and the IQM intervals of S."""
    summary, validation = ev["summary"], ev["validation"]
    rows: list[dict[str, Any]] = []
    for lab in CLASSICAL:
        r = summary_row(summary, lab)
        rows.append({"algo": lab, "env_id": env_id, "return_mean": r["return_mean"], "return_std": r["return_std"],
                     "S_mean": r["S_mean"], "S_std": r["S_std"], "S_per_seed": "", "timesteps": "",
                     "wall_clock_s": "", "seeds": "", "S_IQM": "", "S_IQM_low": "", "S_IQM_high": ""})
    iqm = iqm_intervals({algo: np.array([ev["episode_s"][f"{algo}-s{r['seed']}"] for r in rs])
                         for algo, rs in runs.items()})
    best: dict[str, dict[str, Any]] = {}
    for algo, rs in runs.items():
        rets = np.array([summary_row(summary, f"{algo}-s{r['seed']}")["return_mean"] for r in rs])
        ss = np.array([summary_row(summary, f"{algo}-s{r['seed']}")["S_mean"] for r in rs])
        vs = np.array([summary_row(validation, f"{algo}-s{r['seed']}")["S_mean"] for r in rs])
        k = select_seed([r["seed"] for r in rs], vs)
        best[algo] = {**rs[k], "S": float(ss[k]), "return": float(rets[k]), "S_validation": float(vs[k])}
        rows.append({"algo": algo, "env_id": env_id, "return_mean": float(rets.mean()), "return_std": float(rets.std()),
                     "S_mean": float(ss.mean()), "S_std": float(ss.std()),
                     "S_per_seed": " ".join(f"{s:.3f}" for s in ss),
                     "timesteps": rs[0]["info"]["timesteps"],
                     "wall_clock_s": float(np.mean([r["info"]["wall_clock_s"] for r in rs])), "seeds": len(rs),
                     "S_IQM": iqm[algo][0], "S_IQM_low": iqm[algo][1], "S_IQM_high": iqm[algo][2]})
    return rows, best, iqm


def _ship_pretrained(env_id: str, best: dict[str, dict[str, Any]], heldout: dict[str, dict[str, float]],
                     opt_costs: dict[tuple[int, str], list[float]], episode_rows: list[dict[str, Any]],
                     episodes: int) -> None:
    """``--update-pretrained``: the shipped run of each algorithm copied to ``agents/pretrained/`` with a yml of its
    configuration and its three scores, and the registered task's optimal costs stored for the tests."""
    from agents.apg import apg_path
    from agents.pretrained import PRETRAINED_DIR

    from .references import store_optimal_costs

    PRETRAINED_DIR.mkdir(exist_ok=True)
    for (first, kw_text), costs in opt_costs.items():  # what tests/agents/test_pretrained.py scores agents against
        if kw_text == cost_key(first, None)[1]:  # the registered task's plant (not a variant of it)
            store_optimal_costs(env_id, first, costs)
    for algo, b in best.items():
        stem = PRETRAINED_DIR / f"{algo}_{env_id}"
        if algo == "apg":  # a torch policy file (agents.apg), not an SB3 zip
            copy_atomic(b["dir"] / "model.pt", apg_path(env_id))
        else:  # each file copied under a temporary name and renamed into place; a stale normalisation removed
            copy_atomic(b["dir"] / "model.zip", stem.with_suffix(".zip"))
            norm = b["dir"] / "obs_norm.json"
            if norm.exists():
                copy_atomic(norm, stem.with_suffix(".obs_norm.json"))
            else:
                stem.with_suffix(".obs_norm.json").unlink(missing_ok=True)
        meta = {"algo": b["algo"], "env_id": env_id, "seed": b["seed"], "residual": b["info"].get("residual"),
                "env_kwargs": b["info"]["env_kwargs"], "config": b["info"],
                "selection": f"the seed with {SELECTION} (seeds {VALIDATION_SEED_BASE}.."
                             f"{VALIDATION_SEED_BASE + episodes - 1})",
                "validation": {"episodes": episodes, "seed": VALIDATION_SEED_BASE, "S": b["S_validation"]},
                "evaluation": {"episodes": episodes, "seed": EVAL_SEED, "mean_return": b["return"], "S": b["S"]},
                "heldout": {"episodes": episodes, "seed": HELDOUT_SEED, **heldout[algo]}}
        if algo == "apg":  # the first episodes' scores, which tests/training/test_apg.py replays
            from .apg_runs import CHECK_EPISODES

            first = [e for e in episode_rows if e["controller"] == f"apg-s{b['seed']}"][:CHECK_EPISODES]
            meta["check"] = {"episodes": len(first), "seed": EVAL_SEED,
                             "mean_return": float(np.mean([e["return"] for e in first])),
                             "S": float(np.mean([e["S"] for e in first]))}
        write_text_atomic(stem.with_suffix(".yml"), yaml.safe_dump(meta, sort_keys=False))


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


def _heldout(env_id: str, best: dict[str, dict[str, Any]], episodes: int,
             opt_costs: dict[tuple[int, str], list[float]]) -> dict[str, dict[str, float]]:
    """S and mean return of each shipped agent (chosen on validation) on the held-out episodes (HELDOUT_SEED...);
    the optimal costs of those episodes are planned once (:func:`evaluate_block`)."""
    out: dict[str, dict[str, float]] = {}
    for algo, b in best.items():
        res = evaluate_block(env_id, [(algo, run_agent(b))], HELDOUT_SEED, episodes, b["info"]["env_kwargs"], opt_costs)
        r = summary_row(res.summary, algo)
        out[algo] = {"mean_return": float(r["return_mean"]), "S": float(r["S_mean"])}
    return out




def main(argv: list[str] | None = None) -> None:
    """Command-line entry point (see module docstring)."""
    from fracdamp_env.envs import ENV_IDS

    from .cli import (
        agent_label,
        check_writable,
        env_id_or_all,
        existing_dir_or_new,
        positive_int,
        preflight,
        ray_address,
        seed_int,
    )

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
        preflight(ap, "--timesteps" if a.timesteps else None, check_benchmark_args, env_id, algos[env_id],
                  tuple(a.seeds), a.timesteps, a.episodes)
    runs = sum(len(algos[e]) for e in ids) * len(a.seeds)  # about 20 MiB a run (model, logs), 50 MiB of outputs
    preflight(ap, "--runs-dir", check_writable, a.runs_dir, 0 if a.reuse else runs * 20 * 2**20)
    preflight(ap, "--out", check_writable, a.out, 50 * 2**20)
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
    try:
        main()
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # done: a late SIGINT must not kill the interpreter's exit
    except KeyboardInterrupt as exc:  # the runs finished so far are complete: --reuse takes them
        interrupted_exit(exc, "training.benchmark", None, "add --reuse to keep the runs completed so far")
