"""The vector env's default threads on a quiet machine and beside a learner: env-steps/s against one thread.

An RL learner runs beside the env by design; with two cores and the learner's torch threads on both, a
parallel region that waits at its barrier for a descheduled thread ran at 0.31x one thread (N = 1024,
before :class:`fracdamp_env.util.thread_choice.ThreadChooser`). For N in (1024, 8192) this times the flagship's
vector env with ``threads = 1`` (fixed) and with the default (no ``threads`` set: one thread while the rest
of the machine keeps the cores busy, else the CPUs' count), in alternation, in two conditions:

* quiet: nothing else started by this script (other processes of the machine are not controlled: say so);
* loaded: a torch process doing 512 x 512 matrix products on 2 threads, started before and stopped after.

It prints the env-steps/s of each and the ratio default / one thread (targets: >= 0.9 loaded, and >= 1.5
quiet at N = 8192).

Usage: python -m benchmarks.threads_load [--rounds 3] [--steps 200]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np

import fracdamp_env  # noqa: F401  (registers the ids)

LOAD = ("import torch\ntorch.set_num_threads(2)\na = torch.randn(512, 512)\n"
        "while True:\n    a = torch.tanh(a @ a)\n")


def rate(n: int, threads: int | None, steps: int) -> float:
    """Env-steps/s of ``steps`` steps of an ``n``-env vector env (after 64 warm-up steps)."""
    venv = gym.make_vec("FracVarOrderOscillator-v0", num_envs=n, vectorization_mode="vector_entry_point")
    if threads is not None:
        venv.unwrapped.solver.threads = threads
    venv.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps + 64, n, 1)).astype(np.float32)
    for a in actions[:64]:
        venv.step(a)
    t0 = time.perf_counter()
    for a in actions[64:]:
        venv.step(a)
    return n * steps / (time.perf_counter() - t0)


def measure(sizes: tuple[int, ...], rounds: int, steps: int) -> dict[int, tuple[float, float]]:
    """Median env-steps/s (one thread, default) per size, over ``rounds`` alternating rounds."""
    out = {}
    for n in sizes:
        one, auto = [], []
        for r in range(rounds):
            order = (1, None) if r % 2 == 0 else (None, 1)
            for th in order:
                (one if th == 1 else auto).append(rate(n, th, steps))
        out[n] = (statistics.median(one), statistics.median(auto))
    return out


def main(argv: list[str] | None = None) -> None:
    """Print the four ratios."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=200)
    args = ap.parse_args(argv)
    if args.rounds < 1 or args.steps < 1:
        raise SystemExit("--rounds and --steps must be >= 1")
    sizes = (1024, 8192)
    rate(1024, None, 4)  # compile before timing
    results = {"quiet": measure(sizes, args.rounds, args.steps)}
    load = subprocess.Popen([sys.executable, "-c", LOAD])
    try:
        time.sleep(3.0)
        results["loaded"] = measure(sizes, args.rounds, args.steps)
    finally:
        load.kill()
        load.wait()
    for cond, res in results.items():
        for n, (one, auto) in res.items():
            print(f"{cond:6} N = {n:5}: threads=1 {one / 1e6:.3f} M env-steps/s, default {auto / 1e6:.3f}: "
                  f"ratio {auto / one:.2f}", flush=True)


if __name__ == "__main__":
    main()
