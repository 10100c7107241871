"""The seismic task (issue 27, item 1): Kanai-Tajimi ground motion under an envelope, drawn per episode from
``np_random``, the same in the single env, the vector env and every controller; the MPC sees only the present."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg as sla

import fracdamp_env  # noqa: F401
from fracdamp_env.envs.ground_motion import GroundMotion, draw_record, filter_matrices

ENV_ID = "FracVarOrderSeismic-v1"
SHORT = {"max_episode_steps": 80}


def test_the_soil_filter_is_stepped_exactly_and_normalised():
    """Ad, Bd are the exact half-step of x_f'' + 2 zeta w x_f' + w^2 x_f = -w(t) with the noise held (against the
    damped oscillator's closed form), and s is the stationary standard deviation of a~: a long record's strong
    phase has unit variance."""
    w, z, dl = 15.6, 0.6, 0.025
    Ad, Bd, C, s = filter_matrices(w, z, dl)
    wd = w * math.sqrt(1 - z * z)
    e = math.exp(-z * w * dl)
    # free response from (0, 1): x = e sin(wd t) / wd, x' = e (cos(wd t) - z w sin(wd t) / wd)
    np.testing.assert_allclose(Ad[:, 1], [e * math.sin(wd * dl) / wd,
                                          e * (math.cos(wd * dl) - z * w * math.sin(wd * dl) / wd)], rtol=1e-12)
    # a held unit input -1: the step response's deficit from the static value -1/w^2
    F = np.array([[0.0, 1.0], [-w * w, -2 * z * w]])
    np.testing.assert_allclose(Bd, np.linalg.solve(F, (sla.expm(F * dl) - np.eye(2)) @ np.array([0.0, -1.0])),
                               rtol=1e-10, atol=1e-15)
    motion = GroundMotion(w, z, 1.0, 1e-9, 1e9, 1.0)  # no envelope: stationary from the start
    rec = draw_record(motion, np.random.default_rng(0), 2 * dl, 40_000)
    assert abs(np.std(rec[100:, 1]) - 1.0) < 0.03 and abs(np.mean(rec[100:, 1])) < 0.03


def test_the_envelope_and_the_record_columns():
    """The envelope is 0, 0.25, 1, 1, 1, e^-1 at t = 0, 1, 2, 5, 8, 10 s; a drawn record is (400, 4), starts at 0, and
    its column 1 is envelope(t) x (filter state @ C) to 1e-12."""
    motion = GroundMotion(15.6, 0.6, 1.0, 2.0, 8.0, 0.5)
    t = np.array([0.0, 1.0, 2.0, 5.0, 8.0, 10.0])
    np.testing.assert_allclose(motion.envelope(t), [0.0, 0.25, 1.0, 1.0, 1.0, math.exp(-1.0)])
    rec = draw_record(motion, np.random.default_rng(1), 0.05, 400)
    assert rec.shape == (400, 4) and rec[0, 1] == 0.0  # at rest, e(0) = 0
    _, _, C, s = filter_matrices(15.6, 0.6, 0.025)
    tn = 0.05 * np.arange(400)
    np.testing.assert_allclose(rec[:, 1], motion.envelope(tn) * (rec[:, 2:] @ C), rtol=1e-12, atol=1e-14)


def _ground_of_episode(env, seed, steps=60):
    env.reset(seed=seed)
    out = []
    for _ in range(steps):
        *_, info = env.step(np.zeros(env.action_space.shape, np.float32))
        out.append(info["ground_acceleration"])
    return np.array(out)


def test_one_seed_one_ground_motion_everywhere():
    """The single env reset with seed s + i, env i of the vector env reset with seed s, and the controllers'
    plant (``external_force``) see the same record; another seed another one."""
    single = gym.make(ENV_ID, **SHORT)
    a = _ground_of_episode(single, 7)
    assert np.std(a) > 0.1
    np.testing.assert_array_equal(a, _ground_of_episode(single, 7))
    assert not np.array_equal(a, _ground_of_episode(single, 8))
    single.reset(seed=8)
    vec = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", **SHORT)
    vec.reset(seed=7)
    got = []
    for _ in range(60):
        *_, info = vec.step(np.zeros((2, 1), np.float32))
        got.append(info["ground_acceleration"])
    got = np.array(got)
    np.testing.assert_array_equal(got[:, 0], a)
    np.testing.assert_array_equal(got[:, 1], _ground_of_episode(single, 8))
    from agents.base import plant_from_env

    single.reset(seed=7)
    plant = plant_from_env(single)
    np.testing.assert_array_equal(plant.forcing[:60], -single.unwrapped.config.plant.mass * a)


def test_the_observation_shows_the_present_ground_acceleration():
    """The seismic observation is (4,) with entry 3 = 0 at reset and then the record's present ground acceleration
    (float32, = env.ground_acceleration); after 10 steps the full observation ends with the record's a_g and filter
    state of step 10, then a pending action 0."""
    env = gym.make(ENV_ID, **SHORT)
    obs, _ = env.reset(seed=3)
    assert env.observation_space.shape == (4,) and obs[3] == 0.0
    rec = env.unwrapped.step_function.record[0]
    for n in range(1, 30):
        obs, *_ = env.step(np.zeros(1, np.float32))
        assert obs[3] == np.float32(rec[n, 1]) == np.float32(env.unwrapped.ground_acceleration)
    full = gym.make(ENV_ID, observation="full", **SHORT)
    o, _ = full.reset(seed=3)
    for _ in range(10):
        o, *_ = full.step(np.zeros(1, np.float32))
    k = full.observation_space.shape[0]
    np.testing.assert_array_equal(o[k - 4:k - 1], rec[10, 1:].astype(np.float32))  # a_g, filter state, then the
    assert o[-1] == 0.0  # pending action of the delay


def test_the_mpc_knows_only_the_present_and_the_optimum_the_whole_record():
    """Changing the record's future (after the current step) changes the clairvoyant optimum's plan but not the
    MPC's action."""
    from agents import make_controller

    env = gym.make(ENV_ID, **SHORT)
    obs, _ = env.reset(seed=2)
    for _ in range(20):
        obs, *_ = env.step(np.array([0.2], np.float32))
    mpc = make_controller("mpc", env, horizon=10, max_iter=5)
    a1, _ = mpc.predict(obs, deterministic=True)
    rec = env.unwrapped.step_function.record
    saved = rec.copy()
    rec[0, 21:, 0] *= -3.0  # a different future ground motion
    mpc.reset()
    a2, _ = mpc.predict(obs, deterministic=True)
    assert a1 == a2
    from agents.base import plant_from_env

    f_new = plant_from_env(env).forcing
    rec[:] = saved
    assert not np.array_equal(f_new, plant_from_env(env).forcing)


@pytest.mark.parametrize("kw, name", [({"ground_rms": -1.0}, "ground_rms"), ({"ground_frequency": 0.0},
                                                                             "ground_frequency"),
                                      ({"ground_damping": math.nan}, "ground_damping"),
                                      ({"ground_envelope": (3.0, 2.0, 1.0)}, "ground_envelope"),
                                      ({"ground_envelope": (1.0, 2.0)}, "ground_envelope")])
def test_bad_ground_motion_is_refused_naming_it(kw, name):
    """A negative ground_rms, zero ground_frequency, NaN ground_damping, or an unordered or 2-entry ground_envelope
    raises a ValueError naming the keyword."""
    with pytest.raises(ValueError, match=f"'{name}'"):
        gym.make(ENV_ID, **kw)


def test_the_seismic_forcing_has_no_formula():
    """``external_force`` of the seismic forcing configuration raises a ValueError mentioning "seismic"."""
    from fracdamp_env.envs.config import external_force
    from fracdamp_env.envs.task_config import make_config

    cfg = make_config(forcing="seismic")
    with pytest.raises(ValueError, match="seismic"):
        external_force(cfg.forcing, 0.5)


def test_the_structural_criteria_are_relative_to_the_passive_structure():
    """peak / RMS relative displacement and peak absolute acceleration, each over the passive structure's in the same
    episode; the absolute acceleration is (u - c D^q x - k x) / m, the ground's force cancelling."""
    from training.evaluate import absolute_acceleration, evaluate

    res = evaluate(ENV_ID, ["passive", "pd", "optimal"], n_episodes=2, seed=40_000, env_kwargs=SHORT, out_dir=None,
                   plot=False, progress=False, verbose=False)
    rows = {r["controller"]: r for r in res.summary}
    for k in ("peak_x_rel", "rms_x_rel", "peak_acc_rel"):
        assert rows["passive"][f"{k}_mean"] == 1.0
        assert 0.0 < rows["optimal"][f"{k}_mean"] < 1.0, k
    for e in res.episodes:
        rec = next(r for r in res.records if r.controller == e["controller"] and r.episode == e["episode"])
        assert e["rms_x"] == pytest.approx(np.sqrt(np.mean(rec.x[1:] ** 2)), rel=1e-14)
    assert "Structural criteria" in res.markdown
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    for _ in range(30):
        *_, info = env.step(np.array([0.7], np.float32))
    p, x = env.unwrapped.params, float(env.unwrapped.solver.x[0])
    want = (info["u"] - p.damping * info["derivative"] - p.stiffness * x) / p.mass
    assert absolute_acceleration(p, x, info) == pytest.approx(want, rel=1e-12, abs=1e-14)
