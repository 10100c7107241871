"""Exact references for a constant order q.

For constant q the Caputo problem m x'' + c D^q x + k x = 0, x(0) = x0, x'(0) = v0
has the Laplace transform

    X(s) = [m v0 + m s x0 + c s^(q-1) x0] / (m s^2 + c s^q + k),

inverted here numerically with mpmath's Talbot contour to ~25 digits. For q = 1 the
classical damped oscillator is solved exactly through the matrix exponential. For
q = 1/2, x0 = 0, v0 = 1, m = 1 a Mittag-Leffler closed form is given by
:func:`half_order_closed_form` (through ``pymittagleffler``, Garrappa's algorithm).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from ._validation import finite, finite_array
from .solver import OscillatorParams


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
    """Exact (x, v) at times ``t`` (s) of the free oscillator with constant order q in (0, 1]."""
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

        def xs(s):
            return (m * v0 + m * s * x0 + c * s ** (mq - 1) * x0) / (m * s**2 + c * s**mq + k)

        def vs(s):
            return s * xs(s) - x0

        xo = np.empty(ts.size)
        vo = np.empty(ts.size)
        for i, ti in enumerate(ts.ravel()):
            if ti == 0.0:
                xo[i], vo[i] = x0, v0
            else:
                xo[i] = float(mp.invertlaplace(xs, ti, method="talbot"))
                vo[i] = float(mp.invertlaplace(vs, ti, method="talbot"))
    return xo.reshape(ts.shape), vo.reshape(ts.shape)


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
