"""The measurement that chooses the memory task: full-state control against the best memoryless feedback.

    python -m benchmarks.memory_gap [--configs NAME ...] [--episodes N] [--seed S] [--mpc-horizon SECONDS]
                                    [--mpc-iter K] [--list]

A memory task (issue 27, item 2) is a configuration of the paper's plant on which a controller that
reads the full solver state (the damper's memory) beats every tuned feedback law of the default
observation (x, v, q) by at least 0.1 in S. This script measures that gap, algorithm-independently,
for a list of candidate configurations (:data:`CANDIDATES`: a registered id and ``gym.make`` kwargs
on top of it), one markdown row each:

* J passive and J optimal (the clairvoyant open-loop bound, ``make_controller("optimal", env)``), mean
  +- std over the episodes, and their ratio: a task must have something to learn;
* S of the tuned PD (``make_controller("pd", env)``, tuned on its 16 training episodes);
* S of the best tuned saturated linear law in (x, v, q) (:class:`LinearLawController`):
  a = clip(-(k_x x + k_v v + k_q (q - q_ref)) / max_force, -1, 1), its four parameters (k_x, k_v, k_q,
  q_ref) tuned by Nelder-Mead on the PD's training episodes (seeds 1,000,000 + i, i < 16), started
  from the tuned PD with k_q = 0 and q_ref = q(0, 0), the law's order at rest; the closed loops are
  simulated together by the native vector env (:func:`vector_costs`);
* S of the LQR (``make_controller("lqr", env)``: full state at the order frozen at q(0, 0), with a
  model error that grows with eta) and of the MPC (``make_controller("mpc", env, horizon=H,
  max_iter=K)``: the full solver state and the exact model, H = --mpc-horizon / dt steps planned, K
  L-BFGS-B iterations per decision);
* gap = max(S_LQR, S_MPC) - max(S_PD, S_linear), and the row's wall-clock (tunings included).

Seeds: the episodes scored are ``reset(seed=SEED + i)``, i < N, SEED = 30_000 by default (:data:`MEMGAP_SEED`):
disjoint from
the evaluation seeds 0..19, the validation seeds 10_000... and the search's 20_000..., the RL training
seeds 100_000... and the classical tunings' 1,000,000... (:data:`agents.classical.TRAIN_SEED_BASE`).
The choice of the memory task is made here; its gap is then to be confirmed on the evaluation episodes
(``--seed 0``; seeds that overlap the tunings' are refused by :func:`training.evaluate.evaluate`).

S is per episode, (J_passive - J) / (J_passive - J_optimal), averaged (:func:`training.evaluate.evaluate`).
Timings are of this machine under its load at the time (docs/tasks.md says what ran beside).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from scipy.optimize import minimize

import fracdamp_env  # noqa: F401  (registers the ids)
from agents import make_controller
from agents.base import Controller
from agents.classical import TRAIN_SEED_BASE, PDController
from fracdamp_env.solver.laws import make_law
from training.evaluate import evaluate

MEMGAP_SEED = 30_000
"""First seed of the episodes this script scores (30_000 + i): disjoint from every other seed set."""
N_TRAIN = 16
"""Tuning episodes of the linear law: the PD's (seeds TRAIN_SEED_BASE + i, i < N_TRAIN)."""
MAX_TUNE_EVALS = 600
"""Nelder-Mead's budget of closed-loop batches for the linear law's four parameters."""

SQRT_PI = math.sqrt(math.pi)
"""The paper's heaviest damping ratio (section 6: eta = 0.05, 0.5, 1, sqrt(pi))."""

# Candidates: name -> (registered id, gym.make kwargs on top of it). Episode length changes go through
# "horizon" (seconds; the solver's memory nodes) and "max_episode_steps" (the TimeLimit) together.
CANDIDATES: dict[str, tuple[str, dict[str, Any]]] = {
    "precision": ("FracVarOrderPrecision-v0", {}),
    "memory": ("FracVarOrderMemory-v0", {}),  # the chosen visco-etasqrtpi-F3, as registered
    "flagship": ("FracVarOrderOscillator-v0", {}),
    # The flagship's starts, decisions and 10 s episodes with a heavier damper, the order law, the actuator:
    "visco-eta0.2": ("FracVarOrderOscillator-v0", {"eta": 0.2}),
    "visco-eta0.3": ("FracVarOrderOscillator-v0", {"eta": 0.3}),
    "visco-eta0.5": ("FracVarOrderOscillator-v0", {"eta": 0.5}),
    "visco-eta1": ("FracVarOrderOscillator-v0", {"eta": 1.0}),
    "visco-eta2": ("FracVarOrderOscillator-v0", {"eta": 2.0}),
    "visco-eta0.3-F2": ("FracVarOrderOscillator-v0", {"eta": 0.3, "max_force": 2.0}),
    "visco-eta0.5-F2": ("FracVarOrderOscillator-v0", {"eta": 0.5, "max_force": 2.0}),
    "visco-eta0.5-F4": ("FracVarOrderOscillator-v0", {"eta": 0.5, "max_force": 4.0}),
    "visco-eta1-F2": ("FracVarOrderOscillator-v0", {"eta": 1.0, "max_force": 2.0}),
    "visco-eta1-F4": ("FracVarOrderOscillator-v0", {"eta": 1.0, "max_force": 4.0}),
    "visco-eta1-F3": ("FracVarOrderOscillator-v0", {"eta": 1.0, "max_force": 3.0}),
    "visco-eta2-F2": ("FracVarOrderOscillator-v0", {"eta": 2.0, "max_force": 2.0}),
    "visco-eta2-F4": ("FracVarOrderOscillator-v0", {"eta": 2.0, "max_force": 4.0}),
    "visco-eta2-F3": ("FracVarOrderOscillator-v0", {"eta": 2.0, "max_force": 3.0}),
    "visco-eta2-F8": ("FracVarOrderOscillator-v0", {"eta": 2.0, "max_force": 8.0}),
    "visco-eta3-F4": ("FracVarOrderOscillator-v0", {"eta": 3.0, "max_force": 4.0}),
    "visco-eta4-F4": ("FracVarOrderOscillator-v0", {"eta": 4.0, "max_force": 4.0}),
    "visco-eta4-F8": ("FracVarOrderOscillator-v0", {"eta": 4.0, "max_force": 8.0}),
    "visco-eta2-F4-box": ("FracVarOrderOscillator-v0", {"eta": 2.0, "max_force": 4.0, "amplitude_range": None,
                                                        "x0_range": (-0.5, 0.5), "v0_range": (-1.0, 1.0)}),
    "vv-eta2-F4": ("FracVarOrderOscillator-v0", {"order_law": "viscous-viscoelastic", "eta": 2.0,
                                                 "max_force": 4.0}),
    "const0.5-eta2-F4": ("FracVarOrderOscillator-v0", {"order_law": 0.5, "eta": 2.0, "max_force": 4.0}),
    "precision-eta2-F4": ("FracVarOrderPrecision-v0", {"eta": 2.0, "max_force": 4.0}),
    # The paper's heaviest damping ratio, eta = sqrt(pi) (section 6), with a stronger actuator:
    "visco-etasqrtpi-F2": ("FracVarOrderOscillator-v0", {"eta": SQRT_PI, "max_force": 2.0}),
    "visco-etasqrtpi-F3": ("FracVarOrderOscillator-v0", {"eta": SQRT_PI, "max_force": 3.0}),
    "visco-etasqrtpi-F4": ("FracVarOrderOscillator-v0", {"eta": SQRT_PI, "max_force": 4.0}),
    "visco-etasqrtpi-F6": ("FracVarOrderOscillator-v0", {"eta": SQRT_PI, "max_force": 6.0}),
    "visco-eta1-F2-box": ("FracVarOrderOscillator-v0", {"eta": 1.0, "max_force": 2.0, "amplitude_range": None,
                                                        "x0_range": (-0.5, 0.5), "v0_range": (-1.0, 1.0)}),
    "visco-eta1-F2-A1": ("FracVarOrderOscillator-v0", {"eta": 1.0, "max_force": 2.0,
                                                       "amplitude_range": (0.5, 0.9)}),
    "visco-eta1-F2-5s": ("FracVarOrderOscillator-v0", {"eta": 1.0, "max_force": 2.0, "horizon": 5.0,
                                                       "max_episode_steps": 100}),
    "vv-eta1-F2": ("FracVarOrderOscillator-v0", {"order_law": "viscous-viscoelastic", "eta": 1.0,
                                                 "max_force": 2.0}),
    "const0.5-eta1-F2": ("FracVarOrderOscillator-v0", {"order_law": 0.5, "eta": 1.0, "max_force": 2.0}),
    "const0.3-eta1-F2": ("FracVarOrderOscillator-v0", {"order_law": 0.3, "eta": 1.0, "max_force": 2.0}),
    "visco-eta0.5-F0.5": ("FracVarOrderOscillator-v0", {"eta": 0.5, "max_force": 0.5}),
    "visco-eta0.5-box": ("FracVarOrderOscillator-v0", {"eta": 0.5, "amplitude_range": None,
                                                       "x0_range": (-0.5, 0.5), "v0_range": (-1.0, 1.0)}),
    "visco-eta0.5-dt0.1": ("FracVarOrderOscillator-v0", {"eta": 0.5, "dt": 0.1, "max_episode_steps": 100}),
    "visco-eta0.5-5s": ("FracVarOrderOscillator-v0", {"eta": 0.5, "horizon": 5.0, "max_episode_steps": 100}),
    "vv-eta0.5": ("FracVarOrderOscillator-v0", {"order_law": "viscous-viscoelastic", "eta": 0.5}),
    "vev-eta0.5": ("FracVarOrderOscillator-v0", {"order_law": "viscoelastic-viscous", "eta": 0.5}),
    "const0.5-eta0.5": ("FracVarOrderOscillator-v0", {"order_law": 0.5, "eta": 0.5}),
    "const0.5-eta1": ("FracVarOrderOscillator-v0", {"order_law": 0.5, "eta": 1.0}),
    "const0.5-eta0.5-F2": ("FracVarOrderOscillator-v0", {"order_law": 0.5, "eta": 0.5, "max_force": 2.0}),
    "const0.2-eta0.5": ("FracVarOrderOscillator-v0", {"order_law": 0.2, "eta": 0.5}),
    "const0.8-eta0.5": ("FracVarOrderOscillator-v0", {"order_law": 0.8, "eta": 0.5}),
}
DEFAULT_CONFIGS = ("flagship", "visco-eta0.5", "visco-etasqrtpi-F3", "visco-eta2-F3")
"""The flagship, the eta = 0.5 damper of the precision task at the flagship's dt, and the two heavy dampers with
the 3 N actuator that pass the 0.1 gap (docs/tasks.md, "Choosing the memory task")."""


def linear_law_actions(obs: np.ndarray, gains: Sequence[float], max_force: float) -> np.ndarray:
    """Normalised actions a = clip(-(k_x x + k_v v + k_q (q - q_ref)) / max_force, -1, 1) of observations
    (x, v, q, ...) (shape (obs_dim,) or (n, obs_dim)); ``gains`` = (k_x, k_v, k_q, q_ref). With k_q = 0 the
    q term is skipped, so the law is the PD's, float for float."""
    o = np.asarray(obs, dtype=np.float64)
    kx, kv, kq, qref = (float(g) for g in gains)
    u = -kx * o[..., 0] - kv * o[..., 1]
    if kq != 0.0:
        u = u - kq * (o[..., 2] - qref)
    return np.clip(u / max_force, -1.0, 1.0)


class LinearLawController(Controller):
    """Saturated linear feedback of the default observation (x, v, q), memoryless.

    u = clip(-(k_x x + k_v v + k_q (q - q_ref)), -max_force, max_force), a = u / max_force.

    Args:
        env: the made env (its ``max_force`` is read; it must observe (x, v, q) first).
        gains: (k_x [N/m], k_v [N s/m], k_q [N], q_ref [-]), all finite.
    """

    name = "linear"

    def __init__(self, env: Any, gains: Sequence[float]) -> None:
        super().__init__(env)
        g = tuple(float(v) for v in gains)
        if len(g) != 4:
            raise ValueError(f"'gains' must hold (k_x, k_v, k_q, q_ref), got {gains!r}")
        if not all(math.isfinite(v) for v in g):
            raise ValueError(f"'gains' must be finite, got {gains!r}")
        self.g = g
        self.max_force = float(env.unwrapped.config.actuator.max_force)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The action of :func:`linear_law_actions` for one observation, shape (1,)."""
        if obs.shape[-1] < 3:
            raise ValueError(f"LinearLawController needs (x, v, q) in the observation, got shape {obs.shape}")
        return np.array([float(linear_law_actions(obs, self.g, self.max_force))])

    def gains(self) -> dict[str, float]:
        """The parameters: k_x (N/m), k_v (N s/m), k_q (N), q_ref."""
        return dict(zip(("kx", "kv", "kq", "q_ref"), self.g, strict=True))


def make_vector_env(env_id: str, kwargs: dict[str, Any], n: int) -> Any:
    """The native vector env of ``n`` copies of the configuration (``max_episode_steps`` as the single env's)."""
    kw = dict(kwargs)
    if "max_episode_steps" not in kw:
        kw["max_episode_steps"] = gym.spec(env_id).max_episode_steps
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)


def vector_costs(venv: Any, gains: Sequence[float], seed: int) -> np.ndarray:
    """Episode costs (minus the returns, termination penalties included) of the linear law from
    ``venv.reset(seed=seed)``: env i runs the episode of seed ``seed + i`` to its end, as a single env would."""
    obs, _ = venv.reset(seed=seed)
    n = venv.num_envs
    umax = float(venv.unwrapped.config.actuator.max_force)
    cost = np.zeros(n)
    alive = np.ones(n, dtype=bool)
    while alive.any():
        a = linear_law_actions(obs, gains, umax).reshape(n, 1)
        obs, r, term, trunc, _ = venv.step(a)
        cost[alive] -= r[alive]
        alive &= ~(term | trunc)
    return cost


def tune_linear_law(env_id: str, kwargs: dict[str, Any], pd: PDController, *, n_train: int = N_TRAIN,
                    max_evals: int = MAX_TUNE_EVALS) -> dict[str, Any]:
    """Nelder-Mead over (k_x, k_v, k_q, q_ref) minimising the mean cost on the PD's training episodes,
    started from (k_p, k_d, 0, q(0, 0)). Returns the gains, the start's and the result's mean cost."""
    if n_train < 1:
        raise ValueError(f"'n_train' must be >= 1, got {n_train!r}")
    if max_evals < 1:
        raise ValueError(f"'max_evals' must be >= 1, got {max_evals!r}")
    env = gym.make(env_id, **kwargs)
    cfg = env.unwrapped.config
    q_rest = float(make_law(cfg.order_law, cfg.plant.guide_length)(0.0, 0.0))
    umax = float(cfg.actuator.max_force)
    env.close()
    venv = make_vector_env(env_id, kwargs, n_train)
    try:
        def mean_cost(g: np.ndarray) -> float:
            return float(np.mean(vector_costs(venv, g, TRAIN_SEED_BASE)))

        x0 = np.array([pd.kp, pd.kd, 0.0, q_rest])
        # The simplex: 10 % of each PD gain (or 0.1 max_force), half the force limit per unit order, 0.05 in q.
        steps = np.array([0.1 * abs(pd.kp) or 0.1 * umax, 0.1 * abs(pd.kd) or 0.1 * umax, 0.5 * umax, 0.05])
        simplex = np.vstack([x0] + [x0 + np.eye(4)[i] * steps[i] for i in range(4)])
        start_cost = mean_cost(x0)
        res = minimize(mean_cost, x0, method="Nelder-Mead",
                       options={"initial_simplex": simplex, "xatol": 1e-4, "fatol": 1e-9, "maxfev": max_evals})
    finally:
        venv.close()
    return {"gains": tuple(float(v) for v in res.x), "start_cost": start_cost, "cost": float(res.fun),
            "n_eval": int(res.nfev), "q_rest": q_rest}


def measure(name: str, env_id: str, kwargs: dict[str, Any], episodes: int, mpc_horizon_s: float = 3.0,
            mpc_iter: int = 3, seed: int = MEMGAP_SEED) -> dict[str, Any]:
    """One row: J passive / optimal, S of PD, linear law, LQR and MPC (``mpc_horizon_s`` seconds planned,
    ``mpc_iter`` iterations per decision), the gap and the wall-clock (s)."""
    t0 = time.perf_counter()
    env = gym.make(env_id, **kwargs)
    mpc = (max(1, round(mpc_horizon_s / env.unwrapped.config.stepping.dt)), int(mpc_iter))
    pd = make_controller("pd", env)
    lin = tune_linear_law(env_id, kwargs, pd)
    ctrls = [("pd", pd), ("linear", LinearLawController(env, lin["gains"])), ("lqr", make_controller("lqr", env)),
             ("mpc", make_controller("mpc", env, horizon=mpc[0], max_iter=mpc[1]))]
    res = evaluate(env_id, ctrls, n_episodes=episodes, seed=seed, env_kwargs=kwargs, out_dir=None, plot=False,
                   progress=False, verbose=False)
    env.close()
    s = {r["controller"]: r for r in res.summary}
    jp, jo = res.costs("passive"), res.costs("optimal")
    row = {"name": name, "env_id": env_id, "kwargs": kwargs, "J_passive": float(jp.mean()),
           "J_passive_std": float(jp.std()), "J_optimal": float(jo.mean()), "J_optimal_std": float(jo.std()),
           "ratio": float(jo.mean() / jp.mean()), "gap_po": float((jp - jo).mean()),
           "gap_po_std": float((jp - jo).std()), "linear_gains": lin["gains"], "linear_train": lin["cost"],
           "pd_train": lin["start_cost"], "mpc": mpc}
    for lab in ("pd", "linear", "lqr", "mpc"):
        row[f"S_{lab}"] = float(s[lab]["S_mean"])
    row["gap"] = max(row["S_lqr"], row["S_mpc"]) - max(row["S_pd"], row["S_linear"])
    row["seconds"] = time.perf_counter() - t0
    return row


HEADER = ("| config | id + kwargs | J passive | J optimal | J_opt/J_pass | J_pass - J_opt | S PD | S linear (k_q) "
          "| S LQR | S MPC | gap | s |\n|---|---|---|---|---|---|---|---|---|---|---|---|")


def markdown_row(r: dict[str, Any]) -> str:
    """The markdown row of one :func:`measure` result."""
    kw = ", ".join(f"{k}={v!r}" for k, v in r["kwargs"].items()) or "-"
    short = r["env_id"].replace("FracVarOrder", "").replace("-v0", "")
    return (f"| {r['name']} | {short} {kw} | {r['J_passive']:.4f} ± {r['J_passive_std']:.3f} "
            f"| {r['J_optimal']:.4f} ± {r['J_optimal_std']:.3f} | {r['ratio']:.2f} "
            f"| {r['gap_po']:.4f} ± {r['gap_po_std']:.4f} | {r['S_pd']:.3f} "
            f"| {r['S_linear']:.3f} ({r['linear_gains'][2]:+.2f}) | {r['S_lqr']:.3f} | {r['S_mpc']:.3f} "
            f"| {r['gap']:+.3f} | {r['seconds']:.0f} |")


def _config_name(text: str) -> str:
    """argparse type of --configs: a name of :data:`CANDIDATES`."""
    if text not in CANDIDATES:
        raise argparse.ArgumentTypeError(f"unknown configuration {text!r}; known: {', '.join(CANDIDATES)}")
    return text


def _positive(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return v


def _seed(text: str) -> int:
    """argparse type: an episode seed, an integer >= 0 whose episodes stay below the tunings' seeds."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}") from None
    if not 0 <= v < TRAIN_SEED_BASE:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, {TRAIN_SEED_BASE}) (the tunings' seeds "
                                         f"start at {TRAIN_SEED_BASE}), got {text!r}")
    return v


def _positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return v


def main(argv: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Command-line entry point (see the module docstring)."""
    ap = argparse.ArgumentParser(prog="python -m benchmarks.memory_gap", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--configs", nargs="+", type=_config_name, default=list(DEFAULT_CONFIGS),
                    help="candidate names (--list shows them)")
    ap.add_argument("--episodes", type=_positive, default=10, help="episodes scored, seeds SEED + i")
    ap.add_argument("--seed", type=_seed, default=MEMGAP_SEED, help="seed of the first episode scored")
    ap.add_argument("--mpc-horizon", type=_positive_float, default=3.0, help="MPC horizon (s)")
    ap.add_argument("--mpc-iter", type=_positive, default=3, help="MPC L-BFGS-B iterations per decision")
    ap.add_argument("--list", action="store_true", help="print the candidates and exit")
    a = ap.parse_args(argv)
    if a.list:
        for k, (eid, kw) in CANDIDATES.items():
            print(f"{k}: {eid} {kw}")
        return []
    print(f"{a.episodes} episodes, seeds {a.seed}..{a.seed + a.episodes - 1}; MPC H = {a.mpc_horizon} s, "
          f"k = {a.mpc_iter}\n")
    print(HEADER, flush=True)
    rows = []
    for name in a.configs:
        eid, kw = CANDIDATES[name]
        r = measure(name, eid, kw, a.episodes, a.mpc_horizon, a.mpc_iter, seed=a.seed)
        rows.append(r)
        print(markdown_row(r), flush=True)
    return rows


if __name__ == "__main__":
    main()
