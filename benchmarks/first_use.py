"""First use, cold and warm: seconds from a new process's start to the first result of each entry point.

    python -m benchmarks.first_use [--entries single vector ...] [--json FILE] [--top 8]

For each entry point a copy of ``fracdamp_env`` and ``agents`` without compiled caches is made in a temporary
folder, and the entry runs in a fresh interpreter twice: cold (numba compiles and caches what it calls) and warm
(the same copy again: everything loads from the cache). The time is the subprocess's wall clock, interpreter start
and imports included. The cold run also reports numba's compilations (``numba:compile`` events: how many, and the
functions with the most compile time exclusive of the functions they compile in turn), so a slow first use can be
traced to what it compiled. ``import`` is ``python -X importtime -c "import fracdamp_env"`` (cumulative
microseconds of the package, cold for the copy).

Entries: ``single`` (``gym.make`` + ``reset`` + first ``step`` of FracVarOrderOscillator-v0), ``vector`` (the first
step of a 1024-row native vector env), ``vjp`` (the plant's first vector-Jacobian product), ``optimal`` (the first
plan of the optimal control), ``mpc`` (the first MPC decision), ``identify`` (a system identification). The machine
is shared: run it on a quiet machine and say how loaded it was.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_PRELUDE = """
import json, sys, time
from collections import defaultdict
from numba.core import event as _ev
_stack, _excl, _n = [], defaultdict(float), [0]
class _L(_ev.Listener):
    def on_start(self, e):
        if e.kind == "numba:compile":
            f = getattr(e.data["dispatcher"], "py_func", None)
            _stack.append([f"{f.__module__}.{f.__qualname__}" if f else "?", time.perf_counter(), 0.0])
    def on_end(self, e):
        if e.kind == "numba:compile":
            name, t0, child = _stack.pop()
            dt = time.perf_counter() - t0
            _excl[name] += dt - child
            _n[0] += 1
            if _stack:
                _stack[-1][2] += dt
_ev.register("numba:compile", _L())
import numpy as np
import gymnasium as gym
"""

_REPORT = """
print("FIRST_USE_JSON " + json.dumps({"compilations": _n[0], "compile_s": sum(_excl.values()),
                                     "functions": sorted(_excl.items(), key=lambda kv: -kv[1])}))
"""

ENTRIES = {
    "single": """
import fracdamp_env
env = gym.make("FracVarOrderOscillator-v0")
env.reset(seed=0)
env.step(np.array([0.1], np.float32))
""",
    "vector": """
import fracdamp_env
venv = gym.make_vec("FracVarOrderOscillator-v0", num_envs=1024, vectorization_mode="vector_entry_point")
venv.reset(seed=0)
venv.step(np.full((1024, 1), 0.1, np.float32))
""",
    "vjp": """
import fracdamp_env as fe
from fracdamp_env.gradients import step_vjp
s = fe.BatchSolver("viscoelastic", 8, fe.OscillatorParams(eta=0.5), dt=0.05)
s.reset(np.full(8, 0.1), np.zeros(8))
step_vjp(s, np.zeros(8), np.ones(s.state.shape))
""",
    "optimal": """
import fracdamp_env
from agents import make_controller
env = gym.make("FracVarOrderOscillator-v0", max_episode_steps=20)
obs, _ = env.reset(seed=0)
make_controller("optimal", env).predict(obs)
""",
    "mpc": """
import fracdamp_env
from agents import make_controller
env = gym.make("FracVarOrderOscillator-v0")
obs, _ = env.reset(seed=0)
make_controller("mpc", env).predict(obs)
""",
    "identify": """
import fracdamp_env as fe
f = 0.5 * np.sin(np.arange(100) * 0.1)
tr = fe.simulate("viscoelastic", eta=0.5, t_final=1.0, dt=0.01, control=f)
fe.identify(tr.x, f, dt=0.01)
""",
}
"""Each entry's code, run after :data:`_PRELUDE` (the compile listener, numpy and gymnasium)."""


def _copy_packages(dest: Path) -> None:
    """fracdamp_env and agents into ``dest``, without any compiled cache."""
    for pkg in ("fracdamp_env", "agents"):
        shutil.copytree(ROOT / pkg, dest / pkg, ignore=shutil.ignore_patterns("__pycache__"))


def run_entry(code: str, root: Path) -> tuple[float, dict]:
    """(wall seconds of a fresh interpreter running ``code`` with ``root`` first on the path, its compile report)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["PYTHONPATH"] = os.pathsep.join([str(root), env.get("PYTHONPATH", "")])
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", _PRELUDE + code + _REPORT], cwd=root, env=env,
                         capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(f"the entry failed:\n{out.stderr[-3000:]}")
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("FIRST_USE_JSON "))
    return wall, json.loads(line.removeprefix("FIRST_USE_JSON "))


def import_seconds(root: Path) -> float:
    """Cumulative seconds of ``import fracdamp_env`` by ``python -X importtime`` from ``root``."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    out = subprocess.run([sys.executable, "-X", "importtime", "-c", "import fracdamp_env"], cwd=root, env=env,
                         capture_output=True, text=True, timeout=300)
    for line in reversed(out.stderr.splitlines()):
        parts = [p.strip() for p in line.split("|")]
        if len(parts) == 3 and parts[2] == "fracdamp_env":
            return int(parts[1]) / 1e6
    raise RuntimeError(f"no import time for fracdamp_env in:\n{out.stderr[-2000:]}")


def main(argv: list[str] | None = None) -> dict:
    """Command-line entry point (see the module docstring); returns the measurements."""
    ap = argparse.ArgumentParser(prog="python -m benchmarks.first_use", description=__doc__.split("\n\n")[0])
    ap.add_argument("--entries", nargs="+", choices=list(ENTRIES), default=list(ENTRIES))
    ap.add_argument("--top", type=int, default=8, help="functions listed per entry (default 8)")
    ap.add_argument("--json", type=Path, help="also write the measurements to this file")
    a = ap.parse_args(argv)
    results: dict = {}
    with tempfile.TemporaryDirectory(prefix="first_use_") as tmp:
        root = Path(tmp) / "import"
        _copy_packages(root)
        results["import_s"] = import_seconds(root)
        print(f"import fracdamp_env (python -X importtime, cumulative): {results['import_s']:.3f} s", flush=True)
        print("| entry | cold [s] | warm [s] | compilations | compile [s] | most compile time |", flush=True)
        print("|---|---|---|---|---|---|", flush=True)
        for name in a.entries:
            root = Path(tmp) / name
            _copy_packages(root)
            cold, report = run_entry(ENTRIES[name], root)
            warm, again = run_entry(ENTRIES[name], root)
            top = ", ".join(f"{f.split('.')[-1]} {s:.1f}" for f, s in report["functions"][:a.top])
            results[name] = {"cold_s": cold, "warm_s": warm, "compilations": report["compilations"],
                             "compile_s": report["compile_s"], "warm_compilations": again["compilations"],
                             "functions": report["functions"]}
            print(f"| {name} | {cold:.1f} | {warm:.2f} | {report['compilations']} | {report['compile_s']:.1f} | "
                  f"{top} |", flush=True)
    if a.json:
        a.json.write_text(json.dumps(results, indent=1))
    return results


if __name__ == "__main__":
    main()
