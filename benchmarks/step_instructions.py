"""Instructions per step of the native vector env, counted by callgrind: a measure of the code that the machine's
load does not move (timings on the shared 2-core machines vary by 1.5x between runs of the same code).

    python -m benchmarks.step_instructions [--rows 1024] [--scheme trapezoid am3] [--steps 200]

For each scheme: a warm process (numba's ``generic`` CPU target, its cache filled by a first run outside
valgrind, since valgrind hides the CPU features the host's cache was compiled for) makes
``FracVarOrderPrecision-v0`` with ``--rows`` rows on one thread and takes 20 steps, then ``--steps`` more;
two runs under ``valgrind --tool=callgrind`` (the extra steps and none) give the instructions of ``--steps``
steps as their difference. Needs valgrind (``callgrind_annotate``) on the PATH.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import sys, numpy as np, gymnasium as gym
import fracdamp_env  # noqa: F401
rows, steps, scheme = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
env = gym.make_vec("FracVarOrderPrecision-v0", num_envs=rows, vectorization_mode="vector_entry_point", scheme=scheme)
env.unwrapped.solver.threads = 1
acts = np.random.default_rng(0).uniform(-1, 1, size=(max(steps, 20), rows, 1)).astype(np.float32)
env.reset(seed=0)
for k in range(20):
    env.step(acts[k])
for k in range(steps):
    env.step(acts[k])
"""


def _instructions(script: Path, rows: int, steps: int, scheme: str, env: dict[str, str]) -> int:
    """Total instructions callgrind counts for one run of the child script."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable, str(script),
                        str(rows), str(steps), scheme], env=env, cwd=ROOT, check=True, capture_output=True)
        text = subprocess.run(["callgrind_annotate", str(out)], check=True, capture_output=True, text=True).stdout
    m = re.search(r"([\d,]+) \(100\.0%\)\s+PROGRAM TOTALS|([\d,]+)\s+PROGRAM TOTALS", text)
    if m is None:
        raise RuntimeError("callgrind_annotate printed no PROGRAM TOTALS")
    return int((m.group(1) or m.group(2)).replace(",", ""))


def main(argv: list[str] | None = None) -> dict[str, float]:
    """Command-line entry point (see the module docstring); returns instructions per step by scheme."""
    ap = argparse.ArgumentParser(prog="python -m benchmarks.step_instructions", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rows", type=int, default=1024)
    ap.add_argument("--scheme", nargs="+", default=["trapezoid", "am3"], choices=["trapezoid", "am3"])
    ap.add_argument("--steps", type=int, default=200)
    a = ap.parse_args(argv)
    if a.rows < 1 or a.steps < 1:
        ap.error(f"--rows and --steps must be >= 1, got {a.rows} and {a.steps}")
    for tool in ("valgrind", "callgrind_annotate"):
        if shutil.which(tool) is None:
            ap.error(f"{tool} is not on the PATH")
    env = {**os.environ, "NUMBA_CPU_NAME": "generic"}
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "child.py"
        script.write_text(CHILD)
        for scheme in a.scheme:
            subprocess.run([sys.executable, str(script), str(a.rows), "1", scheme], env=env, cwd=ROOT, check=True)
            base = _instructions(script, a.rows, 0, scheme, env)
            more = _instructions(script, a.rows, a.steps, scheme, env)
            out[scheme] = (more - base) / a.steps
            print(f"{scheme}: {out[scheme] / 1e6:.2f} M instructions per step of {a.rows} rows on one thread "
                  f"({a.steps} steps)", flush=True)
    return out


if __name__ == "__main__":
    main()
