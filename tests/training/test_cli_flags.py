"""Bad flags of every command line: argparse's own error naming the flag (exit status 2), before any work,
and nothing left behind (training.cli). Most cases call ``main(argv)`` in this process (argparse raises
SystemExit); a few run ``python -m ...`` as the user would, with this checkout on PYTHONPATH.
"""

from __future__ import annotations

import importlib
import os
import socket
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest
from _extras import need

need("stable_baselines3", "train")

ROOT = Path(__file__).resolve().parents[2]
SAC_ZIP = ROOT / "agents" / "pretrained" / "sac_FracVarOrderOscillator-v0.zip"
ENV = "FracVarOrderOscillator-v0"


def _dead_port() -> int:
    """A port on 127.0.0.1 that nothing listens on (bound, then released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _inputs(d: Path) -> None:
    """Bad input files in ``d`` (``model.zip.zip`` is a good model that SB3 would load for ``model.zip``)."""
    (d / "corrupt.yml").write_text("a: [1, 2\n")
    (d / "binary.yml").write_bytes(SAC_ZIP.read_bytes()[:400])
    (d / "mixed.yml").write_text(f"1: {{n_timesteps: 10}}\n{ENV}: {{n_timesteps: 10}}\n")
    (d / "abc.yml").write_text(f"{ENV}:\n  policy: MlpPolicy\n  n_timesteps: abc\n")
    (d / "nokey.yml").write_text(f"{ENV}:\n  1: 2\n")
    with zipfile.ZipFile(d / "empty.zip", "w"):
        pass
    (d / "model.zip.zip").write_bytes(SAC_ZIP.read_bytes())  # SB3 would load `model.zip` from here
    (d / "text.zip").write_text("not a zip")


DEAD = "127.0.0.1:DEADPORT"
"""Replaced by a free port at run time: a port in the test ids would differ between xdist workers, which then
refuse the whole session ("Different tests were collected")."""
CASES = [
    # (module, argv, flag the error must name)
    ("training.train", ["--n-envs", "0"], "--n-envs"),
    ("training.train", ["--seed", "-1"], "--seed"),
    ("training.train", ["--seed", "99999999999"], "--seed"),
    ("training.train", ["--timesteps", "10", "--eval-freq", "-1"], "--eval-freq"),
    ("training.train", ["--timesteps", "0"], "--timesteps"),
    ("training.train", ["--eval-episodes", "0"], "--eval-episodes"),
    ("training.train", ["--conf-file", "@corrupt.yml"], "--conf-file"),
    ("training.train", ["--conf-file", "@binary.yml"], "--conf-file"),
    ("training.train", ["--conf-file", "@mixed.yml"], "--conf-file"),
    ("training.train", ["--conf-file", "@abc.yml"], "--conf-file"),
    ("training.train", ["--conf-file", "@nokey.yml"], "--conf-file"),
    ("training.train", ["--conf-file", "missing.yml"], "--conf-file"),
    ("training.train", ["--env-kwargs", "eta"], "--env-kwargs"),
    ("training.train", ["--env-kwargs", "eta=-1"], "--env-kwargs"),
    ("training.train", ["--env", "NoSuchEnv-v0"], "--env"),
    ("training.train", ["--residual", "mpc9"], "--residual"),
    ("training.train", ["--residual", "lqr", "--residual-scale", "nan"], "--residual-scale"),
    ("training.train", ["--residual", "lqr", "--residual-repeat", "0"], "--residual-repeat"),
    ("training.evaluate", ["--env-kwargs", "{bad"], "--env-kwargs"),
    ("training.evaluate", ["--env-kwargs", "[1, 2]"], "--env-kwargs"),
    ("training.evaluate", ["--env-kwargs", '{"eta": -1}'], "--env-kwargs"),
    ("training.evaluate", ["--seed", "-5"], "--seed"),
    ("training.evaluate", ["--episodes", "0"], "--episodes"),
    ("training.evaluate", ["--controllers", "passive", "mpc9"], "--controllers"),
    ("training.evaluate", ["--env", "NoSuchEnv-v0"], "--env"),
    ("training.enjoy", ["--model", "@model.zip"], "--model"),
    ("training.enjoy", ["--model", "@empty.zip"], "--model"),
    ("training.enjoy", ["--model", "@text.zip"], "--model"),
    ("training.enjoy", ["--algo", "ppo", "--model", str(SAC_ZIP)], "--model"),
    ("training.enjoy", ["--algo", "ddpg", "--env", "FracVarOrderHarmonic-v0"], "--algo"),
    ("training.enjoy", ["--algo", "sac+lqr"], "--algo"),
    ("training.enjoy", ["--episodes", "0"], "--episodes"),
    ("training.enjoy", ["--seed", "-1"], "--seed"),
    ("training.benchmark", ["--episodes", "0"], "--episodes"),
    ("training.benchmark", ["--seeds", "0", "-1"], "--seeds"),
    ("training.benchmark", ["--seeds", "1", "1"], "--seeds"),
    ("training.benchmark", ["--timesteps", "0"], "--timesteps"),
    ("training.benchmark", ["--algos", "dqn"], "--algos"),
    ("training.benchmark", ["--algos", "sac+mpc9"], "--algos"),
    ("training.benchmark", ["--address", DEAD], "--address"),
    ("training.tune", ["--algo", "ppo", "--trials", "0"], "--trials"),
    ("training.tune", ["--algo", "ppo", "--budget", "-5"], "--budget"),
    ("training.tune", ["--algo", "ppo", "--seed", "-1"], "--seed"),
    ("training.tune", ["--algo", "ppo", "--num-cpus", "0"], "--num-cpus"),
    ("training.tune", ["--algo", "ppo", "--address", DEAD], "--address"),
    ("training.tune", ["--algo", "ppo", "--address", "127.0.0.1"], "--address"),
    ("training.tune", ["--algo", "ppo", "--enqueue", "[bad"], "--enqueue"),
    ("training.tune", ["--algo", "ppo", "--space", "@corrupt.yml"], "--space"),
    ("training.tune", ["--algo", "ppo", "--hyperparams", "gamma"], "--hyperparams"),
    ("benchmarks.soak", ["--steps", "0"], "--steps"),
    ("benchmarks.soak", ["--steps", "-10"], "--steps"),
    ("benchmarks.soak", ["--num-envs", "0"], "--num-envs"),
    ("benchmarks.soak", ["--seed", "-1"], "--seed"),
    ("benchmarks.ladder", ["--rungs", "mlp", "lstm"], "--rungs"),
    ("benchmarks.ladder", ["--seeds", "1", "1"], "--seeds"),
    ("benchmarks.ladder", ["--frame-stack", "0"], "--frame-stack"),
    ("benchmarks.ladder", ["--env", "NoSuchEnv-v0"], "--env"),
]


@pytest.mark.parametrize(("module", "argv", "flag"), CASES,
                         ids=[f"{m.split('.')[-1]}-{'_'.join(a)[:40]}" for m, a, _ in CASES])
def test_a_bad_flag_is_refused_by_name_before_any_work(module, argv, flag, tmp_path, monkeypatch, capsys):
    """Each bad flag of ``CASES`` makes its module's ``main`` exit with code 2 and an ``argument FLAG:`` error within 10
    s, with no file added to the working folder."""
    _inputs(tmp_path)
    argv = [str(tmp_path / a[1:]) if a.startswith("@") else a for a in argv]  # @name: a file of _inputs
    argv = [a.replace("DEADPORT", str(_dead_port())) for a in argv]
    before = sorted(p.name for p in tmp_path.rglob("*"))
    monkeypatch.chdir(tmp_path)  # the default run, log and result folders would appear here
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    main = importlib.import_module(module).main
    t0 = time.perf_counter()
    with pytest.raises(SystemExit) as exc:
        main(argv)
    wall = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert exc.value.code == 2, err
    assert f"argument {flag}: " in err, err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # no run folder, no debris
    assert wall < 10.0, wall  # refused before any training, tuning or evaluation


def test_the_reproducers_as_commands(tmp_path):
    """As the user runs them: `tune --address` at a dead port fails in seconds (Ray retried for 90 s), and
    `soak --steps 0` and `train --n-envs 0` exit 2 without leaving a folder."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("RAY_ADDRESS", None)
    port = _dead_port()
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "training.tune", "--algo", "ppo", "--trials", "1", "--budget", "64",
                          "--address", f"127.0.0.1:{port}"], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=60)
    wall = time.perf_counter() - t0
    assert res.returncode == 2 and "argument --address: " in res.stderr and f"127.0.0.1:{port}" in res.stderr, res
    assert wall <= 15.0, wall
    for args, flag in ((["benchmarks.soak", "--steps", "0"], "--steps"),
                       (["training.train", "--n-envs", "0", "--timesteps", "10"], "--n-envs")):
        res = subprocess.run([sys.executable, "-m", *args], cwd=tmp_path, env=env, capture_output=True, text=True,
                             timeout=60)
        assert res.returncode == 2 and f"argument {flag}: " in res.stderr, res
    assert not list(tmp_path.iterdir())


def test_the_python_entries_refuse_bad_counts_before_any_work(tmp_path):
    """The same checks behind the flags hold for the functions (a negative eval_freq validated at every step,
    evaluate(seed=-5) was refused after the PD tuning, benchmark(episodes=0) trained for minutes)."""
    from training.benchmark import benchmark
    from training.evaluate import evaluate
    from training.train import train
    from training.tune import search

    calls = [
        (lambda: train("sac", ENV, timesteps=10, eval_freq=-1, save_dir=tmp_path / "m"), "eval_freq"),
        (lambda: train("sac", ENV, timesteps=10, n_envs=0, save_dir=tmp_path / "m"), "n_envs"),
        (lambda: train("sac", ENV, timesteps=10, seed=-1, save_dir=tmp_path / "m"), "seed"),
        (lambda: train("sac", ENV, timesteps=10, seed=2**40, save_dir=tmp_path / "m"), "seed"),
        (lambda: train("sac", ENV, hyperparams={"n_timesteps": "abc"}, save_dir=tmp_path / "m"), "n_timesteps"),
        (lambda: train("sac", ENV, hyperparams={"eval_freq": 0}, save_dir=tmp_path / "m"), "eval_freq"),
        (lambda: evaluate(ENV, ["pd"], n_episodes=1, seed=-5, out_dir=tmp_path / "e"), "seed"),
        (lambda: evaluate(ENV, ["pd", "mpc9"], n_episodes=1, out_dir=tmp_path / "e"), "mpc9"),
        (lambda: benchmark(ENV, ("sac",), (0,), episodes=0, out=tmp_path / "o", runs_dir=tmp_path / "r"), "episodes"),
        (lambda: benchmark(ENV, ("sac",), (-1,), out=tmp_path / "o", runs_dir=tmp_path / "r"), "seeds"),
        (lambda: benchmark(ENV, ("sac",), (0,), timesteps=0, out=tmp_path / "o", runs_dir=tmp_path / "r"), "timesteps"),
        (lambda: search("ppo", ENV, trials=1, budget=64, address=f"127.0.0.1:{_dead_port()}", out=tmp_path / "t"),
         "address"),
    ]
    for call, name in calls:
        t0 = time.perf_counter()
        with pytest.raises((ValueError, TypeError), match=f"'{name}'"):
            call()
        assert time.perf_counter() - t0 < 5.0, name
    assert not list(tmp_path.iterdir())


def test_a_failed_run_leaves_no_folder(tmp_path):
    """A run that fails after it started (here a callback raises at the first step) removes the folders it made."""
    from stable_baselines3.common.callbacks import BaseCallback

    from training.train import train

    class Boom(BaseCallback):
        def _on_step(self) -> bool:
            raise RuntimeError("boom")

    (tmp_path / "tb").mkdir()
    (tmp_path / "tb" / "keep").mkdir()
    with pytest.raises(RuntimeError, match="boom"):
        train("sac", ENV, timesteps=50, hyperparams={"learning_starts": 10, "batch_size": 8},
              save_dir=tmp_path / "models" / "deep", log_dir=tmp_path / "tb", progress_bar=False, callbacks=[Boom()])
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")) == ["tb", "tb/keep"]


def test_good_flags_still_train(tmp_path, monkeypatch):
    """The checks pass a valid command through: a --conf-file copy of sac.yml, a tiny budget, no comparison."""
    from training import train as train_mod

    conf = tmp_path / "conf.yml"
    conf.write_text((ROOT / "training" / "hyperparams" / "sac.yml").read_text())
    monkeypatch.chdir(tmp_path)
    train_mod.main(["--algo", "sac", "--timesteps", "40", "--seed", "3", "--conf-file", str(conf), "--no-compare",
                    "--save-dir", "models", "--log-dir", "tb", "--env-kwargs", "eta=0.3"])
    run = tmp_path / "models" / f"sac_{ENV}_s3"
    assert (run / "model.zip").exists() and (run / "config.yml").exists()


CLIS = ["training/train.py", "training/evaluate.py", "training/benchmark.py", "training/enjoy.py", "training/tune.py",
        "benchmarks/soak.py"]


@pytest.mark.parametrize("path", CLIS)
def test_every_flag_goes_through_the_shared_types(path):
    """A flag typed int/float (or parsed with json.loads after argparse) accepts 0, -1 or '{bad' unchecked: the
    command lines use the types of training/cli.py instead, so a new flag gets the same checks."""
    import ast

    tree = ast.parse((ROOT / path).read_text())
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "attr", "") == "add_argument"]
    assert calls, path
    raw = [ast.unparse(c) for c in calls for kw in c.keywords
           if kw.arg == "type" and isinstance(kw.value, ast.Name) and kw.value.id in ("int", "float", "str")]
    assert not raw, raw
    assert "json.loads(a" not in (ROOT / path).read_text()


def test_a_short_soak_is_clean_and_refuses_what_it_offers(capsys):
    """The soak's own rounds (SB3 adapter options and actions, controller observation shapes) run clean."""
    import numpy as np

    from benchmarks import soak

    assert soak.main(["--steps", "4000", "--num-envs", "4", "--seed", "1"]) == 0
    assert "0 unexpected exceptions" in capsys.readouterr().out
    tally = soak.Tally()
    soak.soak_sb3(ENV, 400, 4, np.random.default_rng(0), tally)
    soak.soak_controllers(ENV, np.random.default_rng(0), tally)
    assert not tally.unexpected and tally.rejected >= 12 and tally.steps >= 400
