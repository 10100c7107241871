"""Exact references for a constant order q.

For constant q the Caputo problem m x'' + c D^q x + k x = 0, x(0) = x0, x'(0) = v0
has the Laplace transform

    X(s) = [m v0 + m s x0 + c s^(q-1) x0] / (m s^2 + c s^q + k),

inverted here numerically with mpmath's Talbot contour to ~25 digits after the pair of
complex poles p, conj(p) on the principal sheet has been subtracted (their residues are
added back as 2 Re(R e^{pt})): lightly damped poles near +-i omega_n lie outside Talbot's
contour at large t, and without the subtraction the inversion fails there (t > ~10 s). For q = 1 the
classical damped oscillator is solved exactly through the matrix exponential. For
q = 1/2, x0 = 0, v0 = 1, m = 1 a Mittag-Leffler closed form is given by
:func:`half_order_closed_form` (through ``pymittagleffler``, Garrappa's algorithm).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from ..model.params import OscillatorParams
from ..util.validation import finite, finite_array, positive_int


def exact_constant_order(
    t: object,
    q: float,
    *,
    eta: float = 0.5,
    omega_n: float = 2.0,
    mass: float = 1.0,
    x0: float = 0.0,
    v0: float = 1.0,
    dps: int = 30,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact (x, v) at times ``t`` (s) of the free oscillator with constant order q in (0, 1].

    ``dps``: decimal digits of mpmath's working precision, an integer >= 15 (the results are
    float64; the Talbot inversion loses digits, so fewer would return wrong numbers).
    """
    dps = positive_int("dps", dps)
    if dps < 15:
        raise ValueError(f"'dps' must be at least 15 (the results are float64), got {dps!r}")
    q = finite("q", q)
    if not (0.0 < q <= 1.0):
        raise ValueError(f"'q' must lie in (0, 1], got {q!r}")
    p = OscillatorParams(mass=mass, omega_n=omega_n, eta=eta)
    x0 = finite("x0", x0)
    v0 = finite("v0", v0)
    ts = finite_array("t", t)
    if np.any(ts < 0):
        raise ValueError(f"'t' must be >= 0, got {ts.min()!r}")
    m, k, c = p.mass, p.stiffness, p.damping
    if q == 1.0:
        a = np.array([[0.0, 1.0], [-k / m, -c / m]])
        out = np.array([expm(a * ti) @ np.array([x0, v0]) for ti in ts.ravel()])
        return out[:, 0].reshape(ts.shape), out[:, 1].reshape(ts.shape)
    import mpmath as mp

    with mp.workdps(dps):
        mq = mp.mpf(q)

        pole = complex_pole(q, eta=eta, omega_n=omega_n, mass=mass)
        if pole is None:
            pp, res = mp.mpc(0), mp.mpc(0)
        else:
            pp = mp.mpc(pole.real, pole.imag)
            pp = mp.findroot(lambda s: m * s**2 + c * s**mq + k, pp)  # polish to working precision
            res = (m * v0 + m * pp * x0 + c * pp ** (mq - 1) * x0) / (2 * m * pp + c * mq * pp ** (mq - 1))

        def xs(s):
            full = (m * v0 + m * s * x0 + c * s ** (mq - 1) * x0) / (m * s**2 + c * s**mq + k)
            return full - res / (s - pp) - mp.conj(res) / (s - mp.conj(pp))

        def vs(s):
            full = s * (m * v0 + m * s * x0 + c * s ** (mq - 1) * x0) / (m * s**2 + c * s**mq + k) - x0
            return full - pp * res / (s - pp) - mp.conj(pp * res) / (s - mp.conj(pp))

        xo = np.empty(ts.size)
        vo = np.empty(ts.size)
        for i, ti in enumerate(ts.ravel()):
            if ti == 0.0:
                xo[i], vo[i] = x0, v0
            else:
                ept = mp.exp(pp * ti)
                xo[i] = float(mp.invertlaplace(xs, ti, method="talbot") + 2 * mp.re(res * ept))
                vo[i] = float(mp.invertlaplace(vs, ti, method="talbot") + 2 * mp.re(pp * res * ept))
    return xo.reshape(ts.shape), vo.reshape(ts.shape)


def complex_pole(q: float, *, eta: float, omega_n: float = 2.0, mass: float = 1.0,
                 guess: complex | None = None) -> complex | None:
    """The root p (Im p > 0) of s^2 + (c/m) s^q + k/m = 0 on the principal sheet, or None.

    For 0 < q < 1 the characteristic function has one complex-conjugate pair of roots on
    the principal sheet (Beyer & Kempfle 1995); -Re p (1/s) is the decay rate and Im p
    (rad/s) the frequency of the oscillatory part of the constant-order response. For
    q = 1 the classical roots are returned (None when they are real: overdamped).
    """
    q = finite("q", q)
    p = OscillatorParams(mass=mass, omega_n=omega_n, eta=eta)
    a, b = p.damping / p.mass, p.stiffness / p.mass
    if q == 1.0:
        disc = b - 0.25 * a * a
        return complex(-0.5 * a, math.sqrt(disc)) if disc > 0 else None
    starts = [guess] if guess is not None else []
    w = math.sqrt(b)
    starts += [complex(-0.5 * a * w ** (q - 1) * math.sin(q * math.pi / 2), w), complex(-0.5 * a, w),
               complex(-a, 2 * w), complex(-0.1, 3 * w), 1j * (a + w)]
    for s in starts:
        s = complex(s)
        for _ in range(200):
            f = s * s + a * s**q + b
            fp = 2 * s + a * q * s ** (q - 1)
            ds = f / fp
            s -= ds
            if s.imag < 0:
                s = s.conjugate()
            if abs(ds) <= 1e-15 * abs(s):
                break
        if s.imag > 0 and abs(s * s + a * s**q + b) <= 1e-10 * (abs(s) ** 2 + b):
            return s
    return None


def half_order_closed_form(t: object, *, eta: float = 0.5, omega_n: float = 2.0) -> np.ndarray:
    """x(t) for q = 1/2, m = 1, x0 = 0, v0 = 1 via the Mittag-Leffler function.

    With a = c/m and b = k/m, 1/(s^2 + a s^(1/2) + b) = sum_i 1/((4 z_i^3 + a)(s^(1/2) - z_i)),
    z_i the roots of z^4 + a z + b, and the inverse transform of 1/(s^(1/2) - z) is
    t^(-1/2) E_{1/2,1/2}(z sqrt(t)).
    """
    from pymittagleffler import mittag_leffler

    p = OscillatorParams(mass=1.0, omega_n=omega_n, eta=eta)
    a, b = p.damping, p.stiffness
    ts = finite_array("t", t)
    roots = np.roots([1.0, 0.0, 0.0, a, b])
    out = np.zeros(ts.shape)
    pos = ts > 0
    sq = np.sqrt(ts[pos])
    acc = np.zeros(sq.shape, dtype=complex)
    for z in roots:
        e = np.asarray(mittag_leffler(z * sq.astype(complex), 0.5, 0.5))
        acc += e / (sq * (4 * z**3 + a))
    out[pos] = acc.real
    return out
