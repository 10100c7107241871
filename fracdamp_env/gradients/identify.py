"""System identification: the damper's eta, the natural frequency and the order law from a measured response.

:func:`identify` fits the physical parameters of m x'' + c D^q x + k x = F (k = m omega_n^2,
c = 2 eta m omega_n^1.5, paper section 6) to a displacement record x(t_0..t_N) under a known force held
over each sampling interval, by least squares on the discrete solver: for each named order law it minimises

    J(eta, omega_n) = 1/2 sum_n (x_model(t_n) - x_measured(t_n))^2

with L-BFGS-B over (log eta, log omega_n), started from the best point of a coarse grid of omega_n (a
forward-only scan, since J is not convex in omega_n over long records: the phase wraps), with the exact
gradient of the plant (:mod:`fracdamp_env.kernel.adjoint`: the same reverse mode as
:func:`fracdamp_env.gradients.vjp.step_vjp`, accumulated over the record). The law with the smallest
residual is chosen. The mass, the guide half-length and the initial state are taken as known.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.optimize import minimize

from ..kernel.adjoint import N_PARAM_GRADS, interval_vjp_trapezoid, rollout_trapezoid
from ..model.layout import C, K, M, X
from ..model.params import OscillatorParams
from ..solver.batch import BatchSolver
from ..solver.laws import LAW_NAMES
from ..util.validation import finite, finite_array, positive

ETA_BOUNDS = (1e-4, 20.0)
OMEGA_BOUNDS = (0.05, 50.0)
OMEGA_GRID = 33
"""Points of the coarse log-spaced grid of omega_n (over :data:`OMEGA_BOUNDS`) that starts each law's fit."""


@njit(cache=True)
def _loss_grad(state0, params, law, forces, nsub, h, u0, du, nodes, xmeas, traj, lpar, with_grad):
    """J = 1/2 sum_n (x_n - xmeas_n)^2 over the record and, if ``with_grad``, its parameter cotangents in
    ``lpar``; NaN if the plant fails (the law leaves its domain)."""
    st, _ = rollout_trapezoid(state0, params, law, forces, nsub, h, nodes, traj)  # the fit's scheme
    if st != 0:
        return math.nan
    n_steps = forces.shape[0]
    loss = 0.0
    for n in range(n_steps):
        r = traj[(n + 1) * nsub, X] - xmeas[n + 1]
        loss += 0.5 * r * r
    if with_grad:
        lam = np.zeros(traj.shape[1])
        lpar[:] = 0.0
        for n in range(n_steps - 1, -1, -1):
            lam[X] += traj[(n + 1) * nsub, X] - xmeas[n + 1]
            interval_vjp_trapezoid(traj, n, params, law, nsub, h, u0, du, nodes, lam, lpar)
    return loss


@dataclass(frozen=True)
class Identification:
    """The result of :func:`identify`.

    Attributes:
        law: the chosen order law (the smallest residual).
        eta, omega_n: its fitted damping ratio and natural frequency (rad/s).
        rms: the root-mean-square residual of x (m) at the fit.
        candidates: every law's (eta, omega_n, rms).
        evaluations: plant rollouts used in all (grid and optimiser).
    """

    law: str
    eta: float
    omega_n: float
    rms: float
    candidates: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    evaluations: int = 0


class _Fit:
    """J and its gradient in (log eta, log omega_n) for one law."""

    def __init__(self, law: str, x: np.ndarray, force: np.ndarray, dt: float, x0: float, v0: float, mass: float,
                 guide_length: float, substeps: int | None) -> None:
        n = force.size
        self.solver = BatchSolver(law, 1, OscillatorParams(mass=mass, guide_length=guide_length), dt=dt,
                                  substeps=substeps, horizon=n * dt)
        self.solver.reset(x0, v0)
        self.state0 = self.solver.get_state()[0]
        self.x, self.force, self.mass, self.guide = x, force, mass, guide_length
        self.traj = np.empty((n * self.solver.substeps + 1, self.state0.size))
        self.lpar = np.zeros(N_PARAM_GRADS)
        self.evals = 0

    def params(self, eta: float, w: float) -> np.ndarray:
        p = self.solver.params[0].copy()
        p[M], p[K], p[C] = self.mass, self.mass * w * w, 2.0 * eta * self.mass * w**1.5
        return p

    def loss(self, theta: np.ndarray, with_grad: bool) -> tuple[float, np.ndarray]:
        eta, w = math.exp(theta[0]), math.exp(theta[1])
        s, nd = self.solver, self.solver.nodes
        self.evals += 1
        J = _loss_grad(self.state0, self.params(eta, w), s.law.code, self.force, s.substeps, s.h, nd.u0, nd.du,
                       nd.arrays, self.x, self.traj, self.lpar, with_grad)
        if not math.isfinite(J):
            return 1e30, np.zeros(2)
        if not with_grad:
            return J, np.zeros(2)
        m = self.mass
        lk, lc = self.lpar[K], self.lpar[C]
        d_eta = lc * 2.0 * m * w**1.5
        d_w = lk * 2.0 * m * w + lc * 3.0 * eta * m * math.sqrt(w)
        return J, np.array([eta * d_eta, w * d_w])  # d/d(log eta), d/d(log omega_n)


def identify(x: object, force: object, *, dt: float = 0.01, x0: float = 0.0, v0: float = 0.0,
             laws: tuple[str, ...] = LAW_NAMES, mass: float = 1.0, guide_length: float = 1.0,
             substeps: int | None = None) -> Identification:
    """Fit eta, omega_n and the order law to a displacement record (module docstring).

    Args:
        x: measured positions (m) at t_n = n dt, n = 0..N (N + 1 samples; x[0] is not fitted).
        force: the known total force (N) held over each interval [t_n, t_n+1), shape (N,).
        dt: the sampling interval (s).
        x0: the known initial position (m).
        v0: the known initial velocity (m/s).
        laws: the candidate order laws (names of :data:`fracdamp_env.LAW_NAMES`).
        mass: the known mass (kg).
        guide_length: the known guide half-length (m).
        substeps: solver steps per dt (default: steps of at most 2.5 ms, the paper's plant).
    """
    xs = finite_array("x", x)
    fs = finite_array("force", force)
    if xs.ndim != 1 or xs.size < 3:
        raise ValueError(f"'x' must be a 1-D record of at least 3 samples, got shape {xs.shape}")
    if fs.shape != (xs.size - 1,):
        raise ValueError(f"'force' must hold one force per interval, shape ({xs.size - 1},), got shape {fs.shape}")
    dt = positive("dt", dt)
    x0, v0 = finite("x0", x0), finite("v0", v0)
    if isinstance(laws, str) or not laws or any(law not in LAW_NAMES for law in laws):
        raise ValueError(f"'laws' must be a non-empty tuple of names of {LAW_NAMES}, got {laws!r}")
    candidates: dict[str, tuple[float, float, float]] = {}
    evals = 0
    bounds = [(math.log(ETA_BOUNDS[0]), math.log(ETA_BOUNDS[1])),
              (math.log(OMEGA_BOUNDS[0]), math.log(OMEGA_BOUNDS[1]))]
    for law in laws:
        fit = _Fit(law, xs, fs, dt, x0, v0, positive("mass", mass), positive("guide_length", guide_length),
                   substeps)
        grid = np.geomspace(*OMEGA_BOUNDS, OMEGA_GRID)
        scan = [(fit.loss(np.log([e, w]), False)[0], e, w) for w in grid for e in (0.05, 0.5)]
        _, e0, w0 = min(scan)
        res = minimize(lambda th, fit=fit: fit.loss(th, True), np.log([e0, w0]), jac=True, method="L-BFGS-B",
                       bounds=bounds, options={"maxiter": 200, "ftol": 1e-15, "gtol": 1e-12})
        J = fit.loss(res.x, False)[0]
        candidates[law] = (math.exp(res.x[0]), math.exp(res.x[1]), math.sqrt(2.0 * J / fs.size))
        evals += fit.evals
    best = min(candidates, key=lambda k: candidates[k][2])
    eta, w, rms = candidates[best]
    return Identification(best, eta, w, rms, candidates, evals)
