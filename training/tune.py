"""Hyperparameter search on Ray Tune, Optuna sampling, early stopping on the search episodes.

    python -m training.tune --algo sac --env FracVarOrderOscillator-v0 [--trials N] [--budget STEPS] \\
        [--address ADDR] [--out DIR] [--space FILE] [--scheduler asha|median|none] [--resume]

Every trial trains ``--algo`` with :func:`training.train.train` (the RL-Zoo entry of
``training/hyperparams/<algo>.yml``, ``--hyperparams key=value`` fixed on top, then the trial's
sampled values) for ``--budget`` steps (default: the entry's ``n_timesteps``) and, ``--reports``
times along the way, plays the ``--episodes`` search episodes ``reset(seed=20_000 + i)``
(:data:`training.hyperparameters.SEARCH_SEED`; never the evaluation seeds 0..19 of
:mod:`training.evaluate`, nor the validation or training seeds) with the deterministic policy.
Its score is S = (J_passive - J)/(J_passive - J_optimal), averaged over those episodes; the
references come from :func:`training.search.reference_costs`. Each report feeds Optuna's TPE
sampler (Ray Tune's ``OptunaSearch``) and the scheduler (ASHA by default, or the median
stopping rule), which stops trials that trail at a rung.

Search spaces are data: ``training/hyperparams/spaces/<algo>.yml`` (or ``--space``), keyed by env
id or ``default``; a dotted key reaches into a mapping of the entry (``policy_kwargs.net_arch``)::

    learning_rate: {type: loguniform, low: 1.0e-4, high: 3.0e-3}    # also: uniform, int (low..high)
    gamma: {type: categorical, choices: [0.98, 0.99, 0.995]}
    policy_kwargs.net_arch: {type: categorical, choices: {small: [64, 64], large: [256, 256]}}

(a mapping of choices samples the names, Optuna only takes scalars). Unless ``--enqueue`` names
points to try first, the first trial is the hand-tuned entry itself, when the space holds it.

Ray: with no ``--address`` (and no ``RAY_ADDRESS``) a local instance sized to this machine's
cores is started (``ray.init``); with one, the search joins that running cluster
(``ray start --head`` there; every node needs this package installed). Each trial takes one CPU.

Faults: a trial that raises (an env error, a bad value) or diverges (a non-finite score or
policy parameter: ``FloatingPointError``) is recorded as failed with its error; the others go
on. Tune keeps the experiment under ``<out>/tune_<algo>_<env>/``; after an interruption
``--resume`` continues it (``Tuner.restore``) without re-running finished trials. Every trial
appends its start, and its end when it reaches the budget, to ``<out>/trials.log`` (JSON lines).

Output in ``--out`` (default ``runs/tune``): ``best_<algo>_<env>.yml``, a ready RL-Zoo entry
(``python -m training.train --conf-file`` or ``rl_zoo3.train --conf-file``); ``trials_<algo>_<env>.md``
and ``.csv``, every trial's configuration, score, steps, wall-clock, status and error;
``search_<algo>_<env>.png``, the score of every trial against time and Optuna's parameter
importances (PED-ANOVA) for the score at the first report, which every trial that did not fail
reached. Details: docs/tuning.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np

from .hyperparameters import SEARCH_SEED, hyperparams_file, read_zoo_entry
from .ray_cluster import ray_address_or_env, ray_init  # noqa: F401  (ray_init: public here too)
from .spaces import (  # noqa: F401  (re-exported: the search spaces are part of this tool's API)
    SPACE_TYPES,
    SPACES_DIR,
    apply_point,
    baseline_point,
    check_space,
    decode,
    load_space,
    optuna_distributions,
    tune_domains,
)
from .tune_outputs import STATUSES, write_outputs

# ----------------------------------------------------------------------------- one trial (runs on a Ray worker)

def _log(path: str, event: str, trial_id: str, **extra: Any) -> None:
    """Append one JSON line to the trials log (one ``write`` of a short line: atomic with O_APPEND)."""
    line = json.dumps({"event": event, "trial_id": trial_id, "time": time.time(), "pid": os.getpid(), **extra},
                      default=str)
    with open(path, "a") as fh:
        fh.write(line + "\n")


def _report_callback_class():
    """An SB3 callback that scores the policy on the search episodes and reports to Tune (built lazily)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class TuneReport(BaseCallback):
        """Every ``every`` steps (and at the end): S on the search episodes, reported with ``tune.report``.

        Raises FloatingPointError when the score or a policy parameter is not finite (divergence).
        """

        def __init__(self, ctx: dict[str, Any], env_kwargs: dict[str, Any]) -> None:
            super().__init__(verbose=0)
            self.ctx = ctx
            self.env_kwargs = env_kwargs
            self.every = int(ctx["report_every"])
            self.next = self.every
            self.last_reported = -1

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next:
                self.report()
                while self.next <= self.num_timesteps:
                    self.next += self.every
            return True

        def report(self) -> None:
            """Score the current policy and report it (once per step count)."""
            if self.num_timesteps == self.last_reported:
                return
            import torch
            from ray import tune

            from agents.pretrained import PretrainedAgent

            from .search import score

            bad = [n for n, p in self.model.policy.named_parameters() if not bool(torch.isfinite(p).all())]
            if bad:
                raise FloatingPointError(f"diverged: non-finite policy parameters {bad[:3]} at step "
                                         f"{self.num_timesteps}")
            vn = self.model.get_vec_normalize_env()
            norm = None if vn is None else {"mean": vn.obs_rms.mean.copy(), "var": vn.obs_rms.var.copy(),
                                            "epsilon": float(vn.epsilon), "clip": float(vn.clip_obs)}
            sc = score(self.ctx["env_id"], self.env_kwargs, PretrainedAgent(self.model, norm), self.ctx["seeds"],
                       self.ctx["ref"])
            if not all(math.isfinite(v) for v in sc.values()):
                raise FloatingPointError(f"diverged: score {sc} at step {self.num_timesteps}")
            self.last_reported = self.num_timesteps
            if self.num_timesteps >= self.ctx["budget"]:  # logged first: Tune may end the trial at this report
                _log(self.ctx["log"], "end", tune.get_context().get_trial_id(), score=sc["S_mean"])
            tune.report({"score": sc["S_mean"], "score_std": sc["S_std"], "J": sc["J_mean"],
                         "timesteps": int(self.num_timesteps)})

    return TuneReport


def run_trial(config: dict[str, Any], ctx: dict[str, Any]) -> None:
    """Ray Tune function trainable: train with the sampled values, reporting S along the way."""
    from ray import tune

    from .train import train

    trial_id = tune.get_context().get_trial_id()
    _log(ctx["log"], "start", trial_id, config=config)
    hp = apply_point(ctx["base"], decode(config, ctx["space"]))
    cb = _report_callback_class()(ctx, {**hp.get("env_kwargs", {})})
    train(ctx["algo"], ctx["env_id"], seed=ctx["seed"], timesteps=ctx["budget"], hyperparams=hp,
          save_dir=Path(ctx["out"]) / "runs" / trial_id, log_dir=None, progress_bar=False, eval_freq=10**12,
          callbacks=[cb])
    cb.report()


# ----------------------------------------------------------------------------- the search (driver)

def warm_numba_cache(env_id: str, env_kwargs: dict[str, Any] | None = None) -> None:
    """Compile the kernels an episode of ``env_id`` runs, in this process, before any trial starts.

    numba caches compiled code on disk beside the package; on a cold cache every trial process that
    starts before the first one has written it compiles the same kernels again (about 12 s of CPU each
    on the 2-core machines). One reset and one step here compile them once, and the trials load them.
    """
    import gymnasium as gym

    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        env.reset(seed=0)
        env.step(np.zeros(env.action_space.shape, dtype=env.action_space.dtype))
    finally:
        env.close()


def _error_line(err: Any) -> str:
    """The last line of an error's text that names an exception (the error itself, not Ray's wrapping)."""
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    named = [ln for ln in lines if ("Error" in ln.split(":")[0] or "Exception" in ln.split(":")[0])]
    return (named or lines or [type(err).__name__])[-1][:300]


def saved_statuses(experiment: Path) -> dict[str, str]:
    """Trial id -> status (TERMINATED, ERROR, RUNNING, PENDING, ...) in Tune's newest saved experiment state,
    the record ``Tuner.restore`` resumes from (empty when there is none)."""
    states = sorted(Path(experiment).glob("experiment_state-*.json"))
    if not states:
        return {}
    out = {}
    for entry in json.loads(states[-1].read_text()).get("trial_data", []):
        meta = json.loads(entry[0]) if isinstance(entry[0], str) else entry[0]
        out[str(meta.get("trial_id"))] = str(meta.get("status"))
    return out


def trial_rows(results: Any, budget: int, tune_status: dict[str, str] | None = None) -> list[dict[str, Any]]:
    """One row per trial of a Tune ResultGrid: id, status, score, steps, wall-clock, error, config, history.

    Status: failed (it raised), completed (it reached the budget), interrupted (Tune's saved state, in
    ``tune_status``, has it unfinished: the sweep was stopped and ``--resume`` continues it), else pruned
    (stopped by the scheduler).
    """
    tune_status = tune_status or {}
    rows = []
    for r in results:
        m = r.metrics or {}
        hist = r.metrics_dataframe
        history = [] if hist is None or "score" not in hist else [
            (float(t), float(s)) for t, s in zip(hist["timestamp"], hist["score"], strict=True)]
        steps = int(m.get("timesteps", 0) or 0)
        found = re.search(r"_([0-9a-f]+(?:_\d{5})?)_\d", Path(r.path).name) if r.path else None
        trial = m.get("trial_id") or (found.group(1) if found else "?")
        status = "failed" if r.error is not None else ("completed" if steps >= budget else "pruned")
        if status != "failed" and tune_status.get(trial, "TERMINATED") not in ("TERMINATED", "ERROR"):
            status = "interrupted"
        rows.append({"trial": trial, "status": status, "score": float(m["score"]) if "score" in m else math.nan,
                     "timesteps": steps, "wall_clock_s": round(float(m.get("time_total_s", math.nan)), 1),
                     "error": "" if r.error is None else _error_line(r.error),
                     "config": dict(r.config or {}), "history": history})
    return rows


def search(algo: str, env_id: str = "FracVarOrderOscillator-v0", *, trials: int = 16, budget: int | None = None,
           address: str | None = None, out: str | Path = "runs/tune", space: str | Path | None = None,
           hyperparams: dict[str, Any] | None = None, enqueue: list[dict[str, Any]] | None = None,
           episodes: int = 10, reports: int = 5, scheduler: str = "asha", seed: int = 0,
           max_concurrent: int | None = None, num_cpus: int | None = None, resume: bool = False,
           command: str = "") -> dict[str, Any]:
    """Run (or with ``resume`` continue) the search described in the module docstring.

    Returns ``{"rows": [...], "paths": {...}, "counts": {status: n}}``.
    """
    _check_search_args(trials=trials, budget=budget, episodes=episodes, reports=reports,
                       max_concurrent=max_concurrent, num_cpus=num_cpus, seed=seed, scheduler=scheduler)
    ray_address_or_env(address)  # a dead cluster address fails here, before the references and the compilation
    ctx = _search_context(algo, env_id, budget=budget, out=out, space=space, hyperparams=hyperparams,
                          episodes=episodes, reports=reports, seed=seed)
    base, budget, sp, out = ctx["base"], ctx["budget"], ctx["space"], Path(ctx["out"])
    warm_numba_cache(env_id, base.get("env_kwargs", {}))
    ray_init(address, num_cpus)
    name = f"tune_{algo}_{env_id}"
    tuner = _tuner(ctx, name, trials=trials, enqueue=enqueue, scheduler=scheduler, max_concurrent=max_concurrent,
                   resume=resume)
    results = tuner.fit()
    rows = trial_rows(results, budget, saved_statuses(out / name))
    paths = write_outputs(out, algo, env_id, rows, base, sp, budget, command, int(reports))
    counts = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    print(paths["md"].read_text())
    return {"rows": rows, "paths": paths, "counts": counts}


def _check_search_args(*, trials: object, budget: object, episodes: object, reports: object, max_concurrent: object,
                       num_cpus: object, seed: object, scheduler: object) -> None:
    """TypeError / ValueError naming the argument of :func:`search`: counts that are not integers >= 1 (``seed``
    >= 0; ``budget``, ``max_concurrent``, ``num_cpus`` may be None), an unknown ``scheduler``."""
    for name, value in (("trials", trials), ("budget", budget), ("episodes", episodes), ("reports", reports),
                        ("max_concurrent", max_concurrent), ("num_cpus", num_cpus), ("seed", seed)):
        if value is None and name in ("budget", "max_concurrent", "num_cpus"):
            continue
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise TypeError(f"'{name}' must be an integer, got {value!r}")
        if value < (0 if name == "seed" else 1):
            raise ValueError(f"'{name}' must be >= {0 if name == 'seed' else 1}, got {value!r}")
    if scheduler not in ("asha", "median", "none"):
        raise ValueError(f"'scheduler' must be 'asha', 'median' or 'none', got {scheduler!r}")
    from .hyperparameters import seed_arg

    seed_arg("seed", seed)


def _search_context(algo: str, env_id: str, *, budget: int | None, out: str | Path, space: str | Path | None,
                    hyperparams: dict[str, Any] | None, episodes: int, reports: int, seed: int) -> dict[str, Any]:
    """What every trial of :func:`search` reads (:func:`run_trial`'s ``ctx``): the base entry, the space, the
    budget, the search episodes' seeds and their passive and optimal costs (cached in ``out``)."""
    base = {**read_zoo_entry(hyperparams_file(algo), env_id), **(hyperparams or {})}
    budget = int(budget if budget is not None else base.get("n_timesteps", 20000))
    sp = load_space(algo, env_id, space)
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    seeds = [SEARCH_SEED + i for i in range(int(episodes))]
    cache = out / f"references_{env_id}.json"
    shipped = Path(__file__).resolve().parents[1] / "docs" / "search" / cache.name
    if not cache.exists() and shipped.exists():
        shutil.copy(shipped, cache)
    from .search import reference_costs

    ref = reference_costs(env_id, base.get("env_kwargs", {}), seeds, cache)
    return {"algo": algo, "env_id": env_id, "base": base, "space": sp, "budget": budget, "seed": int(seed),
            "seeds": seeds, "ref": {"passive": ref["passive"], "optimal": ref["optimal"]},
            "report_every": max(budget // int(reports), 1), "out": str(out), "log": str(out / "trials.log")}


def _tuner(ctx: dict[str, Any], name: str, *, trials: int, enqueue: list[dict[str, Any]] | None, scheduler: str,
           max_concurrent: int | None, resume: bool) -> Any:
    """The Ray Tune ``Tuner`` of :func:`search`: restored from ``<out>/<name>`` with ``resume``, else new, with
    Optuna's TPE (the base entry's point first, or ``enqueue``) and the ``scheduler``'s early stopping."""
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler, FIFOScheduler, MedianStoppingRule
    from ray.tune.search.optuna import OptunaSearch

    trainable = tune.with_resources(tune.with_parameters(run_trial, ctx=ctx), {"cpu": 1})
    domains = tune_domains(ctx["space"])
    out, budget = Path(ctx["out"]), ctx["budget"]
    if resume:
        path = out / name
        if not tune.Tuner.can_restore(str(path)):
            raise ValueError(f"'resume': no Tune experiment to restore in {path}")
        return tune.Tuner.restore(str(path), trainable=trainable, param_space=domains, resume_unfinished=True,
                                  resume_errored=False, restart_errored=False)
    grace = ctx["report_every"]
    sched = {"asha": lambda: ASHAScheduler(time_attr="timesteps", max_t=budget, grace_period=grace,
                                           reduction_factor=2),
             "median": lambda: MedianStoppingRule(time_attr="timesteps", grace_period=grace,
                                                  min_samples_required=3),
             "none": FIFOScheduler}[scheduler]()
    points = enqueue if enqueue is not None else [p for p in [baseline_point(ctx["base"], ctx["space"])]
                                                  if p is not None]
    searcher = OptunaSearch(seed=int(ctx["seed"]), points_to_evaluate=points or None)
    return tune.Tuner(
        trainable, param_space=domains,
        tune_config=tune.TuneConfig(metric="score", mode="max", search_alg=searcher, scheduler=sched,
                                    num_samples=int(trials), max_concurrent_trials=max_concurrent,
                                    reuse_actors=True),
        run_config=tune.RunConfig(name=name, storage_path=str(out), verbose=1,
                                  failure_config=tune.FailureConfig(max_failures=0, fail_fast=False)))


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Command-line entry point (see the module docstring)."""
    import shlex
    import sys

    from agents.pretrained import ALGOS

    from .cli import env_id, json_list, key_value, positive_int, preflight, ray_address, seed_int
    from .train import DEFAULT_ENV, parse_env_kwargs

    ap = argparse.ArgumentParser(prog="python -m training.tune", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--algo", required=True, choices=[a for a in ALGOS if (SPACES_DIR / f"{a}.yml").exists()])
    ap.add_argument("--env", default=DEFAULT_ENV, type=env_id)
    ap.add_argument("--trials", type=positive_int, default=16)
    ap.add_argument("--budget", type=positive_int, default=None,
                    help="steps per trial (default: the entry's n_timesteps)")
    ap.add_argument("--address", default=None, type=ray_address,
                    help="a running Ray cluster, host:port (default: RAY_ADDRESS, else local)")
    ap.add_argument("--out", default="runs/tune")
    ap.add_argument("--space", default=None, help="search-space yml (default training/hyperparams/spaces/ALGO.yml)")
    ap.add_argument("--hyperparams", nargs="*", default=None, metavar="KEY=VALUE", type=key_value,
                    help="fixed overrides of the entry")
    ap.add_argument("--enqueue", default=None, type=json_list,
                    help="JSON list of points to try first (default: the hand-tuned entry)")
    ap.add_argument("--episodes", type=positive_int, default=10, help="search episodes per report (seeds 20_000...)")
    ap.add_argument("--reports", type=positive_int, default=5, help="reports (scheduler rungs) per trial")
    ap.add_argument("--scheduler", default="asha", choices=["asha", "median", "none"])
    ap.add_argument("--seed", type=seed_int, default=0,
                    help="training seed of every trial and Optuna's sampler seed")
    ap.add_argument("--max-concurrent", type=positive_int, default=None)
    ap.add_argument("--num-cpus", type=positive_int, default=None,
                    help="CPUs of the local instance (default: this machine's)")
    ap.add_argument("--resume", action="store_true", help="continue the interrupted search in --out")
    a = ap.parse_args(argv)
    if a.address is None:
        preflight(ap, None, ray_address_or_env, None)  # RAY_ADDRESS
    if a.space is not None:
        preflight(ap, "--space", load_space, a.algo, a.env, a.space)
    cmd = "python -m training.tune " + " ".join(shlex.quote(x) for x in (argv if argv is not None else sys.argv[1:]))
    res = search(a.algo, a.env, trials=a.trials, budget=a.budget, address=a.address, out=a.out, space=a.space,
                 hyperparams=parse_env_kwargs(a.hyperparams), enqueue=a.enqueue,
                 episodes=a.episodes, reports=a.reports, scheduler=a.scheduler, seed=a.seed,
                 max_concurrent=a.max_concurrent, num_cpus=a.num_cpus, resume=a.resume, command=cmd)
    if res["counts"]["interrupted"]:
        print(f"interrupted: continue with the same command and --resume (experiment in {a.out})", file=sys.stderr)
        sys.exit(130)
    if not res["counts"]["completed"]:
        sys.exit("no trial completed")
    return res


if __name__ == "__main__":
    main()
