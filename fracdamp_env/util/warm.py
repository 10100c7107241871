"""Compile the solver's and the envs' numba kernels into the package's cache before they are needed.

    python -m fracdamp_env.util.warm [--scheme trapezoid am3] [--jobs 2]

Every compiled function is compiled on its first call in a process and cached inside the package (numba's
``cache=True``; :mod:`.cache` drops the entries an edit made stale), so a fresh install pays the compilation in
whichever process calls a kernel first. Processes started together (the workers of a test run, of SB3's
``SubprocVecEnv``, of a Ray search) would each compile the same kernels at the same time. :func:`warm` calls the
entry points once on tiny inputs, with the argument types the envs and the solver pass (float32 and float64
actions, one row and a batch, one thread and several), so the cache holds them before such processes start.

The work is split by scheme, which share little compiled code: with ``--jobs 2`` the trapezoid's kernels and
am3's compile in two processes at once. Nothing is computed that anything keeps; a kernel missed here is
compiled on its first use, as without this module.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from collections.abc import Sequence

import numpy as np

SCHEMES = ("trapezoid", "am3")


def warm(scheme: str = "trapezoid") -> None:
    """Call the compiled entry points of one ``scheme`` ("trapezoid" or "am3") once each: the single env (row
    path, float32 and float64 actions, default and full observations, a seismic record), the native vector env
    (the vectorised batch loops), the batch solver on one thread and on two, and the plant's gradients (row path
    and batch layout). ValueError naming 'scheme' for another scheme."""
    if scheme not in SCHEMES:
        raise ValueError(f"'scheme' must be one of {SCHEMES}, got {scheme!r}")
    import gymnasium as gym

    import fracdamp_env  # noqa: F401  (registers the ids)
    from fracdamp_env import BatchSolver, OscillatorParams
    from fracdamp_env.gradients import step_rows, step_vjp

    kw = {"scheme": scheme, "max_episode_steps": 3}
    for env_id, extra in (("FracVarOrderOscillator-v0", {}), ("FracVarOrderOscillator-v0", {"observation": "full"}),
                          ("FracVarOrderSeismic-v1", {}), ("FracVarOrderImpulse-v0", {})):
        env = gym.make(env_id, **kw, **extra)
        env.reset(seed=0)
        for a in (np.array([0.1], np.float32), np.array([0.1])):
            env.step(a)
        env.close()
        venv = gym.make_vec(env_id, num_envs=8, vectorization_mode="vector_entry_point", **kw, **extra)
        venv.reset(seed=0)
        for a in (np.full((8, 1), 0.1, np.float32), np.full((8, 1), 0.1)):
            venv.step(a)
        venv.close()
    big = BatchSolver.parallel_min_rows  # the vector env's step on two threads (its blocks' compiled after-step)
    venv = gym.make_vec("FracVarOrderOscillator-v0", num_envs=big, vectorization_mode="vector_entry_point", **kw)
    venv.unwrapped.solver.threads = 2
    venv.reset(seed=0)
    venv.step(np.full((big, 1), 0.1, np.float32))
    venv.close()
    for n, threads in ((1, 1), (8, 1), (big, 2)):
        s = BatchSolver("viscoelastic", n, OscillatorParams(eta=0.5), dt=0.05, scheme=scheme)
        s.threads = threads
        s.reset(np.full(n, 0.1), np.zeros(n))
        s.step(np.zeros(n))
        if n <= 8:
            step_rows(s, np.zeros(n))
            step_vjp(s, np.zeros(n), np.ones(s.state.shape))


def warm_parallel(schemes: Sequence[str] = SCHEMES, jobs: int = 2) -> float:
    """:func:`warm` of each scheme, ``jobs`` processes at a time (each ``python -m fracdamp_env.util.warm
    --scheme S``); returns the wall-clock seconds. RuntimeError with the failing process's last output if one
    fails."""
    t0 = time.perf_counter()
    pending = list(schemes)
    running: list[tuple[str, subprocess.Popen]] = []
    while pending or running:
        while pending and len(running) < max(1, int(jobs)):
            sc = pending.pop(0)
            running.append((sc, subprocess.Popen([sys.executable, "-m", "fracdamp_env.util.warm", "--scheme", sc,
                                                  "--jobs", "1"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                                 text=True)))
        sc, proc = running.pop(0)
        out, _ = proc.communicate()
        if proc.returncode != 0:
            raise RuntimeError(f"warming the {sc} kernels failed:\n{out[-3000:]}")
    return time.perf_counter() - t0


def main(argv: Sequence[str] | None = None) -> None:
    """Command-line entry point (see the module docstring)."""
    ap = argparse.ArgumentParser(prog="python -m fracdamp_env.util.warm", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scheme", nargs="+", choices=SCHEMES, default=list(SCHEMES))
    ap.add_argument("--jobs", type=int, default=2, help="processes at a time (default 2)")
    a = ap.parse_args(argv)
    if a.jobs < 1:
        ap.error(f"argument --jobs: must be >= 1, got {a.jobs}")
    t0 = time.perf_counter()
    if a.jobs == 1 or len(a.scheme) == 1:
        for sc in a.scheme:
            warm(sc)
    else:
        warm_parallel(a.scheme, a.jobs)
    print(f"compiled kernels of {', '.join(a.scheme)} in {time.perf_counter() - t0:.1f} s", flush=True)


if __name__ == "__main__":
    main()
