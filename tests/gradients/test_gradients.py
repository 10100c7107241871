"""The plant's gradients (fracdamp_env.gradients: vjp, torch_plant) against central finite differences.

Every check is a directional derivative: for a random direction d of the inputs and a random cotangent w of
the outputs, <w, (f(s + eps d) - f(s - eps d)) / (2 eps)> must equal <VJP(w), d> to a relative 1e-6, at
random admissible states (reached by stepping random starts under random forces, so the memory is not empty),
for every named law and a constant order, in the state, the force and each parameter column.
"""

from __future__ import annotations

import numpy as np
import pytest
from _extras import need

import fracdamp_env as fe
from fracdamp_env.gradients.vjp import DIFFERENTIABLE, DIFFERENTIABLE_AM3, step_rows, step_vjp
from fracdamp_env.model.layout import NS, PHI0, QC, SP, C, K, L, M, Q

LAWS = ["viscoelastic", "viscous-viscoelastic", "viscoelastic-viscous", 0.3, 1.0]
EPS = 1e-6
EPS_P = 1e-5
TOL = 1e-6


def _solver(law, n=3, dt=0.05, seed=0, scheme="trapezoid", steps=7):
    rng = np.random.default_rng(seed)
    params = [fe.OscillatorParams(eta=e, omega_n=w) for e, w in zip(rng.uniform(0.05, 0.8, n),
                                                                    rng.uniform(1.5, 2.5, n), strict=True)]
    s = fe.BatchSolver(law, n, params, dt=dt, scheme=scheme)
    s.reset(rng.uniform(-0.3, 0.3, n), rng.uniform(-0.8, 0.8, n))
    for f in rng.uniform(-1.0, 1.0, (steps, n)):
        assert not s.step(f).any()
    return s, rng


def _diff_cols(ncols, scheme="trapezoid"):
    return [*(DIFFERENTIABLE_AM3 if scheme == "am3" else DIFFERENTIABLE), *range(PHI0 + 1, ncols)]


def _rel(a, b):
    return abs(a - b) / max(abs(a), abs(b), 1e-300)


@pytest.mark.parametrize(("scheme", "steps", "n"), [("trapezoid", 7, 3), ("trapezoid", 7, 8), ("am3", 7, 3),
                                                   ("am3", 0, 3), ("am3", 7, 8), ("am3", 0, 8)],
                         ids=["trapezoid", "trapezoid-batch-layout", "am3", "am3-from-reset", "am3-batch-layout",
                              "am3-batch-layout-from-reset"])
@pytest.mark.parametrize("law", LAWS, ids=[str(x) for x in LAWS])
def test_state_force_and_parameter_gradients_match_finite_differences(law, scheme, steps, n):
    """Both schemes; 3 rows take the row path, 8 the batch layout (kernel/vjp_block.py); for am3
    also the first interval after a reset (its first sub-step is trapezoidal, the second has n = 1: the branches
    of the two-step rule)."""
    s, rng = _solver(law, n=n, scheme=scheme, steps=steps)
    n, ncols = s.state.shape
    cols = _diff_cols(ncols, scheme)
    state = s.get_state()
    force = rng.uniform(-1.0, 1.0, n)
    w = np.zeros((n, ncols))
    w[:, cols] = rng.normal(size=(n, len(cols)))
    vjp = step_vjp(s, force, w)
    assert not vjp.status.any()

    def out(st=state, f=force, params=None):
        if params is not None:
            saved = s.params.copy()
            s.params[:] = params
        try:
            rows, status = step_rows(s, f, st)
        finally:
            if params is not None:
                s.params[:] = saved
        assert not status.any()
        return np.sum(w * np.nan_to_num(rows), axis=1)

    # the state: a direction in every differentiable column at once, scaled to the entries
    d = np.zeros((n, ncols))
    d[:, cols] = rng.normal(size=(n, len(cols))) * (np.abs(state[:, cols]) + 1e-3)
    if law == 1.0:  # q = 1 is the top of the admissible orders: a two-sided difference in Q would leave them
        d[:, Q] = 0.0
    fd = (out(st=state + EPS * d) - out(st=state - EPS * d)) / (2 * EPS)
    an = np.sum(vjp.state[:, cols] * d[:, cols], axis=1)
    for i in range(n):
        assert _rel(fd[i], an[i]) <= TOL, ("state", law, i, fd[i], an[i])
    # the force, a direction of unit size in every row (a component near 0 would leave only the differences' noise)
    df = rng.uniform(0.5, 1.5, n) * rng.choice([-1.0, 1.0], n)
    fd = (out(f=force + EPS * df) - out(f=force - EPS * df)) / (2 * EPS)
    for i in range(n):
        assert _rel(fd[i], vjp.force[i] * df[i]) <= TOL, ("force", law, i)
    # each parameter column the law depends on (L: the position laws; QC: a constant order)
    cols_p = [M, K, C] + ([L] if law in ("viscous-viscoelastic", "viscoelastic-viscous") else []) + (
        [QC] if isinstance(law, float) and law < 1.0 else [])
    for c in cols_p:
        dp = np.zeros_like(s.params)
        dp[:, c] = s.params[:, c]  # a relative step: the plant's order iteration is converged to 1e-13 in q,
        p0 = s.params.copy()        # so the differences use eps = 1e-5 (noise ~1e-8, truncation ~1e-10)
        fd = (out(params=p0 + EPS_P * dp) - out(params=p0 - EPS_P * dp)) / (2 * EPS_P)
        for i in range(n):
            assert _rel(fd[i], vjp.params[i, c] * dp[i, c]) <= TOL, ("param", c, law, i, fd[i], vjp.params[i, c])
    for c in {L, QC} - set(cols_p):  # the columns the law does not read have no gradient ...
        if c == QC and law == 1.0:  # ... but q_c = 1 is read: the top of the orders, one-sided, so NaN
            assert np.isnan(vjp.params[:, c]).all()
        else:
            assert np.all(vjp.params[:, c] == 0.0), c
    assert np.isnan(vjp.state[:, [0, 3, 4]]).all()  # T, XI, VI: not differentiated, said so
    if scheme == "am3":
        assert np.isnan(vjp.state[:, NS]).all() and np.all(vjp.state[:, SP] == 0.0)


@pytest.mark.parametrize("n", [3, 8], ids=["rows", "batch-layout"])
@pytest.mark.parametrize("law", ["viscoelastic", "viscoelastic-viscous", 0.3])
def test_am3_history_columns_one_at_a_time(law, n):
    """The columns only am3 reads (x_{n-1}, R_{n-1}, y_{n-2}, E_{n-1}, F_{n-1}, F_{n-2}) carry small gradients
    that a random direction over all columns would hide below 1e-6 of the total: each on its own, with a unit
    step of 1e-2 (the step is affine in them at a fixed order; measured differences <= 2.2e-8 relative)."""
    from fracdamp_env.model.layout import EP, FP, FPP, RP, XP, YPP

    s, rng = _solver(law, n=n, scheme="am3")
    n, ncols = s.state.shape
    state = s.get_state()
    force = rng.uniform(-1.0, 1.0, n)
    w = np.zeros((n, ncols))
    w[:, _diff_cols(ncols, "am3")] = rng.normal(size=(n, len(_diff_cols(ncols, "am3"))))
    vjp = step_vjp(s, force, w)
    for c in (XP, RP, YPP, EP, FP, FPP):
        d = np.zeros((n, ncols))
        d[:, c] = 1e-2
        fd = (np.sum(w * np.nan_to_num(step_rows(s, force, state + d)[0]), axis=1)
              - np.sum(w * np.nan_to_num(step_rows(s, force, state - d)[0]), axis=1)) / 2e-2
        assert np.all(vjp.state[:, c] != 0.0), c
        for i in range(n):
            assert _rel(fd[i], vjp.state[i, c]) <= TOL, (c, law, i, fd[i], vjp.state[i, c])


@pytest.mark.parametrize("scheme", ["trapezoid", "am3"])
@pytest.mark.parametrize("law", LAWS, ids=[str(x) for x in LAWS])
def test_batch_layout_agrees_with_the_row_path(law, scheme):
    """The batch-layout reverse (more than SMALL_BATCH rows) against the row path of the optimal control on the
    same rows: the same forward rows bit for bit, cotangents to rounding (its special functions are the
    vectorised ones; measured <= 1.9e-11 relative for the trapezoid, 5.6e-11 for am3, elementwise above 1e-12 of
    the largest)."""
    from fracdamp_env.gradients.vjp import _ROWS, vjp_arrays
    from fracdamp_env.kernel.rows import SMALL_BATCH

    s, rng = _solver(law, n=16, scheme=scheme)
    assert s.num > SMALL_BATCH
    n, ncols = s.state.shape
    cols = _diff_cols(ncols, scheme)
    state, force = s.get_state(), rng.uniform(-1.0, 1.0, n)
    w = np.zeros((n, ncols))
    w[:, cols] = rng.normal(size=(n, len(cols)))
    blk, after = vjp_arrays(s, state, force, w)
    row = [np.empty((n, ncols)), np.empty(n), np.empty((n, 5)), np.zeros(n, dtype=np.int64), np.empty((n, ncols))]
    rows_vjp = _ROWS[scheme][0]  # the row path of the scheme
    rows_vjp(state, s.params.copy(), s.law.code, force, s.substeps, s.h, s.nodes.u0, s.nodes.du, s.nodes.arrays, w,
             *row)
    np.testing.assert_array_equal(after, row[4])
    for got, ref in ((blk.state[:, cols], row[0][:, cols]), (blk.force, row[1]), (blk.params, row[2])):
        fin = np.isfinite(ref)
        assert np.array_equal(fin, np.isfinite(got))
        scale = 1e-12 * np.max(np.abs(ref[fin]))
        assert np.max(np.abs(got[fin] - ref[fin]) / (np.abs(ref[fin]) + scale)) <= 1e-10


def test_physical_parameter_gradients_follow_the_chain_rule():
    """d/d(eta, omega_n) through k = m omega^2, c = 2 eta m omega^1.5, against finite differences of the plant
    rebuilt from the perturbed OscillatorParams."""
    s, rng = _solver("viscoelastic", n=1)
    state = s.get_state()
    force = np.array([0.4])
    w = np.zeros_like(state)
    w[:, _diff_cols(state.shape[1])] = rng.normal(size=(1, len(_diff_cols(state.shape[1]))))
    phys = step_vjp(s, force, w).physical(s.params)
    p = s.params[0]
    m, wn = p[M], np.sqrt(p[K] / p[M])
    eta = p[C] / (2 * m * wn**1.5)
    for name, base in (("eta", eta), ("omega_n", wn), ("mass", m)):
        vals = []
        for sign in (1, -1):
            kw = {"eta": eta, "omega_n": wn, "mass": m}
            kw[name] = base * (1 + sign * EPS)
            s.set_params([fe.OscillatorParams(**kw)])
            vals.append(np.sum(w * np.nan_to_num(step_rows(s, force, state)[0])))
        fd = (vals[0] - vals[1]) / (2 * EPS * base)
        assert _rel(fd, phys[name][0]) <= TOL, (name, fd, phys[name][0])


def test_refusals_name_the_argument():
    """``step_vjp`` refuses a callable law ('law'), a cotangent of the wrong shape ('cotangent'), a NaN force ('force')
    and a string state (TypeError, 'state'), leaving the solver's state unchanged."""
    cal = fe.BatchSolver(lambda x, v: 0.6, 2)
    cal.reset(0.1, 0.0)
    with pytest.raises(ValueError, match="'law'"):
        step_vjp(cal, np.zeros(2), np.zeros_like(cal.state))
    s, _ = _solver("viscoelastic", n=2)
    before = s.get_state()
    with pytest.raises(ValueError, match="'cotangent'"):
        step_vjp(s, np.zeros(2), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="'force'"):
        step_vjp(s, np.full(2, np.nan), np.zeros_like(s.state))
    with pytest.raises(TypeError, match="'state'"):
        step_vjp(s, np.zeros(2), np.zeros_like(s.state), state="abc")
    np.testing.assert_array_equal(s.get_state(), before)  # nothing was stepped


@pytest.mark.parametrize("scheme", ["trapezoid", "am3"])
def test_torch_step_passes_gradcheck_and_trains_a_force_by_backpropagation(scheme):
    """For each scheme ``plant_step`` passes ``torch.autograd.gradcheck`` in state, force and params (eps 1e-6, atol
    1e-7, rtol 1e-5), and over 15 iterations of normalised gradient descent on a constant force the 10-interval sum of
    x^2 falls below 0.8 of its first value."""
    torch = need("torch", "train")
    from fracdamp_env.gradients.torch_plant import plant_step, split_state

    s, _ = _solver("viscoelastic", n=2, dt=0.02, scheme=scheme)
    z, consts = split_state(s)
    z = z.clone().requires_grad_(True)
    f = torch.tensor([0.3, -0.2], dtype=torch.float64, requires_grad=True)
    p = torch.from_numpy(s.params.copy()).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda z_, f_, p_: plant_step(s, z_, f_, p_, consts)[0], (z, f, p),
                                    eps=1e-6, atol=1e-7, rtol=1e-5)
    # a rollout of 10 intervals through the plant: gradient descent on a constant force lowers sum x^2
    u = torch.zeros(2, dtype=torch.float64, requires_grad=True)
    z0, c0 = split_state(s)
    losses = []
    for _ in range(15):
        zz, cc, loss = z0, c0, 0.0
        for _ in range(10):
            zz, cc = plant_step(s, zz, u, None, cc)
            loss = loss + (zz[:, 0] ** 2).sum()
        losses.append(float(loss))
        (g,) = torch.autograd.grad(loss, u)
        with torch.no_grad():
            u -= 0.5 * g / (g.abs().max() + 1e-12)
    assert losses[-1] < 0.8 * losses[0], losses


@pytest.mark.slow
def test_identify_recovers_the_flagship_plant_from_a_noisy_record():
    """The flagship's plant (viscoelastic, eta = 0.05, omega_n = 2) driven by a random force (a new value in
    [-1, 1] N every 0.05 s), x sampled every 0.01 s for 10 s with 1 mm Gaussian noise, 5 draws: eta within 2 %,
    omega_n within 0.5 % and the viscoelastic law chosen every time."""
    import time

    t0 = time.perf_counter()
    for seed in range(5):
        rng = np.random.default_rng(seed)
        f = np.repeat(rng.uniform(-1.0, 1.0, 200), 5)
        tr = fe.simulate("viscoelastic", eta=0.05, omega_n=2.0, x0=0.0, v0=0.0, t_final=10.0, dt=0.01, control=f)
        r = fe.identify(tr.x + rng.normal(0.0, 1e-3, tr.x.size), f, dt=0.01)
        assert r.law == "viscoelastic", (seed, r.candidates)
        assert abs(r.eta / 0.05 - 1.0) <= 0.02, (seed, r.eta)
        assert abs(r.omega_n / 2.0 - 1.0) <= 0.005, (seed, r.omega_n)
        assert 0.8e-3 <= r.rms <= 1.2e-3, r.rms  # the fit leaves the noise, not more
    print(f"identify: 5 draws in {time.perf_counter() - t0:.1f} s (compile included)")


def test_identify_refuses_bad_records():
    """``fe.identify`` refuses a force of the wrong length ('force'), an unknown law ('laws') and a NaN record ('x')
    with ValueErrors naming them."""
    with pytest.raises(ValueError, match="'force'"):
        fe.identify(np.zeros(11), np.zeros(5))
    with pytest.raises(ValueError, match="'laws'"):
        fe.identify(np.zeros(11), np.zeros(10), laws=("elastic",))
    with pytest.raises(ValueError, match="'x'"):
        fe.identify(np.full(11, np.nan), np.zeros(10))


def test_env_rollout_is_the_envs_step_and_its_gradient_is_exact():
    """The torch rollout reproduces the env's own rewards for the same actions, and the gradient of its return
    in a linear policy's gains matches central differences."""
    torch = need("torch", "train")
    import gymnasium as gym

    from fracdamp_env.gradients.torch_plant import env_rollout

    venv = gym.make_vec("FracVarOrderHarmonic-v0", num_envs=3, vectorization_mode="vector_entry_point")
    gains = torch.tensor([-0.8, -0.6], dtype=torch.float64, requires_grad=True)

    def policy(obs):
        return (obs[:, :2] @ gains).unsqueeze(1)

    ret, rec = env_rollout(venv, policy, 40, seed=7)
    # the env itself under the same actions gives the same rewards
    venv.reset(seed=7)
    for n in range(40):
        _, r, term, trunc, _ = venv.step(rec["a"][n].detach().numpy().astype(np.float32)[:, None])
        assert not (term.any() or trunc.any())
        np.testing.assert_allclose(r, rec["reward"][n].detach().numpy(), rtol=1e-6, atol=1e-9)
    (g,) = torch.autograd.grad(ret.sum(), gains)
    for i in range(2):
        vals = []
        for sign in (1, -1):
            with torch.no_grad():
                gk = gains.detach().clone()
                gk[i] += sign * 1e-5

                def pol(obs, gk=gk):
                    return (obs[:, :2] @ gk).unsqueeze(1)

                vals.append(float(env_rollout(venv, pol, 40, seed=7)[0].sum()))
        fd = (vals[0] - vals[1]) / 2e-5
        assert abs(fd - float(g[i])) <= 1e-6 * max(abs(fd), 1e-12), (i, fd, float(g[i]))
