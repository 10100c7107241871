"""Controllers with known answers (issue 6): adjoint gradient, LQR vs Riccati, OC vs LQR, interface."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import fracdamp_env  # noqa: F401  (registers the ids)
from agents import (
    CONTROLLERS,
    LQRController,
    OptimalControl,
    PassiveController,
    PDController,
    continuous_lqr_gain,
    linear_model,
    make_controller,
    plant_from_env,
    plant_from_solver,
    register_controller,
    solve_episode,
)
from agents.lqr import dlqr_post_step
from agents.optimal import EpisodeProblem
from fracdamp_env import BatchSolver, OscillatorParams
from fracdamp_env.model import layout

# --------------------------------------------------------------------------- adjoint gradient


@pytest.mark.parametrize(
    ("law", "x0", "v0", "forcing"),
    [
        ("viscoelastic", 0.3, -0.7, None),
        ("viscoelastic", 0.2, 0.5, lambda t: 0.5 * math.sin(2.0 * t)),
        ("viscous-viscoelastic", 0.0, 1.0, None),
        ("viscoelastic-viscous", 0.1, 0.4, None),
        (0.5, 0.3, 0.5, None),
        (1.0, 0.3, 0.5, None),
    ],
)
def test_adjoint_gradient_matches_finite_differences(law, x0, v0, forcing):
    """dJ/da of the numba adjoint equals central differences of the solver rollout to 1e-5 (FD noise ~1e-7)."""
    s = BatchSolver(law, 1, OscillatorParams())
    s.reset(x0, v0)
    prob = EpisodeProblem(plant_from_solver(s, horizon=300, forcing=forcing), s.get_state()[0])
    rng = np.random.default_rng(1)
    a = rng.uniform(-0.5, 0.5, 300)
    _, g = prob.value_and_grad(a)
    eps = 1e-6
    for i in (0, 1, 7, 150, 299):
        ap, am = a.copy(), a.copy()
        ap[i] += eps
        am[i] -= eps
        fd = (prob.cost(ap) - prob.cost(am)) / (2 * eps)
        assert abs(fd - g[i]) <= 1e-5 * abs(g[i]) + 1e-11, (i, fd, g[i])
    d = rng.standard_normal(300)
    fd = (prob.cost(a + eps * d) - prob.cost(a - eps * d)) / (2 * eps)
    assert abs(fd - g @ d) <= 1e-6 * abs(g @ d)


# --------------------------------------------------------------------------- LQR


def _plant(law, dt=0.01, **kw):
    return plant_from_solver(BatchSolver(law, 1, OscillatorParams(), dt=dt), horizon=10, **kw)


def test_lqr_q1_matches_continuous_riccati():
    """q = 1: the discrete LQR of the solver's step with the post-step Riemann-sum cost tends to the
    continuous Riccati gain (solve_continuous_are on [[0,1],[-k/m,-c/m]]) with error O(dt).

    Both the zero-order hold and the cost's Riemann sum are first order in dt, so the comparison is
    made at dt = 1e-3 (0.5 % tolerance) and the first-order convergence is checked from dt = 1e-2.
    """
    errs = []
    for dt in (1e-2, 1e-3):
        pl = _plant(1.0, dt)
        K, _ = dlqr_post_step(linear_model(pl, 1.0), pl)
        Kc = continuous_lqr_gain(pl)
        errs.append(np.max(np.abs(K - Kc) / np.abs(Kc)))
    assert errs[1] < 5e-3, errs
    assert 8.0 < errs[0] / errs[1] < 12.0, errs


def _model_step_error(x0):
    s = BatchSolver(0.6, 1, OscillatorParams())
    s.reset(x0, 0.0)
    for f in np.random.default_rng(0).uniform(-1, 1, 40):
        s.step(f)
    pl = plant_from_solver(s, horizon=1)
    m = linear_model(pl, 0.6)
    row = s.get_state()[0]
    # the invariant of the zero-frequency mode: PHI0 - X + h/2 (V + YP) = -x0
    assert abs(row[layout.PHI0] - row[layout.X] + 0.5 * pl.h * (row[layout.V] + row[layout.YP]) + x0) < 1e-14
    z = LQRController.model_state(row, pl, m)
    s.step(0.3)
    z1 = LQRController.model_state(s.get_state()[0], pl, m)
    return m.A @ z + m.B[:, 0] * 0.3 - z1, pl


def test_linear_model_is_the_kernel_step():
    """At a constant order the extracted (A, B) reproduce the kernel's step from a mid-trajectory
    state to rounding when x0 = v0 = 0; with x0 != 0 the only model error is the dropped tail term
    w_tail(q) x0 of the eliminated zero-frequency mode in R = D^q x."""
    err, _ = _model_step_error(0.0)
    assert np.max(np.abs(err)) < 1e-14
    err, pl = _model_step_error(0.2)
    nd = pl.nodes
    w_tail = math.sin(math.pi * 0.6) / math.pi * nd.du * math.exp(0.6 * nd.u0) / math.expm1(0.6 * nd.du)
    assert err[3] == pytest.approx(w_tail * 0.2, rel=2e-2)
    assert np.max(np.abs(err[:3])) < pl.dt * pl.damping * w_tail * 0.2


def _closed_loop_cost(env, ctrl, seed=None, options=None):
    obs, _ = env.reset(seed=seed, options=options)
    ctrl.reset()
    J, umax = 0.0, 0.0
    for _ in range(600):
        a, _ = ctrl.predict(obs, episode_start=None)
        obs, _, term, trunc, info = env.step(a)
        J += info["cost"]
        umax = max(umax, abs(float(a[0])))
        if term or trunc:
            break
    return J, umax


@pytest.mark.parametrize("q", [1.0, 0.5])
def test_optimal_reproduces_lqr_cost_on_linear_unsaturated_case(q):
    """Constant order, max_force = 10 N (never saturated; action_cost 10 keeps the default 0.1 per N^2):
    J_OC <= J_LQR within 1 %.

    The LQR is optimal for the infinite horizon on the (exact at constant order) linear model;
    the OC optimises the 600-step episode, so J_OC is slightly lower.
    """
    env = gym.make("FracVarOrderOscillator-v0", order_law=q, max_force=10.0, action_cost=10.0)
    opts = {"x0": 0.3, "v0": 0.5}
    J_lqr, u_lqr = _closed_loop_cost(env, LQRController(env), 0, opts)
    oc = OptimalControl(env, starts=("zero",))
    J_oc, u_oc = _closed_loop_cost(env, oc, 0, opts)
    assert u_lqr < 1.0 and u_oc < 1.0  # unsaturated
    assert J_oc <= J_lqr
    assert (J_lqr - J_oc) / J_lqr < 0.01, (J_lqr, J_oc)
    print(f"q={q}: J_LQR={J_lqr:.8g} J_OC={J_oc:.8g} rel={(J_lqr - J_oc) / J_lqr:.3g} max|a|={u_lqr:.3g}")


def test_optimal_converges_and_two_starts_agree():
    """Projected gradient <= 1e-8 at the solution; zero and random starts agree to 1e-4 in J."""
    env = gym.make("FracVarOrderOscillator-v0")
    for seed in (0, 2):
        env.reset(seed=seed)
        pl = plant_from_env(env)
        s0 = env.unwrapped.solver.get_state()[0]
        r0 = solve_episode(pl, s0, "zero")
        r1 = solve_episode(pl, s0, "random", seed=seed)
        assert r0.pg_norm < 1e-8 and r1.pg_norm < 1e-8
        assert abs(r0.cost - r1.cost) / min(r0.cost, r1.cost) < 1e-4
        both = solve_episode(pl, s0, ["zero", "random"], seed=seed)
        assert both.cost == pytest.approx(min(r0.cost, r1.cost), rel=1e-12) and both.start_spread < 1e-4


def test_optimal_plan_cost_equals_env_cost():
    """The plan's model cost is the env's J of its replay (the rollout is the env's own kernel)."""
    env = gym.make("FracVarOrderHarmonic-v0")
    oc = OptimalControl(env, starts=("zero",))
    J, _ = _closed_loop_cost(env, oc, seed=3)
    assert len(oc.plans) == 1
    assert abs(oc.plans[0].cost - J) <= 1e-12 * J


# --------------------------------------------------------------------------- PD and interface


def test_pd_tuning_is_deterministic_and_beats_passive():
    """Two PD tunings on 6 training seeds give the same positive (kp, kd), a training cost below the passive one and
    seeds >= 1_000_000; the env's cost of the first training episode equals ``pd_episode_costs``'s to 1e-6 relative."""
    env = gym.make("FracVarOrderOscillator-v0")
    pd1 = PDController(env, n_train=6)
    pd2 = PDController(env, n_train=6)
    assert (pd1.kp, pd1.kd) == (pd2.kp, pd2.kd)
    assert pd1.kp > 0 and pd1.kd > 0
    assert pd1.tuning["train_cost"] < pd1.tuning["passive_train_cost"]
    assert min(pd1.train_seeds) >= 1_000_000
    # the tuning simulation is the env: same cost on a training episode
    env.reset(seed=pd1.train_seeds[0])
    J, _ = _closed_loop_cost(env, pd1, seed=pd1.train_seeds[0])
    from agents.classical import pd_episode_costs, training_set

    rows, params, _ = training_set(env, 1)
    Jsim = pd_episode_costs(plant_from_env(env), rows, params, pd1.kp, pd1.kd)[0]
    assert abs(J - Jsim) < 1e-6 * J  # float32 observations vs float64 states


def test_predict_interface_matches_sb3():
    """PD ``predict`` takes SB3's arguments and returns a float32 (1,) action clip(-kp x - kd v, -1, 1) (rel 1e-6) with
    the state passed through; a (3, 3) batch gives (3, 1), the passive action is 0 and the LQR refuses a batch ("one
    observation")."""
    env = gym.make("FracVarOrderOscillator-v0")
    obs, _ = env.reset(seed=0)
    pd = PDController(env, kp=2.0, kd=1.0)
    a, st = pd.predict(obs, state="keep", episode_start=np.array([True]), deterministic=True)
    assert a.shape == (1,) and a.dtype == np.float32 and st == "keep"
    assert a[0] == pytest.approx(np.clip(-2.0 * obs[0] - 1.0 * obs[1], -1, 1), rel=1e-6)
    batch = np.stack([obs, 2 * obs, -obs])
    ab, _ = pd.predict(batch)
    assert ab.shape == (3, 1)
    assert PassiveController(env).predict(obs)[0].tolist() == [0.0]
    lqr = make_controller("lqr", env)
    assert lqr.predict(obs)[0].shape == (1,)
    with pytest.raises(ValueError, match="one observation"):
        lqr.predict(batch)


def test_factory_names_and_registry():
    """``CONTROLLERS`` holds passive, pd, lqr and optimal and ``make_controller`` builds them; an unknown or non-string
    name, a second registration of a name and a NaN kp are refused with their messages; a registered name builds its
    controller."""
    env = gym.make("FracVarOrderOscillator-v0")
    assert {"passive", "pd", "lqr", "optimal"} <= set(CONTROLLERS)
    assert isinstance(make_controller("passive", env), PassiveController)
    assert isinstance(make_controller("pd", env, kp=1.0, kd=1.0), PDController)
    with pytest.raises(ValueError, match="unknown controller 'no-such-controller'"):
        make_controller("no-such-controller", env)
    with pytest.raises(TypeError, match="'name'"):
        make_controller(3, env)
    register_controller("test-zero", lambda env, **kw: PassiveController(env))
    try:
        assert isinstance(make_controller("test-zero", env), PassiveController)
        with pytest.raises(ValueError, match="already registered"):
            register_controller("test-zero", PassiveController)
    finally:
        CONTROLLERS.pop("test-zero")
    with pytest.raises(ValueError, match="'kp'"):
        PDController(env, kp=math.nan, kd=1.0)
