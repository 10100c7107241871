"""Offline and imitation baselines on the datasets of :mod:`training.datasets`, and the distilled MPC.

``python -m training.offline --env ID [ID ...] | all [--algos bc td3bc distill] [--seeds 0 1 2] [--root DIR]
[--runs-dir DIR] [--out docs/offline] [--benchmark-dir docs/benchmark] [--update-pretrained] [--sections]``

* ``bc``: behaviour cloning, a tanh MLP regressed on the dataset's (observation, action) pairs (mean squared
  error, Adam; torch);
* ``td3bc``: TD3+BC (Fujimoto and Gu 2021) with TorchRL's ``TD3BCLoss`` (``torchrl.objectives``): twin critics,
  target policy smoothing, the actor's loss -lambda Q + (a - a_data)^2 with lambda = alpha / mean |Q|, soft
  target updates (``SoftUpdate``) and a delayed actor;
* ``distill``: the distilled MPC, BC on the ``expert`` dataset followed by DAgger rounds: the learner plays
  fresh episodes, the MPC labels every state the learner visits (it plans from the env's solver state there),
  and the union of the data is fitted again.

Every algorithm normalises the observations by the training data's mean and standard deviation (as TD3+BC
does). Selection, the benchmark's rule: every ``validation_every`` gradient steps the policy plays the validation
episodes (:data:`training.hyperparameters.VALIDATION_SEED_BASE` on, never the evaluation episodes 0..19) and the
run keeps the checkpoint with the best mean validation return; of the seeds, the one with the best validation
S is shipped. The policies are evaluated with the standard harness (:func:`training.evaluate.evaluate`) on the
20 evaluation episodes. A trained policy is an :class:`agents.mlp_policy.MLPPolicy`: its weights and
normalisation in a ``.npz`` (numpy only at inference, which is what the distilled MPC's microseconds per decision
measure).
"""

from __future__ import annotations

import argparse
import copy
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.mlp_policy import (
    MLPPolicy,
    load_mlp_policy,  # noqa: F401  (public here too)
)

from .offline_report import write_section, write_summary, write_tables

ALGOS = ("bc", "td3bc", "distill")
DEFAULTS: dict[str, dict[str, Any]] = {
    "bc": {"dataset": "medium", "steps": 5000, "batch_size": 256, "learning_rate": 1e-3, "net_arch": [64, 64],
           "validation_every": 500},
    "td3bc": {"dataset": "medium", "steps": 20000, "batch_size": 256, "learning_rate": 3e-4,
              "net_arch": [256, 256], "gamma": 0.99, "alpha": 2.5, "tau": 0.005, "policy_delay": 2,
              "validation_every": 2000},
    "distill": {"dataset": "expert", "steps": 5000, "batch_size": 256, "learning_rate": 1e-3, "net_arch": [64, 64],
                "validation_every": 500, "dagger_rounds": 2, "dagger_episodes": 20},
}
"""The hyperparameters of each algorithm (fixed beforehand, not searched)."""
VALIDATION_EPISODES = 5
DAGGER_SEED_BASE = 4_000_000
"""Seeds of the DAgger rounds' episodes (round r, episode i: base + 1000 r + i), disjoint from every other."""


# ---------------------------------------------------------------------------------------------- data
def transitions(episodes: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    """The (s, a, r, s', terminated) arrays of ``episodes`` (:func:`training.datasets.episodes_of` dicts)."""
    obs = np.concatenate([e["observations"][:-1] for e in episodes]).astype(np.float32)
    nxt = np.concatenate([e["observations"][1:] for e in episodes]).astype(np.float32)
    act = np.concatenate([np.asarray(e["actions"]).reshape(-1, 1) for e in episodes]).astype(np.float32)
    rew = np.concatenate([e["rewards"] for e in episodes]).astype(np.float32)
    term = np.concatenate([e["terminations"] for e in episodes]).astype(bool)
    return {"observation": obs, "action": act, "reward": rew, "next_observation": nxt, "terminated": term}


def _mlp(sizes: list[int], tanh_out: bool) -> Any:
    import torch

    layers: list[Any] = []
    for i in range(len(sizes) - 1):
        layers.append(torch.nn.Linear(sizes[i], sizes[i + 1]))
        layers.append(torch.nn.ReLU() if i < len(sizes) - 2 else (torch.nn.Tanh() if tanh_out else torch.nn.Identity()))
    return torch.nn.Sequential(*layers)


def _agent_of(net: Any, mean: np.ndarray, std: np.ndarray, meta: dict[str, Any]) -> MLPPolicy:
    """The numpy agent of a torch actor ``net`` (Linear/ReLU/Tanh layers) on normalised observations."""
    import torch

    lins = [m for m in net if isinstance(m, torch.nn.Linear)]
    return MLPPolicy([m.weight.detach().double().numpy().T.copy() for m in lins],
                        [m.bias.detach().double().numpy().copy() for m in lins], mean, std, meta)


def _validation_return(env_id: str, agent: MLPPolicy, episodes: int = VALIDATION_EPISODES) -> float:
    """The mean return of ``agent`` on the validation episodes (:data:`VALIDATION_SEED_BASE` on)."""
    import gymnasium as gym

    from .hyperparameters import validation_seeds

    env = gym.make(env_id)
    total = 0.0
    try:
        for s in validation_seeds(episodes):
            obs, _ = env.reset(seed=s)
            done = False
            while not done:
                obs, r, term, trunc, _ = env.step(agent.predict(obs)[0].astype(np.float32))
                total += float(r)
                done = term or trunc
    finally:
        env.close()
    return total / episodes


# ---------------------------------------------------------------------------------------------- training
class _BestCheckpoint:
    """The validation schedule of a fit: every ``validation_every`` steps (and at the last) the actor ``net`` plays
    the validation episodes; the state with the best mean return is kept, and each check is logged."""

    def __init__(self, env_id: str, net: Any, mean: np.ndarray, std: np.ndarray, hp: dict[str, Any],
                 log: list[dict[str, Any]] | None) -> None:
        self.env_id, self.net, self.mean, self.std, self.hp, self.log = env_id, net, mean, std, hp, log
        self.best: tuple[float, Any, int] = (-np.inf, None, 0)

    def step(self, step: int, loss_name: str, loss: Any) -> None:
        """Validate at ``step`` if it is due, logging ``loss_name`` = ``loss`` (a torch scalar)."""
        if step % self.hp["validation_every"] and step != self.hp["steps"]:
            return
        ret = _validation_return(self.env_id, _agent_of(self.net, self.mean, self.std, {}))
        if self.log is not None:
            self.log.append({"step": step, loss_name: loss.item(), "validation_return": ret})
        if ret > self.best[0]:
            self.best = (ret, copy.deepcopy(self.net.state_dict()), step)

    def agent(self) -> MLPPolicy:
        """The kept checkpoint as an :class:`~agents.mlp_policy.MLPPolicy` (its step and validation return in
        ``meta``)."""
        self.net.load_state_dict(self.best[1])
        return _agent_of(self.net, self.mean, self.std,
                         {"selected_step": self.best[2], "best_validation_return": self.best[0]})


def fit_bc(env_id: str, data: dict[str, np.ndarray], hp: dict[str, Any], seed: int,
           log: list[dict[str, Any]] | None = None) -> MLPPolicy:
    """Behaviour cloning on ``data``: the checkpoint with the best mean validation return."""
    import torch

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    obs, act = data["observation"], data["action"]
    mean, std = obs.mean(0).astype(np.float64), obs.std(0).astype(np.float64) + 1e-6
    x = torch.as_tensor((obs - mean) / std, dtype=torch.float32)
    y = torch.as_tensor(act, dtype=torch.float32)
    net = _mlp([obs.shape[1], *hp["net_arch"], 1], tanh_out=True)
    opt = torch.optim.Adam(net.parameters(), lr=hp["learning_rate"])
    keep = _BestCheckpoint(env_id, net, mean, std, hp, log)
    for step in range(1, hp["steps"] + 1):
        idx = torch.as_tensor(rng.integers(0, len(x), hp["batch_size"]))
        loss = torch.nn.functional.mse_loss(net(x[idx]), y[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
        keep.step(step, "loss", loss)
    return keep.agent()


def fit_td3bc(env_id: str, data: dict[str, np.ndarray], hp: dict[str, Any], seed: int,
              log: list[dict[str, Any]] | None = None) -> MLPPolicy:
    """TD3+BC with TorchRL's ``TD3BCLoss`` on ``data``: the checkpoint with the best mean validation return."""
    import torch
    from tensordict import TensorDict
    from tensordict.nn import TensorDictModule
    from torchrl.data import Bounded
    from torchrl.modules import ValueOperator
    from torchrl.objectives import SoftUpdate, TD3BCLoss

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    obs = data["observation"]
    mean, std = obs.mean(0).astype(np.float64), obs.std(0).astype(np.float64) + 1e-6
    d = obs.shape[1]
    norm = {k: torch.as_tensor((data[k] - mean) / std, dtype=torch.float32)
            for k in ("observation", "next_observation")}
    act = torch.as_tensor(data["action"])
    rew = torch.as_tensor(data["reward"]).reshape(-1, 1)
    term = torch.as_tensor(data["terminated"]).reshape(-1, 1)
    actor_net = _mlp([d, *hp["net_arch"], 1], tanh_out=True)
    actor = TensorDictModule(actor_net, in_keys=["observation"], out_keys=["action"])

    class Q(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.net = _mlp([d + 1, *hp["net_arch"], 1], tanh_out=False)

        def forward(self, o: Any, a: Any) -> Any:
            return self.net(torch.cat([o, a], -1))

    qvalue = ValueOperator(Q(), in_keys=["observation", "action"])
    loss = TD3BCLoss(actor, qvalue, action_spec=Bounded(-1.0, 1.0, (1,)), alpha=hp["alpha"],
                     num_qvalue_nets=2, loss_function="l2", deactivate_vmap=True)  # (a loop: faster on a CPU)
    loss.make_value_estimator(gamma=hp["gamma"])
    target = SoftUpdate(loss, tau=hp["tau"])
    q_opt = torch.optim.Adam(loss.qvalue_network_params.values(True, True), lr=hp["learning_rate"])
    a_opt = torch.optim.Adam(loss.actor_network_params.values(True, True), lr=hp["learning_rate"])
    n = len(act)
    keep = _BestCheckpoint(env_id, actor_net, mean, std, hp, log)
    for step in range(1, hp["steps"] + 1):
        idx = torch.as_tensor(rng.integers(0, n, hp["batch_size"]))
        td = TensorDict({"observation": norm["observation"][idx], "action": act[idx],
                         "next": {"observation": norm["next_observation"][idx], "reward": rew[idx],
                                  "terminated": term[idx], "done": term[idx]}}, batch_size=[len(idx)])
        q_loss, _ = loss.qvalue_loss(td)
        q_opt.zero_grad()
        q_loss.backward()
        q_opt.step()
        if step % hp["policy_delay"] == 0:
            a_loss, _ = loss.actor_loss(td)
            a_opt.zero_grad()
            a_loss.backward()
            a_opt.step()
            target.step()
        keep.step(step, "q_loss", q_loss)
    return keep.agent()


def dagger_data(env_id: str, agent: MLPPolicy, round_: int, episodes: int) -> dict[str, np.ndarray]:
    """One DAgger round: the learner ``agent`` plays ``episodes`` episodes (seeds :data:`DAGGER_SEED_BASE` +
    1000 round + i) and the MPC labels each visited state with its action there (the learner's action is the
    one applied)."""
    import gymnasium as gym

    from agents import make_controller

    env = gym.make(env_id)
    mpc = make_controller("mpc", env)
    obs_l, act_l = [], []
    try:
        for i in range(episodes):
            obs, _ = env.reset(seed=DAGGER_SEED_BASE + 1000 * round_ + i)
            mpc.reset()
            done = False
            while not done:
                label, _ = mpc.predict(obs, deterministic=True)
                obs_l.append(obs)
                act_l.append(np.asarray(label, dtype=np.float32).reshape(1))
                obs, _, term, trunc, _ = env.step(agent.predict(obs)[0].astype(np.float32))
                done = term or trunc
    finally:
        env.close()
    return {"observation": np.array(obs_l, dtype=np.float32), "action": np.array(act_l, dtype=np.float32)}


def train_offline(env_id: str, algo: str, seed: int, root: str | Path | None = None,
                  hyperparams: dict[str, Any] | None = None,
                  torch_threads: int | None = 1) -> tuple[MLPPolicy, dict[str, Any]]:
    """Train ``algo`` (:data:`ALGOS`) with ``seed`` on its dataset of ``env_id`` (:func:`training.datasets.load_dataset`
    from ``root``); returns the agent (its ``meta`` the run's record) and the validation log. ``torch_threads`` caps
    torch's threads (1: the measured fastest on these 2 shared cores; None leaves torch's setting)."""
    from .datasets import episodes_of, load_dataset

    if algo not in ALGOS:
        raise ValueError(f"'algo' must be one of {ALGOS}, got {algo!r}")
    from fracdamp_env.util.extras import require_extra

    require_extra("offline", "training.offline")
    import torch

    if torch_threads is not None:  # (torch's default, every core, oversubscribes beside another job: 8x slower)
        torch.set_num_threads(int(torch_threads))
    hp = {**DEFAULTS[algo], **(hyperparams or {})}
    t0 = time.perf_counter()
    ds = load_dataset(env_id, hp["dataset"], root)
    data = transitions(episodes_of(ds))
    log: list[dict[str, Any]] = []
    if algo == "td3bc":
        agent = fit_td3bc(env_id, data, hp, seed, log)
    else:
        agent = fit_bc(env_id, data, hp, seed, log)
        for r in range(hp.get("dagger_rounds", 0) if algo == "distill" else 0):
            extra = dagger_data(env_id, agent, r, hp["dagger_episodes"])
            data = {k: np.concatenate([data[k], extra[k]]) for k in ("observation", "action")}
            agent = fit_bc(env_id, data, hp, seed, log)
    agent.meta.update({"algo": algo, "env_id": env_id, "seed": seed, "dataset": ds.id,
                       "dataset_transitions": int(ds.total_steps), "hyperparams": hp,
                       "training_samples": int(len(data["observation"])),
                       "wall_clock_s": round(time.perf_counter() - t0, 1)})
    return agent, {"log": log}


def _timed(agent: Any) -> tuple[Any, list[float]]:
    """``agent`` with its ``predict`` wall-clock recorded per call (seconds) in the returned list."""
    times: list[float] = []

    class Timed:
        def __init__(self) -> None:
            self.inner = agent

        def reset(self) -> None:
            if hasattr(agent, "reset"):
                agent.reset()

        def bind(self, env: Any) -> Any:  # (the evaluation binds the controllers that read the env)
            if hasattr(agent, "bind"):
                agent.bind(env)
            return self

        def predict(self, obs: Any, **kw: Any) -> Any:
            t0 = time.perf_counter()
            out = agent.predict(obs, **kw)
            times.append(time.perf_counter() - t0)
            return out

    return Timed(), times


def offline_benchmark(env_id: str, algos: Sequence[str] = ALGOS, seeds: Sequence[int] = (0, 1, 2),
                      root: str | Path | None = None, runs_dir: str | Path = "runs/offline",
                      out: str | Path | None = "docs/offline", update_pretrained: bool = False,
                      episodes: int = 20, hyperparams: dict[str, dict[str, Any]] | None = None,
                      benchmark_dir: str | Path | None = None) -> list[dict[str, Any]]:
    """Train ``algos`` with ``seeds`` on their datasets of ``env_id``, choose each algorithm's seed by its mean S
    on the validation episodes, score every seed, the behaviour policies and the MPC on the evaluation episodes
    (0..19) with the stored optimal costs, and write ``out/<env_id>.md`` and ``.csv`` and the offline section of
    ``<benchmark_dir>/<env_id>.md`` (:mod:`training.offline_report`; the command line's default is
    ``docs/benchmark``, this function's None writes no section); with
    ``update_pretrained`` the chosen distilled MPC is copied to ``agents/pretrained/mpc-distilled_<env_id>.npz``.
    ``hyperparams`` overrides :data:`DEFAULTS` per algorithm. Returns the table's rows."""
    from agents import make_controller
    from agents.mlp_policy import distilled_path

    from .benchmark import select_seed
    from .datasets import MEDIUM_NOISE, NoisyPolicy
    from .evaluate import evaluate
    from .hyperparameters import EVAL_SEED, VALIDATION_SEED_BASE
    from .references import stored_optimal_costs
    from .run_folder import copy_atomic

    runs = Path(runs_dir)
    runs.mkdir(parents=True, exist_ok=True)
    trained: dict[str, list[tuple[int, MLPPolicy, Path]]] = {}
    for algo in algos:
        for s in seeds:
            agent, rec = train_offline(env_id, algo, s, root, (hyperparams or {}).get(algo))
            agent.meta["validation_log"] = rec["log"]
            path = agent.save(runs / f"{algo}_{env_id}_s{s}.npz")
            print(f"{algo} {env_id} seed {s}: validation return {agent.meta['best_validation_return']:.5f} at step "
                  f"{agent.meta['selected_step']}, {agent.meta['wall_clock_s']} s", flush=True)
            trained.setdefault(algo, []).append((s, agent, path))

    def scores(seed0: int, extra: list[tuple[str, Any]]) -> dict[str, Any]:
        ctrls = {f"{a}-s{s}": ag for a, lst in trained.items() for s, ag, _ in lst}
        ctrls.update(dict(extra))  # (the distilled MPCs timed per decision in place of the plain ones)
        res = evaluate(env_id, list(ctrls.items()), n_episodes=episodes, seed=seed0, out_dir=None, plot=False,
                       progress=False,
                       verbose=False, optimal_costs=stored_optimal_costs(env_id, seed0, episodes))
        episode_rows[seed0] = res.episodes
        return {r["controller"]: r for r in res.summary}

    episode_rows: dict[int, list[dict[str, Any]]] = {}
    validation = scores(VALIDATION_SEED_BASE, [])
    import gymnasium as gym

    env = gym.make(env_id)
    behaviour = NoisyPolicy(make_controller("pd", env), MEDIUM_NOISE)
    mpc, mpc_times = _timed(make_controller("mpc", env))
    env.close()
    timed: dict[str, list[float]] = {}
    extra: list[tuple[str, Any]] = [("medium (behaviour)", behaviour), ("mpc (expert)", mpc)]
    for s, ag, _ in trained.get("distill", []):
        t, timed[f"distill-s{s}"] = _timed(ag)
        extra.append((f"distill-s{s}", t))
    table = scores(EVAL_SEED, extra)
    rows: list[dict[str, Any]] = []
    for label in ("medium (behaviour)", "mpc (expert)"):
        r = table[label]
        us = 1e6 * float(np.mean(mpc_times)) if label.startswith("mpc") else float("nan")
        rows.append({"algo": label, "S": r["S_mean"], "S_std": r["S_std"], "S_per_seed": "", "shipped_seed": "",
                     "validation_S": "", "us_per_decision": us})
    for algo, lst in trained.items():
        per = np.array([table[f"{algo}-s{s}"]["S_mean"] for s, _, _ in lst])
        val = [validation[f"{algo}-s{s}"]["S_mean"] for s, _, _ in lst]
        best = select_seed([s for s, _, _ in lst], val)
        us = (1e6 * float(np.mean(timed[f"distill-s{lst[best][0]}"])) if algo == "distill" else float("nan"))
        rows.append({"algo": algo, "S": float(per.mean()), "S_std": float(per.std()),
                     "S_per_seed": " ".join(f"{x:.3f}" for x in per), "shipped_seed": lst[best][0],
                     "validation_S": " ".join(f"{x:.3f}" for x in val), "us_per_decision": us})
        if algo == "distill" and update_pretrained:
            s, ag, path = lst[best]
            dest = distilled_path(env_id)
            ag.meta.update({"selection": "the seed with the best mean S on the validation episodes "
                            f"(seeds {VALIDATION_SEED_BASE}..{VALIDATION_SEED_BASE + episodes - 1})",
                            "validation_S": val[best], "evaluation_S": float(per[best]),
                            "evaluation_episodes": episodes, "evaluation_seed": EVAL_SEED})
            ag.save(path)
            copy_atomic(path, dest)
            copy_atomic(path.with_suffix(".json"), dest.with_suffix(".json"))
    if out is not None:
        hp = {a: lst[0][1].meta["hyperparams"] for a, lst in trained.items()}
        write_tables(out, env_id, rows, episode_rows[EVAL_SEED], hp, episodes, DEFAULTS)
        if benchmark_dir is not None:
            write_section(env_id, out, benchmark_dir, DEFAULTS)
    return rows


def main(argv: Sequence[str] | None = None) -> None:
    """Command-line entry point (see the module docstring): :func:`offline_benchmark` for each ``--env``."""
    from .cli import env_id_or_all, existing_dir_or_new, seed_int

    ap = argparse.ArgumentParser(prog="python -m training.offline", description=__doc__.splitlines()[0])
    ap.add_argument("--env", nargs="+", required=True, type=env_id_or_all, help="registered ids, or all (ENV_IDS)")
    ap.add_argument("--algos", nargs="+", choices=ALGOS, default=list(ALGOS))
    ap.add_argument("--seeds", nargs="+", type=seed_int, default=[0, 1, 2])
    ap.add_argument("--root", default=None, help="the datasets' root (training.datasets)")
    ap.add_argument("--runs-dir", default="runs/offline", type=existing_dir_or_new)
    ap.add_argument("--out", default="docs/offline", type=existing_dir_or_new)
    ap.add_argument("--update-pretrained", action="store_true", help="ship the chosen distilled MPC")
    ap.add_argument("--benchmark-dir", default="docs/benchmark",
                    help="the benchmark tables that get the offline section (<dir>/<id>.md)")
    ap.add_argument("--sections", action="store_true",
                    help="train nothing: rewrite the offline section of each benchmark table from <out>/<id>.csv, "
                         "and the summary <out>/README.md")
    a = ap.parse_args(argv)
    from fracdamp_env.envs import ENV_IDS

    ids = list(ENV_IDS) if "all" in a.env else a.env
    if a.sections:
        for e in ids:
            try:
                path = write_section(e, a.out, a.benchmark_dir, DEFAULTS)
            except (FileNotFoundError, ValueError) as err:  # (no offline table for the id, or not one)
                ap.error(str(err))
            print(f"{e}: {path if path else 'no benchmark table in ' + repr(a.benchmark_dir)}", flush=True)
        print(write_summary(a.out, list(ENV_IDS)), flush=True)
        return
    for e in ids:
        t0 = time.perf_counter()
        rows = offline_benchmark(e, a.algos, a.seeds, a.root, a.runs_dir, a.out, a.update_pretrained,
                                 benchmark_dir=a.benchmark_dir)
        for r in rows:
            print(f"{e} {r['algo']}: S {r['S']:.3f} ± {r['S_std']:.3f} {r['S_per_seed']}", flush=True)
        print(f"{e}: {time.perf_counter() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main()
