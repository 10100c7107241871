"""Cost per step of the fast solver over one long run: O(1) work and memory per step.

Runs one trajectory of 60,000 control steps (dt = 0.01, 600 s, default accuracy,
memory horizon 600 s) and prints the mean time of ``Solver.step`` over a window
around step 600 and around step 60,000, their ratio (target <= 1.2), and the size
of the solver state (constant). For contrast it times the direct O(n) method at
steps 6,000 and 60,000 (its history sum alone).

Usage: python -m benchmarks.cost
"""

from __future__ import annotations

import time

import numpy as np

from fracdamp_env import OscillatorParams, Solver
from fracdamp_env.reference.direct import history_sum


def _window(solver: Solver, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        solver.step(0.1)
    return (time.perf_counter() - t0) / n


def main() -> None:
    """Print the per-step cost figures."""
    s = Solver("viscoelastic", OscillatorParams(eta=0.05), dt=0.01, horizon=600.0)
    s.reset(0.0, 1.0)
    s.step(0.0)  # compile
    s.reset(0.0, 1.0)
    w = 500
    _window(s, 600 - w // 2)
    early = _window(s, w)
    size_early = s.get_state().nbytes
    _window(s, 60_000 - 600 - w // 2 - w // 2)
    late = _window(s, w)
    print(f"fast solver, {s.batch.nodes.n_modes} memory modes, {s.batch.substeps} sub-steps per dt")
    print(f"  step time around step    600: {early * 1e6:8.2f} us")
    print(f"  step time around step 60,000: {late * 1e6:8.2f} us   (t = {s.t:.1f} s)")
    print(f"  ratio late/early: {late / early:.3f}  (target <= 1.2)")
    print(f"  solver state: {size_early} bytes at step 600, {s.get_state().nbytes} bytes at step 60,000")
    y = np.random.default_rng(0).normal(size=60_002)
    logj = np.log(np.maximum(np.arange(60_003), 1))
    for n in (6000, 60_000):
        t0 = time.perf_counter()
        for _ in range(20):
            history_sum(y, n, 0.7, 0.01, logj)
        print(f"direct method history sum at step {n:5d}: {(time.perf_counter() - t0) / 20 * 1e6:8.1f} us per q")


if __name__ == "__main__":
    main()
