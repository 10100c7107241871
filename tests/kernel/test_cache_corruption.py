"""An unreadable numba cache file (truncated, emptied or overwritten so that it is no longer a whole pickle) is dropped
with one warning naming it and its function is compiled again: never an unpickling error in every later process.
(Bytes changed inside the machine code of a still whole pickle cannot be told from numba's own rewrite: not covered.)"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import fracdamp_env

CODE = ("import warnings, numpy as np; warnings.simplefilter('always'); "
        "import fracdamp_env.kernel.orders as ko; "
        "print(repr(ko.order(ko.VISCOELASTIC, np.array([1.0, 4.0, 1.0, 1.0, 1.0]), 0.0, 0.3)[0]))")


def _run(root: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT")}
    env["PYTHONPATH"] = str(root)
    return subprocess.run([sys.executable, "-c", CODE], cwd=root, env=env, capture_output=True, text=True,
                          timeout=300)


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["truncate-index", "empty-index", "truncate-data", "garbage-data"])
def test_a_damaged_cache_file_is_dropped_and_recompiled(tmp_path, damage):
    """In a copy of the package, the compiled q is cached; after damaging its index or data file the next process
    prints the same q with one RuntimeWarning naming the dropped file (no UnpicklingError or EOFError), the cache
    is written again, and the process after that loads it silently."""
    pkg = tmp_path / "fracdamp_env"
    shutil.copytree(Path(fracdamp_env.__file__).parent, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    first = _run(tmp_path)
    assert first.returncode == 0, first.stderr
    cache = pkg / "kernel" / "__pycache__"
    (index,) = cache.glob("orders.order-*.nbi")
    (data,) = cache.glob("orders.order-*.nbc")
    target = index if "index" in damage else data
    raw = target.read_bytes()
    new = {"truncate-index": raw[: len(raw) // 2], "empty-index": b"", "truncate-data": raw[: len(raw) - 7],
           "garbage-data": b"not a pickle" + raw[12:]}[damage]
    target.write_bytes(new)
    second = _run(tmp_path)
    assert second.returncode == 0, second.stderr[-3000:]
    assert second.stdout == first.stdout
    assert "dropped unreadable numba cache files" in second.stderr and target.name in second.stderr
    assert "Unpickling" not in second.stderr and "EOFError" not in second.stderr
    assert list(cache.glob("orders.order-*.nbc"))  # cached again
    third = _run(tmp_path)
    assert third.returncode == 0 and third.stdout == first.stdout and "dropped" not in third.stderr
