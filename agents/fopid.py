"""Fractional-order PID (PI^lambda D^mu), tuned per env configuration on the PD's training episodes.

The law (Podlubny's PI^lambda D^mu, regulating x to 0) is

    u(t) = sat(-(k_p x(t) + k_i I^lambda x(t) + k_d D^mu x(t))),   |u| <= max_force,

with k_p in N/m, k_i in N/(m s^lambda), k_d in N s^mu/m, 0 < lambda < 1 and 0 < mu <= 1, the
Riemann-Liouville integral and the Caputo derivative from the episode start t = 0,

    I^lambda x(t) = Int_0^t (t-s)^(lambda-1)/Gamma(lambda) x(s) ds,
    D^mu x(t)     = Int_0^t (t-s)^(-mu)/Gamma(1-mu) v(s) ds = I^(1-mu) v(t)   (D^1 x = v).

Both are the kernel tau^(-q)/Gamma(1-q) of the damper applied to a sampled signal e: q = 1 - lambda
on e = x, q = mu on e = v (v is read from the observation, like x). They reuse the solver's
sum-of-exponentials memory (:mod:`fracdamp_env.memory`): on the nodes ``make_nodes(dt, T)`` of
the control interval dt and the episode length T,

    Int_0^t k(t-s) e(s) ds = sum_j a r^j Phi_j + ab Phi_0 + beta (e_n + (1-q) e_{n-1}),

with the weights (r, a, ab, beta) of :func:`fracdamp_env.kernel.special.coefs_at`, e linear
between the samples e_n = e(t_n), the modes Phi_j(t_n) = Int_0^{t_{n-1}} e^{-omega_j (t_n - s)} e(s) ds
advanced exactly by the nodes' (decay, coef_new, coef_old), Phi_0 the lumped zero-frequency mode
(the trapezoidal integral of e up to t_{n-1}) and the last interval [t_{n-1}, t_n] integrated
exactly (weights beta and (1-q) beta). O(J) work per decision (J ~ 40 modes), independent of t.
Accuracy: the kernel sum is the solver's (relative error ~1e-6 on [dt, T]), so the operator is
exact up to that for piecewise-linear signals; for smooth signals the linear interpolation adds
O(dt^2 e''); the checks against the exact step responses and mpmath quadrature of a sine are in
``tests/test_fopid_mpc.py`` (errors in docs/controllers.md).

The controller is stateful: it must see every decision of an episode in order, from a
``reset()`` (or ``predict(..., episode_start=[True])``) at t = 0.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from numba import njit
from scipy.optimize import minimize

from fracdamp_env.kernel.rows import step_batch
from fracdamp_env.kernel.special import coefs_at
from fracdamp_env.layout import V, X
from fracdamp_env.memory import MemoryNodes, make_nodes

from .base import Controller, Plant, check_env, check_observation, episode_horizon, plant_from_env
from .classical import TRAIN_SEED_BASE, PDController, add_stage_costs, training_set

ORDER_RANGE = (0.05, 0.95)  # lambda; mu in (0.05, 1]: q in [0.05, 0.95] or 1, where the kernel sum is accurate
MEM_HEAD = 4  # memory row: (n, e_{n-1}, e_{n-2}, Phi_0, Phi_1..Phi_J)


@njit(cache=True)
def fo_apply(mem, e, q, du, u0, lh, decay, cnew, cold, dt):
    """Int_0^{t_n} (t_n - s)^(-q)/Gamma(1-q) e(s) ds for the new sample e = e(t_n); advances ``mem``.

    ``mem`` = (n, e_{n-1}, e_{n-2}, Phi_0, Phi_1..Phi_J) (zeros at t = 0); q in (0, 1]; q = 1 gives e_n.
    """
    n = int(mem[0])
    nm = decay.shape[0]
    if n >= 2:  # the interval [t_{n-2}, t_{n-1}] enters the modes
        e1 = mem[1]
        e2 = mem[2]
        for j in range(nm):
            mem[MEM_HEAD + j] = decay[j] * mem[MEM_HEAD + j] + cnew[j] * e1 + cold[j] * e2
        mem[3] += 0.5 * dt * (e1 + e2)
    if q >= 1.0:
        val = e
    elif n == 0:
        val = 0.0
    else:
        r, a, ab, _, beta = coefs_at(du, u0, lh, q)
        acc = mem[MEM_HEAD + nm - 1]
        for j in range(nm - 2, -1, -1):
            acc = acc * r + mem[MEM_HEAD + j]
        val = a * acc + ab * mem[3] + beta * (e + (1.0 - q) * mem[1])
    mem[2] = mem[1]
    mem[1] = e
    mem[0] = n + 1
    return val


@njit(cache=True)
def fopid_force(mx, mv, x, v, g, du, u0, lh, decay, cnew, cold, dt):
    """-(k_p x + k_i I^lambda x + k_d D^mu x) (N) for g = (k_p, k_i, k_d, lambda, mu); advances mx, mv."""
    ix = fo_apply(mx, x, 1.0 - g[3], du, u0, lh, decay, cnew, cold, dt)
    dx = fo_apply(mv, v, g[4], du, u0, lh, decay, cnew, cold, dt)
    return -(g[0] * x + g[1] * ix + g[2] * dx)


@njit(cache=True)
def _fopid_costs(states, params, law, f0, g, umax, nsub, h, nodes, dt, fo, wx, wv, ca, wn):
    """Episode cost of the saturated FOPID from every row of ``states`` (copied, not changed)."""
    du, u0, lh, decay, cnew, cold = fo
    st = states.copy()
    nrow = st.shape[0]
    mx = np.zeros((nrow, MEM_HEAD + decay.shape[0]))
    mv = np.zeros_like(mx)
    cost = np.zeros(nrow)
    alive = np.ones(nrow, dtype=np.bool_)
    force = np.empty(nrow)
    act = np.empty(nrow)
    status = np.zeros(nrow, dtype=np.int64)
    for n in range(f0.shape[0]):
        for i in range(nrow):
            u = fopid_force(mx[i], mv[i], st[i, X], st[i, V], g, du, u0, lh, decay, cnew, cold, dt)
            a = min(1.0, max(-1.0, u / umax))
            act[i] = a
            force[i] = f0[n] + umax * a
        step_batch(st, params, force, law, nsub, h, nodes, status)
        add_stage_costs(st, status, act, alive, cost, wx, wv, ca, dt, wn)
    return cost


def operator_nodes(dt: float, horizon: float) -> tuple:
    """The bundle (du, u0, log dt, decay, coef_new, coef_old) of ``make_nodes(dt, horizon)`` for :func:`fo_apply`."""
    nd: MemoryNodes = make_nodes(dt, horizon)
    return (nd.du, nd.u0, math.log(dt), nd.decay, nd.coef_new, nd.coef_old)


def check_gains(gains: object) -> np.ndarray:
    """(k_p, k_i, k_d, lambda, mu) as float64, or ValueError / TypeError naming 'gains' and its value."""
    try:
        g = np.asarray(gains, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"'gains' must be 5 numbers (kp, ki, kd, lam, mu), got {gains!r}") from None
    if g.shape != (5,):
        raise ValueError(f"'gains' must be 5 numbers (kp, ki, kd, lam, mu), got shape {g.shape}: {gains!r}")
    if not np.all(np.isfinite(g)):
        raise ValueError(f"'gains' must be finite, got {g.tolist()!r}")
    lo, hi = ORDER_RANGE
    if not lo <= g[3] <= hi:
        raise ValueError(f"'lam' must lie in [{lo}, {hi}], got {float(g[3])!r}")
    if not (lo <= g[4] <= hi or g[4] == 1.0):
        raise ValueError(f"'mu' must lie in [{lo}, {hi}] or be 1, got {float(g[4])!r}")
    return g


class FOPIDController(Controller):
    """Saturated PI^lambda D^mu law u = clip(-(k_p x + k_i I^lambda x + k_d D^mu x), -max_force, max_force).

    Reads x (m) and v (m/s) from the first two observation entries and keeps the memory of
    both signals since the last reset (see the module docstring).

    Args:
        env: the made env (its dt, episode length, max_force; its reset distribution for tuning).
        gains: (k_p, k_i, k_d, lambda, mu) to use as given; None (default) tunes them.
        n_train, seed_base: the tuning episodes, ``reset(seed=seed_base + i)``, i < n_train: by
            default the PD's 16 training episodes (seeds 1,000,000...).
        max_iter: Nelder-Mead iteration limit of the tuning.

    The tuning minimises the mean episode cost J over the training episodes by Nelder-Mead
    (lambda in [0.05, 0.95], mu in [0.05, 1]), starting from the tuned PD (k_p, 0, k_d, 0.5, 1),
    which is a FOPID: so the tuned law's training J is at most the PD's. The report is in
    ``tuning``; ``train_seeds`` lets the harness refuse evaluation seeds that overlap.
    """

    name = "fopid"

    def __init__(self, env: Any, gains: object = None, *, n_train: int = 16, seed_base: int = TRAIN_SEED_BASE,
                 max_iter: int = 1000) -> None:
        check_env(env, "FOPIDController")
        super().__init__(env)
        for nm, val in (("n_train", n_train), ("max_iter", max_iter)):
            if isinstance(val, bool) or not isinstance(val, (numbers.Integral, np.integer)):
                raise TypeError(f"'{nm}' must be an integer, got {val!r} ({type(val).__name__})")
            if int(val) < 1:
                raise ValueError(f"'{nm}' must be >= 1, got {int(val)!r}")
        n_train, max_iter = int(n_train), int(max_iter)
        g = None if gains is None else check_gains(gains)
        cfg = env.unwrapped.config
        self.max_force = float(cfg.max_force)
        self.dt = float(cfg.dt)
        self.horizon_steps = episode_horizon(env)
        self.fo = operator_nodes(self.dt, self.dt * self.horizon_steps)
        self.tuning: dict[str, Any] | None = None
        self.train_seeds: list[int] = []
        self.g = g if g is not None else self.tune(env, n_train=n_train, seed_base=seed_base, max_iter=max_iter)
        self.reset()

    def reset(self) -> None:
        """Forget the signals: the next decision is t = 0 of an episode."""
        nm = self.fo[3].size
        self._mx = np.zeros(MEM_HEAD + nm)
        self._mv = np.zeros(MEM_HEAD + nm)

    def costs(self, plant: Plant, states: np.ndarray, params: np.ndarray, gains: np.ndarray) -> np.ndarray:
        """Episode costs J of the FOPID with ``gains`` from each solver row of ``states`` (compiled closed loop)."""
        return _fopid_costs(np.ascontiguousarray(states), np.ascontiguousarray(params), plant.law_code,
                            plant.forcing, np.asarray(gains, dtype=np.float64), plant.max_force, plant.substeps,
                            plant.h, plant.nodes.arrays, plant.dt, self.fo, plant.position_weight,
                            plant.velocity_weight, plant.action_cost, plant.omega_n)

    def tune(self, env: Any, *, n_train: int = 16, seed_base: int = TRAIN_SEED_BASE,
             max_iter: int = 1000) -> np.ndarray:
        """Minimise the mean training J over (k_p, k_i, k_d, lambda, mu) from the tuned PD; returns the gains."""
        pd = PDController(env, n_train=n_train, seed_base=seed_base)
        states, params, seeds = training_set(env, n_train, seed_base)
        plant = plant_from_env(env)
        self.train_seeds = seeds
        lo, hi = ORDER_RANGE

        def mean_cost(z: np.ndarray) -> float:
            g = np.array([z[0], z[1], z[2], min(hi, max(lo, z[3])), min(1.0, max(lo, z[4]))])
            return float(np.mean(self.costs(plant, states, params, g)))

        start = np.array([pd.kp, 0.0, pd.kd, 0.5, 1.0])
        steps = np.array([0.25 * max(abs(pd.kp), 0.1), 0.25, 0.25 * max(abs(pd.kd), 0.1), 0.2, -0.2])
        simplex = np.vstack([start] + [start + np.eye(5)[i] * steps[i] for i in range(5)])
        res = minimize(mean_cost, start, method="Nelder-Mead", bounds=[(None, None)] * 3 + [(lo, hi), (lo, 1.0)],
                       options={"initial_simplex": simplex, "xatol": 1e-4, "fatol": 1e-10, "maxiter": max_iter})
        g = np.clip(res.x, [-np.inf] * 3 + [lo, lo], [np.inf] * 3 + [hi, 1.0])
        self.tuning = {**dict(zip(("kp", "ki", "kd", "lam", "mu"), (float(v) for v in g), strict=True)),
                       "train_cost": mean_cost(g), "pd_train_cost": mean_cost(start),
                       "passive_train_cost": mean_cost(np.array([0.0, 0.0, 0.0, 0.5, 1.0])), "n_train": n_train,
                       "seeds": (seeds[0], seeds[-1]), "n_iter": int(res.nit), "success": bool(res.success)}
        return g

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """SB3-compatible, for one observation at a time (the law has memory): ValueError for a batch of n > 1."""
        obs = check_observation(observation)
        if obs.ndim == 2 and obs.shape[0] != 1:
            raise ValueError(f"FOPIDController keeps the memory of one episode and takes one observation, "
                             f"got a batch of shape {obs.shape}")
        return super().predict(obs, state, episode_start, deterministic)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """a = clip(u / max_force, -1, 1) with u the law at (x, v) = obs[0:2]; advances the memory."""
        if obs.shape[-1] < 2:
            raise ValueError(f"FOPIDController needs (x, v) in the observation, got shape {obs.shape}")
        du, u0, lh, decay, cnew, cold = self.fo
        u = fopid_force(self._mx, self._mv, float(obs[0]), float(obs[1]), self.g, du, u0, lh, decay, cnew, cold,
                        self.dt)
        return np.array([np.clip(u / self.max_force, -1.0, 1.0)])

    def gains(self) -> dict[str, float]:
        """k_p (N/m), k_i (N/(m s^lambda)), k_d (N s^mu/m), lambda, mu."""
        return dict(zip(("kp", "ki", "kd", "lam", "mu"), (float(v) for v in self.g), strict=True))
