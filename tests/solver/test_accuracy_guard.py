"""The accuracy guard (issue 29, item 1): the default sub-steps meet the documented accuracy for every plant
that ``simulate`` and ``gym.make`` accept, or the plant is refused naming the argument and the remedy.

The exact references are stored in ``tests/data/accuracy_guard.npz`` (computed by
``python -m benchmarks.accuracy_guard --save``, mpmath's Talbot inversion); two of them are recomputed here
by independent closed forms, so a wrong file cannot pass. The whole grid (both schemes and presets, about
3 minutes) is the benchmark's; this test runs every plant of the default preset that takes at most
:data:`MAX_TEST_SUBSTEPS` steps per 0.01 s, and the refusals.
"""

from __future__ import annotations

import re
import warnings

import gymnasium as gym
import numpy as np
import pytest

import fracdamp_env as fe
from benchmarks import accuracy_guard as guard
from fracdamp_env.envs import REGISTERED_IDS
from fracdamp_env.envs.registration import registered_kwargs
from fracdamp_env.model.params import ACCURACY, default_substeps, resolved_substeps
from fracdamp_env.reference.exact import exact_constant_order, half_order_closed_form

MAX_TEST_SUBSTEPS = 1000


@pytest.fixture(scope="module")
def refs():
    return guard.references(guard.DEFAULT_REFS, guard.grid())


def test_the_stored_references_are_the_exact_solutions(refs):
    """Two stored references against independent exact forms: the Mittag-Leffler closed form at q = 1/2 and the
    matrix exponential at q = 1 (``exact_constant_order`` takes it there), to 1e-9 of their scale."""
    x = half_order_closed_form(guard.TIMES, eta=0.5, omega_n=2.0)
    ref = refs[guard.key(0.5, 2.0, 0.5)]
    assert np.max(np.abs(ref - x)) <= 1e-9 * np.max(np.abs(x))
    x1, _ = exact_constant_order(guard.TIMES, 1.0, eta=0.01, omega_n=30.0)
    ref1 = refs[guard.key(1.0, 30.0, 0.01)]
    assert np.max(np.abs(ref1 - x1)) <= 1e-9 * np.max(np.abs(x1))


def _cheap(q, w, e):
    try:
        p = fe.OscillatorParams(omega_n=w, eta=e)
        return resolved_substeps("trapezoid", guard.DT, guard.T_FINAL, [p], (q, q)) <= MAX_TEST_SUBSTEPS
    except ValueError:
        return True  # refused: checked below, costs nothing


@pytest.mark.parametrize("q", guard.ORDERS)
def test_every_accepted_plant_meets_the_documented_accuracy(refs, q):
    """For each order, every grid plant of at most MAX_TEST_SUBSTEPS steps either meets ACCURACY against its stored
    reference (trapezoid, default preset) or is refused naming 'eta'/'omega_n' and the remedy; at least 15 are
    checked."""
    checked = refused = 0
    for qq, w, e in guard.grid():
        if qq != q or not _cheap(q, w, e):
            continue
        verdict, err = guard.check(q, w, e, refs[guard.key(q, w, e)], "trapezoid", "default")
        if verdict == "ok":
            assert err <= ACCURACY, (q, w, e, err)
            checked += 1
        else:
            assert re.search(r"'(eta|omega_n)'", verdict), verdict  # names the argument ...
            assert re.search(r"use (accuracy='fine'|a smaller 'eta')", verdict), verdict  # ... and the remedy
            refused += 1
    assert checked >= 15, checked


def test_the_reproducer_of_the_issue_is_now_accurate():
    """simulate(1.0, omega_n=50, eta=0.001) was 6.8 % of the amplitude off with the fixed 4 sub-steps."""
    t = np.linspace(0.0, 6.0, 61)
    x_ref, _ = exact_constant_order(t, 1.0, eta=0.001, omega_n=50.0)
    tr = fe.simulate(1.0, omega_n=50, eta=0.001, t_final=6, dt=0.01)
    err = np.max(np.abs(tr.x[::10] - x_ref)) / np.max(np.abs(x_ref))
    assert err <= ACCURACY, err
    with pytest.warns(UserWarning, match="'substeps' = 4 is coarser"):
        coarse = fe.simulate(1.0, omega_n=50, eta=0.001, t_final=6, dt=0.01, substeps=4)
    assert np.max(np.abs(coarse.x[::10] - x_ref)) / np.max(np.abs(x_ref)) > 0.01  # the old answer, 6.8 % off


def test_the_env_at_high_natural_frequency_follows_the_exact_solution():
    """The precision env at q = 0.5, omega_n = 50, eta = 0.001, unforced from (0, 1), stays within ACCURACY (relative to
    the amplitude) of ``exact_constant_order`` over 600 steps, with more than 4 substeps."""
    env = gym.make("FracVarOrderPrecision-v0", order_law=0.5, omega_n=50.0, eta=0.001, max_force=1.0)
    env.reset(seed=0, options={"x0": 0.0, "v0": 1.0})
    xs = [0.0]
    for _ in range(600):
        obs, *_ = env.step(np.zeros(1, np.float32))
        xs.append(float(env.unwrapped.solver.x[0]))
    t = np.arange(601)[::20] * 0.01
    x_ref, _ = exact_constant_order(t, 0.5, eta=0.001, omega_n=50.0)
    err = np.max(np.abs(np.array(xs)[::20] - x_ref)) / np.max(np.abs(x_ref))
    assert err <= ACCURACY, err
    assert env.unwrapped.config.stepping.substeps > 4


PAPER_PLANT_IDS = ("FracVarOrderOscillator-v0", "FracVarOrderPrecision-v0", "FracVarOrderImpulse-v0",
                   "FracVarOrderHarmonic-v0", "FracVarOrderSeismic-v1", "FracVarOrderSeismic-v0")
"""The ids on the paper's plant with eta <= 0.5, which the rule must leave at their 2.5 ms steps."""


def test_the_registered_tasks_keep_their_steps():
    """The rule gives the paper's plant its 2.5 ms steps, so no registered number changes; a heavier damper
    (the memory task, eta = sqrt(pi)) gets finer steps, never coarser ones."""
    assert set(PAPER_PLANT_IDS) <= set(REGISTERED_IDS)
    for env_id in REGISTERED_IDS:
        cfg = gym.make(env_id).unwrapped.config
        default = default_substeps("trapezoid", registered_kwargs(env_id)["dt"])
        if env_id in PAPER_PLANT_IDS:
            assert cfg.stepping.substeps == default, env_id
            if cfg.horizon <= 10.0:  # (over the seismic task's 20 s the rule refines a heavier range's steps)
                ranged = gym.make(env_id, eta_range=(0.3, 0.7)).unwrapped.config
                assert ranged.stepping.substeps == cfg.stepping.substeps
        else:
            assert cfg.stepping.substeps > default, env_id
    assert gym.make("FracVarOrderMemory-v0").unwrapped.config.stepping.substeps == 34


def test_range_corners_and_the_memory_limit_are_refused_at_make():
    """omega_n = 100, eta = 5 is refused naming 'eta' and accuracy='fine' (then accepted with it), an eta_range up to 50
    at omega_n = 30 is refused naming 'eta_range', and the registered flagship makes without a warning."""
    with pytest.raises(ValueError, match="'eta'.*accuracy='fine'"):
        gym.make("FracVarOrderPrecision-v0", omega_n=100.0, eta=5.0)
    gym.make("FracVarOrderPrecision-v0", omega_n=100.0, eta=5.0, accuracy="fine")  # the remedy works
    with pytest.raises(ValueError, match="'eta_range'"):
        gym.make("FracVarOrderPrecision-v0", omega_n=30.0, eta_range=(0.1, 50.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym.make("FracVarOrderOscillator-v0")  # no warning on a registered task
