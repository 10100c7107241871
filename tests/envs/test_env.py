"""The single Gymnasium environment: checkers, determinism, copies, equality with simulate, edges."""

from __future__ import annotations

import copy
import math
import os
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from _extras import need

import fracdamp_env
from fracdamp_env.envs import ENV_IDS, LEGACY_IDS, REGISTERED_IDS, config, starts, task_config

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

OBS_MODES = ("default", "full")


def rollout(env, actions, seed):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    for a in actions:
        step = env.step(a)
        out.append(step)
        if step[2] or step[3]:
            break
    return out


def assert_same(r1, r2):
    assert len(r1) == len(r2)
    for s1, s2 in zip(r1, r2, strict=True):
        np.testing.assert_array_equal(s1[0], s2[0])
        assert s1[1:4] == s2[1:4]
        assert s1[4] == s2[4]


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("observation", OBS_MODES)
def test_checkers_pass_without_warnings(env_id, observation):
    """Gymnasium's ``check_env`` (with and without rgb_array rendering) and SB3's ``check_env`` pass on every env id and
    observation mode, with warnings turned into errors."""
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(env_id, observation=observation).unwrapped, skip_render_check=True)
        check_env(gym.make(env_id, observation=observation, render_mode="rgb_array").unwrapped)
        sb3_check_env(gym.make(env_id, observation=observation), warn=True)


def test_make_with_module_prefix_and_spec():
    """``gym.make("fracdamp_env:...")`` gives the flagship's spec and defaults (200 steps, eta = dt = 0.05, 10 s, 20
    substeps, amplitudes (0.2, 0.5), action Box(-1, 1, (1,))); the six current tasks are ``ENV_IDS`` and
    ``FracVarOrderSeismic-v0`` stays registered as ``LEGACY_IDS``, each id with
    max_episode_steps x dt = horizon, sub-steps of at most 2.5 ms and both entry points."""
    env = gym.make("fracdamp_env:FracVarOrderOscillator-v0")
    assert env.spec.max_episode_steps == 200  # 10 s of 0.05 s decisions
    cfg = env.unwrapped.config
    assert (cfg.plant.eta, cfg.stepping.dt, cfg.horizon) == (0.05, 0.05, 10.0)
    assert (cfg.stepping.substeps, cfg.start.amplitude_range) == (20, (0.2, 0.5))
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    assert set(ENV_IDS) == {"FracVarOrderOscillator-v0", "FracVarOrderPrecision-v0", "FracVarOrderImpulse-v0",
                            "FracVarOrderHarmonic-v0", "FracVarOrderMemory-v0", "FracVarOrderSeismic-v1"}
    assert LEGACY_IDS == ("FracVarOrderSeismic-v0",) and REGISTERED_IDS == ENV_IDS + LEGACY_IDS
    for env_id in REGISTERED_IDS:
        spec = gym.spec(env_id)
        cfg = gym.make(env_id).unwrapped.config
        assert spec.max_episode_steps * cfg.stepping.dt == pytest.approx(cfg.horizon)  # the TimeLimit is the horizon
        assert cfg.stepping.dt / cfg.stepping.substeps <= 0.0025 * (1 + 1e-12)  # steps of the default accuracy
        assert spec.vector_entry_point is not None and spec.entry_point is not None


def test_precision_task_is_the_earlier_flagship():
    """FracVarOrderPrecision-v0 keeps the configuration the flagship had before the redesign."""
    env = gym.make("FracVarOrderPrecision-v0")
    assert env.spec.max_episode_steps == 600
    cfg = env.unwrapped.config
    assert (cfg.plant.eta, cfg.stepping.dt, cfg.horizon, cfg.stepping.substeps) == (0.5, 0.01, 6.0, 4)
    assert (cfg.start.x0_range, cfg.start.v0_range, cfg.start.amplitude_range) == ((-0.5, 0.5), (-1.0, 1.0), None)
    assert task_config.make_config(order_law="viscoelastic") == cfg  # the class defaults


def test_amplitude_starts():
    """amplitude_range: x0 = A cos(phi), v0 = -A omega_n sin(phi) with A and phi drawn in that order."""
    env = gym.make("FracVarOrderOscillator-v0", omega_n_range=(1.5, 2.5))
    u = env.unwrapped
    amps = []
    for seed in range(40):
        env.reset(seed=seed)
        w = u.params.omega_n
        x0, v0 = float(u.solver.x[0]), float(u.solver.v[0])
        amps.append(math.hypot(x0, v0 / w))
    assert min(amps) >= 0.2 - 1e-12 and max(amps) <= 0.5 + 1e-12
    env.reset(seed=7)
    rng = np.random.default_rng(7)  # eta is fixed (no draw); omega_n, then A, then phi
    w = 1.5 + rng.random()
    a = 0.2 + 0.3 * rng.random()
    phi = 2 * math.pi * rng.random()
    assert (u.solver.x[0], u.solver.v[0]) == (a * math.cos(phi), -a * w * math.sin(phi))
    with pytest.raises(ValueError, match="'amplitude_range'"):
        gym.make("FracVarOrderOscillator-v0", x0_range=(0.0, 0.1))
    with pytest.raises(ValueError, match="'amplitude_range'"):
        gym.make("FracVarOrderOscillator-v0", amplitude_range=(0.1, 3.0))  # beyond the guide L = 1
    with pytest.raises(ValueError, match="'amplitude_range'"):
        gym.make("FracVarOrderOscillator-v0", amplitude_range=0.9, omega_n=6.0)  # v0 up to 5.4 > v_lim = 5


def test_spaces_and_bounds():
    """The default observation space is (3,) with bounds [-1, -5, 0] to [1, 5, 1]; the full one has N_FULL_SCALARS +
    n_modes entries, all with finite upper bounds."""
    env = gym.make("FracVarOrderOscillator-v0")
    assert env.observation_space.shape == (3,)
    np.testing.assert_array_equal(env.observation_space.high, [1.0, 5.0, 1.0])
    np.testing.assert_array_equal(env.observation_space.low, [-1.0, -5.0, 0.0])
    full = gym.make("FracVarOrderOscillator-v0", observation="full")
    n_modes = full.unwrapped.solver.nodes.n_modes
    assert full.observation_space.shape == (config.N_FULL_SCALARS + n_modes,)
    assert np.all(np.isfinite(full.observation_space.high))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_seeded_determinism_and_different_seeds(env_id):
    """With noise and randomised eta and omega_n, two rollouts of each env id at seed 3 under the same 150 actions are
    identical (observations, rewards, flags, infos), and at seed 4 the observation after 5 steps differs."""
    actions = np.random.default_rng(0).uniform(-1, 1, size=(150, 1)).astype(np.float32)
    kw = {"obs_noise_std": 0.01, "eta_range": (0.2, 0.8), "omega_n_range": (1.5, 2.5)}
    r1 = rollout(gym.make(env_id, **kw), actions, seed=3)
    r2 = rollout(gym.make(env_id, **kw), actions, seed=3)
    assert_same(r1, r2)
    r3 = rollout(gym.make(env_id, **kw), actions, seed=4)
    assert not np.array_equal(r1[5][0], r3[5][0])


@pytest.mark.parametrize("observation", OBS_MODES)
def test_pickle_and_deepcopy_mid_episode(observation):
    """A deepcopy and a pickle round trip of the harmonic env after 57 steps (noise on, each observation mode) step
    exactly as the original over the next 80 actions."""
    env = gym.make("FracVarOrderHarmonic-v0", observation=observation, obs_noise_std=0.01)
    env.reset(seed=11)
    rng = np.random.default_rng(1)
    for _ in range(57):
        env.step(rng.uniform(-1, 1, 1).astype(np.float32))
    clones = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    actions = rng.uniform(-1, 1, (80, 1)).astype(np.float32)
    ref = [env.step(a) for a in actions]
    for clone in clones:
        got = [clone.step(a) for a in actions]
        for s1, s2 in zip(ref, got, strict=True):
            np.testing.assert_array_equal(s1[0], s2[0])
            assert s1[1:] == s2[1:]


def test_float32_float64_and_swapped_actions_step_alike():
    """The single env's step under float32 actions, and under the same values in another byte order, is bit for
    bit the step under those values as float64 (the compiled step is typed for native floats; anything else is
    converted before it)."""
    envs = [gym.make("FracVarOrderOscillator-v0") for _ in range(3)]
    for e in envs:
        e.reset(seed=4)
    rng = np.random.default_rng(3)
    for _ in range(40):
        a = rng.uniform(-1.2, 1.2, 1).astype(np.float32)
        s32, s64, swapped = envs[0].step(a), envs[1].step(a.astype(np.float64)), envs[2].step(a.astype(">f4"))
        for s in (s32, swapped):
            np.testing.assert_array_equal(s[0], s64[0])
            assert s[1:4] == s64[1:4] and s[4] == s64[4]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_equals_simulate(env_id):
    """A fixed action sequence through the env gives simulate's trajectory with the same total forces (the force
    of the action given ``action_delay`` steps before, plus F0 at the step's midpoint)."""
    env = gym.make(env_id)
    u = env.unwrapped
    cfg = u.config
    env.reset(seed=5)
    x0, v0 = float(u.solver.x[0]), float(u.solver.v[0])
    n = env.spec.max_episode_steps
    actions = 1.3 * np.sin(0.05 * np.arange(n))[:, None].astype(np.float32)  # partly clipped
    xs, vs, qs, forces = [], [], [], []
    for i in range(n):
        _, _, term, trunc, info = env.step(actions[i])
        assert not term
        assert trunc == (i == n - 1)
        xs.append(u.solver.x[0])
        vs.append(u.solver.v[0])
        qs.append(info["q"])
        forces.append(info["force"])
        d = cfg.actuator.delay  # the action that acts was given d steps ago (0 before)
        a = float(np.clip(actions[i - d, 0], -1, 1)) if i >= d else 0.0
        dt = cfg.stepping.dt
        assert info["force"] == u.external_force(i * dt + 0.5 * dt) + cfg.actuator.max_force * a
    p, st = cfg.plant, cfg.stepping
    traj = fracdamp_env.simulate(cfg.order_law, eta=p.eta, omega_n=p.omega_n, mass=p.mass, guide_length=p.guide_length,
                                 x0=x0, v0=v0, t_final=n * st.dt, dt=st.dt, control=np.array(forces),
                                 substeps=st.substeps, accuracy=st.accuracy)
    np.testing.assert_allclose(xs, traj.x[1:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(vs, traj.v[1:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(qs, traj.q[1:], rtol=0, atol=1e-12)


def test_reward_info_and_cost_definition():
    """One step with custom weights and an action of 3: the reward is a float and minus the weighted x^2, v^2, u^2 cost
    times dt (rel 1e-14), u = 1, penalty 0, t, energy and derivative as the solver's, the exact info keys; actions of 7
    and of 1 give identical rollouts."""
    env = gym.make("FracVarOrderOscillator-v0", action_cost=0.2, position_weight=2.0, velocity_weight=0.5)
    u = env.unwrapped
    env.reset(seed=0)
    obs, r, term, trunc, info = env.step(np.array([3.0], np.float32))  # clipped to 1
    x, v = u.solver.x[0], u.solver.v[0]
    expected = (2.0 * x * x + 0.5 * (v / 2.0) ** 2 + 0.2 * 1.0) * 0.05  # dt = 0.05 s
    assert isinstance(r, float)
    assert r == pytest.approx(-expected, rel=1e-14)
    assert info["cost"] == pytest.approx(expected, rel=1e-14) and info["penalty"] == 0.0
    assert info["u"] == 1.0 and info["t"] == pytest.approx(0.05)
    assert info["energy"] == pytest.approx(0.5 * v * v + 0.5 * 4.0 * x * x, rel=1e-14)
    assert info["derivative"] == pytest.approx(u.solver.derivative()[0], rel=1e-14)
    assert set(info) == {"t", "q", "force", "u", "derivative", "energy", "cost", "penalty"}
    # clipping: an out-of-range action acts as the bound
    e1, e2 = gym.make("FracVarOrderOscillator-v0"), gym.make("FracVarOrderOscillator-v0")
    assert_same(rollout(e1, [np.array([7.0], np.float32)] * 5, 1), rollout(e2, [np.array([1.0], np.float32)] * 5, 1))


def test_non_finite_action_raises_and_keeps_state():
    """NaN and inf actions raise ValueError naming 'action' and leave the solver state unchanged; a (2,) action is
    refused naming 'action' too."""
    env = gym.make("FracVarOrderOscillator-v0")
    env.reset(seed=0)
    env.step(np.array([0.1], np.float32))
    before = env.unwrapped.solver.get_state()
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match="'action'"):
            env.step(np.array([bad], np.float32))
    np.testing.assert_array_equal(env.unwrapped.solver.get_state(), before)
    with pytest.raises(ValueError, match="'action'"):
        env.step(np.zeros(2, np.float32))


def test_reset_options_and_paper_cases():
    """Reset options set x0, v0 (q from the law), an out-of-range x0 or unknown key is refused naming 'x0'/'options';
    keywords give the paper's case 1 (0, 1, eta 0.5, dt 0.01, 600 steps) and case 2 (v0 = 1/m, viscous-viscoelastic, no
    force, 6 s at dt 0.01); the harmonic forcing at 0.3 s is 0.5 sin(0.9)."""
    env = gym.make("FracVarOrderOscillator-v0")
    obs, info = env.reset(seed=0, options={"x0": 0.25, "v0": -0.75})
    assert env.unwrapped.solver.x[0] == 0.25 and env.unwrapped.solver.v[0] == -0.75
    assert obs[0] == np.float32(0.25) and info["q"] == pytest.approx(0.5 + 0.5 * math.tanh(0.75))
    with pytest.raises(ValueError, match="'x0'"):
        env.reset(options={"x0": 3.0})
    with pytest.raises(ValueError, match="'options'"):
        env.reset(options={"y": 3.0})
    # case 1 by kwargs alone: eta = 0.5, x0 = 0, v0 = 1, no force, dt = 0.01 s over 6 s
    case1 = gym.make("FracVarOrderPrecision-v0", x0_range=0.0, v0_range=1.0)
    obs, _ = case1.reset(seed=123)
    assert case1.unwrapped.solver.x[0] == 0.0 and case1.unwrapped.solver.v[0] == 1.0
    c1 = case1.unwrapped.config
    assert (c1.plant.eta, c1.stepping.dt, case1.spec.max_episode_steps) == (0.5, 0.01, 600)
    # case 2: at rest, impulse 1 N s -> v0 = 1 / m, viscous-viscoelastic law, no force afterwards
    imp = gym.make("FracVarOrderImpulse-v0", mass=2.0)
    imp.reset(seed=0)
    assert imp.unwrapped.solver.x[0] == 0.0 and imp.unwrapped.solver.v[0] == 0.5
    assert imp.unwrapped.config.order_law == "viscous-viscoelastic"
    assert imp.unwrapped.external_force(0.3) == 0.0
    paper2 = gym.make("FracVarOrderImpulse-v0", dt=0.01, max_episode_steps=600)
    assert (paper2.unwrapped.config.stepping.dt, paper2.unwrapped.config.horizon, paper2.spec.max_episode_steps) == (
        0.01, 6.0, 600)
    harm = gym.make("FracVarOrderHarmonic-v0").unwrapped
    assert harm.external_force(0.3) == pytest.approx(0.5 * math.sin(3.0 * 0.3))


def test_uniform_draw_is_numpys_bit_for_bit():
    """starts.uniform (the episode-start draws) gives the values of Generator.uniform, stream included."""
    for bounds in [(-0.5, 0.5), (-1.0, 1.0), (0.3, 0.7), (1.8, 2.2), (-1e-3, 2.5)]:
        a, b = np.random.default_rng(5), np.random.default_rng(5)
        ours = [starts.uniform(a, bounds) for _ in range(2000)]
        ref = [float(b.uniform(*bounds)) for _ in range(2000)]
        assert ours == ref, bounds


def test_domain_randomisation_per_episode():
    """With eta and omega_n ranges, 5 resets draw 5 different (eta, omega_n) within the ranges, and the solver's mass,
    stiffness and damping are the drawn plant's."""
    env = gym.make("FracVarOrderOscillator-v0", eta_range=(0.1, 0.9), omega_n_range=(1.0, 3.0))
    env.reset(seed=0)
    seen = set()
    for _ in range(5):
        env.reset()
        p = env.unwrapped.params
        assert 0.1 <= p.eta <= 0.9 and 1.0 <= p.omega_n <= 3.0
        np.testing.assert_allclose(env.unwrapped.solver.params[0, :3], [p.mass, p.stiffness, p.damping])
        seen.add((p.eta, p.omega_n))
    assert len(seen) == 5


def test_observation_noise_and_full_layout():
    """Noise of std 0.05 moves the first three full-observation entries at reset (std of the difference in (0, 0.2));
    the clean one after 30 steps holds x, v, q, D^q x, t = 1.5 s, state[0, 4] and, from entry 8, omega x memory (rel
    1e-6)."""
    clean = gym.make("FracVarOrderOscillator-v0", observation="full")
    noisy = gym.make("FracVarOrderOscillator-v0", observation="full", obs_noise_std=0.05)
    o1, _ = clean.reset(seed=2)
    o2, _ = noisy.reset(seed=2)
    assert 0.0 < np.std(o1[:3] - o2[:3]) < 0.2
    for _ in range(30):
        o1, *_ = clean.step(np.array([0.5], np.float32))
    s = clean.unwrapped.solver
    np.testing.assert_allclose(o1[:4], [s.x[0], s.v[0], s.q[0], s.derivative()[0]], rtol=1e-6)
    assert o1[4] == pytest.approx(30 * 0.05) and o1[5] == np.float32(s.state[0, 4])  # t after 30 steps
    np.testing.assert_allclose(o1[8:], s.nodes.omega * s.memory[0, 1:], rtol=1e-6, atol=1e-30)


def test_am3_full_observation_carries_the_previous_steps():
    """With scheme="am3" the full observation appends x_{n-1}, R_{n-1}, v_{n-2}, S_{n-1}, E_{n-1},
    F_{n-1}, F_{n-2}: a solver row rebuilt from the observation alone steps to the same next state."""
    from fracdamp_env.model import layout

    env = gym.make("FracVarOrderPrecision-v0", observation="full", scheme="am3")
    s = env.unwrapped.solver
    assert s.scheme == "am3" and s.substeps == 2
    n_modes = s.nodes.n_modes
    assert env.observation_space.shape == (config.N_FULL_SCALARS + n_modes + config.N_AM3_EXTRAS,)
    env.reset(seed=4)
    for a in np.random.default_rng(0).uniform(-1, 1, 25):
        obs, *_ = env.step(np.array([a], np.float32))
    row = s.state[0]
    extras = obs[config.N_FULL_SCALARS + n_modes:]
    L = layout
    np.testing.assert_allclose(extras, [row[L.XP], row[L.RP], row[L.YPP] + row[L.VI], row[L.SP], row[L.EP],
                                        row[L.FP], row[L.FPP]], rtol=1e-6, atol=1e-12)
    assert row[layout.FP] == pytest.approx(float(np.float32(row[layout.FP])), rel=1e-6) and row[layout.FP] != 0.0


def test_optimal_controller_plans_an_am3_env_on_its_own_scheme():
    """The optimal control differentiates am3 too (issue 26): on an am3 env its plan's cost, computed by the am3
    rollout, is the env's own episode cost (the plan models the env's scheme, not the trapezoid)."""
    from agents import make_controller

    env = gym.make("FracVarOrderOscillator-v0", scheme="am3", max_episode_steps=40)
    obs, _ = env.reset(seed=0)
    ctrl = make_controller("optimal", env)
    cost, done = 0.0, False
    while not done:
        a, _ = ctrl.predict(obs, deterministic=True)
        obs, _, term, trunc, info = env.step(a)
        cost += info["cost"]
        done = term or trunc
    assert len(ctrl.plans) == 1
    assert abs(ctrl.plans[0].cost - cost) <= 1e-6 * cost  # float32 actions: the plan's a_n are rounded


def test_termination_out_of_bounds_and_penalty():
    """Pushed out from x0 = 0.99 the precision env terminates with "out_of_bounds", an observation inside the space,
    penalty worst_cost_rate x (6 s - t), reward -(cost + penalty), worst_cost_rate the largest in-bounds cost rate and x
    > 1."""
    env = gym.make("FracVarOrderPrecision-v0")
    u = env.unwrapped
    env.reset(seed=0, options={"x0": 0.99, "v0": 1.0})
    n = 0
    while True:
        obs, r, term, trunc, info = env.step(np.array([1.0], np.float32))
        if term or n > 50:
            break
        n += 1
    assert term and info["termination"] == "out_of_bounds"
    assert env.observation_space.contains(obs)
    t_n = n * 0.01
    assert info["penalty"] == pytest.approx(u.config.worst_cost_rate * (6.0 - t_n))
    assert r == pytest.approx(-info["cost"] - info["penalty"])
    # leaving never pays: the penalty is at least the cost of any in-bounds continuation up to T
    c_max = 1.0**2 + (5.0 / 2.0) ** 2 + 0.1
    assert u.config.worst_cost_rate == pytest.approx(c_max)
    assert u.solver.x[0] > 1.0


def test_termination_left_guide_keeps_last_state():
    """From x0 = 0.995, v0 = 2 the impulse env terminates at once with "left_guide", keeps x = 0.995, returns an
    observation inside the space and a positive penalty."""
    env = gym.make("FracVarOrderImpulse-v0")
    env.reset(seed=0, options={"x0": 0.995, "v0": 2.0})
    obs, r, term, trunc, info = env.step(np.array([1.0], np.float32))
    assert term and info["termination"] == "left_guide"
    assert env.unwrapped.solver.x[0] == 0.995
    assert env.observation_space.contains(obs)
    assert info["penalty"] > 0.0


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"eta": -1.0}, "eta"), ({"omega_n": 0.0}, "omega_n"), ({"mass": np.nan}, "mass"),
        ({"dt": -0.1}, "dt"), ({"max_force": 0.0}, "max_force"), ({"action_cost": -1.0}, "action_cost"),
        ({"order_law": "elastic"}, "order_law"), ({"order_law": 1.5}, "order_law"),
        ({"observation": "pixels"}, "observation"), ({"forcing": "square"}, "forcing"),
        ({"obs_noise_std": -0.1}, "obs_noise_std"), ({"eta_range": (0.9, 0.1)}, "eta_range"),
        ({"omega_n_range": (0.0, 2.0)}, "omega_n_range"), ({"x0_range": (-2.0, 0.0)}, "x0_range"),
        ({"v0_range": (0.0, 9.0)}, "v0_range"), ({"substeps": 0}, "substeps"),
        ({"accuracy": "coarse"}, "accuracy"), ({"guide_length": -1.0}, "guide_length"),
        ({"scheme": "euler"}, "scheme"),
        ({"position_weight": -1.0}, "position_weight"), ({"velocity_weight": np.inf}, "velocity_weight"),
        ({"forcing": "harmonic", "forcing_frequency": -2.0}, "forcing_frequency"),
    ],
)
def test_bad_kwargs_raise_naming_them(kwargs, name):
    """Each bad ``gym.make`` keyword of the table raises a ValueError naming it."""
    with pytest.raises(ValueError, match=f"'{name}'"):
        gym.make("FracVarOrderOscillator-v0", **kwargs)


def test_bad_render_mode_raises_naming_it():
    """``FracVarOrderOscillatorEnv(render_mode="ascii")`` raises a ValueError naming 'render_mode'."""
    from fracdamp_env.envs.oscillator import FracVarOrderOscillatorEnv

    with pytest.raises(ValueError, match="'render_mode'"):
        FracVarOrderOscillatorEnv(render_mode="ascii")


def test_callable_forcing_and_law():
    """With a callable forcing 0.2 t and law q = 0.7, the first step's info force is F0 at the step's midpoint (0.2 x
    0.025) and its q is 0.7."""
    env = gym.make("FracVarOrderOscillator-v0", forcing=lambda t: 0.2 * t, order_law=lambda x, v: 0.7)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.0], np.float32))
    assert info["force"] == pytest.approx(0.2 * 0.025) and info["q"] == 0.7  # F0 at the midpoint of [0, 0.05]


def test_rgb_array_frame_changes_as_the_mass_moves():
    """``render()`` in rgb_array mode gives a (240, 600, 3) uint8 frame, and after 80 steps at full force more than 1 %
    of its pixels have changed."""
    need("pygame", "render")
    env = gym.make("FracVarOrderOscillator-v0", render_mode="rgb_array")
    env.reset(seed=0, options={"x0": -0.5, "v0": 0.0})
    f0 = env.render()
    assert f0.shape == (240, 600, 3) and f0.dtype == np.uint8
    for _ in range(80):
        env.step(np.array([1.0], np.float32))
    f1 = env.render()
    assert f1.shape == f0.shape
    assert np.mean(np.any(f0 != f1, axis=2)) > 0.01
    env.close()


def test_record_video(tmp_path):
    """RecordVideo around the env in rgb_array mode writes one .mp4 of more than 1000 bytes for a 60-step episode."""
    need("pygame", "render")
    need("moviepy", "train")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make("FracVarOrderOscillator-v0", render_mode="rgb_array"), str(tmp_path / "videos"),
                      episode_trigger=lambda ep: ep == 0, disable_logger=True)
    env.reset(seed=0)
    for _ in range(60):
        env.step(env.action_space.sample())
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
