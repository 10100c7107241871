"""Compiled code never runs from stale caches: editing a source it inlined takes effect on the next import."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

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


@pytest.mark.slow
def test_editing_an_inlined_source_recompiles_on_next_import(tmp_path):
    """In a copy of the package the compiled q at v = 0.3 is 0.5 + 0.5 tanh(0.3), cached and reused; after editing
    the inlined vexp to exp(x + 0.25) the next import gives the edited value (to 1e-15), and the restored source q0
    again."""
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
    """``caching.source_digest`` of a folder changes when a file in a subfolder is edited and again when a new empty
    file is added: three different digests."""
    from fracdamp_env.kernel import caching

    root = tmp_path / "pkg"
    (root / "sub").mkdir(parents=True)
    (root / "a.py").write_text("x = 1\n")
    (root / "sub" / "b.py").write_text("y = 2\n")
    d0 = caching.source_digest([root])
    (root / "sub" / "b.py").write_text("y = 3\n")
    d1 = caching.source_digest([root])
    (root / "sub" / "c.py").write_text("")
    assert len({d0, d1, caching.source_digest([root])}) == 3


STEP = ("import sys, warnings, numpy as np, gymnasium as gym\n"
        "warnings.simplefilter('always')\n"
        "with warnings.catch_warnings(record=True) as seen:\n"
        "    import fracdamp_env\n"
        "    env = gym.make('FracVarOrderOscillator-v0')\n"
        "    env.reset(seed=0)\n"
        "    r = env.step(np.array([0.1], np.float32))[1]\n"
        "def compiled(v):\n"
        "    vs = list(v.values()) if isinstance(v, dict) else [v]\n"
        "    return [x for x in vs if hasattr(x, 'stats') and hasattr(x, 'py_func')]\n"
        "found = {id(d): d for m in list(sys.modules.values()) if m.__name__.startswith('fracdamp_env')\n"
        "         for v in vars(m).values() for x in ([v] if not isinstance(v, dict) else v.values())\n"
        "         for d in compiled(x)}\n"
        "hits = sum(sum(d.stats.cache_hits.values()) for d in found.values())\n"
        "misses = {d.py_func.__qualname__: sum(d.stats.cache_misses.values()) for d in found.values()}\n"
        "print('REWARD', repr(r))\n"
        "print('HITS', hits, 'MISSED', sorted(k for k, v in misses.items() if v))\n"
        "print('WARNINGS', [str(w.message) for w in seen if 'numba' in str(w.message)])\n")


def _as_unprivileged(code: str, root: Path, home: Path, tmp: Path) -> subprocess.CompletedProcess:
    """``code`` run with ``root`` on the path, HOME=``home``, TMPDIR=``tmp``, by a root process that has dropped
    the capabilities that override file permissions (setpriv), so it can write nothing it does not own."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(PYTHONPATH=str(root), HOME=str(home), TMPDIR=str(tmp), XDG_CACHE_HOME=str(home / ".cache"))
    cmd = ["setpriv", "--bounding-set=-dac_override,-dac_read_search,-fowner,-chown", "--", sys.executable, "-c", code]
    return subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True, timeout=600)


def _read_only(path: Path) -> None:
    """``path`` and everything below it owned by nobody and not writable (files 444, folders 555)."""
    for p in [path, *path.rglob("*")]:
        os.chown(p, 65534, 65534)
        p.chmod(0o555 if p.is_dir() else 0o444)


@pytest.mark.slow
def test_a_read_only_install_with_no_writable_home_imports_and_steps(tmp_path):
    """A copy of the package compiled by its owner, then made read-only, run by a process that may write neither
    there nor to its HOME: it warns once (naming NUMBA_CACHE_DIR and the warm-up), loads the owner's compiled
    step from a private temp folder (no compilation: no cache miss, a hit) and steps to the reward of a writable
    install; a copy never compiled also imports and steps there. (And the owner's second process loads every
    compiled function it calls from the cache.)"""
    if os.geteuid() != 0 or shutil.which("setpriv") is None:
        pytest.skip("needs root and util-linux's setpriv to drop the file-permission capabilities")
    warm, cold = tmp_path / "warm", tmp_path / "cold"
    for root in (warm, cold):
        shutil.copytree(Path(fracdamp_env.__file__).parent, root / "fracdamp_env",
                        ignore=shutil.ignore_patterns("__pycache__"))
    env = {**{k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}, "PYTHONPATH": str(warm)}
    owner = subprocess.run([sys.executable, "-c", STEP], cwd=tmp_path, env=env, capture_output=True, text=True,
                           timeout=600)
    assert owner.returncode == 0, owner.stderr[-3000:]
    reward = owner.stdout.split("REWARD ")[1].split()[0]
    again = subprocess.run([sys.executable, "-c", STEP], cwd=tmp_path, env=env, capture_output=True, text=True,
                           timeout=600)
    assert "MISSED []" in again.stdout and " HITS 0 " not in again.stdout, again.stdout + again.stderr[-2000:]
    home, tmp = tmp_path / "home", tmp_path / "tmp"
    home.mkdir()
    tmp.mkdir()
    tmp.chmod(0o1777)
    for p in (warm, cold, home):
        _read_only(p)
    for root, compiled in ((warm, True), (cold, False)):
        out = _as_unprivileged(STEP, root, home, tmp)
        assert out.returncode == 0, out.stderr[-3000:]
        assert out.stdout.split("REWARD ")[1].split()[0] == reward
        warned = out.stdout.split("WARNINGS ")[1]
        assert warned.count("NUMBA_CACHE_DIR") == 1 and "fracdamp_env.util.warm" in warned, warned
        if compiled:
            assert "MISSED []" in out.stdout and " HITS 0 " not in out.stdout, out.stdout
