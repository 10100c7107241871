"""Env-steps per second of the native vector env against Gymnasium's CartPoleVectorEnv.

For N in {1, 64, 1024} both vector envs are stepped in the same process with actions
pre-sampled outside the timed loop (random uniform in [-1, 1] for ours, random 0/1 for
CartPole), autoresets included, the solver at its default accuracy. Prints a table and
the ratio ours / CartPole at N = 1024 (target >= 0.5). Each figure is the best of four
runs of about 0.5 s, alternating with CartPole's in the same process. Batches of at least
``BatchSolver.parallel_min_rows`` rows are stepped on ``BatchSolver.threads`` threads
(CartPoleVectorEnv uses one); the N = 1024 row is also measured on one thread, and with
the opt-in third-order scheme (``scheme="am3"``, 2 steps per dt, at least the default
accuracy: worst error 4.4e-6 against the trapezoid's 9.3e-6 in ``benchmarks/accuracy.py``).
The default id is ``FracVarOrderPrecision-v0`` (dt = 0.01 s, 4 solver steps per env-step, the
configuration this benchmark has always measured); the flagship takes 20 per env-step.

Run: ``python -m benchmarks.vector_throughput [--env ID] [--seconds 0.5]``.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

import fracdamp_env  # noqa: F401  (registers the ids)

SIZES = (1, 64, 1024)


def _rate(env, actions: np.ndarray, seconds: float) -> float:
    """Env-steps/s of one timed run of about ``seconds`` over the pre-sampled ``actions``."""
    n_envs = actions.shape[1]
    steps = 0
    t0 = time.perf_counter()
    while True:
        for k in range(len(actions)):
            env.step(actions[k])
        steps += len(actions)
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return steps * n_envs / dt


def paired(env, actions: np.ndarray, ref, ref_actions: np.ndarray, seconds: float,
           rounds: int = 4) -> tuple[float, float]:
    """Best env-steps/s of ``env`` and of ``ref`` over ``rounds`` alternating timed runs (after a warm-up).

    Alternating the two in one process puts both under the same load of this shared
    machine, so their ratio is steadier than that of two separate measurements.
    """
    for e, acts in ((env, actions), (ref, ref_actions)):
        e.reset(seed=0)
        for k in range(min(20, len(acts))):
            e.step(acts[k])
    best, best_ref = 0.0, 0.0
    for _ in range(rounds):
        best = max(best, _rate(env, actions, seconds))
        best_ref = max(best_ref, _rate(ref, ref_actions, seconds))
    return best, best_ref


def main(argv: list[str] | None = None) -> dict[int, tuple[float, float]]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=0.5, help="length of one timed run (4 per env and size)")
    parser.add_argument("--env", default="FracVarOrderPrecision-v0")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    rows = {}
    for n in SIZES:
        n_steps = max(10, min(2000, 20000 // n))
        ours = gym.make_vec(args.env, num_envs=n, vectorization_mode="vector_entry_point")
        acts = rng.uniform(-1, 1, size=(n_steps, n, 1)).astype(np.float32)
        cart = CartPoleVectorEnv(num_envs=n)
        cacts = rng.integers(0, 2, size=(n_steps * 10, n))
        rows[n] = paired(ours, acts, cart, cacts, args.seconds)
        if n == SIZES[-1]:
            solver = ours.unwrapped.solver
            threads = solver.threads if n >= solver.parallel_min_rows else 1
            solver.threads = 1
            one_thread = paired(ours, acts, cart, cacts, args.seconds)
            am3 = gym.make_vec(args.env, num_envs=n, vectorization_mode="vector_entry_point",
                               scheme="am3")
            am3_rates = paired(am3, acts, cart, cacts, args.seconds)
    print(f"{'N':>6} | {args.env:>26} | {'CartPoleVectorEnv':>18} | ratio")
    for n, (a, b) in rows.items():
        print(f"{n:>6} | {a:>20,.0f} st/s | {b:>12,.0f} st/s | {a / b:.3f}")
    a, b = rows[SIZES[-1]]
    for label, (x, y) in (("on 1 thread", one_thread), (f"scheme='am3' ({threads} thread(s))", am3_rates)):
        print(f"  N = {SIZES[-1]} {label}: {x:,.0f} st/s against {y:,.0f}, ratio {x / y:.3f}")
    print(f"ratio at N = {SIZES[-1]}: {a / b:.3f} on {threads} thread(s)  (target >= 0.5, default accuracy)")
    return rows


if __name__ == "__main__":
    main()
