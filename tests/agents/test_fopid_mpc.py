"""The FOPID (PI^lambda D^mu) and the MPC controllers: operators against exact references, the closed
loops against the env, the limits that must reproduce known controllers, bad input."""

from __future__ import annotations

import csv
import math

import gymnasium as gym
import mpmath as mp
import numpy as np
import pytest

import fracdamp_env  # noqa: F401
from agents import CONTROLLERS, FOPIDController, MPCController, OptimalControl, PDController, make_controller
from agents.base import plant_from_env
from agents.classical import training_set
from agents.fopid import operator_nodes
from agents.fopid_law import MEM_HEAD, derivative_apply, fo_apply, integral_commit, integral_prepare

FLAG = "FracVarOrderOscillator-v0"


def _operator(signal, q: float, dt: float, horizon: float) -> tuple[np.ndarray, np.ndarray]:
    """fo_apply over the samples of ``signal`` at t_n = n dt, n <= horizon/dt."""
    du, u0, lh, dec, cnew, cold = operator_nodes(dt, horizon)
    mem = np.zeros(MEM_HEAD + dec.size)
    t = dt * np.arange(int(round(horizon / dt)) + 1)
    return t, np.array([fo_apply(mem, signal(ti), q, du, u0, lh, dec, cnew, cold, dt) for ti in t])


@pytest.mark.parametrize("order", [0.05, 0.3, 0.5, 0.7, 0.95])
def test_operators_exact_on_step_and_ramp(order):
    """I^lam 1 = t^lam/Gamma(1+lam); D^mu t = t^(1-mu)/Gamma(2-mu): only the kernel sum's error remains
    (measured <= 9.4e-8 relative at dt = 0.05 s over 10 s)."""
    t, y = _operator(lambda s: 1.0, 1.0 - order, 0.05, 10.0)
    exact = t[1:] ** order / math.gamma(1.0 + order)
    assert np.max(np.abs(y[1:] - exact) / exact) < 2e-7
    assert y[0] == 0.0
    t, y = _operator(lambda s: 1.0, order, 0.05, 10.0)  # v = 1: the Caputo derivative of x = t
    exact = t[1:] ** (1.0 - order) / math.gamma(2.0 - order)
    assert np.max(np.abs(y[1:] - exact) / exact) < 2e-7


def _channel(signal, order: float, dt: float, horizon: float, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """The controller's I^order (kind "int", on samples of x) or D^order (kind "der", on samples of v)."""
    du, u0, lh, dec, cnew, cold = operator_nodes(dt, horizon)
    mem = np.zeros(MEM_HEAD + dec.size)
    t = dt * np.arange(int(round(horizon / dt)) + 1)
    out = []
    for ti in t:
        e = signal(ti)
        if kind == "int":
            c0, c1 = integral_prepare(mem, order, du, u0, lh, dec, cnew, cold, dt)
            integral_commit(mem, order, e, dt)
            out.append(c0 + c1 * e)
        else:
            out.append(derivative_apply(mem, order, e, du, u0, lh, dec, cnew, cold, dt))
    return t, np.array(out)


@pytest.mark.parametrize("order", [1e-6, 0.01, 0.999, 1.0, 1.001, 1.3, 1.7, 1.99, 2.0 - 1e-6])
def test_integral_channel_exact_on_a_step(order):
    """I^lam 1 = t^lam/Gamma(1+lam) for lam in (0, 2): lam > 1 acts on the trapezoidal integral y = t (exact
    for the step), so only the kernel sum's error remains; lam within 1e-6 of 1 is the integral itself."""
    t, y = _channel(lambda s: 1.0, order, 0.05, 10.0, "int")
    exact = t[1:] ** order / math.gamma(1.0 + order)
    tol = 2e-6 if abs(order - 1.0) <= 1e-6 or order < 1e-5 else 2e-7  # the snap to 1 / q = 1 - 1e-6
    assert np.max(np.abs(y[1:] - exact) / exact) < tol
    assert y[0] == 0.0


@pytest.mark.parametrize("order", [1e-6, 0.01, 0.999, 1.0, 1.001, 1.3, 1.5, 1.7, 1.99])
def test_derivative_channel_on_a_ramp_and_a_parabola(order):
    """mu < 1: D^mu t = t^(1-mu)/Gamma(2-mu) (Caputo, v = 1) to the kernel sum's error. mu >= 1: on x = v0 t and
    x = t^2/2 (v = v0, v = t) D^mu x = v0 t^(1-mu)/Gamma(2-mu) and t^(2-mu)/Gamma(3-mu); the backward difference
    of Y = I^(2-mu) v leaves (dt^2/3) Y''' = (dt^2/3) |(p-1)(p-2)| / t^2 relative (p = 2 - mu, 3 - mu), which
    bounds the error at t >= 1 s with a factor 1.5 of margin."""
    dt = 0.05
    if order < 1.0 - 1e-6:
        t, d = _channel(lambda s: 1.0, order, dt, 10.0, "der")
        exact = t[1:] ** (1.0 - order) / math.gamma(2.0 - order)
        assert np.max(np.abs(d[1:] - exact) / exact) < (2e-6 if order > 0.9 else 2e-7)
        return
    for v0, p in ((0.7, 2.0 - order), (None, 3.0 - order)):
        t, d = _channel((lambda s, v0=v0: v0) if v0 is not None else (lambda s: s), order, dt, 10.0, "der")
        k = t >= 1.0
        exact = (v0 if v0 is not None else 1.0) * t[k] ** (p - 1.0) / math.gamma(p)
        rel = np.abs(d[k] - exact) / np.abs(exact)
        bound = 1.5 * dt**2 / 3.0 * abs((p - 1.0) * (p - 2.0)) / t[k] ** 2 + 2e-6
        assert np.all(rel <= bound), (order, float(np.max(rel / bound)))


def _quad(kernel_order: float, f, t: float) -> float:
    """Int_0^t (t-s)^(-q)/Gamma(1-q) f(s) ds by mpmath (tanh-sinh on subintervals of about 1/3 s)."""
    q = kernel_order
    val = mp.quad(lambda s: (t - s) ** (-q) * f(s), mp.linspace(0, t, int(3 * t) + 2))
    return float(val) / math.gamma(1.0 - q)


def test_operators_on_a_sine_against_mpmath():
    """I^0.5 sin 3t and D^0.5 sin 3t against quadrature: second order in dt (linear interpolation of the
    samples); measured max errors 1.16e-3 and 2.16e-3 at dt = 0.05 s, 4.8e-5 and 9.3e-5 at dt = 0.01 s."""
    mp.mp.dps = 15
    w = 3.0
    pts = np.array([0.5, 2.0, 4.5, 7.0, 10.0])
    ref_i = np.array([_quad(0.5, lambda s: mp.sin(w * s), t) for t in pts])
    ref_d = np.array([_quad(0.5, lambda s: w * mp.cos(w * s), t) for t in pts])
    errs = {}
    for dt in (0.05, 0.01):
        t, yi = _operator(lambda s: math.sin(w * s), 0.5, dt, 10.0)
        _, yd = _operator(lambda s: w * math.cos(w * s), 0.5, dt, 10.0)
        k = np.rint(pts / dt).astype(int)
        errs[dt] = (np.max(np.abs(yi[k] - ref_i)), np.max(np.abs(yd[k] - ref_d)))
    assert errs[0.05][0] < 2e-3 and errs[0.05][1] < 4e-3
    assert errs[0.01][0] < 1e-4 and errs[0.01][1] < 2e-4
    for a, b in zip(errs[0.05], errs[0.01], strict=True):
        assert a / b > 15.0  # (0.05/0.01)^2 = 25 for second order


def test_orders_above_one_on_a_sine_against_mpmath():
    """I^1.5 sin 3t = I^0.5 (1 - cos 3t)/3 and D^1.5 sin 3t = I^0.5 (-9 sin 3t) + 3 t^-0.5/Gamma(0.5) (the
    initial-velocity term of d/dt I^0.5 v) against quadrature: second order in dt (measured ratios 25.0, 24.4)."""
    mp.mp.dps = 15
    w = 3.0
    pts = np.array([0.5, 2.0, 4.5, 7.0, 10.0])
    ref_i = np.array([_quad(0.5, lambda s: (1 - mp.cos(w * s)) / w, t) for t in pts])
    ref_d = np.array([_quad(0.5, lambda s: -w * w * mp.sin(w * s), t) + w / math.sqrt(math.pi * t) for t in pts])
    errs = {}
    for dt in (0.05, 0.01):
        t, yi = _channel(lambda s: math.sin(w * s), 1.5, dt, 10.0, "int")
        _, yd = _channel(lambda s: w * math.cos(w * s), 1.5, dt, 10.0, "der")
        k = np.rint(pts / dt).astype(int)
        errs[dt] = (np.max(np.abs(yi[k] - ref_i)), np.max(np.abs(yd[k] - ref_d)))
    assert errs[0.05][0] < 4e-3 and errs[0.05][1] < 4e-2  # measured 2.66e-3, 2.81e-2 (max |D^1.5| ~ 5)
    assert errs[0.01][0] < 1.5e-4 and errs[0.01][1] < 1.5e-3  # measured 1.06e-4, 1.15e-3
    for a, b in zip(errs[0.05], errs[0.01], strict=True):
        assert a / b > 15.0  # (0.05/0.01)^2 = 25 for second order


def _episode(env, ctrl, seed: int) -> tuple[float, list[float]]:
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    cost, acts, done = 0.0, [], False
    while not done:
        a, _ = ctrl.predict(obs)
        acts.append(float(a[0]))
        obs, _, term, trunc, info = env.step(a)
        cost += info["cost"]
        done = term or trunc
    return cost, acts


def test_fopid_integer_limit_is_the_pd():
    """k_i = 0, mu = 1: D^1 x = v exactly, so the FOPID is the PD law action for action."""
    env = gym.make("FracVarOrderHarmonic-v0")
    f = make_controller("fopid", env, gains=(1.2, 0.0, 1.5, 0.5, 1.0))
    pd = PDController(env, kp=1.2, kd=1.5)
    jf, af = _episode(env, f, 3)
    jp, ap = _episode(env, pd, 3)
    assert af == ap and jf == jp


def test_fopid_tuning_simulation_is_the_env():
    """The compiled closed loop the tuning minimises agrees with the env's episodes to float32 noise."""
    env = gym.make("FracVarOrderHarmonic-v0")
    g = (1.0, 0.4, 1.3, 0.6, 0.7)
    f = FOPIDController(env, gains=g)
    states, params, seeds = training_set(env, 2)
    sim = f.costs(plant_from_env(env), states, params, np.array(g))
    for i, s in enumerate(seeds):
        j, _ = _episode(env, f, s)
        assert abs(j - sim[i]) / j < 1e-6
    pd_j, _ = _episode(env, PDController(env, kp=1.0, kd=1.3), seeds[0])
    assert abs(pd_j - sim[0]) / pd_j > 1e-3  # the fractional terms act


def test_fopid_tuning_never_worse_than_its_pd_start():
    """FOPID tuning on 2 seeds: training cost <= its PD start's < the passive one, training seeds 1_000_000 and
    1_000_001, gains kp, ki, kd, lam, mu with lam and mu in [1e-6, 2 - 1e-6], and a positive tuning time."""
    env = gym.make(FLAG)
    f = FOPIDController(env, n_train=2, max_iter=40)
    tun = f.tuning
    assert tun["train_cost"] <= tun["pd_train_cost"] < tun["passive_train_cost"]
    assert f.train_seeds == [1_000_000, 1_000_001]
    assert set(f.gains()) == {"kp", "ki", "kd", "lam", "mu"}
    assert 1e-6 <= tun["lam"] <= 2 - 1e-6 and 1e-6 <= tun["mu"] <= 2 - 1e-6 and tun["seconds"] > 0


def test_fopid_batch_is_one_controller_per_row():
    """A batch of 3 rows gives, action for action, what 3 controllers give one observation at a time; an
    episode_start True for one row restarts that row's memory only."""
    env = gym.make(FLAG)
    g = (0.9, 0.6, 1.4, 1.4, 1.3)
    batch = FOPIDController(env, gains=g)
    singles = [FOPIDController(env, gains=g) for _ in range(3)]
    rng = np.random.default_rng(5)
    for n in range(12):
        obs = rng.normal(size=(3, 3)) * 0.1
        start = np.array([False, n == 6, False])
        a_b, _ = batch.predict(obs, episode_start=start)
        a_s = [c.predict(o, episode_start=np.array([s]))[0] for c, o, s in zip(singles, obs, start, strict=True)]
        assert a_b.shape == (3, 1) and a_b.dtype == np.float32
        assert np.array_equal(a_b[:, 0], np.concatenate(a_s))
    mem = (batch._mx.copy(), batch._mv.copy())
    for bad, kw, match in ((np.zeros((2, 3)), {}, "batch of 2 rows while .* 3 episodes"),
                           (np.zeros((3, 3)), {"episode_start": [True, False]}, "'episode_start'"),
                           (np.zeros((3, 3)), {"episode_start": ["yes"] * 3}, "'episode_start'")):
        with pytest.raises(ValueError, match=match):
            batch.predict(bad, **kw)
        assert np.array_equal(batch._mx, mem[0]) and np.array_equal(batch._mv, mem[1])
    a, _ = batch.predict(np.zeros((2, 3)), episode_start=np.ones(2, dtype=bool))  # a new batch size at a start
    assert a.shape == (2, 1) and batch._mx.shape[0] == 2


def test_fopid_anti_windup_stops_the_integral_while_saturated():
    """Held at x = -0.5 m (u = 1.5 N and more, beyond the 1 N limit in the direction the integral pushes), the
    integral term
    does not accumulate: its memory stays zero, so the force leaves the limit as soon as x crosses 0 (k_p x plus
    the integral over the last interval only); without
    anti-windup the wound-up integral keeps the actuator saturated in the old direction."""
    env = gym.make(FLAG)
    g = (3.0, 3.0, 0.0, 0.8, 1.0)
    fo = {aw: FOPIDController(env, gains=g, anti_windup=aw) for aw in (True, False)}
    for c in fo.values():
        for _ in range(100):
            a, _ = c.predict(np.array([-0.5, 0.0, 0.5]))
            assert a[0] == 1.0
    assert not np.any(fo[True]._mx[0, 1:])  # every input sample was 0: no memory
    assert np.any(fo[False]._mx[0, 1:])
    after = {aw: float(c.predict(np.array([0.05, 0.0, 0.5]))[0][0]) for aw, c in fo.items()}
    beta = 0.05**0.8 / math.gamma(2.8)  # I^0.8 over the last interval, from the input 0 to x = 0.05
    umax = env.unwrapped.config.actuator.max_force
    assert after[True] == pytest.approx(-(3.0 * 0.05 + 3.0 * beta * 0.05) / umax, rel=1e-6)
    assert after[False] == 1.0


@pytest.mark.parametrize(("gains", "err", "match"), [
    ((1.0, 0.0, 1.0, 0.5), ValueError, r"'gains' .* shape \(4,\)"),
    ((1.0, math.nan, 1.0, 0.5, 1.0), ValueError, "'gains' must be finite"),
    ((1.0, 0.0, 1.0, 2.0, 1.0), ValueError, r"'lam' must lie in .*\(0, 2\).* got 2.0"),
    ((1.0, 0.0, 1.0, -0.5, 1.0), ValueError, "'lam' must lie in .* got -0.5"),
    ((1.0, 0.0, 1.0, 0.5, 0.0), ValueError, "'mu' must lie in .* got 0.0"),
    ("abc", TypeError, "'gains'"),
])
def test_fopid_bad_gains(gains, err, match):
    """``make_controller("fopid", gains=...)`` with 4 gains, a NaN, lam or mu outside (0, 2), or a string raises the
    given ValueError/TypeError with the matching message."""
    with pytest.raises(err, match=match):
        make_controller("fopid", gym.make(FLAG), gains=gains)


def test_fopid_bad_calls_leave_state():
    """FOPID ``predict`` refuses a batch, a NaN, a wrong-length and a string observation with its memories ``_mx``,
    ``_mv`` unchanged; bad n_train, max_iter, an unknown keyword, a vector env and a None or object env (FOPID and MPC)
    are refused; both names are in ``CONTROLLERS``."""
    env = gym.make(FLAG)
    f = make_controller("fopid", env, gains=(1.0, 0.5, 1.0, 0.5, 0.5))
    obs, _ = env.reset(seed=0)
    f.predict(obs)
    mem = (f._mx.copy(), f._mv.copy())
    for bad, err in ((np.stack([obs, obs]), ValueError), (np.array([np.nan, 0.0, 0.5]), ValueError),
                     (np.array([0.1]), ValueError), ("x", TypeError)):
        with pytest.raises(err, match="observation|FOPIDController"):
            f.predict(bad)
        assert np.array_equal(f._mx, mem[0]) and np.array_equal(f._mv, mem[1])
    for kw, match in (({"n_train": 0}, "'n_train' must be >= 1, got 0"), ({"max_iter": 0}, "'max_iter'"),
                      ({"n_train": 2.5}, "'n_train' must be an integer"), ({"nope": 1}, "nope")):
        with pytest.raises((ValueError, TypeError), match=match):
            make_controller("fopid", env, **kw)
    vec = gym.make_vec(FLAG, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(TypeError, match="single environment"):
        make_controller("fopid", vec)
    for bad in (None, object()):
        with pytest.raises(TypeError, match="'env'"):
            FOPIDController(bad, gains=(1.0, 0.5, 1.0, 0.5, 0.5))
        with pytest.raises(TypeError, match="'env'"):
            MPCController(bad)
    assert "fopid" in CONTROLLERS and "mpc" in CONTROLLERS


# ---------------------------------------------------------------- MPC
def test_mpc_full_horizon_is_the_optimal_control():
    """H = the episode and a full solve: the first plan is OptimalControl's (same start, same solver), and
    re-planning the rest at every step keeps the optimum (Bellman): J within 1e-7 of J_optimal."""
    env = gym.make("FracVarOrderHarmonic-v0", max_episode_steps=30)
    opt = OptimalControl(env, starts=("zero",))
    mpc = MPCController(env, horizon=30, max_iter=3000, pgtol=1e-10)
    j_opt, a_opt = _episode(env, opt, 5)
    j_mpc, a_mpc = _episode(env, mpc, 5)
    assert a_mpc[0] == a_opt[0]
    assert abs(j_mpc - j_opt) / j_opt < 1e-7
    assert len(mpc.decision_times) == 30 and mpc.settings()["H"] == 30.0


def test_mpc_short_horizon_and_warm_start():
    """An H = 5 MPC (max_iter 3) acts plan[0], warm-starts the next step with the plan shifted by one (zeros for a step
    that is not the next), iterates at most 3 times, and its episode cost is below half the passive one."""
    env = gym.make(FLAG)
    mpc = make_controller("mpc", env, horizon=5, max_iter=3)
    obs, _ = env.reset(seed=10_000)
    mpc.reset()
    a, _ = mpc.predict(obs)
    plan = mpc._plan.copy()
    assert plan.size == 5 and a[0] == np.float32(plan[0])
    assert np.array_equal(mpc._warm_start(1, 5), np.r_[plan[1:], plan[-1]])
    assert np.array_equal(mpc._warm_start(7, 5), np.zeros(5))  # not the next step: no warm start
    assert max(mpc.n_iters) <= 3
    j_mpc, _ = _episode(env, mpc, 10_000)
    j_pas, _ = _episode(env, make_controller("passive", env), 10_000)
    assert j_mpc < 0.5 * j_pas


@pytest.mark.parametrize(("make", "kw", "err", "match"), [
    (lambda: gym.make(FLAG, order_law=lambda x, v: 0.6), {}, TypeError, "order law"),
    (lambda: gym.make(FLAG), {"horizon": 0}, ValueError, "'horizon' must be >= 1, got 0"),
    (lambda: gym.make(FLAG), {"horizon": 2.5}, TypeError, "'horizon' must be an integer"),
    (lambda: gym.make(FLAG), {"max_iter": -1}, ValueError, "'max_iter'"),
    (lambda: gym.make(FLAG), {"pgtol": 0.0}, ValueError, "'pgtol'"),
    (lambda: gym.make(FLAG), {"budget": 3}, TypeError, "budget"),
    (lambda: gym.make_vec(FLAG, num_envs=2, vectorization_mode="vector_entry_point"), {}, TypeError,
     "single environment"),
])
def test_mpc_bad_input(make, kw, err, match):
    """``make_controller("mpc", ...)`` refuses a callable order law, a bad horizon, max_iter or pgtol, an unknown
    keyword and a vector env with the given error and message."""
    with pytest.raises(err, match=match):
        make_controller("mpc", make(), **kw)


def test_mpc_batch_refused_state_kept():
    """The MPC refuses a batch of observations ("one observation") and binding to an env with a callable order law,
    keeping its plan and its env."""
    env = gym.make(FLAG)
    mpc = make_controller("mpc", env, horizon=4, max_iter=2)
    obs, _ = env.reset(seed=10_001)
    mpc.predict(obs)
    plan = mpc._plan.copy()
    with pytest.raises(ValueError, match="one observation"):
        mpc.predict(np.stack([obs, obs]))
    with pytest.raises(TypeError, match="order law"):
        mpc.bind(gym.make(FLAG, order_law=lambda x, v: 0.6))
    assert np.array_equal(mpc._plan, plan) and mpc.env is env


def test_optimal_and_mpc_plan_on_an_am3_env():
    """The am3 scheme is differentiated too: the optimal plan's gradient on an am3 env matches central finite
    differences of its episode cost (the am3 rollout), the plan beats the PD there, and the MPC runs on it."""
    from agents.optimal import EpisodeProblem

    env = gym.make("FracVarOrderHarmonic-v0", scheme="am3", max_episode_steps=25)
    env.reset(seed=4)
    plant = plant_from_env(env)
    assert plant.scheme == "am3"
    prob = EpisodeProblem(plant, env.unwrapped.solver.get_state()[0])
    a = np.random.default_rng(1).uniform(-0.5, 0.5, plant.horizon)
    j, g = prob.value_and_grad(a)
    for i in (0, 7, 24):
        e = np.zeros_like(a)
        e[i] = 1e-6
        fd = (prob.cost(a + e) - prob.cost(a - e)) / 2e-6
        assert abs(fd - g[i]) <= 1e-6 * max(abs(fd), 1e-3), (i, fd, g[i])
    j_opt, _ = _episode(env, OptimalControl(env), 4)
    j_pd, _ = _episode(env, PDController(env, kp=1.0, kd=1.5), 4)
    j_mpc, _ = _episode(env, make_controller("mpc", env, horizon=20, max_iter=5), 4)
    assert j_opt < j_mpc < j_pd


# ---------------------------------------------------------------- harness and tables
def test_evaluate_takes_fopid_and_mpc():
    """``training.evaluate.evaluate`` takes a FOPID instance and the name "mpc"; each one's one-episode S_mean lies in
    (0.9, 1 + 1e-9]."""
    from training.evaluate import evaluate

    env = gym.make(FLAG)
    res = evaluate(FLAG, [("fopid", FOPIDController(env, gains=(0.8, 0.1, 1.9, 0.6, 1.0))), "mpc"], n_episodes=1,
                   out_dir=None, plot=False, progress=False, verbose=False)
    s = {r["controller"]: r["S_mean"] for r in res.summary}
    assert 0.9 < s["fopid"] <= 1.0 + 1e-9 and 0.9 < s["mpc"] <= 1.0 + 1e-9


def test_add_controllers_only_inserts_lines(tmp_path):
    """The table update keeps every existing byte (CRLF CSV included) and adds one line per new row."""
    import shutil
    from pathlib import Path
    from types import SimpleNamespace

    from training.add_controllers import update_tables

    src = Path(__file__).resolve().parents[2] / "docs" / "benchmark"
    env_id = "FracVarOrderImpulse-v0"
    for ext in (".csv", ".md"):
        shutil.copy(src / f"{env_id}{ext}", tmp_path / f"{env_id}{ext}")
    old = {ext: (tmp_path / f"{env_id}{ext}").read_bytes() for ext in (".csv", ".md")}
    rows = list(csv.DictReader((tmp_path / f"{env_id}.csv").read_text().splitlines()))
    summary = [{"controller": r["algo"], **{k: float(r[k]) for k in ("return_mean", "return_std", "S_mean", "S_std")}}
               for r in rows if r["algo"] in ("passive", "pd", "lqr", "optimal")]
    summary += [{"controller": "fopid", "return_mean": -0.5, "return_std": 0.1, "S_mean": 0.25, "S_std": 0.0},
                {"controller": "mpc", "return_mean": -0.4, "return_std": 0.1, "S_mean": 0.5, "S_std": 0.0}]
    for _ in range(2):  # a second run replaces its own rows, nothing else
        assert update_tables(tmp_path, env_id, SimpleNamespace(summary=summary), ("fopid", "mpc")) == 0.0
    for ext in (".csv", ".md"):
        new = (tmp_path / f"{env_id}{ext}").read_bytes()
        sep = b"\r\n" if ext == ".csv" else b"\n"
        old_lines = [ln for ln in old[ext].split(sep)  # (the offline section's "| mpc (expert) |" row stays)
                     if b"fopid" not in ln and not ln.startswith((b"mpc,", b"| mpc |"))]
        new_lines = new.split(sep)
        assert [ln for ln in new_lines if ln in old_lines] == old_lines
        added = [ln for ln in new_lines if ln not in old_lines]
        assert len(added) == 2 and all(b"fopid" in ln or b"mpc" in ln for ln in added)
    pd_summary = next(s for s in summary if s["controller"] == "pd")
    pd_summary["S_mean"] += 1e-6
    with pytest.raises(RuntimeError, match="pd S_mean"):
        update_tables(tmp_path, env_id, SimpleNamespace(summary=summary), ("fopid", "mpc"))


def test_mpc_horizon_measurement_runs_on_validation_seeds():
    """``benchmarks.mpc_horizon.measure`` returns one row per (H, k) in order, each with ms_mean > 0, 0 < iters <= k and
    S_mean <= 1 + 1e-9."""
    from benchmarks.mpc_horizon import measure

    rows = measure("FracVarOrderImpulse-v0", [(4, 1), (8, 2)], 1)
    assert [(r["H"], r["k"]) for r in rows] == [(4, 1), (8, 2)]
    assert all(r["ms_mean"] > 0 and 0 < r["iters"] <= r["k"] and r["S_mean"] <= 1 + 1e-9 for r in rows)


@pytest.mark.parametrize(("argv", "flag"), [(["--grid", "0x3"], "--grid"), (["--grid", "20"], "--grid"),
                                            (["--grid", "20x3", "--episodes", "0"], "--episodes")])
def test_mpc_horizon_refuses_bad_flags_before_any_work(argv, flag, capsys):
    """``benchmarks.mpc_horizon.main`` with a bad --grid or --episodes exits with code 2 and an ``argument FLAG:`` error
    naming the flag."""
    from benchmarks.mpc_horizon import main

    with pytest.raises(SystemExit) as exc:
        main(["--env", FLAG, *argv])
    assert exc.value.code == 2
    assert f"argument {flag}:" in capsys.readouterr().err
