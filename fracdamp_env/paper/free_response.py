"""Effective damped frequency and decay of a free response (the paper's open question, section 6 (ii)).

:func:`measure_free_response` measures them from a computed x(t); :func:`equivalent_linearisation`
predicts them from the oscillator linearised at its own frequency; the exact constant-order pole
is :func:`fracdamp_env.reference.exact.complex_pole`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..util.validation import finite_array, positive
from .method import checked_order, per_mass_coefficients


def equivalent_linearisation(q: float, *, eta: float, omega_n: float = 2.0,
                             mass: float = 1.0) -> tuple[float, float] | None:
    """Self-consistent (omega_d, decay) of the oscillator linearised at its own frequency.

    On x = A cos(w t), c D^q x acts like a stiffness c w^q cos(q pi/2) plus a viscous
    damper c w^(q-1) sin(q pi/2). The effective oscillator has
    w0^2 = omega_n^2 + (c/m) w^q cos(q pi/2) and decay sigma = (c/2m) w^(q-1) sin(q pi/2),
    and its damped frequency sqrt(w0^2 - sigma^2) must equal w. Returns the largest
    solution (omega_d in rad/s, decay in 1/s), or None when no w > 0 solves it (no
    oscillation in this approximation). For q = 1 it is the classical
    omega_d = omega_n sqrt(1 - zeta^2), decay = zeta omega_n with zeta = c / (2 m omega_n).
    """
    from scipy.optimize import brentq

    q = checked_order(q)
    a, b = per_mass_coefficients(eta, omega_n, mass)
    cq, sq = math.cos(q * math.pi / 2), math.sin(q * math.pi / 2)

    def sigma(w: float) -> float:
        return 0.5 * a * w ** (q - 1) * sq

    def g(w: float) -> float:
        return b + a * w**q * cq - sigma(w) ** 2 - w * w

    grid = np.geomspace(1e-6, 10 * (math.sqrt(b) + a + 1), 4000)
    vals = np.array([g(w) for w in grid])
    idx = np.nonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)[0]
    if idx.size == 0:
        return None
    i = int(idx[-1])
    w = brentq(g, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15)
    return w, sigma(w)


@dataclass(frozen=True)
class FreeResponseMeasure:
    """Effective frequency and decay measured from a free response x(t).

    Attributes:
        omega_d: pi / (mean spacing of the zero crossings) in rad/s (nan if < 2 crossings).
        decay: decay rate in 1/s: minus the slope of a least-squares fit of log|peak|
            against the peak times (>= 2 peaks), else minus the slope of log|x| over the
            last third of the response (non-oscillatory tail).
        n_crossings: zero crossings for t > 0 while the lobes exceed ``rel_tol`` x max|x|.
        zeta_eff: decay / sqrt(decay^2 + omega_d^2) (nan without oscillation).
        regime: "undamped" (oscillating, zeta_eff < 0.1), "under" (oscillating),
            "critical" (no oscillation, tail decay >= 0.8 omega_n) or "over".
    """

    omega_d: float
    decay: float
    n_crossings: int
    zeta_eff: float
    regime: str


def measure_free_response(t: object, x: object, *, omega_n: float = 2.0,
                          rel_tol: float = 1e-3) -> FreeResponseMeasure:
    """Measure omega_d, the decay rate and the regime of a free response (paper, section 6).

    ``t`` (s) and ``x`` (m) are equal-length arrays starting at x(0) = 0. Crossings are
    located by linear interpolation, peaks by a parabola through the three samples around
    the largest |x| of each lobe; lobes below ``rel_tol`` x max|x| are ignored (numerical
    noise at tiny amplitudes). The classification rule is given in
    :class:`FreeResponseMeasure`; it is this project's reading of the paper's words.
    """
    ta = finite_array("t", t)
    xa = finite_array("x", x)
    if ta.shape != xa.shape or ta.ndim != 1 or ta.size < 8:
        raise ValueError(f"'t' and 'x' must be 1-D arrays of the same length >= 8, got {ta.shape} and {xa.shape}")
    omega_n = positive("omega_n", omega_n)
    rel_tol = positive("rel_tol", rel_tol)
    amax = float(np.max(np.abs(xa)))
    start = int(np.argmax(np.abs(xa) > 1e-12 * amax)) if amax > 0 else 0
    sgn = np.sign(xa[start:])
    ic = np.nonzero(sgn[:-1] * sgn[1:] < 0)[0] + start
    bounds = np.concatenate(([start], ic + 1, [xa.size]))
    peaks_t, peaks_a = [], []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        seg = np.abs(xa[lo:hi])
        if seg.size == 0:
            continue
        k = lo + int(np.argmax(seg))
        if abs(xa[k]) < rel_tol * amax:
            break
        tk, ak = float(ta[k]), abs(float(xa[k]))
        if 0 < k < xa.size - 1:
            y0, y1, y2 = abs(xa[k - 1]), abs(xa[k]), abs(xa[k + 1])
            den = y0 - 2 * y1 + y2
            if den < 0:
                d = 0.5 * (y0 - y2) / den
                h = ta[k + 1] - ta[k]
                tk, ak = tk + d * h, y1 - 0.25 * (y0 - y2) * d
        if hi < xa.size or lo == start:
            peaks_t.append(tk)
            peaks_a.append(ak)
    n_lobes = len(peaks_t)
    ic = ic[: max(n_lobes - 1, 0)]
    tc = ta[ic] - xa[ic] * (ta[ic + 1] - ta[ic]) / (xa[ic + 1] - xa[ic])
    ncross = int(tc.size)
    if ncross >= 2:
        omega_d = math.pi * (ncross - 1) / float(tc[-1] - tc[0])
    else:
        omega_d = math.nan
    if ncross >= 2 and n_lobes >= 2:
        slope = np.polyfit(np.array(peaks_t), np.log(np.array(peaks_a)), 1)[0]
        decay = -float(slope)
        zeta = decay / math.hypot(decay, omega_d)
        regime = "undamped" if zeta < 0.1 else "under"
    else:
        n3 = xa.size - xa.size // 3
        tail = np.abs(xa[n3:])
        ok = tail > 0
        decay = -float(np.polyfit(ta[n3:][ok], np.log(tail[ok]), 1)[0]) if ok.sum() > 2 else math.nan
        zeta = math.nan
        regime = "critical" if decay >= 0.8 * omega_n else "over"
    return FreeResponseMeasure(omega_d=omega_d, decay=decay, n_crossings=ncross, zeta_eff=zeta, regime=regime)
