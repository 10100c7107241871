"""Test-session hooks: tests marked ``early`` are run first.

The two Ray tests of ``test_tune.py`` spend most of their ~90 s waiting on processes of their own (Ray
starting, one-CPU trials), not on the worker that runs them. Collected in file order they came last,
both on one xdist worker, and the other worker sat idle for ~50 s at the end of a cold run (measured
on 2026-12-17: that worker finished at 201 s, the run at 251 s). Moved to the front of the collection,
they start at once on the first worker while the second compiles the batch kernels, and xdist's load
scheduling evens out the rest. Only the order changes: every test is independent of the others.
"""

from __future__ import annotations

import pytest


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "early: run at the start of the session (a test that mostly waits)")


def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config, items: list[pytest.Item]) -> None:
    """Tests marked ``early`` first; a stable sort, so every xdist worker computes the same order."""
    items.sort(key=lambda item: item.get_closest_marker("early") is None)
