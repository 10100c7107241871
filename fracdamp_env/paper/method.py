"""The seed paper's own method: successive iteration with a frozen order (sections 5.1, 5.2).

At each time t_n = n dt the paper computes the order q from the state of the previous
step (eq. 5.1.3 for case 1, eq. 5.2.3 for case 2) and takes x(t_n) to be the
*constant-order* solution with that order, started afresh from t = 0 and evaluated at
t_n: the successive-iteration series (5.1.11) / (5.2.11),

    x(t) = v0 * sum_{r,j >= 0} (-b)^r (-a)^j C(j+r, r) t^(2r+1+(2-q)j) / Gamma(2r+2+(2-q)j),

with a = c/m = 2 eta omega_n^(3/2) and b = k/m = omega_n^2; the n-th iterate x_n of the
paper is the shell r + j = n. Case 1 has v0 = 1 (x(0) = 0, x'(0) = 1); case 2 has the
impulse F = delta(t), whose iterate x_0 = t/m is the same series with v0 = 1/m. The
velocity fed to the next order is the time derivative of the series.

Two evaluations of that same constant-order solution are provided:

* :func:`constant_order_series`: the series itself, summed in mpmath with a precision
  chosen from the magnitude of its largest term (the alternating series loses every
  digit in double precision for large arguments), optionally truncated to the paper's
  first ``n_iterates`` iterates (the paper prints 4);
* :func:`constant_order_response`: the inverse Laplace transform of
  v0 / (s^2 + a s^q + b) (which the series expands), in double precision: the residues
  of the two complex-conjugate poles on the principal sheet are taken exactly and the
  pole-free remainder is inverted on a fixed Talbot contour (Abate & Valko 2004). It
  agrees with the series to ~1e-12 and costs ~0.1 ms, so 600 steps x 8 runs take a
  second. (The plain Talbot contour misses the poles near +-i omega_n at large t; the
  pole subtraction removes that failure mode.)

Effective damped frequencies and decay rates of free responses (the open question of
section 6 (ii)) are measured in :mod:`fracdamp_env.paper.free_response`.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.params import OscillatorParams
from ..reference.exact import complex_pole
from ..solver.laws import make_law
from ..solver.trajectory import Trajectory
from ..util.validation import finite, non_negative, positive, positive_int, step_grid

#: The damping ratios of the paper's figures 5-7.
PAPER_ETAS = (0.05, 0.5, 1.0, math.sqrt(math.pi))

_TALBOT_M = 24
_K = np.arange(1, _TALBOT_M)
_TH = _K * np.pi / _TALBOT_M
_COT = 1.0 / np.tan(_TH)
_SIG = _TH + (_TH * _COT - 1.0) * _COT


def per_mass_coefficients(eta: float, omega_n: float, mass: float) -> tuple[float, float]:
    """(a, b) = (c/m, k/m) of the oscillator x'' + a D^q x + b x = 0 with the paper's parameters (eta, omega_n,
    mass), through :class:`fracdamp_env.OscillatorParams` (which validates them)."""
    p = OscillatorParams(mass=mass, omega_n=omega_n, eta=eta)
    return p.damping / p.mass, p.stiffness / p.mass


def checked_order(q: object) -> float:
    """``q`` as a float in (0, 1]; ValueError (TypeError for a non-number) naming 'q' otherwise."""
    q = finite("q", q)
    if not (0.0 < q <= 1.0):
        raise ValueError(f"'q' must lie in (0, 1], got {q!r}")
    return q


# ---------------------------------------------------------------------------- the series
def constant_order_series(
    t: float,
    q: float,
    *,
    eta: float,
    omega_n: float = 2.0,
    mass: float = 1.0,
    v0: float = 1.0,
    n_iterates: int | None = None,
    damping_sign: float = 1.0,
    digits: int = 20,
) -> tuple[float, float]:
    """(x, v) at time ``t`` (s) from the successive-iteration series (5.1.11) / (5.2.11).

    The sum runs over the iterates x_0, x_1, ... (shells r + j = n of the double series in
    the module docstring), all of them until the terms fall below 10^-digits (default), or
    the first ``n_iterates`` only (the paper's eqs. 5.1.8 and 5.2.8 keep 4). It is summed
    in mpmath with ``digits`` significant digits beyond the largest term, which is
    estimated beforehand in double precision from log-gamma (no cancellation there).
    ``v`` is the term-by-term time derivative. ``damping_sign = -1`` flips the sign of
    c (used to reproduce the slip in the paper's printed case-2 value; see docs/paper.md).
    ``v0`` (m/s) scales the response: 1 for case 1, 1/m for the impulse of case 2.
    """
    import mpmath as mp

    t = finite("t", t)
    if t < 0:
        raise ValueError(f"'t' must be >= 0, got {t!r}")
    q = checked_order(q)
    a, b = per_mass_coefficients(eta, omega_n, mass)
    v0 = finite("v0", v0)
    damping_sign = finite("damping_sign", damping_sign)
    digits = positive_int("digits", digits)
    if n_iterates is not None:
        n_iterates = positive_int("n_iterates", n_iterates)
    if t == 0.0:
        return 0.0, v0
    a_s = a * damping_sign
    alpha = 2.0 - q
    # Magnitudes of the terms in double precision: log|term(r, j)|.
    size = 32
    while True:
        r, j = np.meshgrid(np.arange(size), np.arange(size), indexing="ij")
        p = 2 * r + 1 + alpha * j
        with np.errstate(divide="ignore"):
            logt = (r * math.log(b) if b > 0 else np.where(r == 0, 0.0, -np.inf)) + (
                j * math.log(abs(a_s)) if a_s != 0 else np.where(j == 0, 0.0, -np.inf))
        lc = np.vectorize(math.lgamma)
        logt = logt + lc(j + r + 1.0) - lc(j + 1.0) - lc(r + 1.0) + p * math.log(t) - lc(p + 1.0)
        if n_iterates is not None:
            logt = np.where(r + j < n_iterates, logt, -np.inf)
        lmax = float(np.max(logt))
        cut = min(lmax, 0.0) - (digits + 3) * math.log(10)  # absolute accuracy 10^-digits (or finer)
        edge = max(float(np.max(logt[-1, :])), float(np.max(logt[:, -1])))
        if edge < cut - math.log(10) or size >= 4096:
            break
        size *= 2
    keep = logt > cut
    dps = int(max(lmax, 0.0) / math.log(10)) + digits + 10
    with mp.workdps(dps):
        mt, ma, mb, mq = mp.mpf(t), mp.mpf(a_s), mp.mpf(b), mp.mpf(q)
        mal = 2 - mq
        sx = mp.mpf(0)
        sv = mp.mpf(0)
        for jj in range(size):
            rows = np.nonzero(keep[:, jj])[0]
            if rows.size == 0:
                continue
            rmax = int(rows[-1])
            pw = mal * jj + 1
            term = (-ma) ** jj * mt**pw / mp.gamma(pw + 1)
            for rr in range(rmax + 1):
                if keep[rr, jj]:
                    sx += term
                    sv += term * pw / mt
                # term(r+1, j) / term(r, j)
                term = term * (-mb) * mt**2 * (jj + rr + 1) / ((rr + 1) * (pw + 1) * (pw + 2))
                pw = pw + 2
        return float(v0 * sx), float(v0 * sv)


# ---------------------------------------------------------------------- exact evaluation
def constant_order_response(t: float, q: float, *, eta: float, omega_n: float = 2.0, mass: float = 1.0,
                            v0: float = 1.0, pole: complex | None = None) -> tuple[float, float]:
    """Exact (x, v) at time ``t`` (s) of m x'' + c D^q x + k x = 0, x(0) = 0, x'(0) = v0, q fixed.

    This is the function the series (5.1.11) / (5.2.11) expands (for case 2, v0 = 1/m).
    Double precision, absolute error ~1e-12 for t <= 20 s (tests compare it with the
    mpmath series and with :func:`fracdamp_env.exact_constant_order`). ``pole`` is an
    optional starting guess for :func:`complex_pole`.
    """
    t = finite("t", t)
    if t < 0:
        raise ValueError(f"'t' must be >= 0, got {t!r}")
    if t == 0.0:
        return 0.0, finite("v0", v0)
    x, v, _ = _response(t, checked_order(q), *per_mass_coefficients(eta, omega_n, mass), finite("v0", v0), pole)
    return x, v


def _response(t: float, q: float, a: float, b: float, v0: float, guess: complex | None):
    if q == 1.0:
        return _classical(t, a, b, v0)
    # a = 0 (undamped): the pole is exactly i sqrt(b).
    p = complex(0.0, math.sqrt(b)) if a == 0 else _pole_ab(q, a, b, guess)
    r = 2 * _TALBOT_M / (5 * t)
    s = np.concatenate(([complex(r)], r * _TH * (_COT + 1j)))
    g = 1.0 / (s * s + a * s**q + b)
    w = np.concatenate(([0.5 * math.exp(r * t)], np.exp(t * s[1:]) * (1 + 1j * _SIG)))
    if p is None:  # no pole found: plain Talbot (accurate while the contour encloses the poles)
        x = r / _TALBOT_M * float(np.sum((w * g).real))
        v = r / _TALBOT_M * float(np.sum((w * s * g).real))
        return v0 * x, v0 * v, None
    res = 1.0 / (2 * p + a * q * p ** (q - 1))
    pc, rc = p.conjugate(), res.conjugate()
    hx = g - res / (s - p) - rc / (s - pc)
    hv = s * g - p * res / (s - p) - pc * rc / (s - pc)
    ept = np.exp(p * t)
    x = r / _TALBOT_M * float(np.sum((w * hx).real)) + 2.0 * (res * ept).real
    v = r / _TALBOT_M * float(np.sum((w * hv).real)) + 2.0 * (p * res * ept).real
    return v0 * x, v0 * v, p


def _pole_ab(q: float, a: float, b: float, guess: complex | None) -> complex | None:
    # complex_pole with (a, b) given directly (m = 1, omega_n = sqrt(b)).
    omega_n = math.sqrt(b)
    return complex_pole(q, eta=a / (2 * omega_n**1.5), omega_n=omega_n, mass=1.0, guess=guess)


def _classical(t: float, a: float, b: float, v0: float) -> tuple[float, float, None]:
    # x'' + a x' + b x = 0, x(0) = 0, x'(0) = v0.
    sig = 0.5 * a
    disc = b - sig * sig
    e = math.exp(-sig * t)
    if disc > 1e-14 * b:
        w = math.sqrt(disc)
        x = e * math.sin(w * t) / w
        v = e * (math.cos(w * t) - sig * math.sin(w * t) / w)
    elif disc < -1e-14 * b:
        w = math.sqrt(-disc)
        x = e * math.sinh(w * t) / w
        v = e * (math.cosh(w * t) - sig * math.sinh(w * t) / w)
    else:
        x = t * e
        v = e * (1 - sig * t)
    return v0 * x, v0 * v, None


# -------------------------------------------------------------------- the paper's method
def frozen_order(
    law: object,
    *,
    eta: float,
    omega_n: float = 2.0,
    mass: float = 1.0,
    guide_length: float = 1.0,
    v0: float = 1.0,
    dt: float = 0.01,
    t_final: float = 6.0,
    n_terms: int | None = None,
) -> Trajectory:
    """The paper's successive-iteration method for any order law, from x(0) = 0, x'(0) = v0.

    For n >= 1, x(t_n) and v(t_n) are the constant-order solution with the order of the
    previous state, q_{n-1} = q(x_{n-1}, v_{n-1}), started at t = 0 and evaluated at t_n
    (eqs. 5.1.3-5.1.11 and 5.2.3-5.2.11). ``q[n]`` is the order the law gives at the state
    of t_n (the paper's printed "q(0.01) = 0.877492"), i.e. the order used for x[n+1].
    With ``n_terms`` the paper's truncated series of that many iterates is used (mpmath;
    slow), otherwise the exact constant-order solution (:func:`constant_order_response`).

    Returns a :class:`Trajectory`; ``u`` is zero (nan in the last slot) and ``d`` is nan
    (the method defines no consistent D^q x). Raises ``LeftGuideError`` when a position
    law is evaluated off its guide, like :func:`fracdamp_env.simulate`.
    """
    p = OscillatorParams(mass=mass, omega_n=omega_n, eta=eta, guide_length=guide_length)
    v0 = finite("v0", v0)
    t_final, dt, n = step_grid(t_final, dt)
    if n_terms is not None:
        n_terms = positive_int("n_terms", n_terms)
    law_obj = make_law(law, p.guide_length)
    a, b = p.damping / p.mass, p.stiffness / p.mass
    t = dt * np.arange(n + 1)
    x = np.zeros(n + 1)
    v = np.zeros(n + 1)
    q = np.zeros(n + 1)
    v[0] = v0
    q[0] = law_obj.checked(0.0, v0)
    pole = None
    for i in range(1, n + 1):
        if n_terms is None:
            x[i], v[i], pole = _response(float(t[i]), float(q[i - 1]), a, b, v0, pole)
        else:
            x[i], v[i] = constant_order_series(float(t[i]), float(q[i - 1]), eta=p.eta, omega_n=p.omega_n,
                                               mass=p.mass, v0=v0, n_iterates=n_terms)
        q[i] = law_obj.checked(float(x[i]), float(v[i]))
    u = np.zeros(n + 1)
    u[-1] = np.nan
    return Trajectory(t=t, x=x, v=v, q=q, u=u, d=np.full(n + 1, np.nan))


def successive_iteration(
    case: int,
    *,
    eta: float,
    omega_n: float = 2.0,
    mass: float = 1.0,
    guide_length: float = 1.0,
    dt: float = 0.01,
    t_final: float = 6.0,
    n_terms: int | None = None,
) -> Trajectory:
    """The paper's two worked cases by its frozen-order successive iteration (section 5).

    * ``case=1`` (section 5.1): free oscillation, x(0) = 0, x'(0) = 1 m/s, viscoelastic
      law q = 0.5 + 0.5 tanh|v| (eqs. 4.1.8, 5.1.3); series (5.1.11).
    * ``case=2`` (section 5.2): impulse F = delta(t) N s from rest, so x_0 = t/m (the
      response to x'(0+) = 1/m); viscous-viscoelastic law q = (1 + (x/L)^2)/2
      (eqs. 4.2.1, 5.2.3); series (5.2.11).

    ``eta`` (>= 0), ``omega_n`` (rad/s), ``mass`` (kg), ``guide_length`` L (m), ``dt`` and
    ``t_final`` (s): as in :func:`fracdamp_env.simulate` (paper: dt = 0.01, t_final = 6).
    ``n_terms``: keep only that many iterates of the series (None: the exact sum). See
    :func:`frozen_order` for what ``t, x, v, q, u, d`` hold.
    """
    if isinstance(case, bool) or case not in (1, 2):
        raise ValueError(f"'case' must be 1 or 2, got {case!r}")
    mass = positive("mass", mass)
    non_negative("eta", eta)
    law, v0 = ("viscoelastic", 1.0) if case == 1 else ("viscous-viscoelastic", 1.0 / mass)
    return frozen_order(law, eta=eta, omega_n=omega_n, mass=mass, guide_length=guide_length, v0=v0,
                        dt=dt, t_final=t_final, n_terms=n_terms)
