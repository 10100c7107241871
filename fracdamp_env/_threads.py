"""How large batches are split over threads: numba's thread pool, or a Python one where that cannot run.

Batches of at least ``BatchSolver.parallel_min_rows`` rows (environment variable
FRACDAMP_PARALLEL_MIN_ROWS, default 256) are split into ``BatchSolver.threads`` blocks
(FRACDAMP_THREADS, default: the CPUs this process may use, at most 8) and stepped on numba's
thread pool in one compiled call (:mod:`fracdamp_env.kernel.threads`), or on a Python thread pool
with FRACDAMP_THREADING=pool, in a process forked from one that used numba's pool, or with
numba's "workqueue" layer. Results are bit-identical to one thread.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor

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


def _layer_forced_workqueue() -> bool:
    """Whether numba is told to use its "workqueue" layer (NUMBA_THREADING_LAYER), known before any use."""
    return str(getattr(numba.config, "THREADING_LAYER", "")).strip().lower() == "workqueue"


# The compiled thread pool: (pid of the process that first used it, whether it may be used).
_COMPILED = {"pid": 0, "usable": threading_mode() == "compiled" and not _layer_forced_workqueue()}
_FIRST_USE = threading.Lock()
"""Held around the first call of numba's pool in a process: numba picks its threading layer there, and the
"workqueue" layer aborts the process if two threads enter it at once (found only after that first call)."""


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


def run_compiled(call: Callable[[], None]) -> bool:
    """Run ``call`` (a compiled function on numba's thread pool) if that pool may be used here; False if not.

    The first use in a process is made under a lock, and whether the pool may be used is decided
    again after it: numba chooses its threading layer at that first call, and its "workqueue" layer,
    which aborts the process when two threads enter it at once, is then refused for every later
    call (the caller falls back to the Python pool, with the same results).
    """
    if not compiled_threads_usable():
        return False
    if _COMPILED["pid"] == 0:
        with _FIRST_USE:
            if _COMPILED["pid"] == 0:
                call()
                compiled_threads_used()
                return True
        if not compiled_threads_usable():
            return False
    call()
    return True


_POOL_LOCK = threading.Lock()


def submit_all(n: int, fn: Callable[..., None], args: Sequence[tuple]) -> list[Future]:
    """Submit ``fn(*a)`` for every ``a`` of ``args`` to a process-wide pool of at least ``n`` threads.

    The pool is looked up (rebuilt after a fork, or grown when a caller asks for more threads: the
    old pool finishes what it was given and then stops) and the jobs submitted under one lock, so a
    thread that grows the pool never shuts it down under another thread's submissions.
    """
    global _POOL
    with _POOL_LOCK:
        if _POOL is None or _POOL[0] != os.getpid() or _POOL[1] < n:
            if _POOL is not None and _POOL[0] == os.getpid():
                _POOL[2].shutdown(wait=False)
            _POOL = (os.getpid(), n, ThreadPoolExecutor(max_workers=n, thread_name_prefix="fracdamp"))
        pool = _POOL[2]
        return [pool.submit(fn, *a) for a in args]



class ThreadChooser:
    """Chooses, step by step, whether a large batch is stepped on its threads or on one, by measuring both.

    On a quiet machine a second thread nearly halves a large batch step; beside another process that
    keeps the cores busy (an RL learner's matrix products, a compiler) a parallel region waits at its
    barrier for a thread the scheduler has set aside, and two threads measured 0.06-0.6x the speed of
    one. So the batch solver's default (:attr:`fracdamp_env.BatchSolver.threads` not set by the user or
    FRACDAMP_THREADS) is measured rather than fixed: the solver times each step's stepping (the wall
    clock of the compiled call), keeps an exponential average of the choice in use, steps with the faster
    one, and every :attr:`probe_every` steps tries the other once (its time replaces its stale average), so it
    follows the load within about ``probe_every`` steps as it changes. The
    choice never changes a result (rows are independent: bit-identical for any number of threads).

    Args:
        clock: the timer (``time.perf_counter``; tests pass a fake one).
    """

    probe_every = 32
    """Steps between two tries of the choice not in use."""
    smoothing = 0.25
    """Weight of the newest time in each choice's exponential average."""
    margin = 0.95
    """The other choice is taken when its average is below ``margin`` times the current one's."""

    def __init__(self, clock: Callable[[], float] | None = None) -> None:
        import time

        self._clock = clock or time.perf_counter
        self._avg = {True: math.inf, False: math.inf}  # True: the batch's threads, False: one thread
        self._use_threads = True
        self._trying: bool | None = None
        self._steps = 0
        self._t0 = 0.0
        self._plan()

    def threaded(self) -> bool:
        """Whether the coming step uses the threads (decided at the end of the step before, fixed until
        :meth:`end`, so every caller that asks in between gets the same answer)."""
        return self._use_threads if self._trying is None else self._trying

    def _plan(self) -> None:
        """Decide the coming step: the first steps try both choices, then every ``probe_every``-th the other."""
        n = self._steps
        if n < 4:  # two steps with the threads (the first may start them), then two on one thread
            self._trying = n < 2
        elif n % self.probe_every == 0:
            self._trying = not self._use_threads
        else:
            self._trying = None

    def begin(self) -> None:
        """Start timing the coming step's stepping."""
        self._t0 = self._clock()

    def end(self) -> None:
        """Record the step's time and choose for the next steps."""
        dt = self._clock() - self._t0
        used = self.threaded()
        avg = self._avg[used]
        probe = used != self._use_threads  # a try of the other choice: its old average is stale, take the new time
        self._avg[used] = dt if probe or not math.isfinite(avg) else (1.0 - self.smoothing) * avg + self.smoothing * dt
        self._steps += 1
        cur, other = self._avg[self._use_threads], self._avg[not self._use_threads]
        if other < self.margin * cur:
            self._use_threads = not self._use_threads
        self._plan()
