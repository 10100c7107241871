"""training.ray_watchdog ends what its parent started once the parent dies, SIGKILL included, and nothing else."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# a parent that starts a long-lived child in a session of its own (as Ray's agents outlive a killed driver), prints
# the child's pid and waits
PARENT = ("import subprocess, sys, time; "
          "c = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'], start_new_session=True); "
          "print(c.pid, flush=True); time.sleep(600)")


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="the watchdog reads /proc (Linux)")
def test_the_watchdog_ends_the_children_of_a_sigkilled_parent_and_spares_others():
    """A parent starts a child in its own session, the watchdog watches the parent; after SIGKILL of the parent the
    child (which nothing else would end) is gone within 6 s and the watchdog exits; an unrelated process started
    beside them is alive."""
    parent = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, text=True)
    bystander = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    try:
        child = int(parent.stdout.readline())
        dog = subprocess.Popen([sys.executable, "-m", "training.ray_watchdog", str(parent.pid)], cwd=ROOT,
                               start_new_session=True)
        time.sleep(1.5)  # the watchdog has recorded the child
        assert _alive(child) and dog.poll() is None
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=10)
        t0 = time.monotonic()
        while _alive(child) and time.monotonic() - t0 < 6:
            time.sleep(0.1)
        assert not _alive(child), "the child outlived its killed parent"
        assert dog.wait(timeout=10) == 0
        assert _alive(bystander.pid)
    finally:
        for p in (parent, bystander):
            p.kill()
        try:
            os.kill(child, signal.SIGKILL)
        except (ProcessLookupError, UnboundLocalError):
            pass
