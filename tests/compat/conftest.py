"""Every test here is slow by design and needs the ``compat`` extra (TorchRL, skrl, Tianshou), which the default tier
does not install: where the selection leaves slow tests out (the default ``-m 'not slow'``), these modules are not
collected at all, so their imports do not fail under FRACDAMP_REQUIRE_EXTRAS."""

from __future__ import annotations

from pathlib import Path

import pytest


def pytest_ignore_collect(collection_path: Path, config: pytest.Config) -> bool | None:
    """True for this folder's test modules when the marker expression is exactly the default tier's."""
    if collection_path.name.startswith("test_") and (config.getoption("markexpr") or "").strip() == "not slow":
        return True
    return None
