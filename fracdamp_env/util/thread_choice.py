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
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor

import numba

from .validation import env_int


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



def machine_busy_seconds() -> float | None:
    """CPU seconds the whole machine has spent busy (user, nice, system, irq, softirq and steal, over all CPUs)
    since boot, from /proc/stat; None where it cannot be read (not Linux)."""
    try:
        with open("/proc/stat", "rb") as f:
            fields = f.readline().split()
    except OSError:
        return None
    if not fields or fields[0] != b"cpu" or len(fields) < 9:
        return None
    user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in fields[1:9])
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def process_cpu_seconds() -> float:
    """CPU seconds this process has used (all its threads)."""
    t = os.times()
    return t.user + t.system


class ThreadChooser:
    """Chooses, step by step, whether a large batch is stepped on its threads or on one, from the machine's load.

    On a quiet machine a second thread nearly halves a large batch step; beside another process that
    keeps the cores busy (an RL learner's matrix products, a compiler) a parallel region waits at its
    barrier for a thread the scheduler has set aside, and two threads measured 0.06-0.6x the speed of
    one (0.31x at N = 1024 beside torch on 2 threads). So the batch solver's default
    (:attr:`fracdamp_env.BatchSolver.threads` not set by the user or FRACDAMP_THREADS) follows the load:
    every :attr:`interval` seconds of stepping it measures how many cores the rest of the machine kept
    busy meanwhile (the machine's busy CPU time from /proc/stat, steal time included, less this process's
    own), and steps on one thread while that is above :attr:`busy_above` cores, on the threads again once it
    is below :attr:`quiet_below`. Timing the two choices against each other was tried first and rejected:
    on these virtual machines a short try on the threads after a stretch on one thread ran at the one-thread
    speed or slower (the idle vCPU has to be woken), so the measured choice stayed on one thread on a quiet
    machine (1.25x one thread where two fixed threads gave 1.83x). Where /proc/stat cannot be read, the
    threads are used, as before. The choice never changes a result (rows are independent: bit-identical for
    any number of threads).

    Args:
        clock, busy, own: the wall clock, the machine's busy CPU seconds and this process's CPU seconds
            (:func:`machine_busy_seconds`, :func:`process_cpu_seconds`; tests pass fake ones).
    """

    interval = 0.05
    """Seconds of wall time between two readings of the load."""
    busy_above = 0.6
    """Cores kept busy by the rest of the machine above which one thread is used."""
    quiet_below = 0.3
    """... and below which the threads are used again."""

    def __init__(self, clock: Callable[[], float] | None = None, busy: Callable[[], float | None] | None = None,
                 own: Callable[[], float] | None = None) -> None:
        import time

        self._clock = clock or time.perf_counter
        self._busy = busy or machine_busy_seconds
        self._own = own or process_cpu_seconds
        self._use_threads = True
        self._last: tuple[float, float, float] | None = None
        self.others = 0.0
        """The cores the rest of the machine kept busy over the last reading's interval."""

    def threaded(self) -> bool:
        """Whether the threads are in use (as decided by the last :meth:`update`)."""
        return self._use_threads

    def update(self) -> bool:
        """Read the load when :attr:`interval` has passed since the last reading, choose, and return
        :meth:`threaded`."""
        now = self._clock()
        if self._last is not None and now - self._last[0] < self.interval:
            return self._use_threads
        busy = self._busy()
        if busy is None:
            return self._use_threads
        own = self._own()
        if self._last is not None:
            t0, b0, o0 = self._last
            self.others = max(0.0, (busy - b0) - (own - o0)) / (now - t0)
            if self._use_threads and self.others > self.busy_above:
                self._use_threads = False
            elif not self._use_threads and self.others < self.quiet_below:
                self._use_threads = True
        self._last = (now, busy, own)
        return self._use_threads
