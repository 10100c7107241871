"""Mean time of ``env.step`` through ``gym.make``: a fracdamp_env id against Pendulum-v1.

Both are measured in the same process, with a fixed action, resetting whenever an
episode ends (the resets are outside the timed steps' mean only through their share).
The solver runs at its default accuracy (``accuracy="default"``: max error <= 1e-5 on the
paper's cases, see ``python -m benchmarks.accuracy``). The default id is
``FracVarOrderPrecision-v0`` (dt = 0.01 s, 4 solver steps per env-step: the configuration
this benchmark has measured since it was written); the flagship decides every 0.05 s with
20 solver steps per env-step (``--env FracVarOrderOscillator-v0``).

Run: ``python -m benchmarks.env_speed [--env ID] [--steps 20000] [--repeats 5]``. The best of the
repeats is reported for each env (the machine is shared; the minimum is the least
disturbed estimate), and the ratio of the two.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import fracdamp_env  # noqa: F401  (registers the ids)

TARGETS = {"FracVarOrderOscillator-v0": 1.2, "FracVarOrderPrecision-v0": 1.0}
"""The ratio to Pendulum-v1's step each id is held to (issue 28); other ids have none."""


def time_steps(env_id: str, steps: int, **kwargs: object) -> float:
    """Mean seconds per env.step over ``steps`` steps with a fixed action (resets not timed)."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    action = np.full(env.action_space.shape, 0.3, dtype=env.action_space.dtype)
    for _ in range(200):  # warm-up (JIT, caches)
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            env.reset()
    env.reset(seed=1)
    total = 0.0
    done = 0
    while done < steps:
        chunk = 0
        t0 = time.perf_counter()
        while chunk < steps - done:
            _, _, term, trunc, _ = env.step(action)
            chunk += 1
            if term or trunc:
                break
        total += time.perf_counter() - t0
        done += chunk
        if term or trunc:
            env.reset()
    env.close()
    return total / steps


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--env", default="FracVarOrderPrecision-v0")
    args = parser.parse_args(argv)
    frac, pend = [], []
    for _ in range(args.repeats):  # interleaved, so both see the same machine load
        frac.append(time_steps(args.env, args.steps))
        pend.append(time_steps("Pendulum-v1", args.steps))
    tf, tp = min(frac), min(pend)
    print(f"{args.env} env.step: {tf * 1e6:7.2f} us  (default accuracy, best of {args.repeats})")
    print(f"Pendulum-v1 env.step: {tp * 1e6:7.2f} us")
    target = f"  (target <= {TARGETS[args.env]})" if args.env in TARGETS else ""
    print(f"ratio {args.env} / Pendulum: {tf / tp:.3f}{target}")
    return {"frac_us": tf * 1e6, "pendulum_us": tp * 1e6, "ratio": tf / tp}


if __name__ == "__main__":
    main()
