"""Training runs under faults (issue: a run folder that never lies): a save that fails with a full disk, a stale or
missing normalisation, a budget that differs from the one asked for, SIGINT, a second writer, an output folder
that cannot take the run. Each reproducer of the fault, and what happens now."""

from __future__ import annotations

import errno
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _extras import need

need("stable_baselines3", "train")

import training.train as train_mod  # noqa: E402
from agents.pretrained import load_model  # noqa: E402
from training.benchmark_runs import reusable  # noqa: E402
from training.run_folder import MANIFEST, RunFolderError, check_complete  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ENV = "FracVarOrderOscillator-v0"
TINY = {"eval_freq": 256, "eval_episodes": 1, "log_dir": None, "progress_bar": False}


def _train(save_dir: Path, steps: int, **kw):
    return train_mod.train("ppo", ENV, timesteps=steps, save_dir=save_dir, hyperparams={"n_steps": 128,
                           "batch_size": 64, "n_epochs": 1}, **TINY, **kw)


def test_a_rerun_that_fails_while_saving_keeps_the_previous_model(tmp_path, monkeypatch):
    """A complete run, then a re-run whose save fails with ENOSPC: the error propagates, the previous run is
    complete and loads as before, and no staging folder or lock is left."""
    _, run_dir, _ = _train(tmp_path, 256)
    before = (run_dir / "model.zip").read_bytes()

    def full_disk(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(train_mod, "save_run", full_disk)
    with pytest.raises(OSError, match="No space left"):
        _train(tmp_path, 512)
    assert (run_dir / "model.zip").read_bytes() == before and check_complete(run_dir, timesteps=256)
    assert sorted(p.name for p in tmp_path.iterdir()) == [run_dir.name]
    load_model("ppo", run_dir / "model.zip", run_dir / "obs_norm.json", normalize=True)


def test_reuse_takes_only_a_complete_run_of_the_budget_asked_for(tmp_path, capsys):
    """``benchmark --reuse`` (its :func:`reusable`) takes a complete run of the asked budget; one of another budget,
    one without its manifest, or one with a changed model is trained again, and says why."""
    _, run_dir, _ = _train(tmp_path / "models", 256)
    assert reusable(run_dir, "ppo", ENV, 0, 256, None)["timesteps"] == 256
    assert reusable(run_dir, "ppo", ENV, 0, 512, None) is None
    assert "trained for 256 steps, not the 512 asked for" in capsys.readouterr().out
    (run_dir / "model.zip").write_bytes(b"PK truncated")
    assert reusable(run_dir, "ppo", ENV, 0, 256, None) is None
    assert "model.zip changed" in capsys.readouterr().out
    (run_dir / MANIFEST).unlink()
    assert reusable(run_dir, "ppo", ENV, 0, 256, None) is None
    assert "not a complete run" in capsys.readouterr().out


def test_a_missing_stale_corrupt_or_foreign_normalisation_is_refused_naming_the_file(tmp_path):
    """load_model of a run trained with normalisation: its file missing, not JSON, without 'mean', or of another
    observation width each raise ValueError naming the file; a normalisation beside a run trained without one (a
    stale file) is refused too. With the right file it loads."""
    _, run_dir, _ = _train(tmp_path, 256)
    zip_path, norm = run_dir / "model.zip", run_dir / "obs_norm.json"
    good = norm.read_text()
    load_model("ppo", zip_path, norm, normalize=True)
    cases = {"missing": None, "not-json": "{mean", "no-mean": json.dumps({"var": [1.0]}),
             "width": json.dumps({"mean": [0.0] * 5, "var": [1.0] * 5, "epsilon": 1e-8, "clip": 10.0})}
    for case, text in cases.items():
        norm.unlink(missing_ok=True)
        if text is not None:
            norm.write_text(text)
        with pytest.raises(ValueError, match="obs_norm.json") as err:
            load_model("ppo", zip_path, norm, normalize=True)
        assert case != "missing" or "is missing" in str(err.value)
    norm.write_text(good)
    with pytest.raises(ValueError, match="another run"):
        load_model("ppo", zip_path, norm, normalize=False)


def test_enjoy_refuses_an_interrupted_run(tmp_path):
    """``training.enjoy`` with the model of an interrupted run (a config.yml, no manifest) raises RunFolderError
    naming the folder, before any window opens."""
    from training.enjoy import run

    _, run_dir, _ = _train(tmp_path, 256)
    (run_dir / MANIFEST).unlink()
    with pytest.raises(RunFolderError, match="not a complete run"):
        run("ppo", ENV, model_path=run_dir / "model.zip", episodes=1)


def _cli(save_dir: Path, steps: int) -> list[str]:
    return [sys.executable, "-m", "training.train", "--algo", "ppo", "--env", ENV, "--timesteps", str(steps),
            "--save-dir", str(save_dir), "--log-dir", str(save_dir / "tb"), "--eval-freq", "40960",
            "--eval-episodes", "1", "--no-compare"]


def _wait_for(path: Path, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while not path.exists():
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"{path} did not appear in {timeout} s")
        time.sleep(0.2)


@pytest.mark.slow
def test_sigint_keeps_the_model_so_far_aside_exits_130_and_loses_nothing(tmp_path):
    """SIGINT to ``training.train`` while it re-trains a complete run's folder: exit 130, one message naming the kept
    ``.interrupted`` folder and the command to train again, no traceback; the previous run is complete and
    unchanged; the interrupted folder has a model and no manifest, so it is never taken as complete."""
    save = tmp_path / "models"
    assert subprocess.run(_cli(save, 256), cwd=ROOT, capture_output=True, timeout=600).returncode == 0
    run_dir = save / f"ppo_{ENV}_s0"
    before = (run_dir / "model.zip").read_bytes()
    proc = subprocess.Popen(_cli(save, 2_000_000), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    _wait_for(save / f".{run_dir.name}.lock")
    time.sleep(8)  # well into model.learn
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-3000:]
    assert "Traceback" not in err and "sys.meta_path" not in err, err[-3000:]
    assert f"the model so far is in {save / (run_dir.name + '.interrupted')}" in err and "--resume" in err
    assert (run_dir / "model.zip").read_bytes() == before and check_complete(run_dir, timesteps=256)
    kept = save / f"{run_dir.name}.interrupted"
    assert (kept / "model.zip").exists() and not (kept / MANIFEST).exists()
    assert not (save / f".{run_dir.name}.lock").exists()


@pytest.mark.slow
def test_a_second_writer_is_refused_and_a_killed_writers_lock_is_taken_over(tmp_path):
    """While one ``training.train`` writes a run folder, a second one for the same folder exits 2 naming the first's
    pid; after SIGKILL of the first, its lock and staging folder are left, nothing is complete, and a third run
    takes the lock over and completes."""
    save = tmp_path / "models"
    first = subprocess.Popen(_cli(save, 2_000_000), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        lock = save / f".ppo_{ENV}_s0.lock"
        _wait_for(lock)
        second = subprocess.run(_cli(save, 256), cwd=ROOT, capture_output=True, text=True, timeout=600)
        assert second.returncode == 2, second.stderr[-2000:]
        assert f"being written by process {first.pid}" in second.stderr
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait(timeout=60)
    run_dir = save / f"ppo_{ENV}_s0"
    assert lock.exists() and not run_dir.exists()  # what SIGKILL left: nothing complete
    third = subprocess.run(_cli(save, 256), cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert third.returncode == 0, third.stderr[-2000:]
    assert check_complete(run_dir, timesteps=256) and not lock.exists()
    assert not list(save.glob(".*partial*"))


def test_benchmark_refuses_a_budget_below_the_validation_period_before_training():
    """``benchmark --timesteps 1500`` (below SAC's validation period of 2000 steps) exits 2 naming --timesteps and
    the period, before anything is trained (it used to train and evaluate everything, then fail drawing the
    curves)."""
    res = subprocess.run([sys.executable, "-m", "training.benchmark", "--algos", "sac", "--seeds", "0",
                          "--timesteps", "1500", "--out", "/nonexistent-never-made", "--runs-dir",
                          "/nonexistent-never-made"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and "argument --timesteps" in res.stderr and "eval_freq = 2000" in res.stderr, \
        res.stderr[-2000:]
    assert not Path("/nonexistent-never-made").exists()


def _can_mount() -> bool:
    return subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode == 0


@pytest.mark.slow
@pytest.mark.parametrize("fs", ["read-only", "small"])
def test_benchmark_and_train_refuse_an_output_folder_that_cannot_take_the_run(tmp_path, fs):
    """On a read-only filesystem, or one with 1 MiB free (tmpfs in a private mount namespace), ``benchmark --out`` and
    ``train --save-dir`` exit 2 naming the flag within seconds, before any training."""
    if not _can_mount():
        pytest.skip("needs a private mount namespace (unshare -m, root)")
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    opts = "ro,size=1m" if fs == "read-only" else "size=1m"
    bench = [sys.executable, "-m", "training.benchmark", "--algos", "sac", "--seeds", "0", "--out", f"{mnt}/out",
             "--runs-dir", str(tmp_path / "runs")]
    train = _cli(mnt / "models", 256)
    for cmd, flag in ((bench, "--out"), (train, "--save-dir")):
        script = f"mount -t tmpfs -o {opts} tmpfs {mnt} && exec " + " ".join(cmd)
        t0 = time.monotonic()
        res = subprocess.run(["unshare", "-m", "sh", "-c", script], cwd=ROOT, capture_output=True, text=True,
                             timeout=300)
        assert res.returncode == 2 and f"argument {flag}" in res.stderr, res.stderr[-2000:]
        assert ("cannot be written" if fs == "read-only" else "MiB free") in res.stderr
        assert time.monotonic() - t0 < 60



def _interrupt_at(step: int):
    """An SB3 callback that raises KeyboardInterrupt (what SIGINT raises) once ``step`` steps are done."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Interrupt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= step:
                raise KeyboardInterrupt
            return True

    return Interrupt()


@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_an_interrupted_run_resumes_to_a_complete_run(tmp_path, algo):
    """A run interrupted after 300 of 600 steps keeps model, normalisation (PPO), replay buffer (SAC) and curve in
    ``<name>.interrupted``; ``resume=True`` loads them, trains the remaining steps (the model's step counter goes on
    from 300) and writes a complete run of the full budget whose config records ``resumed_at_timestep``; the
    interrupted folder is then gone. Resuming with other hyperparameters, or with nothing to resume, is refused naming
    why."""
    from training.resume import ResumeError
    from training.run_folder import RunInterrupted

    hp = {"learning_starts": 100, "batch_size": 32} if algo == "sac" else {"n_steps": 100, "batch_size": 50,
                                                                          "n_epochs": 1}
    kw = dict(timesteps=600, save_dir=tmp_path, hyperparams=hp, eval_freq=200, eval_episodes=1, log_dir=None,
              progress_bar=False)
    with pytest.raises(RunInterrupted) as err:
        train_mod.train(algo, ENV, callbacks=[_interrupt_at(300)], **kw)
    kept = err.value.folder
    assert 300 <= err.value.timestep < 600 and (kept / "model.zip").exists()
    assert (kept / ("replay_buffer.pkl" if algo == "sac" else "vecnormalize.pkl")).exists()
    assert (kept / "evaluations.npz").exists()
    with pytest.raises(ResumeError, match="its hyperparams is"):  # the same folder, another run
        train_mod.train(algo, ENV, resume=True, **{**kw, "hyperparams": {**hp, "learning_rate": 1e-5}})
    model, run_dir, info = train_mod.train(algo, ENV, resume=True, **kw)
    assert info["resumed_at_timestep"] == err.value.timestep and model.num_timesteps >= 600
    assert check_complete(run_dir, timesteps=600) and not kept.exists()
    import numpy as np

    with np.load(run_dir / "evaluations.npz") as d:  # the curve goes on: 200 (before) and 400, 600 (after)
        assert list(d["timesteps"]) == sorted(set(d["timesteps"])) and d["timesteps"][0] <= 300 < d["timesteps"][-1]
    with pytest.raises(ResumeError, match="nothing to resume"):
        train_mod.train(algo, ENV, resume=True, **kw)
