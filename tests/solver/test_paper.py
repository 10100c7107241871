"""The seed paper's frozen-order method (fracdamp_env.paper.method): its printed numbers, its series, and
the damped-frequency measurements of section 6 (ii)."""

import math

import numpy as np
import pytest

from fracdamp_env import LeftGuideError, exact_constant_order, simulate
from fracdamp_env.paper.free_response import equivalent_linearisation, measure_free_response
from fracdamp_env.paper.method import (
    PAPER_ETAS,
    constant_order_response,
    constant_order_series,
    frozen_order,
    successive_iteration,
)
from fracdamp_env.reference.exact import complex_pole


def rounds_to(value, printed: str) -> bool:
    """True when ``value`` rounded to the decimals of ``printed`` gives ``printed``."""
    decimals = len(printed.split(".")[1])
    return f"{value:.{decimals}f}" == printed


# ------------------------------------------------------------------ printed numbers, case 1
@pytest.fixture(scope="module")
def case1():
    return successive_iteration(1, eta=0.5, t_final=0.05)


def truncates_to(value, printed: str) -> bool:
    """True when ``value`` cut (not rounded) to the decimals of ``printed`` gives ``printed``."""
    decimals = len(printed.split(".")[1])
    return f"{math.floor(value * 10**decimals) / 10**decimals:.{decimals}f}" == printed


def test_case1_initial_order_eq_5_1_6(case1):
    """Case 1's q(0) cut to 4 decimals is eq. (5.1.6)'s printed 0.8807, rounds to 0.880797, and 2 - q(0) rounds to
    1.1192."""
    # q(0) = 0.5 + 0.5 tanh(1) = 0.8807970...: eq. (5.1.6) prints it cut to 0.8807 (rounding
    # gives 0.8808); eqs. (5.1.7)-(5.1.8) use 2 - q = 1.1192 and "q = 0.880797".
    assert truncates_to(case1.q[0], "0.8807")
    assert rounds_to(case1.q[0], "0.880797")
    assert rounds_to(2 - case1.q[0], "1.1192")


def test_case1_first_step_printed_values(case1):
    """Case 1's first-step x, v and q round to the printed 0.0099267, 0.984444 and 0.877492."""
    assert rounds_to(case1.x[1], "0.0099267")
    assert rounds_to(case1.v[1], "0.984444")
    assert rounds_to(case1.q[1], "0.877492")


def test_case1_truncated_paper_series_gives_the_same_digits():
    """Case 1 with only the paper's 4 iterates (n_terms=4) rounds to the same printed first-step x, v and q."""
    # The paper sums the iterates x_0..x_3 (eq. 5.1.8); at t = 0.01 that is enough.
    tr = successive_iteration(1, eta=0.5, t_final=0.02, n_terms=4)
    assert rounds_to(tr.x[1], "0.0099267")
    assert rounds_to(tr.v[1], "0.984444")
    assert rounds_to(tr.q[1], "0.877492")


# ------------------------------------------------------------------ printed numbers, case 2
def test_case2_true_series_value_eq_5_2_8():
    """Case 2's x(0.01) by the 4-iterate series, the full series and the method all round to 0.0099908 (not the printed
    0.0100078), and the method's lies below t/m = 0.01."""
    x4, _ = constant_order_series(0.01, 0.5, eta=0.5, n_iterates=4)  # eq. (5.2.8) as printed
    x_full, _ = constant_order_series(0.01, 0.5, eta=0.5)
    tr = successive_iteration(2, eta=0.5, t_final=0.02)
    assert rounds_to(x4, "0.0099908")
    assert rounds_to(x_full, "0.0099908")
    assert rounds_to(tr.x[1], "0.0099908")
    assert not rounds_to(tr.x[1], "0.0100078")
    # Any c >= 0 makes x(t) < t/m near 0: the leading correction -c t^(3-q)/Gamma(4-q) is negative.
    assert tr.x[1] < 0.01


def test_case2_printed_value_is_the_series_with_the_damping_sign_flipped():
    """The 4-iterate series with the damping sign flipped rounds to the printed 0.0100078, and (1 + x^2)/2 of it to the
    paper's next order 0.50005."""
    # The slip: + c/m D^{-1.5} x instead of - c/m D^{-1.5} x in eq. (5.2.7).
    x_flip, _ = constant_order_series(0.01, 0.5, eta=0.5, n_iterates=4, damping_sign=-1.0)
    assert rounds_to(x_flip, "0.0100078")
    # ... and the paper's next order, q = 0.50005, follows from it (and also from the true value).
    assert f"{(1 + x_flip**2) / 2:.5f}" == "0.50005"


@pytest.mark.parametrize(
    "label, kwargs",
    [
        ("order 1", dict(q=1.0)),
        ("order 0.88", dict(q=0.8807970779778824)),
        ("no 1/m is moot at m = 1", dict(mass=1.0)),
        ("c = 2 eta omega_n", dict(eta=0.5 / math.sqrt(2.0))),
        ("no spring", dict(omega_n=1e-9)),
    ],
)
def test_case2_other_slips_do_not_give_the_printed_value(label, kwargs):
    """No other candidate slip (order 1 or 0.88, m = 1, c = 2 eta omega_n, no spring) gives a 4-iterate value that
    rounds to the printed 0.0100078."""
    args = dict(q=0.5, eta=0.5, omega_n=2.0, mass=1.0)
    args.update(kwargs)
    q = args.pop("q")
    x, _ = constant_order_series(0.01, q, n_iterates=4, **args)
    assert not rounds_to(x, "0.0100078"), label


# ------------------------------------------------------------------ series vs exact evaluation
@pytest.mark.parametrize("eta", PAPER_ETAS)
@pytest.mark.parametrize("q", [0.5, 0.8807970779778824, 0.97])
def test_double_precision_series_agrees_with_exact_where_it_converges(eta, q):
    """Where no term of the series (5.1.11) exceeds 1 in size, its double-precision sum at t = 0.01, 0.1, 0.5, 1 agrees
    with ``constant_order_response`` to 1e-12, for each paper eta and q = 0.5, 0.88, 0.97."""
    a, b = 2 * eta * 2.0**1.5, 4.0
    for t in (0.01, 0.1, 0.5, 1.0):
        # naive double-precision sum of the (r, j) series (5.1.11)
        terms = []
        for r in range(40):
            for j in range(60):
                p = 2 * r + 1 + (2 - q) * j
                mag = math.exp(p * math.log(t) - math.lgamma(p + 1))
                terms.append((-b) ** r * (-a) ** j * math.comb(j + r, r) * mag)
        terms = np.array(terms)
        if np.max(np.abs(terms)) > 1.0:  # cancellation would cost digits: not "converges in double"
            continue
        x_double = float(np.sum(terms))
        x_exact, _ = constant_order_response(t, q, eta=eta)
        assert abs(x_double - x_exact) < 1e-12


@pytest.mark.parametrize("eta", PAPER_ETAS)
def test_mpmath_series_agrees_with_exact_at_large_t(eta):
    """At t = 6 the series' x and v agree with ``constant_order_response`` to 1e-11 for q = 0.5, 0.88 and each paper
    eta."""
    # At eta = sqrt(pi), t = 6 the series' terms reach ~1e23: double precision would give noise.
    for q in (0.5, 0.88):
        xs, vs = constant_order_series(6.0, q, eta=eta)
        xe, ve = constant_order_response(6.0, q, eta=eta)
        assert abs(xs - xe) < 1e-11 and abs(vs - ve) < 1e-11


def test_exact_response_agrees_with_talbot_reference():
    """``constant_order_response`` agrees with ``exact_constant_order`` in x and v to 1e-10 at t = 0.01, 0.7, 3, 6 for
    eta = 0.05, 1 and q = 0.3, 0.75, 0.99."""
    ts = np.array([0.01, 0.7, 3.0, 6.0])
    for eta in (0.05, 1.0):
        for q in (0.3, 0.75, 0.99):
            xr, vr = exact_constant_order(ts, q, eta=eta)
            for i, t in enumerate(ts):
                x, v = constant_order_response(float(t), q, eta=eta)
                assert abs(x - xr[i]) < 1e-10 and abs(v - vr[i]) < 1e-10


def test_exact_response_q1_is_classical():
    """At q = 1, x(2 s) is the classical under-, critically or over-damped response from v0 = 1 (zeta = eta sqrt(2)) to
    1e-14."""
    for eta in (0.05, 0.5, 1.0 / math.sqrt(2.0), 1.0):
        zeta = eta * math.sqrt(2.0)  # c/(2 m omega_n) = eta sqrt(omega_n)
        x, _ = constant_order_response(2.0, 1.0, eta=eta)
        if zeta < 1:
            wd = 2 * math.sqrt(1 - zeta**2)
            ref = math.exp(-zeta * 2 * 2.0) * math.sin(wd * 2.0) / wd
        elif zeta == 1:
            ref = 2.0 * math.exp(-4.0)
        else:
            w = 2 * math.sqrt(zeta**2 - 1)
            ref = math.exp(-zeta * 4.0) * math.sinh(w * 2.0) / w
        assert x == pytest.approx(ref, abs=1e-14)


# ------------------------------------------------------------------ the method itself
def test_frozen_order_with_constant_law_is_the_exact_solution():
    """``frozen_order`` with the constant order 0.7 gives ``exact_constant_order``'s x and v to 1e-10 at its 0.5 s
    steps."""
    tr = frozen_order(0.7, eta=0.5, t_final=3.0, dt=0.5)
    xr, vr = exact_constant_order(tr.t, 0.7, eta=0.5)
    np.testing.assert_allclose(tr.x, xr, atol=1e-10)
    np.testing.assert_allclose(tr.v, vr, atol=1e-10)


def test_case2_is_impulse_response_scaled_by_one_over_m():
    """Case 2's x(0.01) with m = 2 is the constant-order response from v0 = 0.5, and with m = 1 twice that, to 1e-12
    relative."""
    tr1 = successive_iteration(2, eta=0.5, t_final=1.0, mass=1.0)
    tr2 = successive_iteration(2, eta=0.5, t_final=1.0, mass=2.0, omega_n=2.0)
    x, _ = constant_order_response(0.01, 0.5, eta=0.5, v0=0.5)
    assert tr2.x[1] == pytest.approx(x, rel=1e-12)
    assert tr1.x[1] == pytest.approx(2 * x, rel=1e-12)


def test_trajectory_fields():
    """A case-1 trajectory to 0.1 s has t, x, v, q, u, d of shape (11,), u 0 but a NaN last entry, d all NaN, and starts
    at x = 0, v = 1."""
    tr = successive_iteration(1, eta=1.0, t_final=0.1)
    assert tr.t.shape == tr.x.shape == tr.v.shape == tr.q.shape == tr.u.shape == tr.d.shape == (11,)
    assert np.all(tr.u[:-1] == 0) and np.isnan(tr.u[-1]) and np.all(np.isnan(tr.d))
    assert tr.x[0] == 0 and tr.v[0] == 1


def test_frozen_order_and_memory_model_agree_for_a_constant_order():
    """At the constant order 0.5 the frozen-order method and ``simulate`` agree in x to 1e-5 over 6 s."""
    # With a constant order nothing is frozen: both are the same constant-order solution.
    fro = frozen_order(0.5, eta=0.5, t_final=6.0)
    mem = simulate(0.5, eta=0.5, x0=0.0, v0=1.0, t_final=6.0, dt=0.01)
    assert np.max(np.abs(fro.x - mem.x)) < 1e-5


def test_case1_models_part_as_soon_as_the_order_moves():
    """For case 1 the frozen-order method and ``simulate`` agree to 1e-7 after the first step and differ by between 3e-4
    and 3e-3 at t = 0.1 s."""
    # Same first step (same q(0)); by t = 0.1 s q has fallen to ~0.84 and the frozen method has
    # re-solved the whole history with it: the two differ by ~7e-4 already.
    fro = successive_iteration(1, eta=0.5, t_final=0.1)
    mem = simulate("viscoelastic", eta=0.5, x0=0.0, v0=1.0, t_final=0.1, dt=0.01)
    assert abs(fro.x[1] - mem.x[1]) < 1e-7
    assert 3e-4 < abs(fro.x[-1] - mem.x[-1]) < 3e-3


@pytest.mark.parametrize(
    "kwargs, exc",
    [
        (dict(case=3, eta=0.5), ValueError),
        (dict(case=True, eta=0.5), ValueError),
        (dict(case=1, eta=-0.1), ValueError),
        (dict(case=1, eta="a"), TypeError),
        (dict(case=1, eta=0.5, dt=0.0), ValueError),
        (dict(case=1, eta=0.5, t_final=0.015), ValueError),
        (dict(case=1, eta=0.5, mass=0.0), ValueError),
        (dict(case=1, eta=0.5, n_terms=0), ValueError),
    ],
)
def test_argument_validation(kwargs, exc):
    """``successive_iteration`` with an unknown or bool case, a negative or string eta, zero dt or mass, a too short
    t_final or n_terms = 0 raises the given ValueError/TypeError."""
    with pytest.raises(exc):
        successive_iteration(**kwargs)


def test_series_validation():
    """``constant_order_series`` refuses q = 1.5 naming 'q', and ``constant_order_response`` a negative t naming 't'."""
    with pytest.raises(ValueError, match="'q'"):
        constant_order_series(0.1, 1.5, eta=0.5)
    with pytest.raises(ValueError, match="'t'"):
        constant_order_response(-1.0, 0.5, eta=0.5)


def test_position_law_leaving_guide_raises():
    """``frozen_order`` of the viscous-viscoelastic law with eta = 0 and v0 = 5 raises ``LeftGuideError``."""
    with pytest.raises(LeftGuideError):
        frozen_order("viscous-viscoelastic", eta=0.0, v0=5.0, t_final=2.0)


# ------------------------------------------------------------------ damped frequency, section 6 (ii)
@pytest.mark.parametrize("eta", [0.0, 0.05, 0.5])
def test_equivalent_linearisation_q1_is_classical(eta):
    """At q = 1 the equivalent linearisation gives the classical omega_d = 2 sqrt(1 - zeta^2) and sigma = 2 zeta (zeta =
    eta sqrt(2)) to 1e-12."""
    zeta = eta * math.sqrt(2.0)
    wd, sigma = equivalent_linearisation(1.0, eta=eta)
    assert wd == pytest.approx(2.0 * math.sqrt(1 - zeta**2), rel=1e-12)
    assert sigma == pytest.approx(zeta * 2.0, rel=1e-12)


def test_equivalent_linearisation_omega_n_1_gives_paper_formula():
    """At omega_n = 1, q = 1, eta = 0.5 it gives omega_d = sqrt(0.75) and sigma = 0.5 to 1e-12, and None at eta =
    1.2."""
    # With omega_n = 1 the paper's c = 2 eta omega_n^(3/2) is the classical 2 eta omega_n at q = 1.
    wd, sigma = equivalent_linearisation(1.0, eta=0.5, omega_n=1.0)
    assert wd == pytest.approx(math.sqrt(1 - 0.25), rel=1e-12)
    assert sigma == pytest.approx(0.5, rel=1e-12)
    assert equivalent_linearisation(1.0, eta=1.2, omega_n=1.0) is None


def test_complex_pole_solves_characteristic_equation():
    """For q = 0.1, 0.5, 0.9 and each paper eta ``complex_pole`` gives a pole with imag > 0 and real < 0 that solves p^2
    + a p^q + 4 = 0 to 1e-10."""
    for q in (0.1, 0.5, 0.9):
        for eta in PAPER_ETAS:
            p = complex_pole(q, eta=eta)
            a = 2 * eta * 2**1.5
            assert p is not None and p.imag > 0 and p.real < 0
            assert abs(p * p + a * p**q + 4) < 1e-10


def test_measure_exact_damped_sine():
    """``measure_free_response`` of exp(-0.3 t) sin(1.7 t) gives omega_d 1.7 (rel 1e-4), decay 0.3 (rel 1e-3) and the
    regime "under"."""
    t = np.linspace(0, 20, 2001)
    x = np.exp(-0.3 * t) * np.sin(1.7 * t)
    m = measure_free_response(t, x)
    assert m.omega_d == pytest.approx(1.7, rel=1e-4)
    assert m.decay == pytest.approx(0.3, rel=1e-3)
    assert m.regime == "under"


@pytest.mark.parametrize("eta", [0.05, 0.5])
def test_measure_q1_simulation_gives_classical(eta):
    """On a simulated q = 1 free response the measured omega_d and decay are 2 sqrt(1 - zeta^2) (rel 2e-3) and 2 zeta
    (rel 5e-3), the regime "undamped" at eta = 0.05 and "under" at 0.5."""
    zeta = eta * math.sqrt(2.0)
    tr = simulate(1.0, eta=eta, x0=0.0, v0=1.0, t_final=12.0, dt=0.01)
    m = measure_free_response(tr.t, tr.x)
    assert m.omega_d == pytest.approx(2 * math.sqrt(1 - zeta**2), rel=2e-3)
    assert m.decay == pytest.approx(2 * zeta, rel=5e-3)
    assert m.regime == ("undamped" if eta == 0.05 else "under")


def test_measure_critical_and_over():
    """``measure_free_response`` calls t exp(-2 t) "critical" and exp(-0.4 t) - exp(-9 t) "over"."""
    t = np.linspace(0, 12, 1201)
    assert measure_free_response(t, t * np.exp(-2 * t)).regime == "critical"
    assert measure_free_response(t, np.exp(-0.4 * t) - np.exp(-9 * t)).regime == "over"
