"""How much a second thread adds on this machine, for SIMD work and for scalar work.

The batched solver's loops over envs (``fracdamp_env.kernel.block``) are vectorised (AVX2,
four envs per instruction). Two kinds of compiled loop are timed, each
on one thread and then the same work twice on two threads at once (Python threads, the
compiled functions release the GIL), and the speed-up 2 t(1 thread) / t(2 threads) is
printed (2.0: two independent cores; 1.0: no gain):

* SIMD: a multiply-add over a 2 KiB array, vectorised, bound by the vector units;
* scalar: one chain of dependent multiply-adds, bound by their latency.

On a host whose two vCPUs are hyperthreads of one physical core the scalar loop scales
about 2x and the SIMD loop about 1x or less: the two threads share one core's vector
units. That bounds what ``BatchSolver.threads`` can give the vector env there
(``python -m benchmarks.vector_throughput``: one thread against two at N = 1024).

The machines are shared, so every round times the one-thread run and the two-thread run
back to back, and the median and range of the per-round speed-ups are printed, with the
range of the one-thread times (a wide range there means the vector units' speed itself
moves from run to run).

Run: ``python -m benchmarks.cpu_scaling [--rounds 5]``.
"""

from __future__ import annotations

import argparse
import threading
import time

import numpy as np
from numba import njit


@njit(nogil=True, fastmath=True)
def simd_work(a: np.ndarray, n: int) -> float:
    """n passes of a <- 0.9999999 a + 1e-7 over the array a (vectorised; modifies a)."""
    for _ in range(n):
        for i in range(a.shape[0]):
            a[i] = a[i] * 0.9999999 + 1e-7
    return a[0]


@njit(nogil=True)
def scalar_work(x: float, n: int) -> float:
    """n dependent steps x <- 0.9999999 x + 1e-7 from x (one latency-bound chain)."""
    for _ in range(n):
        x = x * 0.9999999 + 1e-7
    return x


def _two_threads(fn, args: list[tuple]) -> float:
    """Seconds for ``fn(*args[0])`` and ``fn(*args[1])`` run at once on two threads."""
    threads = [threading.Thread(target=fn, args=a) for a in args]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return time.perf_counter() - t0


def speedups(fn, args: list[tuple], rounds: int) -> tuple[list[float], list[float]]:
    """Per round: the seconds of ``fn(*args[0])`` on one thread, then the speed-up
    2 t(1 thread) / t(both args at once on 2 threads) measured right after it."""
    ones, ratios = [], []
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn(*args[0])
        one = time.perf_counter() - t0
        ones.append(one)
        ratios.append(2.0 * one / _two_threads(fn, args))
    return ones, ratios


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="timed rounds per case (1 thread, then 2)")
    args = parser.parse_args(argv)
    if args.rounds < 1:
        raise ValueError(f"'--rounds' must be at least 1, got {args.rounds}")
    arrays = np.ones((2, 256))
    simd_work(arrays[0], 1)  # compile outside the timed runs
    scalar_work(1.0, 1)
    cases = {
        "SIMD (vector multiply-add)": (simd_work, [(arrays[0], 3_000_000), (arrays[1], 3_000_000)]),
        "scalar (dependent chain)": (scalar_work, [(1.0, 150_000_000), (2.0, 150_000_000)]),
    }
    out = {}
    for label, (fn, fargs) in cases.items():
        ones, ratios = speedups(fn, fargs, args.rounds)
        out[label] = float(np.median(ratios))
        print(f"{label:>28}: speed-up on 2 threads {np.median(ratios):.2f} (median of {args.rounds}; "
              f"{min(ratios):.2f}-{max(ratios):.2f}), 1 thread {min(ones):.3f}-{max(ones):.3f} s")
    return out


if __name__ == "__main__":
    main()
