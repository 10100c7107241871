"""Fixed-node sum-of-exponentials memory of the Caputo kernel.

The kernel of the Caputo derivative has the integral representation

    tau^(-q) / Gamma(1-q) = (sin(pi q) / pi) * Int_R exp(q u - e^u tau) du,   0 < q < 1,

so the trapezoid rule in u with step ``du`` on nodes u_j = u_0 + j du gives

    tau^(-q) / Gamma(1-q) ~= sum_j w_j(q) exp(-omega_j tau),  omega_j = e^{u_j},
    w_j(q) = (sin(pi q) / pi) du e^{q u_j}.

The nodes omega_j do not depend on q; only the weights do, so the memory modes
Phi_j(t) = Int_0^{t-h} exp(-omega_j (t - s)) y(s) ds are updated exactly every step and
never rebuilt when q changes. The nodes below u_0 (frequencies << 1/T) are lumped
into one zero-frequency mode Phi_0 = Int_0^{t-h} y ds with the weight of the
geometric tail of the trapezoid sum, sum_{j<0} w_j = (sin(pi q)/pi) du e^{q u_0} / (e^{q du} - 1).
Because u_j is an arithmetic sequence, sum_j w_j Phi_j is a polynomial in e^{q du}
and is evaluated by Horner's rule with one exponential per order.

References: Montseny (1998), Trigeassou & Maamri (diffusive representation);
Jiang, Zhang, Zhang & Zhang (2017), Baffet & Hesthaven (2017).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.special import gamma as _gamma

from ..model.layout import NODE_DECAY, NODE_NEW, NODE_OLD, NODE_OMEGA, NODE_QPAR, NODE_QUAD0, NODE_QUAD1, NODE_QUAD2
from ..util.validation import positive

# Accuracy presets: (du, low, high). Nodes run from log(low / horizon) to log(high / h).
# "default" keeps the relative kernel error on [h, horizon] near 1e-6 for q in [0.05, 0.99]
# (about 40 modes); "fine" near 5e-8 (about 55 modes), used for references.
PRESETS = {
    "default": (0.6, 1e-5, 36.0),
    "fine": (0.5, 1e-6, 40.0),
}


@dataclass(frozen=True)
class MemoryNodes:
    """The fixed exponential nodes and the exact one-step mode-update coefficients.

    Attributes:
        h: the time step (s) that the coefficients are built for.
        horizon: the longest time span (s) over which the kernel is resolved; past it
            the lumped zero-frequency mode keeps the memory approximately.
        du: trapezoid step in u = log(omega).
        u0: the lowest explicit node log(omega_0).
        omega: node frequencies omega_j (1/s), shape (J,).
        decay, coef_new, coef_old: mode update Phi_j <- decay_j Phi_j + coef_new_j y_n
            + coef_old_j y_{n-1}, exact for y linear on [t_{n-1}, t_n].
        quad: three arrays of shape (J,): the update of the am3 scheme, Phi_j <- decay_j Phi_j
            + quad[0, j] y_n + quad[1, j] y_{n-1} + quad[2, j] y_{n-2}, exact for y
            quadratic through the three values.
        qpar: (du, u0, log h) as a float64 array, from which the compiled kernel
            evaluates the order-only coefficients of a step (:func:`fracdamp_env.kernel.special.order_coefs`).
    """

    h: float
    horizon: float
    du: float
    u0: float
    omega: np.ndarray
    decay: np.ndarray
    coef_new: np.ndarray
    coef_old: np.ndarray
    quad: tuple[np.ndarray, np.ndarray, np.ndarray]
    qpar: np.ndarray

    @functools.cached_property
    def arrays(self) -> np.ndarray:
        """The bundle the compiled steppers take: one (8, J) float64 array whose rows are named by
        :data:`fracdamp_env.model.layout.NODE_DECAY` ... ``NODE_OMEGA`` (decay, coef_new, coef_old, the three
        quad arrays, qpar in the first three entries of a row, and omega). One array, not a tuple of eight:
        numba unboxes it in one go (a tuple of seven arrays cost about 0.8 us more per compiled call)."""
        out = np.zeros((NODE_OMEGA + 1, self.n_modes))
        for row, a in zip((NODE_DECAY, NODE_NEW, NODE_OLD, NODE_QUAD0, NODE_QUAD1, NODE_QUAD2),
                          (self.decay, self.coef_new, self.coef_old, *self.quad), strict=True):
            out[row] = a
        out[NODE_QPAR, :3] = self.qpar
        out[NODE_OMEGA] = self.omega
        return out

    @property
    def n_modes(self) -> int:
        """Number of explicit exponential modes (the zero-frequency mode not counted)."""
        return int(self.omega.size)

    def kernel(self, tau: np.ndarray, q: float) -> np.ndarray:
        """The approximated kernel sum_j w_j(q) exp(-omega_j tau) + lumped tail, for checks."""
        tau = np.asarray(tau, dtype=float)
        s = math.sin(math.pi * q) / math.pi
        w = s * self.du * np.exp(q * (self.u0 + self.du * np.arange(self.n_modes)))
        tail = s * self.du * math.exp(q * self.u0) / math.expm1(q * self.du)
        return np.exp(-np.multiply.outer(tau, self.omega)) @ w + tail


def _phik(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """phi_k(z) = Int_0^1 s^k e^{-z s} ds for k = 0, 1, 2, accurate for all z >= 0."""
    z = np.asarray(z, dtype=float)
    out = np.empty((3,) + z.shape)
    small = z < 2.0
    zs = z[small]
    # Taylor series sum_m (-z)^m / (m! (m+k+1)); 40 terms reach rounding for z < 2.
    for kk in range(3):
        term = np.ones_like(zs)
        acc = np.zeros_like(zs)
        for m in range(40):
            acc += term / (m + kk + 1)
            term = term * (-zs) / (m + 1)
        out[kk][small] = acc
    # Upward recurrence phi_k = (k phi_{k-1} - e^{-z}) / z, stable for z >= 2 > k.
    zl = z[~small]
    e = np.exp(-zl)
    p0 = -np.expm1(-zl) / zl
    p1 = (p0 - e) / zl
    out[0][~small] = p0
    out[1][~small] = p1
    out[2][~small] = (2.0 * p1 - e) / zl
    return out[0], out[1], out[2]


def make_nodes(h: float, horizon: float, accuracy: str = "default") -> MemoryNodes:
    """Design the nodes for step ``h`` (s) and memory ``horizon`` (s) at an accuracy preset."""
    h = positive("h", h)
    horizon = positive("horizon", horizon)
    if accuracy not in PRESETS:
        raise ValueError(f"'accuracy' must be one of {tuple(PRESETS)}, got {accuracy!r}")
    du, low, high = PRESETS[accuracy]
    horizon = max(horizon, h)
    u0 = math.log(low / horizon)
    u1 = math.log(high / h)
    n = int(math.ceil((u1 - u0) / du)) + 1
    u = u0 + du * np.arange(n)
    omega = np.exp(u)
    z = omega * h
    p0, p1, p2 = _phik(z)
    decay = np.exp(-z)
    # Contribution of [t_{n-1}, t_n] to Phi_j(t_{n+1}), with s = (t_n - tau)/h:
    # e^{-z} h Int_0^1 e^{-z s} y(t_n - s h) ds, for y linear through y_n (s = 0), y_{n-1} (s = 1) ...
    coef_new = decay * h * (p0 - p1)
    coef_old = decay * h * p1
    # ... and quadratic through y_n, y_{n-1}, y_{n-2} (s = 0, 1, 2; Lagrange basis in s).
    quad = tuple(np.ascontiguousarray(a) for a in (decay * h * (p0 - 1.5 * p1 + 0.5 * p2),
                                                   decay * h * (2.0 * p1 - p2), decay * h * 0.5 * (p2 - p1)))
    if du > 1.4:  # the kernel's expm1(q du) is accurate for q du <= 1.4 (kernel.vmath.vexpm1)
        raise ValueError(f"node spacing du must be <= 1.4, got {du!r} (accuracy preset {accuracy!r})")
    qpar = np.array([du, u0, math.log(h)])
    if n < 3:  # the bundle's last row holds qpar (3 entries); never reached by the presets' ranges
        raise ValueError(f"the memory needs at least 3 modes, got {n} (h = {h!r}, horizon = {horizon!r})")
    return MemoryNodes(h, horizon, du, u0, omega, decay, coef_new, coef_old, quad, qpar)


def exact_kernel(tau: np.ndarray, q: float) -> np.ndarray:
    """The exact Caputo kernel tau^(-q) / Gamma(1 - q) for 0 < q < 1."""
    return np.asarray(tau, dtype=float) ** (-q) / _gamma(1.0 - q)
