"""How large batches are split over threads: numba's thread pool, or a Python one where that cannot run.

Batches of at least ``BatchSolver.parallel_min_rows`` rows (environment variable
FRACDAMP_PARALLEL_MIN_ROWS, default 256) are split into ``BatchSolver.threads`` blocks
(FRACDAMP_THREADS, default: the CPUs this process may use, at most 8) and stepped on numba's
thread pool in one compiled call (:mod:`fracdamp_env.kernel.threads`), or on a Python thread pool
with FRACDAMP_THREADING=pool, in a process forked from one that used numba's pool, or with
numba's "workqueue" layer. Results are bit-identical to one thread.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numba

from ._validation import env_int


def default_threads() -> int:
    """FRACDAMP_THREADS if set, else the number of CPUs this process may run on, at most 8."""
    if os.environ.get("FRACDAMP_THREADS", "").strip():
        return env_int("FRACDAMP_THREADS", 1, 1)
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        n = os.cpu_count() or 1
    return max(1, min(n, 8))


_POOL: tuple[int, int, ThreadPoolExecutor] | None = None


def threading_mode() -> str:
    """FRACDAMP_THREADING: "compiled" (default, numba's thread pool) or "pool" (a Python thread pool)."""
    mode = os.environ.get("FRACDAMP_THREADING", "compiled").strip()
    if mode not in ("compiled", "pool"):
        raise ValueError(f"the environment variable FRACDAMP_THREADING must be 'compiled' or 'pool', got {mode!r}")
    return mode


# The compiled thread pool: (pid of the process that first used it, whether it may be used).
_COMPILED = {"pid": 0, "usable": threading_mode() == "compiled"}


def compiled_threads_usable() -> bool:
    """Whether large batches may be stepped on numba's thread pool (:mod:`fracdamp_env.kernel.threads`) here.

    Not with FRACDAMP_THREADING=pool; not in a process forked from one that used it (GNU
    OpenMP, numba's usual threading layer, cannot run in such a child: numba would end
    it); not if numba chose its "workqueue" layer, which must not be entered from two
    threads at once. The Python thread pool, with the same results, is used instead.
    """
    return _COMPILED["usable"] and _COMPILED["pid"] in (0, os.getpid())


def compiled_threads_used() -> None:
    """Record the first use of numba's thread pool in this process (see :func:`compiled_threads_usable`)."""
    if _COMPILED["pid"] == 0:
        _COMPILED["pid"] = os.getpid()
        if numba.threading_layer() == "workqueue":
            _COMPILED["usable"] = False


def thread_pool(n: int) -> ThreadPoolExecutor:
    """A process-wide pool of at least n worker threads (rebuilt after a fork)."""
    global _POOL
    if _POOL is None or _POOL[0] != os.getpid() or _POOL[1] < n:
        if _POOL is not None and _POOL[0] == os.getpid():
            _POOL[2].shutdown(wait=False)
        _POOL = (os.getpid(), n, ThreadPoolExecutor(max_workers=n, thread_name_prefix="fracdamp"))
    return _POOL[2]
