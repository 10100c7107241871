"""RLlib (in the compatibility environment: ray[rllib] 2.61 pins gymnasium 1.2.2) on a Ray cluster started on
127.0.0.1 in a loopback-only network namespace: PPO with 2 env runners on the single env and on the native vector
env, and the episodes RLlib collects replayed in the env (tests/compat/rllib_check.py)."""

from __future__ import annotations

import json
import shlex
import subprocess
import time
from pathlib import Path

import pytest
from _compat import compat_python
from _ray import cluster_script, netns, ray_processes

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.early
def test_rllib_ppo_trains_on_the_single_and_the_native_vector_env_with_true_episodes(ray_env, tmp_path):
    """On a 2-CPU cluster that the check joins by address: 3 PPO iterations (2400 steps) with 2 env runners, on the
    single env and on the native vector env (4 per runner, ``gym_env_vectorize_mode="vector_entry_point"``). Every
    complete episode the runners then sample replays in a single env from its start under its actions: observations
    to float32's rounding, rewards and returns to 1e-6, the same end (no fake transition; terminations and 40-step
    truncations at staggered steps). With the vector env in SAME_STEP, which RLlib does not expect, the replay finds
    the episodes wrong, so the check can fail. The cluster's processes are gone afterwards."""
    tmp, env = ray_env
    python = compat_python()
    ray = str(Path(python).parent / "ray")
    check = shlex.join([python, str(ROOT / "tests" / "compat" / "rllib_check.py")]) + ' --address "127.0.0.1:$PORT"'
    res = subprocess.run(netns(cluster_script(python, ray, tmp, f"cd {shlex.quote(str(tmp_path))} && {check}")),
                         env={**env, "PYTHONPATH": ""}, capture_output=True, text=True, timeout=480)
    log = f"rc={res.returncode}\n" + res.stdout[-4000:] + res.stderr[-4000:]
    assert res.returncode == 0, log
    assert "STOP_RC=0" in res.stdout, log
    line = next(x for x in res.stdout.splitlines() if x.startswith("RLLIB_RESULT "))
    out = json.loads(line.removeprefix("RLLIB_RESULT "))
    assert (out["ray"], out["gymnasium"]) == ("2.61.0", "1.2.2")
    runs = {r["label"]: r for r in out["runs"]}
    for label, kind in (("single", "SyncVectorEnv"), ("vector", "FracVarOrderOscillatorVectorEnv")):
        r = runs[label]
        assert r["runners"] == 2 and r["runner_envs"] == [kind, kind], r
        assert r["iterations"] == 3 and r["steps_sampled"] >= 2400, r
        assert r["episodes"] >= 4 and r["all_same_end"], r
        assert r["max_obs_err"] <= 1e-6 and r["max_reward_err"] <= 1e-6 and r["max_return_err"] <= 1e-6, r
    vec = runs["vector"]
    assert vec["terminated"] >= 1 and 40 in vec["lengths"] and min(vec["lengths"]) < 40, vec
    control = runs["vector-same-step"]
    assert not control["all_same_end"] or control["max_obs_err"] > 1e-3, control
    time.sleep(0.5)
    assert ray_processes(tmp) == [], "the cluster's processes outlived ray stop"
