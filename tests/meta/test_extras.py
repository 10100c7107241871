"""A missing extra is named: each entry that needs an optional extra says which one and how to install it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

from fracdamp_env.util.extras import EXTRAS, MissingExtraError, require_extra

ROOT = Path(__file__).resolve().parents[2]

# A subprocess in which the given top-level modules cannot be imported, as if their distribution were missing.
_HIDE = """
import importlib.abc, sys
HIDDEN = set(sys.argv[1].split(","))
class Hide(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in HIDDEN:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, Hide())
sys.argv = sys.argv[2:]
code = sys.argv[0]
if code.startswith("-m "):
    import runpy
    sys.argv = [code[3:], *sys.argv[1:]]
    runpy.run_module(code[3:], run_name="__main__", alter_sys=True)
else:
    exec(code)
"""

ENTRIES = [
    ("yaml", ["-m training.train", "--help"], "train"),
    ("yaml", ["-m training.enjoy", "--help"], "train"),
    ("stable_baselines3", ["import gymnasium as gym, fracdamp_env\nfrom agents import make_controller\n"
                           "make_controller('sac', gym.make('FracVarOrderOscillator-v0'))"], "train"),
    ("torch", ["import gymnasium as gym, fracdamp_env\nfrom agents import make_controller\n"
               "make_controller('apg', gym.make('FracVarOrderOscillator-v0'))"], "train"),
    ("torch", ["import fracdamp_env.gradients.torch_plant"], "train"),
    ("pygame", ["import gymnasium as gym, fracdamp_env\n"
                "e = gym.make('FracVarOrderOscillator-v0', render_mode='rgb_array'); e.reset(seed=0); e.render()"],
     "render"),
    ("matplotlib", ["-m fracdamp_env.paper.reproduce", "--help"], "plots"),
    ("rliable", ["from training.suite import suite_statistics\nsuite_statistics([])"], "tune"),
    ("ray", ["from training.tune import ray_init\nray_init(None, 1)"], "tune"),
    ("minari", ["-m training.datasets", "--env", "FracVarOrderOscillator-v0", "--episodes", "1"], "offline"),
    ("torchrl", ["from training.offline import train_offline\ntrain_offline('FracVarOrderOscillator-v0', 'td3bc', 0)"],
     "offline"),
]


@pytest.mark.parametrize(("hidden", "argv", "extra"), ENTRIES, ids=[f"{e[0]}:{e[1][0][:30]}" for e in ENTRIES])
def test_each_entry_names_its_extra(hidden, argv, extra):
    """With ``hidden``'s distribution missing, the entry fails with a MissingExtraError that names the extra and the
    pip command (and not with a bare ``No module named``)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", _HIDE, hidden, *argv], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode != 0, out.stdout
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith("fracdamp_env.util.extras.MissingExtraError:"), out.stderr[-2000:]
    assert f"'{extra}' extra" in last and f"pip install 'fracdamp_env[{extra}]'" in last, last


def test_every_extra_is_one_of_pyproject_and_holds_its_modules():
    """Each extra of :data:`EXTRAS` is in pyproject.toml and lists a distribution for each of its import names."""
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    dist = {"yaml": "pyyaml", "stable_baselines3": "stable-baselines3", "rl_zoo3": "rl_zoo3"}
    for extra, modules in EXTRAS.items():
        assert extra in extras, extra
        names = {r.split(">")[0].split("=")[0].split("<")[0].split("[")[0].strip().lower() for r in extras[extra]}
        for m in modules:
            assert dist.get(m, m).lower() in names, (extra, m, names)


def test_require_extra_checks_without_importing_and_refuses_unknown_extras():
    """A present extra passes; a missing one raises MissingExtraError (a ModuleNotFoundError) naming it; an unknown
    extra is a ValueError naming 'extra'."""
    require_extra("train", "this test")
    with pytest.raises(ValueError, match="'extra' must be one of"):
        require_extra("gpu", "this test")
    saved = EXTRAS["plots"]
    EXTRAS["plots"] = ("a_module_that_is_not_installed",)
    try:
        with pytest.raises(ModuleNotFoundError, match=r"'plots' extra.*pip install 'fracdamp_env\[plots\]'"):
            require_extra("plots", "this test")
        assert issubclass(MissingExtraError, ModuleNotFoundError)
    finally:
        EXTRAS["plots"] = saved
