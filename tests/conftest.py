"""Test-session hooks: tests marked ``early`` are run first.

The two Ray tests of ``test_tune.py`` spend most of their ~90 s waiting on processes of their own (Ray
starting, one-CPU trials), not on the worker that runs them. Collected in file order they came last,
both on one xdist worker, and the other worker sat idle for ~50 s at the end of a cold run (measured
on 2026-12-17: that worker finished at 201 s, the run at 251 s). Moved to the front of the collection,
they start at once on the first worker while the second compiles the batch kernels, and xdist's load
scheduling evens out the rest. Only the order changes: every test is independent of the others.

Before the xdist workers start, the controller compiles the package's kernels into its cache, the trapezoid's
and am3's in two processes at once (``tests/_warm.py``, :mod:`fracdamp_env.util.warm`): from a fresh clone each
worker would otherwise compile the same kernels at the same time, the two cores doing the same work twice.
A kernel the warm-up misses is compiled where it is first used, as before; ``FRACDAMP_NO_WARM=1`` skips it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _ray import ray_env  # noqa: F401  (the fixture of a private Ray instance, for every test module)

ROOT = Path(__file__).resolve().parents[1]


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "early: run at the start of the session (a test that mostly waits)")
    workers = getattr(config.option, "numprocesses", None)
    if workers and not os.environ.get("PYTEST_XDIST_WORKER") and not os.environ.get("FRACDAMP_NO_WARM"):
        _warm_cache()


def _warm_cache() -> None:
    """tests/_warm.py for each scheme, both at once; a failure is reported and the session goes on (the tests
    that use the kernel will show it)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    t0 = time.perf_counter()
    procs = [(sc, subprocess.Popen([sys.executable, str(ROOT / "tests" / "_warm.py"), sc], cwd=ROOT, env=env,
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
             for sc in ("trapezoid", "am3")]
    for sc, proc in procs:
        try:
            out, _ = proc.communicate(timeout=600)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
        if proc.returncode != 0:
            sys.stderr.write(f"warming the {sc} kernels failed (the tests go on):\n{out[-2000:]}\n")
    sys.stderr.write(f"numba kernels compiled into the cache in {time.perf_counter() - t0:.0f} s\n")


def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config, items: list[pytest.Item]) -> None:
    """Tests marked ``early`` first; a stable sort, so every xdist worker computes the same order."""
    items.sort(key=lambda item: item.get_closest_marker("early") is None)
