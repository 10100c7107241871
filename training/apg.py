"""Analytic policy gradients (APG): a torch policy trained by backpropagation through the plant.

    python -m training.train --algo apg --env FracVarOrderOscillator-v0 [--seed S] [--timesteps N]

The method is full-episode backpropagation through time. Each iteration draws a batch of ``batch_size``
training episodes from the native vector env, rolls the :class:`agents.apg.APGPolicy` through them with
:func:`fracdamp_env.gradients.torch_plant.env_rollout` (the env's own reset, action clipping, force and reward; the
plant's exact reverse mode), and takes one Adam step on the gradient of the mean episode cost
J = -return (the gradient's norm clipped at ``grad_clip``, the learning rate on a cosine from
``learning_rate`` down to ``lr_final`` times it). Why full episodes and no critic: an episode is 200
decisions and the plant, damped and driven by a bounded force, does not amplify a perturbation over that
span, so the gradient of the whole episode is well conditioned (and one iteration costs about 1 s at
batch 32 on one core); the exact return is then the objective, with no critic's bias nor a horizon to tune.
``horizon`` (decisions per training rollout) can be set below the episode for a cheaper, truncated
variant (the policy then learns the first ``horizon`` steps of each episode only); no shipped entry does.

Seeds, as :func:`training.train.train` draws them: the first batch is ``reset(seed=100_000 + 1000 seed)``
(env i: that + i) and every later batch continues the envs' generators, so training never sees a
validation episode (10_000..) or an evaluation episode (0..19). Every ``validation_freq`` env steps (rounded to
whole iterations; and after the last) the policy plays the validation episodes ``reset(seed=10_000 + i)``, i <
``validation_episodes``, through the real env's ``step`` (with its termination and observation noise); the
run keeps the checkpoint with the best mean validation return (``select_best`` of the SB3 runs, always on).

Where training differs from the env (``env_rollout``): no observation noise (every registered id has
``obs_noise_std = 0``), no termination (|x| > L or |v| > v_lim would end the episode with a penalty;
training rollouts go on) and no autoreset. The policy's observation shift and scale are the mean and
standard deviation of (x, v, q) over the first batch under the initial policy (then frozen).

Hyperparameters: ``training/hyperparams/apg.yml``, keyed by env id, with the keys of :data:`DEFAULTS`.
A run writes ``<save_dir>/apg_<env_id>_s<seed>/``: ``model.pt`` (the chosen checkpoint, :mod:`agents.apg`),
``config.yml``, ``evaluations.npz`` (validation returns, as SB3's EvalCallback writes them) and
``progress.csv`` (per iteration: env steps, training cost, gradient norm, learning rate, seconds).
"""

from __future__ import annotations

import copy
import csv
import json
import math
import numbers
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from .hyperparameters import HYPERPARAMS_DIR, VALIDATION_SEED_BASE, count, read_zoo_entry, seed_arg, train_env_seed

APG_FILE = HYPERPARAMS_DIR / "apg.yml"

DEFAULTS: dict[str, Any] = {
    "n_timesteps": 200_000,       # env steps of training: iterations = ceil(n_timesteps / (batch_size horizon))
    "batch_size": 32,             # training episodes per gradient step
    "horizon": None,              # decisions per training rollout; None: the whole episode
    "learning_rate": 3.0e-3,      # Adam's initial step
    "lr_final": 0.1,              # the cosine schedule ends at lr_final * learning_rate
    "grad_clip": 1.0,             # largest gradient norm
    "net_arch": [32, 32],
    "activation": "tanh",
    "clock_frequencies": [],      # rad/s: sin(w t), cos(w t) features of the episode clock
    "validation_freq": 32_000,    # env steps between validations (rounded to whole iterations, >= 1)
    "validation_episodes": 5,     # episodes reset(seed=10_000 + i)
    "env_kwargs": {},
}
"""The keys of an ``apg.yml`` entry and their defaults."""


def _positive_float(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"'{name}' must be a finite number > 0, got {value!r}")
    return float(value)


def check_apg_hyperparams(hp: dict[str, Any]) -> dict[str, Any]:
    """``hp`` merged over :data:`DEFAULTS` and checked; ValueError / TypeError naming the key (an unknown key,
    a count < 1, a non-positive rate, ``lr_final`` outside (0, 1], a bad architecture)."""
    if not isinstance(hp, dict):
        raise TypeError(f"'hyperparams' must be a mapping, got {hp!r}")
    unknown = sorted(set(hp) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"unknown APG hyperparameter(s) {unknown}; known: {sorted(DEFAULTS)}")
    out = {**copy.deepcopy(DEFAULTS), **copy.deepcopy(hp)}
    for key in ("n_timesteps", "batch_size", "validation_freq", "validation_episodes"):
        out[key] = count(key, out[key])
    if out["horizon"] is not None:
        out["horizon"] = count("horizon", out["horizon"])
    for key in ("learning_rate", "grad_clip"):
        out[key] = _positive_float(key, out[key])
    out["lr_final"] = _positive_float("lr_final", out["lr_final"])
    if out["lr_final"] > 1.0:
        raise ValueError(f"'lr_final' must lie in (0, 1] (a fraction of learning_rate), got {out['lr_final']!r}")
    from agents.apg import check_arch

    out["net_arch"], out["activation"], out["clock_frequencies"] = check_arch(
        out["net_arch"], out["activation"], out["clock_frequencies"])
    if not isinstance(out["env_kwargs"], dict) or not all(isinstance(k, str) for k in out["env_kwargs"]):
        raise TypeError(f"'env_kwargs' must be a mapping of keyword arguments, got {out['env_kwargs']!r}")
    return out


def load_apg_hyperparams(env_id: str, conf_file: str | Path | None = None) -> dict[str, Any]:
    """The checked entry of ``env_id`` in ``apg.yml`` (or ``conf_file``, a file of the same format)."""
    return check_apg_hyperparams(read_zoo_entry(conf_file if conf_file is not None else APG_FILE, env_id))


def _unsupported_task(env_id: str, env_kwargs: dict) -> str | None:
    """Why the env ``gym.make(env_id, **env_kwargs)`` cannot be differentiated, or None."""
    import gymnasium as gym

    import fracdamp_env  # noqa: F401  (registers the ids)
    from fracdamp_env.gradients.torch_plant import rollout_unsupported

    env = gym.make(env_id, **env_kwargs)
    try:
        return rollout_unsupported(env.unwrapped.config)
    finally:
        env.close()


def episode_steps(env_id: str, env_kwargs: dict | None = None) -> int:
    """Decisions in one episode of ``env_id``: its registered TimeLimit (``horizon / dt`` steps)."""
    import gymnasium as gym

    import fracdamp_env  # noqa: F401  (registers the ids)

    spec = gym.spec(env_id)
    if spec.max_episode_steps:
        return int(spec.max_episode_steps)
    env = gym.make(env_id, **(env_kwargs or {}))
    cfg = env.unwrapped.config
    env.close()
    return int(round(cfg.horizon / cfg.stepping.dt))


def make_vector_env(env_id: str, env_kwargs: dict, num_envs: int) -> Any:
    """The native vector env of ``env_id`` with ``num_envs`` envs (``gym.make_vec(..., "vector_entry_point")``)."""
    import gymnasium as gym

    import fracdamp_env  # noqa: F401  (registers the ids)

    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **env_kwargs)


def resolve_apg(env_id: str, *, seed: int = 0, timesteps: int | None = None, batch_size: int | None = None,
                horizon: int | None = None, hyperparams: dict | None = None, env_kwargs: dict | None = None,
                conf_file: str | Path | None = None) -> dict[str, Any]:
    """The checked settings of an APG run before any work: ``hp`` (every key of :data:`DEFAULTS`), ``seed``,
    ``env_kwargs``, ``steps`` (decisions per training rollout), ``episode_steps``, ``iterations`` and
    ``validate_every`` (iterations between validations).

    Arguments override the file's entry; TypeError / ValueError naming the argument (a seed outside
    [0, 2**32 - 1], a non-positive ``timesteps``, ``batch_size`` or ``horizon``, a horizon longer than the
    episode, an unknown key, an observation other than the default one, a task the differentiable rollout
    cannot follow: an actuator delay or a seismic record, see
    :func:`fracdamp_env.gradients.torch_plant.rollout_unsupported`).
    """
    seed = seed_arg("seed", seed)
    given = {"n_timesteps": timesteps, "batch_size": batch_size, "horizon": horizon}
    names = {"n_timesteps": "timesteps", "batch_size": "batch_size", "horizon": "horizon"}
    given = {k: count(names[k], v) for k, v in given.items() if v is not None}
    if env_kwargs is not None and not isinstance(env_kwargs, dict):
        raise TypeError(f"'env_kwargs' must be a dict, got {env_kwargs!r}")
    raw = read_zoo_entry(conf_file if conf_file is not None else APG_FILE, env_id)
    raw.update(hyperparams or {})
    raw.update(given)
    hp = check_apg_hyperparams(raw)
    kw = {**hp["env_kwargs"], **(env_kwargs or {})}
    if kw.get("observation", "default") != "default":
        raise ValueError(f"'env_kwargs' sets observation={kw['observation']!r}: APG observes (x, v, q), the "
                         "default observation (clock features: 'clock_frequencies')")
    unsupported = _unsupported_task(env_id, kw)
    if unsupported:
        raise ValueError(f"'env_id' = {env_id!r} with env_kwargs {kw!r} {unsupported}")
    n_ep = episode_steps(env_id, kw)
    steps = n_ep if hp["horizon"] is None else hp["horizon"]
    if steps > n_ep:
        raise ValueError(f"'horizon' must be at most the episode's {n_ep} steps, got {steps}")
    per_iteration = hp["batch_size"] * steps
    iterations = math.ceil(hp["n_timesteps"] / per_iteration)
    every = max(1, round(hp["validation_freq"] / per_iteration))
    return {"hp": hp, "seed": seed, "env_kwargs": kw, "steps": steps, "episode_steps": n_ep,
            "iterations": iterations, "validate_every": every}


class ClockedPolicy:
    """``policy`` as :func:`fracdamp_env.gradients.torch_plant.env_rollout` calls it, ``policy(obs)``, with the episode
    time t = n dt of its n-th call (s) passed on for the clock features; :meth:`restart` sets n = 0."""

    def __init__(self, policy: Any, dt: float) -> None:
        self.policy, self.dt, self.n = policy, float(dt), 0

    def restart(self) -> ClockedPolicy:
        """Start a new episode (t = 0); returns self."""
        self.n = 0
        return self

    def __call__(self, obs: Any) -> Any:
        """Actions (N, 1) for observations (N, 3) at t = n dt."""
        out = self.policy(obs, self.n * self.dt)
        self.n += 1
        return out


def rollout_return(venv: Any, policy: Any, steps: int, seed: int | None = None) -> tuple[Any, dict]:
    """(returns (N,), per-step tensors) of ``policy`` (an :class:`agents.apg.APGPolicy`) over ``steps``
    decisions of ``venv`` from ``reset(seed=seed)``, differentiable through the plant (``env_rollout``)."""
    from fracdamp_env.gradients.torch_plant import env_rollout

    dt = float(venv.unwrapped.config.stepping.dt)
    return env_rollout(venv, ClockedPolicy(policy, dt), steps, seed=seed)


def episode_cost(venv: Any, policy: Any, steps: int, seed: int | None = None) -> Any:
    """The training loss: the mean over ``venv``'s N episodes of the cost J = -return of ``policy`` over
    ``steps`` decisions from ``reset(seed=seed)`` (a torch scalar, differentiable in the policy's weights)."""
    returns, _ = rollout_return(venv, policy, steps, seed=seed)
    return -returns.mean()


def validation_returns(policy: Any, venv: Any, steps: int, seed: int = VALIDATION_SEED_BASE) -> tuple[np.ndarray,
                                                                                                     np.ndarray]:
    """(returns, lengths) of the deterministic ``policy`` on ``venv``'s episodes ``reset(seed=seed + i)``
    through the real env's ``step`` (termination and noise included), each episode up to its end or
    ``steps`` decisions."""
    import torch

    obs, _ = venv.reset(seed=seed)
    n = venv.num_envs
    dt = float(venv.unwrapped.config.stepping.dt)
    total, length = np.zeros(n), np.zeros(n, dtype=np.int64)
    alive = np.ones(n, dtype=bool)
    with torch.no_grad():
        for k in range(steps):
            a = policy(torch.from_numpy(np.asarray(obs, dtype=np.float64)), k * dt).numpy()
            obs, r, term, trunc, _ = venv.step(a.astype(np.float32))
            total[alive] += r[alive]
            length[alive] += 1
            alive &= ~(term | trunc)
            if not alive.any():
                break
    return total, length


def observation_stats(venv: Any, policy: Any, steps: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation (floored at 1e-3 of the units) of (x, v, q) over ``venv``'s episodes
    ``reset(seed=seed)`` under ``policy`` (no gradient)."""
    import torch

    with torch.no_grad():
        _, rec = rollout_return(venv, policy, steps, seed=seed)
    obs = np.stack([rec["x"].numpy(), rec["v"].numpy(), rec["q"].numpy()], axis=-1).reshape(-1, 3)
    return obs.mean(axis=0), np.maximum(obs.std(axis=0), 1e-3)


def make_policy(hp: dict[str, Any], obs_shift: Any = (0.0, 0.0, 0.0), obs_scale: Any = (1.0, 1.0, 1.0)) -> Any:
    """A fresh :class:`agents.apg.APGPolicy` of ``hp``'s architecture; its last layer starts at a tenth of
    torch's initialisation (the first actions are small)."""
    import torch

    from agents.apg import APGPolicy

    policy = APGPolicy(hp["net_arch"], hp["activation"], hp["clock_frequencies"], obs_shift, obs_scale)
    with torch.no_grad():
        policy.net[-1].weight.mul_(0.1)
        policy.net[-1].bias.zero_()
    return policy


def train_apg(env_id: str, *, seed: int = 0, timesteps: int | None = None, batch_size: int | None = None,
              horizon: int | None = None, hyperparams: dict | None = None, env_kwargs: dict | None = None,
              conf_file: str | Path | None = None, save_dir: str | Path | None = "runs/models",
              torch_threads: int | None = 1, verbose: int = 0) -> tuple[Any, Path | None, dict]:
    """Train an APG policy on ``env_id`` (module docstring); returns (the chosen policy, the run directory or
    None when ``save_dir`` is None, the run info of ``config.yml``).

    ``timesteps`` (env steps), ``batch_size`` (episodes per gradient step) and ``horizon`` (decisions per
    rollout) override the entry of ``apg.yml`` (or ``conf_file``), ``hyperparams`` any of its keys
    (:func:`resolve_apg` checks them all before any work). ``torch_threads`` caps torch's threads.
    """
    import torch

    from agents.apg import save_policy

    plan = resolve_apg(env_id, seed=seed, timesteps=timesteps, batch_size=batch_size, horizon=horizon,
                       hyperparams=hyperparams, env_kwargs=env_kwargs, conf_file=conf_file)
    hp, seed, kw, steps, iterations = plan["hp"], plan["seed"], plan["env_kwargs"], plan["steps"], plan["iterations"]
    if torch_threads is not None:
        torch.set_num_threads(int(torch_threads))
    torch.manual_seed(seed)
    venv = make_vector_env(env_id, kw, hp["batch_size"])
    val_env = make_vector_env(env_id, kw, hp["validation_episodes"])
    try:
        dt = float(venv.unwrapped.config.stepping.dt)
        t0 = time.perf_counter()
        shift, scale = observation_stats(venv, make_policy(hp), steps, train_env_seed(seed))
        policy = make_policy(hp, shift, scale)
        opt = torch.optim.Adam(policy.parameters(), lr=hp["learning_rate"])
        lr0, lr1 = hp["learning_rate"], hp["learning_rate"] * hp["lr_final"]
        rows: list[dict[str, float]] = []
        val_steps, val_results, val_lengths = [], [], []
        best = (-math.inf, None, None, None)  # (mean validation return, iteration, env steps, state_dict)
        env_steps = 0
        for it in range(iterations):
            frac = it / max(iterations - 1, 1)
            lr = lr1 + 0.5 * (lr0 - lr1) * (1.0 + math.cos(math.pi * frac))
            for g in opt.param_groups:
                g["lr"] = lr
            # the first batch re-draws the episodes of the statistics; later ones continue the generators
            loss = episode_cost(venv, policy, steps, seed=train_env_seed(seed) if it == 0 else None)
            opt.zero_grad()
            loss.backward()
            grad_norm = float(torch.nn.utils.clip_grad_norm_(policy.parameters(), hp["grad_clip"]))
            if math.isfinite(grad_norm):
                opt.step()
            env_steps += hp["batch_size"] * steps
            rows.append({"iteration": it + 1, "env_steps": env_steps, "train_cost": float(loss.detach()),
                         "grad_norm": grad_norm, "lr": lr, "wall_s": time.perf_counter() - t0})
            if (it + 1) % plan["validate_every"] == 0 or it + 1 == iterations:
                ret, lengths = validation_returns(policy, val_env, plan["episode_steps"])
                val_steps.append(env_steps)
                val_results.append(ret.tolist())
                val_lengths.append(lengths.tolist())
                if ret.mean() > best[0]:
                    best = (float(ret.mean()), it + 1, env_steps, copy.deepcopy(policy.state_dict()))
                if verbose:
                    print(f"iteration {it + 1}/{iterations}: training cost {float(loss):.5f}, validation "
                          f"return {ret.mean():.5f}, {time.perf_counter() - t0:.1f} s", flush=True)
        wall = time.perf_counter() - t0
    finally:
        venv.close()
        val_env.close()
    policy.load_state_dict(best[3])
    info = {
        "algo": "apg", "residual": None, "env_id": env_id, "env_kwargs": kw, "seed": seed,
        "timesteps": env_steps, "n_envs": hp["batch_size"], "normalize": False, "hyperparams": hp,
        "iterations": iterations, "rollout_steps": steps, "wall_clock_s": round(wall, 1),
        "selected_timestep": best[2],
        "selected_iteration": best[1], "best_validation_return": best[0],
        "validation_seeds": [VALIDATION_SEED_BASE + i for i in range(hp["validation_episodes"])],
        "versions": {"torch": str(torch.__version__), "python": platform.python_version()},
        "machine": f"{platform.machine()}, {len(os.sched_getaffinity(0))} CPU cores",
    }
    info = json.loads(json.dumps(info, default=str))
    run_dir = None
    if save_dir is not None:
        import yaml

        run_dir = Path(save_dir) / f"apg_{env_id}_s{seed}"
        run_dir.mkdir(parents=True, exist_ok=True)
        save_policy(policy, run_dir / "model.pt", dt)
        (run_dir / "config.yml").write_text(yaml.safe_dump(info, sort_keys=False))
        np.savez(run_dir / "evaluations.npz", timesteps=np.array(val_steps), results=np.array(val_results),
                 ep_lengths=np.array(val_lengths))
        with (run_dir / "progress.csv").open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return policy, run_dir, info


CHECK_EPISODES = 3
"""Evaluation episodes (seeds 0..2) whose scores a shipped policy's yml records for tests/test_apg.py."""


def evaluate_policy_file(env_id: str, model: str | Path, env_kwargs: dict, n_episodes: int = 20,
                         seed: int = 0) -> dict[str, Any]:
    """The standard harness (:func:`training.evaluate.evaluate`, passive and optimal references) on the APG
    policy file ``model``: {"episodes", "seed", "mean_return", "std_return", "S", "S_std", "S_episodes"} over
    the episodes ``reset(seed=seed + i)``, i < n_episodes (``S_episodes``: each episode's S in order)."""
    from agents.apg import load_apg

    from .evaluate import evaluate

    res = evaluate(env_id, [("apg", load_apg(model))], n_episodes=n_episodes, seed=seed, out_dir=None,
                   env_kwargs=env_kwargs, plot=False, progress=False, verbose=False)
    row = next(r for r in res.summary if r["controller"] == "apg")
    return {"episodes": int(n_episodes), "seed": int(seed), "mean_return": float(row["return_mean"]),
            "std_return": float(row["return_std"]), "S": float(row["S_mean"]), "S_std": float(row["S_std"]),
            "S_episodes": [float(r.metrics["S"]) for r in res.records if r.controller == "apg"]}


def benchmark_apg(env_id: str, seeds: list[int], *, out_dir: str | Path = "runs/apg", ship: bool = False,
                  reuse: bool = False, verbose: int = 1) -> dict[str, Any]:
    """Train APG on ``env_id`` once per seed (its ``apg.yml`` entry), score each run with the standard harness on
    the 20 evaluation episodes (seeds 0..19), and report per seed and over the seeds (mean +- std of each
    seed's mean S and return, wall-clock, env steps; the IQM of the seeds x episodes S with its 95 %
    stratified-bootstrap interval when rliable is installed, :mod:`training.iqm`). With ``reuse`` a seed
    whose run folder under ``out_dir/models`` holds a model is evaluated, not retrained. With ``ship`` the
    run with the best validation return (never the evaluation episodes) is copied to
    ``agents/pretrained/apg_<env_id>.pt`` with a ``.yml`` recording its configuration, its evaluation, its
    score on the first :data:`CHECK_EPISODES` evaluation episodes and on 20 held-out episodes (seeds
    500_000..). Writes ``out_dir/<env_id>.yml``."""
    import shutil

    import yaml

    from agents.apg import apg_path

    from .hyperparameters import EVAL_SEED, HELDOUT_SEED

    if not seeds:
        raise ValueError(f"'seeds' must name at least one seed, got {seeds!r}")
    out_dir = Path(out_dir)
    runs = []
    for s in seeds:
        run_dir = out_dir / "models" / f"apg_{env_id}_s{s}"
        if reuse and (run_dir / "model.pt").exists() and (run_dir / "config.yml").exists():
            info = yaml.safe_load((run_dir / "config.yml").read_text())
        else:
            _, run_dir, info = train_apg(env_id, seed=s, save_dir=out_dir / "models", verbose=0)
        ev = evaluate_policy_file(env_id, run_dir / "model.pt", info["env_kwargs"], 20, EVAL_SEED)
        runs.append({"seed": s, "run_dir": str(run_dir), "wall_clock_s": info["wall_clock_s"],
                     "env_steps": info["timesteps"], "iterations": info["iterations"],
                     "selected_iteration": info["selected_iteration"],
                     "best_validation_return": info["best_validation_return"], "evaluation": ev})
        if verbose:
            print(f"{env_id} seed {s}: S = {ev['S']:.4f} +- {ev['S_std']:.4f}, return {ev['mean_return']:.5f}, "
                  f"{info['wall_clock_s']} s, {info['timesteps']} env steps (validation "
                  f"{info['best_validation_return']:.5f} at iteration {info['selected_iteration']})", flush=True)
    S = np.array([r["evaluation"]["S"] for r in runs])
    R = np.array([r["evaluation"]["mean_return"] for r in runs])
    summary = {"env_id": env_id, "seeds": list(seeds), "S_mean": float(S.mean()), "S_std": float(S.std()),
               "return_mean": float(R.mean()), "return_std": float(R.std()),
               "wall_clock_s_mean": float(np.mean([r["wall_clock_s"] for r in runs])),
               "env_steps": int(runs[0]["env_steps"]), "runs": runs}
    try:
        from .iqm import iqm_intervals

        m = np.array([r["evaluation"]["S_episodes"] for r in runs])
        summary["S_iqm"] = [float(v) for v in iqm_intervals({"apg": m})["apg"]]
    except ImportError:
        pass
    if ship:
        best = max(runs, key=lambda r: r["best_validation_return"])
        run_dir = Path(best["run_dir"])
        info = yaml.safe_load((run_dir / "config.yml").read_text())
        dest = apg_path(env_id)
        shutil.copy(run_dir / "model.pt", dest)
        meta = {"algo": "apg", "env_id": env_id, "seed": best["seed"], "residual": None,
                "env_kwargs": info["env_kwargs"], "config": info,
                "selected_by": "best mean validation return over the seeds (episodes 10000..)",
                "evaluation": best["evaluation"],
                "check": evaluate_policy_file(env_id, dest, info["env_kwargs"], CHECK_EPISODES, EVAL_SEED),
                "heldout": evaluate_policy_file(env_id, dest, info["env_kwargs"], 20, HELDOUT_SEED)}
        dest.with_suffix(".yml").write_text(yaml.safe_dump(meta, sort_keys=False))
        summary["shipped"] = {"seed": best["seed"], "evaluation": meta["evaluation"], "heldout": meta["heldout"]}
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / f"{env_id}.yml").write_text(yaml.safe_dump(summary, sort_keys=False))
    if verbose:
        print(f"{env_id}: S = {summary['S_mean']:.4f} +- {summary['S_std']:.4f} over seeds {list(seeds)} "
              f"(per seed {' '.join(f'{x:.4f}' for x in S)}), return {summary['return_mean']:.5f} +- "
              f"{summary['return_std']:.5f}, {summary['wall_clock_s_mean']:.1f} s, {summary['env_steps']} env steps"
              + (", IQM {:.4f} [{:.4f}, {:.4f}]".format(*summary["S_iqm"]) if "S_iqm" in summary else ""),
              flush=True)
    return summary


def main(argv: list[str] | None = None) -> None:
    """``python -m training.apg --env ID [ID ...] [--seeds 0 1 2] [--out-dir runs/apg] [--update-pretrained]
    [--reuse]``: the APG benchmark of :func:`benchmark_apg`."""
    import argparse

    from .cli import env_id, existing_dir_or_new, seed_int

    ap = argparse.ArgumentParser(prog="python -m training.apg", description=benchmark_apg.__doc__)
    ap.add_argument("--env", required=True, type=env_id, nargs="+")
    ap.add_argument("--seeds", type=seed_int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--out-dir", type=existing_dir_or_new, default=Path("runs/apg"))
    ap.add_argument("--update-pretrained", action="store_true",
                    help="ship the run with the best validation return to agents/pretrained/apg_<id>.pt")
    ap.add_argument("--reuse", action="store_true", help="evaluate the runs already under --out-dir, do not retrain")
    args = ap.parse_args(argv)
    for e in args.env:
        try:
            load_apg_hyperparams(e)
        except (ValueError, TypeError) as exc:
            ap.error(f"argument --env: {exc}")
    import torch

    torch.set_num_threads(1)
    for e in args.env:
        benchmark_apg(e, args.seeds, out_dir=args.out_dir, ship=args.update_pretrained, reuse=args.reuse)


if __name__ == "__main__":
    main()
