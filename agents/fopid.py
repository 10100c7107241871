"""Fractional-order PID (PI^lambda D^mu) with anti-windup, tuned per env configuration on the PD's training episodes.

The law (Podlubny's PI^lambda D^mu, regulating x to 0, error e = -x) is

    u(t) = sat(-(k_p x(t) + k_i I^lambda x(t) + k_d D^mu x(t))),   |u| <= max_force,

with k_p in N/m, k_i in N/(m s^lambda), k_d in N s^mu/m and both orders in (0, 2): the
Riemann-Liouville integral from the episode start t = 0 and, with v = x' read from the observation,

    I^lambda x(t) = Int_0^t (t-s)^(lambda-1)/Gamma(lambda) x(s) ds,                  0 < lambda < 2,
    D^mu x(t)     = I^(1-mu) v(t)                   (Caputo),                        0 < mu < 1,
    D^1 x         = v,
    D^mu x(t)     = d/dt I^(2-mu) v(t)              (Riemann-Liouville order mu-1 of v), 1 < mu < 2.

Above 1 the derivative is the Caputo one, I^(2-mu) v', plus the initial-velocity term
v(0) t^(1-mu)/Gamma(2-mu): so D^mu x -> v as mu -> 1 from either side and the tuning's search is
continuous across mu = 1 (Caputo's own D^mu would jump there to v - v(0)).

Every fractional operator is the damper's kernel tau^(-q)/Gamma(1-q) = I^(1-q) applied to a sampled
signal, with q in (0, 1]: I^lambda is q = 1 - lambda on x (lambda < 1) or q = 2 - lambda on
y = I^1 x (lambda > 1; y the trapezoidal integral of the samples); D^mu is q = mu on v (mu < 1) or,
for mu > 1, the second-order backward difference (3 Y_n - 4 Y_{n-1} + Y_{n-2})/(2 dt) of
Y = I^(2-mu) v (q = mu - 1 on v; (Y_1 - Y_0)/dt at the first interval, 0 at t = 0). Each reuses
the solver's sum-of-exponentials memory (:mod:`fracdamp_env.solver.memory`): on the nodes
``make_nodes(dt, T)`` of the control interval dt and the episode length T,

    Int_0^t k(t-s) e(s) ds = sum_j a r^j Phi_j + ab Phi_0 + beta (e_n + (1-q) e_{n-1}),

with the weights (r, a, ab, beta) of :func:`fracdamp_env.solver.compiled.memory_coefs`, e linear
between the samples e_n = e(t_n), the modes Phi_j(t_n) = Int_0^{t_{n-1}} e^{-omega_j (t_n - s)} e(s) ds
advanced exactly by the nodes' (decay, coef_new, coef_old), Phi_0 the lumped zero-frequency mode
(the trapezoidal integral of e up to t_{n-1}) and the last interval [t_{n-1}, t_n] integrated
exactly (weights beta and (1-q) beta). O(J) work per decision (J ~ 40 modes), independent of t.
An order within :data:`INTEGER_SNAP` (1e-6) of 1 is taken as 1 (the kernel sum's weights are
0/0 at q = 0; the operator changes by O(1e-6) relative there), and orders must lie in
[1e-6, 2 - 1e-6] (:data:`ORDER_RANGE`), where q >= 1e-6 = :data:`fracdamp_env.solver.laws.MIN_ORDER`,
the smallest order the solver is checked at.

Accuracy: the kernel sum is the solver's (relative error ~1e-7 on [dt, T]), so the integrals are
exact up to that for piecewise-linear signals (y for lambda > 1 is piecewise quadratic: O(dt^2));
for smooth signals the linear interpolation adds O(dt^2 e''), and the backward difference of
mu > 1 adds (dt^2/3) Y''' (largest near t = 0, where Y is least smooth). The checks against the
exact responses to a step, a ramp and a parabola and against mpmath quadrature of a sine are in
``tests/agents/test_fopid_mpc.py`` (errors in docs/controllers.md).

Anti-windup (conditional integration): when the unsaturated law is beyond the actuator limit and the
new sample would drive the integral term further in the same direction (sign(-k_i x_n) = sign(u)),
the integrator's input sample is 0 instead of x_n, so the integral term stops accumulating while
the actuator is saturated (its memory of earlier samples still fades as I^lambda's kernel says).

The controller is stateful, one memory per row of a batch: it must see every decision of an episode
in order, from a ``reset()`` (or ``predict(..., episode_start=...)`` True for that row) at t = 0.
"""

from __future__ import annotations

import math
import numbers
import time
from typing import Any

import numpy as np
from scipy.optimize import minimize

from fracdamp_env.solver.laws import MIN_ORDER
from fracdamp_env.solver.memory import MemoryNodes, make_nodes

from .base import Controller, Plant, check_env, check_observation, episode_horizon, plant_from_env
from .classical import (
    TRAIN_SEED_BASE,
    PDController,
    episode_forcing,
    training_episodes,
)
from .fopid_law import MEM_HEAD, fopid_actions, fopid_costs

RESTARTS = 2
"""Nelder-Mead restarts of the tuning from its best result (a fresh simplex), while one improves J."""
ORDER_RANGE = (MIN_ORDER, 2.0 - MIN_ORDER)
"""The admissible lambda and mu: every operator's q then lies in [1e-6, 1], where the solver's kernel is checked."""


def operator_nodes(dt: float, horizon: float) -> tuple:
    """The bundle (du, u0, log dt, decay, coef_new, coef_old) of ``make_nodes(dt, horizon)`` for
    :func:`agents.fopid_law.fo_apply`."""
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
    for k, nm in ((3, "lam"), (4, "mu")):
        if not lo <= g[k] <= hi:
            raise ValueError(f"'{nm}' must lie in [{lo}, {hi}] (orders in (0, 2)), got {float(g[k])!r}")
    return g


class FOPIDController(Controller):
    """Saturated PI^lambda D^mu law u = clip(-(k_p x + k_i I^lambda x + k_d D^mu x), -max_force, max_force).

    Reads x (m) and v (m/s) from the first two observation entries and keeps, per row of a batch, the
    memory of both signals since that row's episode start (see the module docstring).

    Args:
        env: the made env (its dt, episode length, max_force; its reset distribution for tuning).
        gains: (k_p, k_i, k_d, lambda, mu) to use as given; None (default) tunes them.
        n_train, seed_base: the tuning episodes, ``reset(seed=seed_base + i)``, i < n_train: by
            default the PD's 16 training episodes (seeds 1,000,000...).
        max_iter: Nelder-Mead iteration limit of the tuning.
        anti_windup: conditional integration while saturated (module docstring); True by default.

    The tuning minimises the mean episode cost J over the training episodes by Nelder-Mead
    (lambda, mu in [1e-6, 2 - 1e-6]) from the tuned PD (k_p, 0, k_d, 0.5, 1), twice (all five free, and
    with mu = 1), then over all five from the better result, restarted up to :data:`RESTARTS` times while
    that lowers J. The PD is a FOPID, and the start is kept if nothing beats it: so the tuned law's training J is
    at most the PD's. The report is in
    ``tuning`` (with its wall-clock ``seconds``); ``train_seeds`` lets the harness refuse evaluation
    seeds that overlap.
    """

    name = "fopid"

    def __init__(self, env: Any, gains: object = None, *, n_train: int = 16, seed_base: int = TRAIN_SEED_BASE,
                 max_iter: int = 1000, anti_windup: bool = True) -> None:
        check_env(env, "FOPIDController")
        super().__init__(env)
        for nm, val in (("n_train", n_train), ("max_iter", max_iter)):
            if isinstance(val, bool) or not isinstance(val, (numbers.Integral, np.integer)):
                raise TypeError(f"'{nm}' must be an integer, got {val!r} ({type(val).__name__})")
            if int(val) < 1:
                raise ValueError(f"'{nm}' must be >= 1, got {int(val)!r}")
        if not isinstance(anti_windup, (bool, np.bool_)):
            raise TypeError(f"'anti_windup' must be True or False, got {anti_windup!r}")
        n_train, max_iter = int(n_train), int(max_iter)
        g = None if gains is None else check_gains(gains)
        cfg = env.unwrapped.config
        self.max_force = float(cfg.actuator.max_force)
        self.dt = float(cfg.stepping.dt)
        self.anti_windup = bool(anti_windup)
        self.horizon_steps = episode_horizon(env)
        self.fo = operator_nodes(self.dt, self.dt * self.horizon_steps)
        self.tuning: dict[str, Any] | None = None
        self.train_seeds: list[int] = []
        self.g = g if g is not None else self.tune(env, n_train=n_train, seed_base=seed_base, max_iter=max_iter)
        self.reset()

    def reset(self, rows: int = 1) -> None:
        """Forget the signals: the next decision is t = 0 of ``rows`` new episodes (one per batch row)."""
        width = MEM_HEAD + self.fo[3].size
        self._mx = np.zeros((rows, width))
        self._mv = np.zeros((rows, width))

    def costs(self, plant: Plant, states: np.ndarray, params: np.ndarray, gains: np.ndarray,
              forcing: np.ndarray | None = None) -> np.ndarray:
        """Episode costs J of the FOPID with ``gains`` from each solver row of ``states`` (compiled closed loop,
        under the plant's actuator delay; ``forcing`` (rows, steps) as in :func:`agents.classical.pd_episode_costs`)."""
        return fopid_costs(np.ascontiguousarray(states), np.ascontiguousarray(params), plant.law_code,
                            episode_forcing(plant, len(states), forcing), np.asarray(gains, dtype=np.float64),
                            plant.max_force, self.anti_windup, plant.substeps, plant.h, plant.nodes.arrays, plant.dt,
                            self.fo, plant.position_weight, plant.velocity_weight, plant.action_cost, plant.omega_n,
                            int(plant.delay))

    def tune(self, env: Any, *, n_train: int = 16, seed_base: int = TRAIN_SEED_BASE,
             max_iter: int = 1000) -> np.ndarray:
        """Minimise the mean training J over (k_p, k_i, k_d, lambda, mu) from the tuned PD; returns the gains."""
        t0 = time.perf_counter()
        pd = PDController(env, n_train=n_train, seed_base=seed_base)
        states, params, forcing, seeds = training_episodes(env, n_train, seed_base)
        plant = plant_from_env(env)
        self.train_seeds = seeds
        lo, hi = ORDER_RANGE

        def clipped(z: np.ndarray) -> np.ndarray:
            return np.array([z[0], z[1], z[2], min(hi, max(lo, z[3])), min(hi, max(lo, z[4]))])

        def mean_cost(z: np.ndarray) -> float:
            return float(np.mean(self.costs(plant, states, params, clipped(z), forcing)))

        start = np.array([pd.kp, 0.0, pd.kd, 0.5, 1.0])
        n_iter = 0

        def search(z: np.ndarray, free_mu: bool = True) -> tuple[np.ndarray, float]:
            nonlocal n_iter
            k = 5 if free_mu else 4
            steps = np.array([0.25 * max(abs(z[0]), 0.1), 0.25 * max(abs(z[1]), 1.0), 0.25 * max(abs(z[2]), 0.1),
                              0.2, -0.2])[:k]
            simplex = np.vstack([z[:k]] + [z[:k] + np.eye(k)[i] * steps[i] for i in range(k)])

            def cost(w: np.ndarray) -> float:
                return mean_cost(w if free_mu else np.append(w, 1.0))

            res = minimize(cost, z[:k], method="Nelder-Mead", bounds=([(None, None)] * 3 + [(lo, hi)] * 2)[:k],
                           options={"initial_simplex": simplex, "xatol": 1e-4, "fatol": 1e-8, "maxiter": max_iter})
            n_iter += int(res.nit)
            return clipped(res.x if free_mu else np.append(res.x, 1.0)), float(res.fun)

        # from the PD: all five free, and the PI^lambda D sub-family (mu = 1, a local minimum the five-parameter
        # search can miss); then the five from the better one, restarted on fresh simplices while J falls
        z, best = min((search(start), search(start, free_mu=False)), key=lambda zf: zf[1])
        runs = 2
        for _ in range(1 + RESTARTS):
            z1, f1 = search(z)
            runs += 1
            if not f1 < best - 1e-9 * abs(best):
                break
            z, best = z1, f1
        if not best <= mean_cost(start):
            z = start
        g = z
        self.tuning = {**dict(zip(("kp", "ki", "kd", "lam", "mu"), (float(v) for v in g), strict=True)),
                       "train_cost": mean_cost(g), "pd_train_cost": mean_cost(start),
                       "passive_train_cost": mean_cost(np.array([0.0, 0.0, 0.0, 0.5, 1.0])), "n_train": n_train,
                       "seeds": (seeds[0], seeds[-1]), "n_iter": n_iter, "runs": runs,
                       "seconds": time.perf_counter() - t0}
        return g

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """SB3-compatible: actions (1,) for one observation or (n, 1) for a batch, one memory per row.

        ``episode_start`` (one bool, or n) restarts the rows where it is True. A batch of another size than the
        last one is taken only at the start of every row (all True, or after :meth:`reset`): ValueError naming
        'observation' otherwise. A refused call changes no memory.
        """
        obs = check_observation(observation, self.observation_shape)
        if obs.shape[-1] < 2:
            raise ValueError(f"FOPIDController needs (x, v) in the observation, got shape {obs.shape}")
        batch = obs.reshape(-1, obs.shape[-1])
        n = batch.shape[0]
        starts = np.zeros(n, dtype=bool)
        if episode_start is not None:
            es = np.asarray(episode_start)
            if es.dtype.kind not in "biu" or es.size not in (1, n):
                raise ValueError(f"'episode_start' must be one bool or {n} of them, got {episode_start!r}")
            starts = np.broadcast_to(es.reshape(-1).astype(bool), (n,)).copy()
        if n != self._mx.shape[0]:
            if not (starts.all() or not np.any(self._mx[:, 0])):
                raise ValueError(f"'observation' is a batch of {n} rows while the controller is in the middle of "
                                 f"{self._mx.shape[0]} episodes: start them with episode_start=True or reset()")
            self.reset(n)
        else:
            self._mx[starts] = 0.0
            self._mv[starts] = 0.0
        du, u0, lh, decay, cnew, cold = self.fo
        a = fopid_actions(self._mx, self._mv, np.ascontiguousarray(batch[:, :2]), self.g, self.max_force,
                          self.anti_windup, du, u0, lh, decay, cnew, cold, self.dt)
        out = a.reshape(obs.shape[:-1] + (1,))
        return out.astype(np.float32), state

    def act(self, obs: np.ndarray) -> np.ndarray:
        """a = clip(u / max_force, -1, 1) for one observation (x, v, ...) of the one-row memory; advances it."""
        return self.predict(obs)[0].astype(np.float64).reshape(1)

    def gains(self) -> dict[str, float]:
        """k_p (N/m), k_i (N/(m s^lambda)), k_d (N s^mu/m), lambda, mu."""
        return dict(zip(("kp", "ki", "kd", "lam", "mu"), (float(v) for v in self.g), strict=True))
