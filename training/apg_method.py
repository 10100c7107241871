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
``progress.csv`` (per iteration: env steps, training cost, gradient norm, learning rate, seconds), as a
:class:`training.run_folder.RunTransaction`: locked while it trains, written staged and marked complete by its
``manifest.json`` (the budget ``n_timesteps``), so a failed or interrupted run leaves the previous one whole.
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

    plan = resolve_apg(env_id, seed=seed, timesteps=timesteps, batch_size=batch_size, horizon=horizon,
                       hyperparams=hyperparams, env_kwargs=env_kwargs, conf_file=conf_file)
    hp, seed = plan["hp"], plan["seed"]
    if save_dir is None:
        return _train_apg(env_id, plan, None, torch_threads, verbose)
    from .run_folder import RunTransaction

    # the run folder is locked from before the training to its commit; written staged, marked complete last
    with RunTransaction(Path(save_dir) / f"apg_{env_id}_s{seed}") as tx:
        policy, _, info = _train_apg(env_id, plan, tx.stage, torch_threads, verbose)
        run_dir = tx.commit(int(hp["n_timesteps"]), {"algo": "apg", "env_id": env_id, "seed": seed})
    return policy, run_dir, info


def _train_apg(env_id: str, plan: dict[str, Any], stage: Path | None, torch_threads: int | None,
               verbose: int) -> tuple[Any, Path | None, dict]:
    """:func:`train_apg` on a resolved ``plan``, the run's files written into ``stage`` (None: not saved)."""
    import torch

    hp, seed, kw = plan["hp"], plan["seed"], plan["env_kwargs"]
    if torch_threads is not None:
        torch.set_num_threads(int(torch_threads))
    torch.manual_seed(seed)
    venv = make_vector_env(env_id, kw, hp["batch_size"])
    val_env = make_vector_env(env_id, kw, hp["validation_episodes"])
    try:
        dt = float(venv.unwrapped.config.stepping.dt)
        t0 = time.perf_counter()
        shift, scale = observation_stats(venv, make_policy(hp), plan["steps"], train_env_seed(seed))
        policy = make_policy(hp, shift, scale)
        log = _optimise(policy, venv, val_env, plan, t0, verbose)
        wall = time.perf_counter() - t0
    finally:
        venv.close()
        val_env.close()
    best = log["best"]
    policy.load_state_dict(best[3])
    info = _apg_info(env_id, plan, log["env_steps"], best, wall)
    run_dir = None if stage is None else _save_apg_run(stage, policy, dt, info, log)
    return policy, run_dir, info


def _optimise(policy: Any, venv: Any, val_env: Any, plan: dict[str, Any], t0: float, verbose: int) -> dict[str, Any]:
    """The gradient steps of :func:`train_apg`: Adam on the mean episode cost of a batch of rollouts, the learning
    rate on a cosine, the gradient's norm clipped, the policy validated every ``validate_every`` iterations.
    Returns the log: per-iteration ``rows``, the validation ``val_steps``/``val_results``/``val_lengths``, the
    total ``env_steps`` and ``best`` = (mean validation return, iteration, env steps, state_dict)."""
    import torch

    hp, steps, iterations, seed = plan["hp"], plan["steps"], plan["iterations"], plan["seed"]
    opt = torch.optim.Adam(policy.parameters(), lr=hp["learning_rate"])
    lr0, lr1 = hp["learning_rate"], hp["learning_rate"] * hp["lr_final"]
    log: dict[str, Any] = {"rows": [], "val_steps": [], "val_results": [], "val_lengths": [], "env_steps": 0,
                           "best": (-math.inf, None, None, None)}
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
        log["env_steps"] += hp["batch_size"] * steps
        log["rows"].append({"iteration": it + 1, "env_steps": log["env_steps"], "train_cost": float(loss.detach()),
                            "grad_norm": grad_norm, "lr": lr, "wall_s": time.perf_counter() - t0})
        if (it + 1) % plan["validate_every"] == 0 or it + 1 == iterations:
            ret, lengths = validation_returns(policy, val_env, plan["episode_steps"])
            log["val_steps"].append(log["env_steps"])
            log["val_results"].append(ret.tolist())
            log["val_lengths"].append(lengths.tolist())
            if ret.mean() > log["best"][0]:
                log["best"] = (float(ret.mean()), it + 1, log["env_steps"], copy.deepcopy(policy.state_dict()))
            if verbose:
                print(f"iteration {it + 1}/{iterations}: training cost {float(loss):.5f}, validation "
                      f"return {ret.mean():.5f}, {time.perf_counter() - t0:.1f} s", flush=True)
    return log


def _apg_info(env_id: str, plan: dict[str, Any], env_steps: int, best: tuple, wall: float) -> dict[str, Any]:
    """What the run's ``config.yml`` records (everything needed to reproduce it), as plain data."""
    import torch

    hp = plan["hp"]
    info = {
        "algo": "apg", "residual": None, "env_id": env_id, "env_kwargs": plan["env_kwargs"], "seed": plan["seed"],
        "timesteps": env_steps, "n_envs": hp["batch_size"], "normalize": False, "hyperparams": hp,
        "iterations": plan["iterations"], "rollout_steps": plan["steps"], "wall_clock_s": round(wall, 1),
        "selected_timestep": best[2],
        "selected_iteration": best[1], "best_validation_return": best[0],
        "validation_seeds": [VALIDATION_SEED_BASE + i for i in range(hp["validation_episodes"])],
        "versions": {"torch": str(torch.__version__), "python": platform.python_version()},
        "machine": f"{platform.machine()}, {len(os.sched_getaffinity(0))} CPU cores",
    }
    return json.loads(json.dumps(info, default=str))


def _save_apg_run(run_dir: Path, policy: Any, dt: float, info: dict[str, Any], log: dict[str, Any]) -> Path:
    """The run folder's files (into the staging folder of a :class:`training.run_folder.RunTransaction`):
    ``model.pt`` (the chosen policy), ``config.yml``, ``evaluations.npz`` (the validation returns) and
    ``progress.csv`` (one row per iteration)."""
    import yaml

    from agents.apg import save_policy

    run_dir.mkdir(parents=True, exist_ok=True)
    save_policy(policy, run_dir / "model.pt", dt)
    (run_dir / "config.yml").write_text(yaml.safe_dump(info, sort_keys=False))
    np.savez(run_dir / "evaluations.npz", timesteps=np.array(log["val_steps"]), results=np.array(log["val_results"]),
             ep_lengths=np.array(log["val_lengths"]))
    with (run_dir / "progress.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(log["rows"][0]))
        w.writeheader()
        w.writerows(log["rows"])
    return run_dir
