"""Optional packages in tests (the ``tune`` and ``train`` extras, grimp): skipped where they are not installed,
a failure where they must be.

``.ci/run`` sets FRACDAMP_REQUIRE_EXTRAS=1 (the ``test`` extra pulls in every package these tests use), so
a missing package or a machine that cannot make a loopback-only network namespace fails the CI run instead
of skipping the tests silently. Use :func:`need` instead of a bare ``pytest.importorskip``.
"""

from __future__ import annotations

import importlib
import os
import subprocess

import pytest

REQUIRED = os.environ.get("FRACDAMP_REQUIRE_EXTRAS", "").strip() not in ("", "0")


def need(module: str, extra: str = "tune"):
    """``module``, imported; pytest.skip when it is missing, unless FRACDAMP_REQUIRE_EXTRAS is set (then the
    ImportError fails the test). ``extra`` names the extra that installs it, for the skip reason."""
    if REQUIRED:
        return importlib.import_module(module)
    return pytest.importorskip(module, reason=f"{module} is in the '{extra}' extra: pip install -e '.[{extra}]'")


def need_netns() -> None:
    """Skip (or fail under FRACDAMP_REQUIRE_EXTRAS) where ``unshare -n`` with loopback cannot run (needs root)."""
    try:
        ok = subprocess.run(["unshare", "-n", "ip", "link", "set", "lo", "up"], capture_output=True,
                            timeout=10).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        ok = False
    if not ok:
        msg = "Ray tests run in a loopback-only network namespace (unshare -n, needs root)"
        if REQUIRED:
            pytest.fail(msg)
        pytest.skip(msg)
