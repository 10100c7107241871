"""Numerical checks of the core solver against exact solutions (issue: core solver)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import gamma, hyp1f1

from fracdamp_env import (
    LeftGuideError,
    NoConvergenceError,
    NonFiniteStateError,
    OrderRangeError,
    OscillatorParams,
    Solver,
    simulate,
)
from fracdamp_env.reference.exact import exact_constant_order, half_order_closed_form
from fracdamp_env.solver.memory import exact_kernel, make_nodes


def _order(errors: list[float]) -> float:
    return min(math.log2(a / b) for a, b in zip(errors, errors[1:], strict=False))


@pytest.mark.parametrize("q", [0.5, 0.88])
def test_convergence_order_against_exact(q):
    """Second order in h from t = 0 despite the v0 singularity (naive schemes give 2 - q)."""
    t = np.arange(0, 601, 25) * 0.01
    ref = half_order_closed_form(t) if q == 0.5 else exact_constant_order(t, q)[0]
    errs = []
    for sub in (1, 2, 4):
        tr = simulate(q, eta=0.5, substeps=sub, accuracy="fine")
        errs.append(np.max(np.abs(tr.x[::25] - ref)))
    assert _order(errs) >= 1.9, errs
    assert errs[-1] <= 1e-5


def test_half_order_closed_form_matches_talbot():
    """The q = 1/2 closed form at eta = 1 matches ``exact_constant_order`` to 1e-12 at 7 times in [0.05, 6] s."""
    t = np.linspace(0.05, 6, 7)
    assert np.max(np.abs(half_order_closed_form(t, eta=1.0) - exact_constant_order(t, 0.5, eta=1.0)[0])) < 1e-12


def _classical(t, m, k, c, x0, v0):
    """Textbook damped oscillator m x'' + c x' + k x = 0 (under- or over-damped)."""
    wn = math.sqrt(k / m)
    z = c / (2 * math.sqrt(k * m))
    if z < 1:
        wd = wn * math.sqrt(1 - z * z)
        return np.exp(-z * wn * t) * (x0 * np.cos(wd * t) + (v0 + z * wn * x0) / wd * np.sin(wd * t))
    s = wn * math.sqrt(z * z - 1)
    return np.exp(-z * wn * t) * (x0 * np.cosh(s * t) + (v0 + z * wn * x0) / s * np.sinh(s * t))


@pytest.mark.parametrize("eta", [0.05, 0.5, math.sqrt(math.pi)])
def test_integer_order_matches_classical_closed_form(eta):
    """At q = 1 ``simulate`` from (0.3, 1) matches the textbook damped oscillator's x to 1e-5 for each eta, and its D^1
    x equals v to 1e-14."""
    p = OscillatorParams(eta=eta)
    tr = simulate(1.0, eta=eta, x0=0.3, v0=1.0)
    ref = _classical(tr.t, p.mass, p.stiffness, p.damping, 0.3, 1.0)
    assert np.max(np.abs(tr.x - ref)) <= 1e-5
    assert np.allclose(tr.d[1:], tr.v[1:], atol=1e-14)  # D^1 x = x'


@pytest.mark.parametrize("law", ["viscoelastic", "viscous-viscoelastic", "viscoelastic-viscous", 0.3])
def test_fast_agrees_with_direct(law):
    """For each law the fast method at 1 substep matches the direct method to 5e-9 in x and q with accuracy="fine", and
    to 2e-7 in x with the default accuracy."""
    d = simulate(law, eta=0.5, method="direct")
    f = simulate(law, eta=0.5, substeps=1, accuracy="fine")
    g = simulate(law, eta=0.5, substeps=1)
    assert np.max(np.abs(f.x - d.x)) < 5e-9
    assert np.max(np.abs(g.x - d.x)) < 2e-7
    assert np.max(np.abs(f.q - d.q)) < 5e-9


def test_memory_kernel_accuracy():
    """The memory nodes' kernel (h = 0.0025, horizon 6 s) matches the exact kernel to 2e-6 relative at 500 lags in [h,
    6] for q = 0.05, 0.3, 0.5, 0.88, 0.99."""
    nodes = make_nodes(0.0025, 6.0)
    tau = np.geomspace(0.0025, 6.0, 500)
    for q in (0.05, 0.3, 0.5, 0.88, 0.99):
        rel = np.abs(nodes.kernel(tau, q) / exact_kernel(tau, q) - 1)
        assert rel.max() < 2e-6, (q, rel.max())


def _coefs_mpmath(q, h, u0, du):
    """(r, a, ab, gi, beta) of ``kernel.special.order_coefs_of`` at the binary value q, to 30 digits."""
    import mpmath as mp

    with mp.workdps(30):
        q, h, u0, du = mp.mpf(q), mp.mpf(h), mp.mpf(u0), mp.mpf(du)
        a = mp.sin(mp.pi * q) / mp.pi * du * mp.exp(q * u0)
        gi = 1 / mp.gamma(3 - q)
        return [float(v) for v in (mp.exp(q * du), a, a / mp.expm1(q * du), gi, h ** (1 - q) * gi)]


@pytest.mark.parametrize(
    "h,horizon,accuracy", [(0.0025, 6.0, "default"), (1e-6, 600.0, "fine"), (0.05, 1.0, "default")]
)
def test_order_coefficients_match_special_functions(h, horizon, accuracy):
    """The kernel's order-only coefficients (exp, expm1, sin(pi q), 1/Gamma(3-q), h^(1-q)) are
    within a few ulps of 30-digit references, relative, also where sin(pi q) vanishes."""
    from numba import njit

    from fracdamp_env.kernel.special import order_coefs_of

    @njit(error_model="numpy")
    def coefs(qpar, q):
        out = np.empty((5, q.size))
        for i in range(q.size):
            out[0, i], out[1, i], out[2, i], out[3, i], out[4, i] = order_coefs_of(qpar, q[i])
        return out

    nodes = make_nodes(h, horizon, accuracy)
    q = np.concatenate([np.random.default_rng(3).uniform(0, 1, 1500), np.linspace(1e-9, 1 - 1e-9, 500),
                        [1e-300, 1e-12, 0.5, 1 - 1e-12, 1 - 2**-53]])
    got = coefs(nodes.qpar, q)
    ref = np.array([_coefs_mpmath(qi, h, nodes.u0, nodes.du) for qi in q]).T
    # e^{q u0} and h^(1-q) = e^{(1-q) log h} have condition numbers |q u0| and |(1-q) log h|:
    # rounding their arguments alone moves them by that many ulps (as rounding q itself does).
    cond = np.array([np.zeros_like(q), np.abs(q * nodes.u0), np.abs(q * nodes.u0), np.zeros_like(q),
                     np.abs((1 - q) * math.log(h))])
    excess = np.max(np.abs(got - ref) / np.spacing(np.abs(ref)) - cond, axis=1)
    assert np.all(excess <= [3, 4, 6, 3, 8]), excess  # r, a, ab, gi, beta: ulps beyond the conditioning
    np.testing.assert_array_equal(coefs(nodes.qpar, np.array([1.0]))[:, 0], [1.0, 0.0, 0.0, 1.0, 1.0])
    # Independent references: scipy's gamma and numpy's power, at a few orders.
    for qi in (0.05, 0.5, 0.88, 0.99):
        r, a, ab, gi, beta = coefs(nodes.qpar, np.array([qi]))[:, 0]
        assert gi == pytest.approx(1 / gamma(3 - qi), rel=5e-15)
        assert beta == pytest.approx(h ** (1 - qi) / gamma(3 - qi), rel=5e-15)
        assert a / ab == pytest.approx(math.expm1(qi * nodes.du), rel=5e-15)


def _manufactured(law_fn, t):
    """Force that makes x = t^2 e^{-t} exact: F = m x'' + c D^{q(x,v)} x + k x."""
    p = OscillatorParams(eta=0.5)
    x = t * t * np.exp(-t)
    v = (2 * t - t * t) * np.exp(-t)
    a = (2 - 4 * t + t * t) * np.exp(-t)
    q = law_fn(x, v)
    dq = 2 * t ** (2 - q) * hyp1f1(3, 3 - q, -t) / gamma(3 - q)
    return p.mass * a + p.damping * dq + p.stiffness * x, x


@pytest.mark.parametrize(
    "law,fn",
    [
        ("viscoelastic", lambda x, v: 0.5 + 0.5 * np.tanh(np.abs(v))),
        ("viscous-viscoelastic", lambda x, v: 0.5 * (1 + x * x)),
    ],
)
@pytest.mark.parametrize("scheme", ["trapezoid", "am3"])
def test_manufactured_variable_order_solution(law, fn, scheme):
    """Second order with a force held over each step (its midpoint rule is second order; with am3
    the force jumps at every step boundary, which exercises the kink terms)."""
    errs = []
    for dt in (0.02, 0.01, 0.005, 0.0025):  # 0.0025 is the default internal step (dt 0.01, 4 sub-steps)
        n = int(round(4.0 / dt))
        f, _ = _manufactured(fn, dt * (np.arange(n) + 0.5))  # midpoint of each hold interval
        tr = simulate(law, eta=0.5, x0=0.0, v0=0.0, t_final=4.0, dt=dt, control=f, substeps=1, accuracy="fine",
                      scheme=scheme)
        _, xe = _manufactured(fn, tr.t)
        errs.append(np.max(np.abs(tr.x - xe)))
    assert _order(errs) >= 1.9, errs
    assert errs[-1] < 1e-5


@pytest.mark.parametrize("scheme", ["trapezoid", "am3"])
def test_python_callable_law_matches_builtin(scheme):
    """A Python callable of the viscoelastic law gives x and q within 1e-13 of the built-in "viscoelastic" under the
    same random force, for each scheme."""
    f = np.random.default_rng(3).uniform(-1, 1, 600)
    a = simulate("viscoelastic", eta=0.5, scheme=scheme, control=f)
    b = simulate(lambda x, v: 0.5 + 0.5 * math.tanh(abs(v)), eta=0.5, scheme=scheme, control=f)
    assert np.max(np.abs(a.x - b.x)) < 1e-13
    assert np.max(np.abs(a.q - b.q)) < 1e-13


@pytest.mark.parametrize("scheme", ["trapezoid", "am3"])
def test_order_is_implicit_in_state(scheme):
    """The order used at t_n is the law at the state of t_n (to the iteration tolerance)."""
    tr = simulate("viscoelastic", eta=0.5, scheme=scheme)
    assert np.max(np.abs(tr.q - (0.5 + 0.5 * np.tanh(np.abs(tr.v))))) < 1e-12
    tr = simulate("viscous-viscoelastic", eta=0.05, v0=0.5, scheme=scheme)
    assert np.max(np.abs(tr.q - 0.5 * (1 + tr.x**2))) < 1e-12


# ---------------------------------------------------------------- the am3 scheme
@pytest.mark.parametrize("q", [0.5, 0.88])
def test_am3_converges_with_order_3_minus_q_and_beats_the_trapezoid_at_half_the_steps(q):
    """Against the exact constant-order solution (v0 = 1, eta = 1): observed order at least 3 - q - 0.1
    (third order on smooth solutions; from t = 0 the t^(2-q) term that v0 puts into y limits it to
    3 - q), and at its default 2 steps per dt a smaller error than the trapezoid at its default 4."""
    t = np.arange(0, 601, 25) * 0.01
    ref = half_order_closed_form(t, eta=1.0) if q == 0.5 else exact_constant_order(t, q, eta=1.0)[0]
    errs = [np.max(np.abs(simulate(q, eta=1.0, substeps=n, accuracy="fine", scheme="am3").x[::25] - ref))
            for n in (1, 2, 4)]
    assert _order(errs) >= 3.0 - q - 0.1, errs
    trap = np.max(np.abs(simulate(q, eta=1.0).x[::25] - ref))
    am3 = np.max(np.abs(simulate(q, eta=1.0, scheme="am3").x[::25] - ref))
    assert am3 < trap and am3 <= 1e-5, (am3, trap)


@pytest.mark.parametrize("law", [0.5, "viscoelastic"])
def test_am3_with_a_jumping_force_matches_the_direct_reference(law):
    """A new random force every dt puts kinks into y' at every step boundary; am3 removes them exactly
    and stays within 1e-5 of the Richardson-extrapolated direct method. At constant order it is also
    below the trapezoid; with the viscoelastic law the force jump also kinks q(t) (through v), which
    am3 does not remove, and the two schemes are comparable (2.2e-6 against 1.7e-6 here)."""
    f = np.random.default_rng(1).uniform(-1, 1, 300)
    kw = dict(eta=1.0, t_final=3.0, control=f)
    r8 = simulate(law, method="direct", substeps=8, **kw).x
    r16 = simulate(law, method="direct", substeps=16, **kw).x
    ref = (4.0 * r16 - r8) / 3.0
    am3 = np.max(np.abs(simulate(law, scheme="am3", **kw).x - ref))
    trap = np.max(np.abs(simulate(law, **kw).x - ref))
    assert am3 <= 1e-5, (am3, trap)
    if law == 0.5:
        assert am3 < trap, (am3, trap)


def test_bad_scheme_names_the_argument():
    """``Solver(..., scheme="rk4")`` raises a ValueError naming 'scheme'."""
    with pytest.raises(ValueError, match="'scheme'"):
        Solver("viscoelastic", scheme="rk4")


# ---------------------------------------------------------------- order laws
def test_law_values_and_ranges():
    """The viscoelastic law is 0.5 at rest, 0.8807970779778823 at v = 1 (to 1e-15) and in [0.5, 1] for |v| <= 50; the
    position laws take their known values and ranges on the guide, and ``checked`` raises LeftGuideError at or beyond
    its end; a constant law is constant."""
    from fracdamp_env import make_law

    ve = make_law("viscoelastic")
    assert ve(0.0, 0.0) == 0.5
    assert ve(0.0, 1.0) == pytest.approx(0.8807970779778823, abs=1e-15)  # paper eq. 5.1.6
    v = np.linspace(-50, 50, 1001)
    qs = np.array([ve(0.0, vi) for vi in v])
    assert qs.min() >= 0.5 and qs.max() <= 1.0
    vve = make_law("viscous-viscoelastic", guide_length=2.0)
    assert vve(0.0, 3.0) == 0.5 and vve(2.0, 0.0) == 1.0 and vve(1.0, 0.0) == 0.625
    vev = make_law("viscoelastic-viscous", guide_length=2.0)
    assert vev(0.0, 0.0) == 0.5 and vev(1.0, 0.0) == 0.375
    xs = np.linspace(-1.999, 1.999, 101)
    assert all(0.5 <= vve.checked(x, 0.0) <= 1 for x in xs)
    assert all(0 < vev.checked(x, 0.0) <= 0.5 for x in xs)
    with pytest.raises(LeftGuideError, match="guide"):
        vve.checked(2.01, 0.0)
    with pytest.raises(LeftGuideError):
        vev.checked(2.0, 0.0)  # q = 0 is not a fractional order: off the guide
    assert make_law(0.7)(5.0, 5.0) == 0.7


def test_leaving_the_guide_raises_and_keeps_state():
    """``simulate`` of viscoelastic-viscous from v0 = 3 raises LeftGuideError ("left its guide"); a Solver stepping it
    raises with the state of before the failed step and |x| < 1."""
    with pytest.raises(LeftGuideError, match="left its guide"):
        simulate("viscoelastic-viscous", eta=0.05, v0=3.0)
    s = Solver("viscoelastic-viscous", OscillatorParams(eta=0.05))
    s.reset(0.0, 3.0)
    before = None
    with pytest.raises(LeftGuideError):
        for _ in range(1000):
            before = s.get_state()
            s.step(0.0)
    assert np.array_equal(s.get_state(), before)
    assert abs(s.x) < 1.0


def test_state_roundtrip_and_copy():
    """After ``set_state`` of a snapshot the solver, and a ``copy()`` taken at the snapshot, retrace the same 50 x
    values exactly."""
    s = Solver("viscoelastic")
    s.reset(0.2, -0.5)
    for _ in range(50):
        s.step(0.3)
    snap, twin = s.get_state(), s.copy()
    xs = []
    for _ in range(50):
        s.step(-0.2)
        xs.append(s.x)
    s.set_state(snap)
    for i in range(50):
        s.step(-0.2)
        twin.step(-0.2)
        assert s.x == xs[i] == twin.x


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kwargs,name",
    [
        ({"mass": 0.0}, "mass"),
        ({"mass": -1.0}, "mass"),
        ({"omega_n": 0.0}, "omega_n"),
        ({"omega_n": -2.0}, "omega_n"),
        ({"eta": -0.1}, "eta"),
        ({"dt": 0.0}, "dt"),
        ({"dt": -0.01}, "dt"),
        ({"t_final": 0.001}, "t_final"),
        ({"x0": math.nan}, "x0"),
        ({"v0": math.inf}, "v0"),
        ({"control": np.r_[np.zeros(599), np.nan]}, "control"),
        ({"control": lambda t, x, v, q: math.inf}, "control"),
    ],
)
def test_bad_input_names_argument_and_value(kwargs, name):
    """``simulate`` with each bad parameter, start or control raises a ValueError naming the argument and (except for
    control) the value's repr."""
    with pytest.raises(ValueError) as exc:
        simulate("viscoelastic", **kwargs)
    msg = str(exc.value)
    assert f"'{name}'" in msg
    if name != "control":
        assert repr(float(next(iter(kwargs.values())))) in msg


def test_law_out_of_range_raises_value_error():
    """A callable law above 1 raises OrderRangeError (a ValueError) naming 'law'; the constant laws 1.5 and 0.0 and an
    unknown name raise ValueErrors naming 'law' (and the value)."""
    with pytest.raises(OrderRangeError, match="'law'") as exc:
        simulate(lambda x, v: 1.0 + abs(v), eta=0.5)
    assert isinstance(exc.value, ValueError)
    with pytest.raises(ValueError, match="'law'.*1.5"):
        simulate(1.5)
    with pytest.raises(ValueError, match="'law'.*0.0"):
        simulate(0.0)
    with pytest.raises(ValueError, match="'law'"):
        simulate("bogus")


def test_each_failed_step_raises_its_own_error():
    """A state that overflows raises NonFiniteStateError, an order iteration without a fixed point
    NoConvergenceError (they were both OrderRangeError itself, with nothing to tell them apart): both
    subclass OrderRangeError, so an ``except OrderRangeError`` still catches them, and neither is the other
    or a LeftGuideError. The solver keeps its state; the direct method raises the same errors."""
    for cls in (NonFiniteStateError, NoConvergenceError):
        assert issubclass(cls, OrderRangeError) and issubclass(cls, ValueError)
        assert not issubclass(cls, LeftGuideError)
    assert not issubclass(NonFiniteStateError, NoConvergenceError)
    assert not issubclass(NoConvergenceError, NonFiniteStateError)

    s = Solver(0.5)
    s.reset(1e307, 1e307)  # finite, but k x + c D^q x overflows within two steps
    with pytest.raises(NonFiniteStateError, match="non-finite") as exc:
        for _ in range(3):
            snap = s.get_state()
            s.step(0.0)
    assert not isinstance(exc.value, NoConvergenceError)
    assert np.array_equal(s.get_state(), snap)

    # A law that jumps between 0.3 and 0.9 at a velocity the step straddles: from the start (q = 0.9) the
    # step's v1 is above the threshold at q1 = 0.3 and below it at q1 = 0.9, so q1 = q(x1(q1), v1(q1)) has no
    # solution. v1 at each q1 from the same start, by laws that take it and keep it:
    h = 0.0025
    v1 = {}
    for q1, v_jump in ((0.3, 0.5), (0.9, 0.45)):
        s = Solver(lambda x, v, v_jump=v_jump: 0.9 if v >= v_jump else 0.3, dt=h, substeps=1)
        s.reset(0.1, 0.5)
        s.step(0.0)
        assert s.q == pytest.approx(q1, abs=1e-12)
        v1[q1] = s.v
    thr = 0.5 * (v1[0.3] + v1[0.9])
    assert v1[0.9] < thr < v1[0.3] < 0.5

    def jump(x, v):
        return 0.9 if v > thr else 0.3  # 0.9 at the start (v0 = 0.5)

    s = Solver(jump, dt=h, substeps=1)
    s.reset(0.1, 0.5)
    snap = s.get_state()
    with pytest.raises(NoConvergenceError, match="did not converge") as exc:
        s.step(0.0)
    assert not isinstance(exc.value, NonFiniteStateError)
    assert np.array_equal(s.get_state(), snap)
    with pytest.raises(OrderRangeError):  # what callers wrote before the split still catches it
        s.step(0.0)
    with pytest.raises(NoConvergenceError, match="did not converge"):
        simulate(jump, x0=0.1, v0=0.5, dt=h, t_final=0.01, substeps=1, method="direct")
    with pytest.raises(NonFiniteStateError, match="non-finite"), np.errstate(over="ignore", invalid="ignore"):
        simulate(0.5, x0=1.7e308, v0=0.0, t_final=0.05, method="direct")  # k x0 overflows in the first steps


def test_bad_force_leaves_state_untouched():
    """A NaN force raises a ValueError naming 'force' and leaves the solver's state unchanged."""
    s = Solver(0.5)
    s.reset(0.1, 0.2)
    s.step(0.5)
    snap = s.get_state()
    with pytest.raises(ValueError, match="'force'"):
        s.step(math.nan)
    assert np.array_equal(snap, s.get_state())


def test_exact_reference_at_long_times_with_light_damping():
    """Talbot alone misses the poles near +-i omega_n at large t; the pole-subtracted inversion must not."""
    tr = simulate(0.1, eta=0.5, t_final=20.0, substeps=16, accuracy="fine")  # converged further than default
    t = np.array([10.0, 15.0, 20.0])
    x, v = exact_constant_order(t, 0.1, eta=0.5)
    idx = np.round(t / 0.01).astype(int)
    assert np.max(np.abs(tr.x[idx] - x)) < 1e-5
    assert np.max(np.abs(tr.v[idx] - v)) < 1e-4
    assert abs(x[-1] - 0.011565928) < 1e-8  # value confirmed with the 90-digit series of the paper module


def test_secant_interpolation_of_the_step_is_at_rounding_level():
    """The last secant correction (<= INTERP_DQ) is applied by interpolating two solves of the step
    in q (secant_state); it agrees with a new solve at that order to ~1e-15, for both schemes."""
    from fracdamp_env import BatchSolver
    from fracdamp_env.kernel import am3, trapezoid
    from fracdamp_env.kernel.iteration import INTERP_DQ, secant_state
    from fracdamp_env.kernel.special import order_coefs
    from fracdamp_env.model.layout import Q

    for scheme in ("trapezoid", "am3"):
        s = BatchSolver("viscoelastic", 1, scheme=scheme)
        s.reset(0.2, 0.7)
        for f in np.random.default_rng(0).uniform(-1, 1, 30):
            s.step(f)
        row = s.state[0].copy()
        p = s.params[0]
        nd = s.nodes
        f = 0.3
        scheme_mod = am3 if scheme == "am3" else trapezoid
        gi0 = order_coefs(*nd.qpar, row[Q])[3]
        ctx, _, _ = scheme_mod.begin(row, p, f, s.h, nd.arrays, gi0, True)

        def solve(q, ctx=ctx, scheme_mod=scheme_mod):
            return np.array(scheme_mod.solve(ctx, q))
        qa = float(row[Q])
        qb = qa + 1e-6
        qc = qb + INTERP_DQ
        a, b, c = solve(qa), solve(qb), solve(qc)
        interp = np.array(secant_state(qc, qb, qa, *b, *a))
        np.testing.assert_allclose(interp, c, rtol=1e-14, atol=1e-17)
        assert np.max(np.abs(b - c)) > 1e-12  # the correction itself is far above that level


# ---------------------------------------------------------------------------- batch kernel
def _mixed_batch(law, n, seed, scheme="trapezoid"):
    """A BatchSolver of n rows with spread initial states, masses and forces."""
    from fracdamp_env import BatchSolver

    rng = np.random.default_rng(seed)
    params = [OscillatorParams(mass=float(m), eta=0.5) for m in rng.uniform(0.5, 2.0, n)]
    s = BatchSolver(law, n, params, scheme=scheme)
    x0, v0 = rng.uniform(-0.6, 0.6, n), rng.uniform(-2.0, 2.0, n)
    assert not s.reset(x0, v0).any()
    forces = rng.uniform(-2.0, 2.0, (30, n))
    return s, params, x0, v0, forces


@pytest.mark.parametrize("scheme", ["trapezoid", "am3"])
@pytest.mark.parametrize("law", ["viscoelastic", "viscous-viscoelastic", "viscoelastic-viscous", 0.37])
def test_batch_row_does_not_depend_on_its_neighbours_or_position(law, scheme):
    """A row stepped in a batch (vectorised loops), in a permuted batch, alone (the scalar path of
    small blocks), or through the row-major wrapper ends bit-identical; for am3 that wrapper is
    ``scalar_rows_am3``, the row-by-row path, so the batch loops equal it bit for bit (and likewise
    ``scalar_rows_trapezoid`` for the trapezoid)."""
    from fracdamp_env import BatchSolver
    from fracdamp_env.kernel.rows import scalar_rows_am3, scalar_rows_trapezoid

    n = 37  # not a multiple of the SIMD width: rows fall in vector bodies and remainders
    s, params, x0, v0, forces = _mixed_batch(law, n, 5, scheme)
    perm = np.random.default_rng(6).permutation(n)
    sp = BatchSolver(law, n, [params[i] for i in perm], scheme=scheme)
    sp.reset(x0[perm], v0[perm])
    rowmajor = s.get_state()
    pr = s.params.copy()
    nd = s.nodes
    st = np.zeros(n, np.int64)
    for f in forces:
        assert not s.step(f).any()
        assert not sp.step(f[perm]).any()
        (scalar_rows_am3 if scheme == "am3" else scalar_rows_trapezoid)(rowmajor, pr, f, s.law.code, s.substeps, s.h,
                                                             nd.arrays, st)
        assert not st.any()
    np.testing.assert_array_equal(sp.state, s.state[perm])
    np.testing.assert_array_equal(rowmajor, s.state)
    for i in (0, 5, 36):
        one = BatchSolver(law, 1, [params[i]], scheme=scheme)
        one.reset(x0[i], v0[i])
        for f in forces:
            one.step(f[i : i + 1])
        np.testing.assert_array_equal(one.state[0], s.state[i])


@pytest.mark.parametrize("scheme", ["trapezoid", "am3"])
def test_failed_batch_row_is_restored_while_the_others_advance(scheme):
    """A row that leaves its guide keeps its state from before the step, reports LEFT_GUIDE, and
    the other rows advance exactly as in a batch without it."""
    from fracdamp_env import BatchSolver
    from fracdamp_env.model.layout import LEFT_GUIDE

    law = "viscoelastic-viscous"  # guide half-length 1 m by default
    s = BatchSolver(law, 9, scheme=scheme)
    x0 = np.linspace(-0.5, 0.5, 9)
    v0 = np.full(9, 0.3)
    x0[4], v0[4] = 0.999, 5.0  # about to leave the guide
    s.reset(x0, v0)
    keep = np.delete(np.arange(9), 4)
    ref = BatchSolver(law, 8, scheme=scheme)
    ref.reset(x0[keep], v0[keep])
    before = s.get_state()
    status = s.step(np.zeros(9)).copy()
    ref_status = ref.step(np.zeros(8))
    assert status[4] == LEFT_GUIDE and not np.delete(status, 4).any() and not ref_status.any()
    np.testing.assert_array_equal(s.state[4], before[4])
    np.testing.assert_array_equal(s.state[keep], ref.state)
    assert np.all(s.t[keep] == pytest.approx(s.dt))
