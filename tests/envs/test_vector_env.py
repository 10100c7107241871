"""The native vector env: equality with N single envs (autoresets included), API, SB3 adapter."""

from __future__ import annotations

import os
import warnings

import gymnasium as gym
import numpy as np
import pytest
from _extras import need
from gymnasium.vector import AutoresetMode

import fracdamp_env  # noqa: F401
from fracdamp_env.envs import ENV_IDS
from fracdamp_env.envs.config import TERMINATION_REASONS

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

INFO_KEYS = ("t", "q", "force", "u", "derivative", "energy", "cost", "penalty")


def make_vec(env_id, n, **kwargs):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


def compare_with_singles(env_id, n, steps, seed, actions_scale=1.0, max_episode_steps=None, **kwargs):
    """Step N single envs (with NEXT_STEP autoreset done by hand) and the vector env side by side."""
    vkw = dict(kwargs)
    if max_episode_steps is not None:
        vkw["max_episode_steps"] = max_episode_steps
    venv = make_vec(env_id, n, **vkw)
    singles = [gym.make(env_id, max_episode_steps=max_episode_steps, **kwargs) for _ in range(n)]
    rng = np.random.default_rng(seed)
    actions = (actions_scale * rng.uniform(-1, 1, size=(steps, n, 1))).astype(np.float32)
    vobs, vinfo = venv.reset(seed=seed)
    sobs = [e.reset(seed=seed + i) for i, e in enumerate(singles)]
    for i in range(n):
        np.testing.assert_allclose(vobs[i], sobs[i][0], rtol=0, atol=1e-12)
        for k in INFO_KEYS:
            assert vinfo[k][i] == pytest.approx(sobs[i][1][k], abs=1e-12), k
    done = np.zeros(n, bool)
    n_resets = n_terms = 0
    for k in range(steps):
        vo, vr, vt, vtr, vi = venv.step(actions[k])
        for i, e in enumerate(singles):
            if done[i]:
                o, info = e.reset()
                r, t, tr = 0.0, False, False
                n_resets += 1
            else:
                o, r, t, tr, info = e.step(actions[k, i])
            np.testing.assert_allclose(vo[i], o, rtol=0, atol=1e-12)
            assert abs(vr[i] - r) <= 1e-12
            assert (vt[i], vtr[i]) == (t, tr)
            for key in INFO_KEYS:
                assert abs(vi[key][i] - info[key]) <= 1e-12, key
            assert vi["termination_code"][i] == info.get("termination_code", 0)
            assert vi["_termination_code"][i] == ("termination" in info)
            if "termination" in info:
                assert TERMINATION_REASONS[int(vi["termination_code"][i])] == info["termination"]
            done[i] = t or tr
            n_terms += bool(t)
    return n_resets, n_terms


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_vector_equals_single_envs_over_full_episodes(env_id):
    """For each env id (randomised plants, noise), 3 vector envs over 1205 steps equal 3 single envs reset by hand:
    observations, rewards and infos to 1e-12, flags and termination exactly, across at least 6 autoresets."""
    # at least 2 full episodes (600 steps at most): autoresets by truncation, with randomisation and noise
    n_resets, _ = compare_with_singles(env_id, 3, 1205, seed=7, eta_range=(0.3, 0.7), omega_n_range=(1.8, 2.2),
                                       obs_noise_std=0.02)
    assert n_resets >= 6


def test_vector_equals_single_envs_am3_scheme():
    """With scheme="am3" and the full observation, 3 vector envs equal 3 single envs over 260 steps (to 1e-12, flags
    exactly), across at least 6 autoresets."""
    # the am3 scheme, full observation (with its previous-step entries), autoresets by truncation
    n_resets, _ = compare_with_singles("FracVarOrderPrecision-v0", 3, 260, seed=5, scheme="am3",
                                       observation="full", eta_range=(0.3, 0.7), max_episode_steps=120)
    assert n_resets >= 6


def test_vector_equals_single_envs_am3_scheme_batch_loops():
    """6 am3 envs (the batch loops) with a position law on a 0.4 m guide equal 6 single envs over 300 steps (to 1e-12,
    flags exactly), across at least 12 autoresets and 1 termination."""
    # 6 envs: more than SMALL_BATCH rows, so the vector env runs the am3 batch loops while each
    # single env runs the row-by-row path; with position laws, terminations and autoresets
    n_resets, n_terms = compare_with_singles("FracVarOrderPrecision-v0", 6, 300, seed=11, scheme="am3",
                                             order_law="viscoelastic-viscous", guide_length=0.4,
                                             x0_range=(-0.35, 0.35), max_episode_steps=100)
    assert n_resets >= 12 and n_terms >= 1, (n_resets, n_terms)


def test_vector_equals_single_envs_with_terminations_full_obs():
    """With a short guide (impulse env) and a low velocity limit (precision env), full observation, 4 vector envs equal
    4 single envs (to 1e-12, flags and termination reasons exactly), with at least 4 terminations in each."""
    # a small guide makes episodes end early by termination (left_guide / out_of_bounds) at varied times
    _, n_terms = compare_with_singles("FracVarOrderImpulse-v0", 4, 400, seed=3, guide_length=0.3, impulse=1.3,
                                      observation="full", max_episode_steps=150)
    assert n_terms >= 4
    _, n_terms = compare_with_singles("FracVarOrderPrecision-v0", 4, 300, seed=1, velocity_limit=0.8,
                                      x0_range=(-0.9, 0.9), v0_range=(-0.8, 0.8), observation="full",
                                      max_episode_steps=200)
    assert n_terms >= 4


def test_vector_api_spaces_autoreset_metadata():
    """The harmonic vector env of 5: NEXT_STEP autoreset, max_episode_steps 200, action Box(-1, 1, (1,)), spaces (5, 1)
    and (5, 3); NaN or wrong-length actions and eta = -1 are refused naming them; x0, v0 options set the solver's x and
    v."""
    venv = make_vec("FracVarOrderHarmonic-v0", 5)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert venv.max_episode_steps == 200  # the registered TimeLimit: 10 s of 0.05 s steps
    assert venv.single_action_space == gym.spaces.Box(-1, 1, (1,), np.float32)
    assert venv.action_space.shape == (5, 1) and venv.observation_space.shape == (5, 3)
    obs, info = venv.reset(seed=[1, 2, 3, 4, 5])
    assert venv.observation_space.contains(obs)
    with pytest.raises(ValueError, match="'actions'"):
        venv.step(np.full((5, 1), np.nan, np.float32))
    with pytest.raises(ValueError, match="'actions'"):
        venv.step(np.zeros((4, 1), np.float32))
    with pytest.raises(ValueError, match="'eta'"):
        make_vec("FracVarOrderOscillator-v0", 2, eta=-1.0)
    obs, info = venv.reset(seed=0, options={"x0": np.linspace(-0.4, 0.4, 5), "v0": 0.0})
    np.testing.assert_allclose(venv.unwrapped.solver.x, np.linspace(-0.4, 0.4, 5))
    np.testing.assert_array_equal(venv.unwrapped.solver.v, 0.0)


def test_vector_checks_and_render():
    """With warnings as errors, a 3-env vector env in rgb_array mode renders a list of 3 (240, 600, 3) uint8 frames, the
    first two different."""
    need("pygame", "render")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        venv = make_vec("FracVarOrderOscillator-v0", 3, render_mode="rgb_array")
        venv.reset(seed=0)
        frames = venv.render()
    assert isinstance(frames, list) and len(frames) == 3
    assert all(f.shape == (240, 600, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[1])
    venv.close()


def test_sb3_adapter_and_ppo_smoke():
    """SB3VecEnv of 4 envs is an SB3 VecEnv of (4, 3) observations and (4,) rewards; within 55 steps all 4 truncate with
    TimeLimit.truncated, a (3,) terminal_observation and step counts back at 0; PPO learns 256 steps on it and predicts
    (4, 1) actions."""
    need("stable_baselines3", "train")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecEnv

    from fracdamp_env.envs.sb3 import SB3VecEnv

    venv = SB3VecEnv(make_vec("FracVarOrderOscillator-v0", 4, max_episode_steps=50))
    assert isinstance(venv, VecEnv) and venv.num_envs == 4
    venv.seed(3)
    obs = venv.reset()
    assert obs.shape == (4, 3)
    dones_seen = 0
    for _ in range(55):
        venv.step_async(np.zeros((4, 1), np.float32))
        obs, rew, dones, infos = venv.step_wait()
        assert obs.shape == (4, 3) and rew.shape == (4,) and len(infos) == 4
        if dones.all():  # SAME_STEP reset: the returned observations start new episodes
            np.testing.assert_array_equal(venv.venv.step_function.steps, 0)
        for d, info in zip(dones, infos, strict=True):
            if d:
                dones_seen += 1
                assert info["TimeLimit.truncated"] and info["terminal_observation"].shape == (3,)
    assert dones_seen == 4
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (4, 1)
    venv.close()


@pytest.mark.parametrize("scheme", ["trapezoid", "am3"])
def test_parallel_kernel_is_bit_identical_to_serial(scheme):
    """Rows split over threads (uneven chunks) give exactly the single-thread result."""
    serial = make_vec("FracVarOrderOscillator-v0", 64, scheme=scheme)
    serial.unwrapped.solver.threads = 1
    threaded = make_vec("FracVarOrderOscillator-v0", 64, scheme=scheme)
    threaded.unwrapped.solver.parallel_min_rows = 1
    threaded.unwrapped.solver.threads = 3
    o1, _ = serial.reset(seed=9)
    o2, _ = threaded.reset(seed=9)
    actions = np.random.default_rng(2).uniform(-1, 1, (40, 64, 1)).astype(np.float32)
    np.testing.assert_array_equal(o1, o2)
    for a in actions:
        r1 = serial.step(a)
        r2 = threaded.step(a)
        for x1, x2 in zip(r1[:4], r2[:4], strict=True):  # observations (evaluated in the threads), rewards, flags
            np.testing.assert_array_equal(x1, x2)
        np.testing.assert_array_equal(r1[4]["derivative"], r2[4]["derivative"])
    np.testing.assert_array_equal(serial.unwrapped.solver.state, threaded.unwrapped.solver.state)


def _threaded_run(scheme, threads, queue=None):
    """Final state of a 300-row batch stepped 15 times on ``threads`` threads."""
    from fracdamp_env import BatchSolver

    rng = np.random.default_rng(4)
    s = BatchSolver("viscoelastic", 300, scheme=scheme)
    s.parallel_min_rows = 1
    s.threads = threads
    s.reset(rng.uniform(-0.5, 0.5, 300), rng.uniform(-1.0, 1.0, 300))
    for f in rng.uniform(-1.0, 1.0, (15, 300)):
        assert not s.step(f).any()
    if queue is not None:
        queue.put(s.state.copy())
    return s.state.copy()


@pytest.mark.parametrize("scheme", ["trapezoid", "am3"])
def test_compiled_and_python_thread_pools_agree_also_in_a_forked_child(scheme, monkeypatch):
    """numba's thread pool and the Python thread pool give the one-thread result bit for bit; a
    child forked after numba's pool ran steps a large batch too (on the Python pool: GNU OpenMP
    cannot run in such a child, numba would end it), with the same result."""
    import multiprocessing

    from fracdamp_env.util import thread_choice as _threads


    one = _threaded_run(scheme, 1)
    compiled = _threaded_run(scheme, 2)
    assert _threads._COMPILED["pid"] in (0, os.getpid())
    np.testing.assert_array_equal(compiled, one)
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_threaded_run, args=(scheme, 2, queue))
    child.start()
    forked = queue.get(timeout=300)
    child.join(timeout=60)
    assert child.exitcode == 0
    np.testing.assert_array_equal(forked, one)
    monkeypatch.setitem(_threads._COMPILED, "usable", False)
    np.testing.assert_array_equal(_threaded_run(scheme, 2), one)


def test_step_hook_sees_each_block_once_after_it_was_stepped():
    """BatchSolver.step_unchecked(after=...) calls after(a, b) on disjoint blocks covering all rows,
    each after its rows were advanced (t already dt later), on one thread or several."""
    from fracdamp_env import BatchSolver

    for threads in (1, 3):
        s = BatchSolver("viscoelastic", 10)
        s.parallel_min_rows = 1
        s.threads = threads
        s.reset(0.1, 0.2)
        seen = []
        s.step_unchecked(np.zeros(10), after=lambda a, b, seen=seen, s=s: seen.append((a, b, s.t[a:b].copy())))
        blocks = sorted((a, b) for a, b, _ in seen)
        assert len(blocks) == threads
        assert blocks[0][0] == 0 and blocks[-1][1] == 10
        assert all(blocks[i][1] == blocks[i + 1][0] for i in range(len(blocks) - 1))
        for _, _, t in seen:
            np.testing.assert_allclose(t, s.dt, rtol=0, atol=1e-15)


_TWO_THREADS_AT_FIRST_USE = r"""
import threading, numpy as np, gymnasium as gym, fracdamp_env
envs = [gym.make_vec("FracVarOrderOscillator-v0", num_envs=512, vectorization_mode="vector_entry_point")
        for _ in range(2)]
for e in envs:
    e.reset(seed=0)
errors = []
def run(e):
    try:
        for _ in range(20):
            e.step(np.zeros((512, 1), np.float32))
    except Exception as exc:  # reported by the parent
        errors.append(repr(exc))
threads = [threading.Thread(target=run, args=(e,)) for e in envs]
for t in threads: t.start()
for t in threads: t.join()
print("errors", errors)
"""


@pytest.mark.parametrize("layer", ["workqueue", "omp"])
def test_two_threads_stepping_large_envs_at_first_use_do_not_abort(layer):
    """numba's "workqueue" layer aborts the process when two threads enter it at once (rc 134 at first use,
    2 of 2 runs before the fix): the first use is now made under a lock, and workqueue is refused after it."""
    import subprocess
    import sys

    env = {**os.environ, "NUMBA_THREADING_LAYER": layer}
    env.pop("FRACDAMP_THREADING", None)
    out = subprocess.run([sys.executable, "-c", _TWO_THREADS_AT_FIRST_USE], env=env, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, (out.returncode, out.stderr[-2000:])
    assert "errors []" in out.stdout, out.stdout


def test_changing_threads_while_another_thread_steps_on_the_python_pool(monkeypatch):
    """With the Python pool, growing it from one thread shut it down under another thread's submissions
    (RuntimeError: cannot schedule new futures after shutdown, 3 of 3 runs); now both go on."""
    import threading

    from fracdamp_env import BatchSolver
    from fracdamp_env.util import thread_choice as _threads

    monkeypatch.setitem(_threads._COMPILED, "usable", False)
    big = BatchSolver("viscoelastic", 300)
    big.threads = 2
    big.reset(0.1, 0.0)
    other = BatchSolver("viscoelastic", 300)
    other.reset(0.1, 0.0)
    errors, stop = [], threading.Event()

    def step_big():
        try:
            while not stop.is_set():
                big.step(np.zeros(300))
        except Exception as exc:
            errors.append(exc)

    t = threading.Thread(target=step_big)
    t.start()
    try:
        for n in range(2, 10):
            other.threads = n  # each larger count rebuilds the process-wide pool
            other.step(np.zeros(300))
    finally:
        stop.set()
        t.join(timeout=120)
    assert not errors, errors


def test_the_default_thread_count_follows_the_machines_load():
    """The chooser (the default of BatchSolver.threads) steps on one thread while the rest of the machine keeps
    more than 0.6 cores busy and on the threads once it is below 0.3: fake readings stand for a torch learner
    on 2 cores for 2 s, then a quiet machine; this process's own CPU time is not counted as load."""
    from fracdamp_env.util.thread_choice import ThreadChooser

    clock, busy, own = [0.0], [0.0], [0.0]
    chooser = ThreadChooser(clock=lambda: clock[0], busy=lambda: busy[0], own=lambda: own[0])
    used = []
    for step in range(400):
        loaded = step < 200
        threaded = chooser.update()  # as BatchSolver does before each large step
        used.append(threaded)
        dt = 0.01
        clock[0] += dt
        mine = (2.0 if threaded else 1.0) * dt * (0.5 if loaded else 1.0)  # our cores, shared when loaded
        own[0] += mine
        busy[0] += mine + (1.5 * dt if loaded else 0.05 * dt)  # the learner's cores, or the machine's noise
    assert not any(used[20:200])  # loaded: one thread (after the first reading)
    assert all(used[220:])  # quiet again: the threads
    assert 0.0 <= chooser.others < 0.3


def test_without_proc_stat_the_threads_are_used():
    """A ThreadChooser whose busy reading is None (no /proc/stat) chooses the threads at each of 50 updates."""
    from fracdamp_env.util.thread_choice import ThreadChooser

    clock = [0.0]
    chooser = ThreadChooser(clock=lambda: clock[0], busy=lambda: None, own=lambda: 0.0)
    for _ in range(50):
        clock[0] += 0.02
        assert chooser.update()


def test_measured_thread_choice_gives_the_same_numbers():
    """Whatever the chooser picks, a large batch gives the one-thread result bit for bit."""
    from fracdamp_env import BatchSolver

    rng = np.random.default_rng(4)
    forces = rng.uniform(-1.0, 1.0, (40, 300))
    fixed = BatchSolver("viscoelastic", 300)
    fixed.threads = 1
    auto = BatchSolver("viscoelastic", 300)
    assert "threads" not in auto.__dict__ and auto.adaptive_threads == (not os.environ.get("FRACDAMP_THREADS"))
    for s in (fixed, auto):
        s.reset(0.2, 0.1)
        for f in forces:
            s.step(f)
    np.testing.assert_array_equal(fixed.state, auto.state)
