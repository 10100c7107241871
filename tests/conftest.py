"""Test-session hooks: the longest tests are run first.

Tests marked ``@pytest.mark.heavy(seconds)`` (their cold-run duration on the 2-core machines) are moved to
the front of the collection, longest first; the order of the others is unchanged. With the README's
``-n 2 --maxschedchunk 1`` xdist hands out one test at a time, so the longest tests start at once on
different workers and the short ones fill in behind them (longest-processing-time-first scheduling),
instead of two Ray tests arriving last on one worker while the other waits (measured on 2026-12-17:
48 s of idle worker at the end of a 264-s run). The order changes nothing else: every test is
independent.
"""

from __future__ import annotations

import pytest


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "heavy(seconds): a long test, scheduled first (its cold duration in s)")


def _seconds(item: pytest.Item) -> float:
    mark = item.get_closest_marker("heavy")
    if mark is None:
        return 0.0
    if len(mark.args) != 1 or isinstance(mark.args[0], bool) or not isinstance(mark.args[0], (int, float)):
        raise pytest.UsageError(f"{item.nodeid}: heavy takes one number (seconds), got {mark.args!r}")
    return float(mark.args[0])


def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config, items: list[pytest.Item]) -> None:
    """Heavy tests first, longest first; a stable sort, so every worker computes the same order."""
    items.sort(key=lambda item: -_seconds(item))
