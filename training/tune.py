"""Hyperparameter search on Ray Tune, Optuna sampling, early stopping on the search episodes.

    python -m training.tune --algo sac --env FracVarOrderOscillator-v0 [--trials N] [--budget STEPS] \\
        [--address ADDR] [--out DIR] [--space FILE] [--scheduler asha|median|none] [--resume]

Every trial trains ``--algo`` with :func:`training.train.train` (the RL-Zoo entry of
``training/hyperparams/<algo>.yml``, ``--hyperparams key=value`` fixed on top, then the trial's
sampled values) for ``--budget`` steps (default: the entry's ``n_timesteps``) and, ``--reports``
times along the way, plays the ``--episodes`` search episodes ``reset(seed=20_000 + i)``
(:data:`training.config.SEARCH_SEED`; never the evaluation seeds 0..19 of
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
import copy
import csv
import json
import math
import os
import re
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .config import HYPERPARAMS_DIR, SEARCH_SEED, hyperparams_file, read_zoo_entry

SPACES_DIR = HYPERPARAMS_DIR / "spaces"
SPACE_TYPES = ("loguniform", "uniform", "int", "categorical")
STATUSES = ("completed", "pruned", "failed", "interrupted")


# ----------------------------------------------------------------------------- search spaces (pure data)

def load_space(algo: str, env_id: str, path: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """The search space of ``algo`` on ``env_id``: the file's ``env_id`` entry, else its ``default`` one.

    Every parameter is checked (:func:`check_space`); ValueError naming the file or the parameter.
    """
    path = Path(path) if path is not None else SPACES_DIR / f"{algo}.yml"
    if not path.is_file():
        raise ValueError(f"'space' = {str(path)!r} is not a file")
    table = yaml.safe_load(path.read_text()) or {}
    if not isinstance(table, dict):
        raise ValueError(f"'space' = {str(path)!r} must map env ids (or 'default') to parameters")
    space = table.get(env_id, table.get("default"))
    if not space:
        raise ValueError(f"'space' = {str(path)!r} has neither an entry {env_id!r} nor 'default'")
    return check_space(space)


def check_space(space: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Validate a space mapping (name -> {type, low/high or choices}); returns a deep copy."""
    if not isinstance(space, dict) or not space:
        raise ValueError(f"'space' must be a non-empty mapping of parameters, got {space!r}")
    out = copy.deepcopy(space)
    for name, spec in out.items():
        if not isinstance(spec, dict) or spec.get("type") not in SPACE_TYPES:
            raise ValueError(f"space parameter {name!r} must be a mapping with 'type' in {SPACE_TYPES}, got {spec!r}")
        if spec["type"] == "categorical":
            ch = spec.get("choices")
            if not isinstance(ch, (list, dict)) or not ch:
                raise ValueError(f"space parameter {name!r}: 'choices' must be a non-empty list or mapping, got {ch!r}")
            values = ch if isinstance(ch, list) else list(ch)
            bad = [v for v in values if not (v is None or isinstance(v, (bool, int, float, str)))]
            if bad:
                raise ValueError(f"space parameter {name!r}: choices must be scalars (use a mapping of names for "
                                 f"lists), got {bad!r}")
        else:
            lo, hi = spec.get("low"), spec.get("high")
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (lo, hi)) or not lo < hi:
                raise ValueError(f"space parameter {name!r}: needs numbers low < high, got low={lo!r} high={hi!r}")
            if spec["type"] == "loguniform" and lo <= 0:
                raise ValueError(f"space parameter {name!r}: a loguniform range needs low > 0, got {lo!r}")
            if spec["type"] == "int" and not (float(lo).is_integer() and float(hi).is_integer()):
                raise ValueError(f"space parameter {name!r}: an int range needs integer bounds, got {lo!r}, {hi!r}")
    return out


def tune_domains(space: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Ray Tune domains of the space (the names of a mapping of choices for a categorical)."""
    from ray import tune

    out: dict[str, Any] = {}
    for name, s in space.items():
        if s["type"] == "loguniform":
            out[name] = tune.loguniform(float(s["low"]), float(s["high"]))
        elif s["type"] == "uniform":
            out[name] = tune.uniform(float(s["low"]), float(s["high"]))
        elif s["type"] == "int":
            out[name] = tune.randint(int(s["low"]), int(s["high"]) + 1)
        else:
            out[name] = tune.choice(list(s["choices"]))
    return out


def optuna_distributions(space: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Optuna distributions of the space (for the parameter importances)."""
    import optuna.distributions as od

    out: dict[str, Any] = {}
    for name, s in space.items():
        if s["type"] == "loguniform":
            out[name] = od.FloatDistribution(float(s["low"]), float(s["high"]), log=True)
        elif s["type"] == "uniform":
            out[name] = od.FloatDistribution(float(s["low"]), float(s["high"]))
        elif s["type"] == "int":
            out[name] = od.IntDistribution(int(s["low"]), int(s["high"]))
        else:
            out[name] = od.CategoricalDistribution(list(s["choices"]))
    return out


def decode(point: dict[str, Any], space: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The sampled point in hyperparameter values (choice names of a mapping replaced by their values)."""
    out = {}
    for name, value in point.items():
        ch = space.get(name, {}).get("choices")
        out[name] = copy.deepcopy(ch[value]) if isinstance(ch, dict) else value
    return out


def baseline_point(entry: dict[str, Any], space: dict[str, dict[str, Any]]) -> dict[str, Any] | None:
    """The hand-tuned entry as a point of the space, or None when the space does not hold one of its values."""
    point: dict[str, Any] = {}
    for name, s in space.items():
        node: Any = entry
        for part in name.split("."):
            if not isinstance(node, dict) or part not in node:
                return None
            node = node[part]
        if s["type"] == "categorical":
            ch = s["choices"]
            names = [k for k, v in ch.items() if v == node] if isinstance(ch, dict) else [v for v in ch if v == node]
            if not names:
                return None
            point[name] = names[0]
        elif isinstance(node, (int, float)) and not isinstance(node, bool) and s["low"] <= node <= s["high"]:
            point[name] = int(node) if s["type"] == "int" else float(node)
        else:
            return None
    return point


def apply_point(entry: dict[str, Any], values: dict[str, Any]) -> dict[str, Any]:
    """A copy of the yml entry with the (dotted) keys set (:func:`training.search.apply_point`)."""
    from .search import apply_point as _apply

    return _apply(entry, values)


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

def _ray_init(address: str | None, num_cpus: int | None) -> None:
    """Join ``address`` (or RAY_ADDRESS), else start a local instance sized to ``num_cpus`` or this machine."""
    import ray

    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        ray.init(address=address, log_to_driver=False)
        print(f"joined the Ray cluster at {address}: {ray.cluster_resources().get('CPU', 0):g} CPUs", flush=True)
    else:
        from .train import _cpu_count

        ray.init(num_cpus=int(num_cpus or _cpu_count()), include_dashboard=False, log_to_driver=False)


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


def search(algo: str, env_id: str = "FracVarOrderOscillator-v0", *, trials: int = 16, budget: int | None = None,
           address: str | None = None, out: str | Path = "runs/tune", space: str | Path | None = None,
           hyperparams: dict[str, Any] | None = None, enqueue: list[dict[str, Any]] | None = None,
           episodes: int = 10, reports: int = 5, scheduler: str = "asha", seed: int = 0,
           max_concurrent: int | None = None, num_cpus: int | None = None, resume: bool = False,
           command: str = "") -> dict[str, Any]:
    """Run (or with ``resume`` continue) the search described in the module docstring.

    Returns ``{"rows": [...], "paths": {...}, "counts": {status: n}}``.
    """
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
    ctx = {"algo": algo, "env_id": env_id, "base": base, "space": sp, "budget": budget, "seed": int(seed),
           "seeds": seeds, "ref": {"passive": ref["passive"], "optimal": ref["optimal"]},
           "report_every": max(budget // int(reports), 1), "out": str(out), "log": str(out / "trials.log")}

    from ray import tune
    from ray.tune.schedulers import ASHAScheduler, FIFOScheduler, MedianStoppingRule
    from ray.tune.search.optuna import OptunaSearch

    _ray_init(address, num_cpus)
    name = f"tune_{algo}_{env_id}"
    trainable = tune.with_resources(tune.with_parameters(run_trial, ctx=ctx), {"cpu": 1})
    domains = tune_domains(sp)
    if resume:
        path = out / name
        if not tune.Tuner.can_restore(str(path)):
            raise ValueError(f"'resume': no Tune experiment to restore in {path}")
        tuner = tune.Tuner.restore(str(path), trainable=trainable, param_space=domains, resume_unfinished=True,
                                   resume_errored=False, restart_errored=False)
    else:
        grace = ctx["report_every"]
        sched = {"asha": lambda: ASHAScheduler(time_attr="timesteps", max_t=budget, grace_period=grace,
                                               reduction_factor=2),
                 "median": lambda: MedianStoppingRule(time_attr="timesteps", grace_period=grace,
                                                      min_samples_required=3),
                 "none": FIFOScheduler}[scheduler]()
        points = enqueue if enqueue is not None else [p for p in [baseline_point(base, sp)] if p is not None]
        searcher = OptunaSearch(seed=int(seed), points_to_evaluate=points or None)
        tuner = tune.Tuner(
            trainable, param_space=domains,
            tune_config=tune.TuneConfig(metric="score", mode="max", search_alg=searcher, scheduler=sched,
                                        num_samples=int(trials), max_concurrent_trials=max_concurrent,
                                        reuse_actors=True),
            run_config=tune.RunConfig(name=name, storage_path=str(out), verbose=1,
                                      failure_config=tune.FailureConfig(max_failures=0, fail_fast=False)))
    results = tuner.fit()
    rows = trial_rows(results, budget, saved_statuses(out / name))
    paths = write_outputs(out, algo, env_id, rows, base, sp, budget, command, int(reports))
    counts = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    print(paths["md"].read_text())
    return {"rows": rows, "paths": paths, "counts": counts}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Command-line entry point (see the module docstring)."""
    import shlex
    import sys

    from agents.pretrained import ALGOS

    from .train import DEFAULT_ENV, parse_env_kwargs

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--algo", required=True, choices=[a for a in ALGOS if (SPACES_DIR / f"{a}.yml").exists()])
    ap.add_argument("--env", default=DEFAULT_ENV)
    ap.add_argument("--trials", type=int, default=16)
    ap.add_argument("--budget", type=int, default=None, help="steps per trial (default: the entry's n_timesteps)")
    ap.add_argument("--address", default=None, help="a running Ray cluster (default: RAY_ADDRESS, else local)")
    ap.add_argument("--out", default="runs/tune")
    ap.add_argument("--space", default=None, help="search-space yml (default training/hyperparams/spaces/ALGO.yml)")
    ap.add_argument("--hyperparams", nargs="*", default=None, metavar="KEY=VALUE", help="fixed overrides of the entry")
    ap.add_argument("--enqueue", default=None, help="JSON list of points to try first (default: the hand-tuned entry)")
    ap.add_argument("--episodes", type=int, default=10, help="search episodes per report (seeds 20_000...)")
    ap.add_argument("--reports", type=int, default=5, help="reports (scheduler rungs) per trial")
    ap.add_argument("--scheduler", default="asha", choices=["asha", "median", "none"])
    ap.add_argument("--seed", type=int, default=0, help="training seed of every trial and Optuna's sampler seed")
    ap.add_argument("--max-concurrent", type=int, default=None)
    ap.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local instance (default: this machine's)")
    ap.add_argument("--resume", action="store_true", help="continue the interrupted search in --out")
    a = ap.parse_args(argv)
    cmd = "python -m training.tune " + " ".join(shlex.quote(x) for x in (argv if argv is not None else sys.argv[1:]))
    res = search(a.algo, a.env, trials=a.trials, budget=a.budget, address=a.address, out=a.out, space=a.space,
                 hyperparams=parse_env_kwargs(a.hyperparams), enqueue=json.loads(a.enqueue) if a.enqueue else None,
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
