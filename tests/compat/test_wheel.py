"""The wheel: what it installs (the three packages users import, their data, the license), built with no warning;
and, installed into the compatibility environment (a fresh virtual environment outside the checkout, with the
lowest supported versions), it makes, resets and steps the env and scores a pretrained agent as recorded."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest
from _compat import compat_python

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]


def test_the_wheel_ships_fracdamp_env_agents_and_training_with_their_data_and_no_build_warning(tmp_path):
    """``pip wheel .`` builds with no warning (pip's own notes on this machine's index locations and on running as
    root outside a virtual environment, as CI does, aside); its top-level
    packages are exactly fracdamp_env, agents and training (not the repository's benchmarks), with the pretrained
    models, the hyperparameter files and ``py.typed``, no compiled cache, and the license as an SPDX expression
    with its file."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PIP_ROOT_USER_ACTION"] = "ignore"  # pip's documented switch for its root-user note; says nothing of the build
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "-v", "--no-deps", "-w", str(tmp_path), str(ROOT)],
                         capture_output=True, text=True, timeout=600, env=env)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    out = res.stdout + res.stderr
    warnings = [line for line in out.splitlines() if re.search(r"(?i)warning", line)
                and not re.search(r"WARNING: Location '.*' is ignored", line)]  # pip's index settings, not the build
    assert not warnings, warnings
    (wheel,) = tmp_path.glob("fracdamp_env-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert top == {"fracdamp_env", "agents", "training"}, top
    assert "agents/pretrained/sac_FracVarOrderOscillator-v0.zip" in names
    assert "training/hyperparams/sac.yml" in names and "fracdamp_env/py.typed" in names
    assert not [n for n in names if "__pycache__" in n or n.endswith((".nbi", ".nbc", ".pyc"))]
    meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
    text = zipfile.ZipFile(wheel).read(meta).decode()
    assert "License-Expression: MIT" in text
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)


def test_the_installed_wheel_runs_outside_the_checkout():
    """In the compatibility environment (the wheel, gymnasium 1.2.2, numpy 2.0.2, numba 0.60: the lowest supported
    versions) and from a folder outside the checkout, the flagship makes, resets and steps, and the shipped SAC agent
    scores its recorded mean return (rel 1e-3, as tests/agents/test_pretrained.py) on its 20 recorded episodes; every
    package comes from that environment, none from the checkout."""
    python = compat_python()
    with tempfile.TemporaryDirectory() as cwd:
        res = subprocess.run([python, str(ROOT / "tests" / "compat" / "wheel_smoke.py")], cwd=cwd, capture_output=True,
                             text=True, timeout=600, env={**os.environ, "PYTHONPATH": ""})
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert not [f for f in out["files"] if str(ROOT) in f], out["files"]
    assert (out["gymnasium"], out["numpy"]) == ("1.2.2", "2.0.2"), out
    assert out["return_mean"] == pytest.approx(out["recorded"], rel=1e-3)
    assert out["S"] == pytest.approx(out["recorded_S"], abs=1e-3)
