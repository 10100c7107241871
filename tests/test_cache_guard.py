"""Compiled code never runs from stale caches: editing a source it inlined takes effect on the next import."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import fracdamp_env

# q of the viscoelastic law at v = 0.3 through the compiled kernel (it inlines kernel/vmath.py's vexp)
CODE = ("import numpy as np, fracdamp_env.kernel.orders as ko; "
        "print(repr(ko.order(ko.VISCOELASTIC, np.array([1.0, 4.0, 1.0, 1.0, 1.0]), 0.0, 0.3)[0]))")


def _run(root: Path) -> float:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT")}
    env["PYTHONPATH"] = str(root)
    out = subprocess.run([sys.executable, "-c", CODE], cwd=root, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return float(out.stdout.strip())


def test_editing_an_inlined_source_recompiles_on_next_import(tmp_path):
    pkg = tmp_path / "fracdamp_env"
    shutil.copytree(Path(fracdamp_env.__file__).parent, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    q0 = _run(tmp_path)
    assert q0 == 0.5 + 0.5 * math.tanh(0.3) or abs(q0 - (0.5 + 0.5 * math.tanh(0.3))) < 1e-15
    assert list((pkg / "kernel" / "__pycache__").glob("orders.order-*.nbc"))  # numba cached it
    assert _run(tmp_path) == q0  # and reuses it
    # Edit the inlined exponential (a file the cached function does not live in): exp(x) -> exp(x + 0.25).
    vm = pkg / "kernel" / "vmath.py"
    src = vm.read_text()
    old = "    x = min(max(x, -708.0), 708.0)\n    kd = x * _INV_LN2 + _SHIFT"
    assert src.count(old) == 1
    vm.write_text(src.replace(old, "    x = min(max(x + 0.25, -708.0), 708.0)\n    kd = x * _INV_LN2 + _SHIFT"))
    q1 = _run(tmp_path)
    assert abs(q1 - (1.0 - 1.0 / (1.0 + math.exp(0.6 + 0.25)))) < 1e-15  # the edited source, not the cache
    vm.write_text(src)  # and back
    assert _run(tmp_path) == q0


def test_digest_covers_every_source_file(tmp_path):
    from fracdamp_env.kernel import caching as _cache

    root = tmp_path / "pkg"
    (root / "sub").mkdir(parents=True)
    (root / "a.py").write_text("x = 1\n")
    (root / "sub" / "b.py").write_text("y = 2\n")
    d0 = _cache.source_digest([root])
    (root / "sub" / "b.py").write_text("y = 3\n")
    d1 = _cache.source_digest([root])
    (root / "sub" / "c.py").write_text("")
    assert len({d0, d1, _cache.source_digest([root])}) == 3
