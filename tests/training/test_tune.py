"""training.tune on real Ray instances (each in a loopback-only network namespace, docs/tuning.md) and the
rliable intervals of training.benchmark.

The sweeps are tiny: SAC for 200 steps, two reports, one search episode.
"""

from __future__ import annotations

import json
import shlex
import signal
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import numpy as np
import pytest
from _extras import need
from _ray import cluster_script, cmdline, instance_processes, netns, ray_processes

ROOT = Path(__file__).resolve().parents[2]
ENV = "FracVarOrderOscillator-v0"
need("ray")
need("optuna")
TINY = ["--algo", "sac", "--env", ENV, "--budget", "200", "--reports", "2", "--episodes", "1",
        "--hyperparams", "learning_starts=100", "batch_size=32"]


def _rows(out: Path) -> list[dict[str, str]]:
    import csv

    with (out / f"trials_sac_{ENV}.csv").open() as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
@pytest.mark.early
def test_a_sweep_on_a_running_cluster_survives_a_failing_trial(ray_env, tmp_path):
    """`ray start --head` on 127.0.0.1, training.tune joins it by address: 4 trials, the one with a negative
    learning rate fails with its error, 3 complete, the best entry trains with training.train; cluster stopped."""
    tmp, env = ray_env
    out, space = tmp_path / "out", tmp_path / "space.yml"
    space.write_text("default:\n  learning_rate: {type: categorical, choices: [0.001, 0.0003, 0.0001, -1.0]}\n")
    points = json.dumps([{"learning_rate": v} for v in (0.001, -1.0, 0.0003, 0.0001)])
    ray = str(Path(sysconfig.get_path("scripts")) / "ray")  # this interpreter's, not the PATH's
    tune = shlex.join([sys.executable, "-m", "training.tune", *TINY, "--trials", "4", "--out", str(out),
                       "--space", str(space), "--enqueue", points])
    script = cluster_script(sys.executable, ray, tmp, f"{tune} --address 127.0.0.1:$PORT")
    res = subprocess.run(netns(script), cwd=ROOT, env=env, capture_output=True, text=True, timeout=240)
    log = f"rc={res.returncode}\n" + res.stdout[-4000:] + res.stderr[-4000:]
    assert res.returncode == 0, log
    assert "STOP_RC=0" in res.stdout, log
    assert "joined the Ray cluster at 127.0.0.1:" in res.stdout, log  # it joined, it did not start one
    assert "Started a local Ray instance" not in res.stdout + res.stderr, log
    rows = _rows(out)
    status = {json.loads(r["config"])["learning_rate"]: r for r in rows}
    assert sorted(r["status"] for r in rows) == ["completed"] * 3 + ["failed"], rows
    assert status[-1.0]["status"] == "failed" and "Invalid learning rate: -1.0" in status[-1.0]["error"]
    assert all(int(status[v]["timesteps"]) == 200 and np.isfinite(float(status[v]["score"]))
               for v in (0.001, 0.0003, 0.0001))
    assert (out / f"search_sac_{ENV}.png").stat().st_size > 1000
    time.sleep(0.5)
    assert ray_processes(tmp) == [], "the cluster's processes outlived ray stop"

    from training.train import train

    best = out / f"best_sac_{ENV}.yml"
    _, run_dir, info = train("sac", ENV, conf_file=best, save_dir=tmp_path / "models", log_dir=None,
                             progress_bar=False, eval_freq=100, eval_episodes=1)
    best_lr = max((float(r["score"]), json.loads(r["config"])["learning_rate"]) for r in rows
                  if r["status"] == "completed")[1]
    assert info["hyperparams"]["learning_rate"] == best_lr and info["timesteps"] == 200
    assert (run_dir / "model.zip").exists()


@pytest.mark.slow
@pytest.mark.early
def test_an_interrupted_sweep_resumes_without_rerunning_finished_trials(ray_env, tmp_path):
    """SIGINT to a local-default sweep once its first trial ended and the next started; --resume finishes the
    others. From the trials' own log: a trial that ended before the interruption never started again."""
    tmp, env = ray_env
    out, space = tmp_path / "out", tmp_path / "space.yml"
    space.write_text("default:\n  learning_rate: {type: loguniform, low: 1.0e-4, high: 3.0e-3}\n")
    # 1200 steps a trial (the last --budget wins): long enough that the second trial cannot also finish in the
    # second or so Tune takes to act on the SIGINT (at 200 steps it sometimes did, and both trials had ended)
    args = [sys.executable, "-m", "training.tune", *TINY, "--budget", "1200", "--trials", "2", "--max-concurrent", "1",
            "--num-cpus", "1", "--out", str(out), "--space", str(space), "--scheduler", "none"]
    log = out / "trials.log"

    def events() -> list[dict]:
        return [json.loads(x) for x in log.read_text().splitlines()] if log.exists() else []

    proc = subprocess.Popen(netns("exec " + shlex.join(args)), cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 150
        def next_started() -> bool:  # a trial ended and the next one started: Tune has retired the first
            ev = events()
            ended = {e["trial_id"] for e in ev if e["event"] == "end"}
            return bool(ended) and any(e["event"] == "start" and e["trial_id"] not in ended for e in ev[1:])

        while not next_started():
            assert proc.poll() is None and time.monotonic() < deadline, "the first trials did not run"
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        first_out = proc.communicate(timeout=90)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, first_out[-3000:]  # training.tune's exit status for an interrupted sweep
    before = events()
    ended = {e["trial_id"] for e in before if e["event"] == "end"}
    assert len(ended) == 1, first_out[-3000:]
    res = subprocess.run(netns(shlex.join([*args, "--resume"])), cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=240)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    after = events()[len(before):]
    assert not {e["trial_id"] for e in after if e["event"] == "start"} & ended  # finished trials not re-run
    assert {e["trial_id"] for e in after if e["event"] == "end"}  # and the rest did run
    rows = _rows(out)
    assert len(rows) == 2 and all(r["status"] == "completed" for r in rows), rows
    assert {e["trial_id"] for e in events() if e["event"] == "end"} == {r["trial"] for r in rows}


@pytest.mark.slow
@pytest.mark.early
def test_a_sigkilled_sweep_leaves_no_ray_process_behind(ray_env, tmp_path):
    """SIGKILL to a local-default sweep once a trial has started and Ray's agents are up: within 20 s no process of
    its Ray instance is alive (its watchdog, training.ray_watchdog, ends them in about 4 s). Without the watchdog
    the defect is intermittent: in 1 of 3 runs ray::DashboardAgent and ray::RuntimeEnvAgent were alive 40 s later,
    in the others all had gone in 2.5 s; tests/training/test_ray_watchdog.py checks the watchdog deterministically."""
    tmp, env = ray_env
    out = tmp_path / "out"
    args = [sys.executable, "-m", "training.tune", *TINY, "--budget", "100000", "--trials", "2", "--out", str(out),
            "--num-cpus", "1", "--scheduler", "none"]
    log = out / "trials.log"
    proc = subprocess.Popen(netns("exec " + shlex.join(args)), cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 150
        while not (log.exists() and '"start"' in log.read_text()):
            assert proc.poll() is None and time.monotonic() < deadline, "no trial started"
            time.sleep(0.2)
        while not any("agent" in cmdline(p).lower() for p in instance_processes(tmp)):
            # Ray's dashboard and runtime-env agents: the processes that outlived the sweep
            assert proc.poll() is None and time.monotonic() < deadline, "Ray's agents did not start"
            time.sleep(0.2)
        assert len(instance_processes(tmp)) >= 3  # the GCS, the raylet, the agents, the trial's worker
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    deadline = time.monotonic() + 20
    while instance_processes(tmp) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert instance_processes(tmp) == []


def test_iqm_intervals_are_rliables_and_reproducible():
    """The intervals are rliable's own: rliable's API called directly on the same scores with the same
    bootstrap settings (500 replications; its StratifiedBootstrap draws from numpy's global generator,
    seeded with 0 per algorithm, and arch's RandomState(0)) gives the same numbers, bit for bit; the IQM is
    scipy's 25 % trimmed mean; a fixed seed gives the same table every run and leaves the global generator
    as it was."""
    need("rliable")
    import warnings

    from rliable import library as rly
    from rliable import metrics
    from scipy.stats import trim_mean

    from training.benchmark import iqm_intervals

    rng = np.random.default_rng(0)
    scores = {"a": rng.uniform(0.9, 1.0, (3, 20)), "b": rng.uniform(0.5, 1.0, (3, 20))}
    got = iqm_intervals(scores, reps=500)
    for algo, m in scores.items():
        iqm, lo, hi = got[algo]
        assert iqm == pytest.approx(trim_mean(m.ravel(), 0.25), rel=1e-12)
        assert lo < iqm < hi and hi - lo < 0.2
        state = np.random.get_state()
        np.random.seed(0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            point, ci = rly.get_interval_estimates({algo: m}, lambda x: np.array([metrics.aggregate_iqm(x)]),
                                                   reps=500, random_state=np.random.RandomState(0))
        np.random.set_state(state)
        assert (iqm, lo, hi) == (point[algo][0], ci[algo][0, 0], ci[algo][1, 0])
        assert iqm == metrics.aggregate_iqm(m)
    before = np.random.get_state()[1].copy()
    assert iqm_intervals(scores, reps=500) == got  # a fixed seed: the same table every run
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # and the global generator left as it was
    with pytest.raises(ValueError, match="'scores'"):
        iqm_intervals({"a": np.array([1.0, np.nan])})


def test_a_diverged_policy_is_reported_as_a_failure_not_a_score(tmp_path):
    """The trial's report refuses non-finite policy parameters (the NaN-loss case) with FloatingPointError."""
    import torch

    from training.train import train
    from training.tune import _report_callback_class

    model, _, _ = train("sac", ENV, timesteps=16, hyperparams={"learning_starts": 8, "batch_size": 8},
                        save_dir=tmp_path, log_dir=None, progress_bar=False, eval_freq=10**9)
    ctx = {"env_id": ENV, "report_every": 8, "budget": 16, "seeds": [20_000], "log": str(tmp_path / "log"),
           "ref": {"passive": [1.0], "optimal": [0.5]}}
    cb = _report_callback_class()(ctx, {})
    cb.init_callback(model)
    with torch.no_grad():
        next(model.policy.actor.parameters()).fill_(float("nan"))
    with pytest.raises(FloatingPointError, match="diverged: non-finite policy parameters"):
        cb.report()
