"""A watchdog for the local Ray instance of a sweep: when its parent (``training.tune``, ``training.benchmark --ray``)
dies in any way, SIGKILL included, it ends the processes the parent had started (Ray's GCS, raylet, dashboard and
runtime-env agents, workers), which would otherwise live on with parent 1 for minutes.

``python -m training.ray_watchdog PID`` polls every half second: it records the descendants of PID (with their start
times, so a reused pid is never killed), and once PID is gone it sends SIGTERM to those still alive, then SIGKILL to
any left 3 s later, and exits. Started by :func:`training.ray_cluster.ray_init` for a local instance (Linux: it reads
``/proc``)."""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path


def _stat(pid: int) -> tuple[int, int] | None:
    """(parent pid, start time in clock ticks) of ``pid`` from /proc, or None if it is gone (a zombie included:
    it has died, and its children have been given to another parent)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()  # after the command name, which may hold spaces
    if fields[0] in ("Z", "X"):
        return None
    return int(fields[1]), int(fields[19])


def descendants(root: int) -> dict[int, int]:
    """Every live descendant of ``root``: pid -> start time."""
    children: dict[int, list[int]] = {}
    starts: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            st = _stat(int(d.name))
            if st is not None:
                children.setdefault(st[0], []).append(int(d.name))
                starts[int(d.name)] = st[1]
    out, todo = {}, [root]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in out and c != os.getpid():
                out[c] = starts[c]
                todo.append(c)
    return out


def _signal_all(tracked: dict[int, int], sig: int) -> int:
    """Send ``sig`` to the tracked processes still alive with the same start time; returns how many."""
    n = 0
    for pid, start in tracked.items():
        st = _stat(pid)
        if st is not None and st[1] == start:
            try:
                os.kill(pid, sig)
                n += 1
            except (ProcessLookupError, PermissionError):
                pass
    return n


def watch(parent: int, period: float = 0.5) -> None:
    """Track ``parent``'s descendants until it is gone, then end them (SIGTERM, SIGKILL after 3 s)."""
    first = _stat(parent)
    if first is None:
        return
    tracked: dict[int, int] = {}
    while (_stat(parent) or (0, -1))[1] == first[1]:  # alive, and not another process under a reused pid
        tracked.update(descendants(parent))
        time.sleep(period)
    if _signal_all(tracked, signal.SIGTERM):
        time.sleep(3.0)
        _signal_all(tracked, signal.SIGKILL)


def main() -> None:
    """``python -m training.ray_watchdog PID``."""
    if len(sys.argv) != 2 or not sys.argv[1].isdigit():
        raise SystemExit("usage: python -m training.ray_watchdog PID")
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C to the sweep's terminal is for the sweep
    watch(int(sys.argv[1]))


if __name__ == "__main__":
    main()
