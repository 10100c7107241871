"""Open-loop optimal control of one episode: the per-episode lower bound on the episode cost.

For a known initial solver state, known plant (order law included) and known external
force F0, the force sequence a_0..a_{N-1} (N control steps of the episode, |a_n| <= 1) that
minimises the episode cost

    J(a) = sum_n dt * (w_x x_{n+1}^2 + w_v (v_{n+1}/omega_n)^2 + c_a a_n^2)

is found by L-BFGS-B with the exact gradient of the discrete solver, computed by the
discrete adjoint (reverse mode) written below in numba. Because the plant is
deterministic and the plan knows everything a controller could know (and more: the
whole future), no controller can reach a lower J on that episode than the global
minimum. L-BFGS-B finds a local minimum; for a constant order the problem is a convex
quadratic program, for the state-dependent orders it is mildly non-convex, and the
tests and the evaluation check that two different starting points agree.

The adjoint (notation of :mod:`fracdamp_env.layout`, one solver sub-step of size h)
----------------------------------------------------------------------------------
The differentiable state is s = (X, V, YP, R, Q, PHI0, PHI_1..J); T, XI, VI (= v0) are
constants of the episode. A sub-step with force F is

1. advance:  Phi'_j = d_j Phi_j + a_j y_n + b_j YP,  Phi0' = Phi0 + h/2 (y_n + YP),
   y_n = V - v0 (d, a, b: ``decay``, ``coef_new``, ``coef_old``);
2. the implicit step for a trial order q (Horner weights r = e^{q du}):
       H(q)  = S(q) (sum_j r^j Phi'_j + Phi0' / expm1(q du)),  S(q) = sin(pi q)/pi du e^{q u0}
       beta  = h^{1-q} / Gamma(3-q),   rg = H + beta (1-q) y_n
       I(q)  = v0 ((t+h)^{2-q} - t^{2-q}) / Gamma(3-q)
       A     = m + h^2 k/4 + c h beta/2
       v1    = [m V + h F - h k X - h^2 k V/4 - c h/2 (R + rg - beta v0) - c/2 (I(q0) + I(q))] / A
       x1    = X + h/2 (V + v1),   r1 = rg + beta (v1 - v0)
   and the order is the fixed point q1 = qlaw(x1(q1), v1(q1)) (the kernel's iteration
   converges to it to 1e-13);
3. commit: (X, V, YP, R, Q) <- (x1, v1, V - v0, r1, q1).

Implicit function theorem: with G(q, z) = q - qlaw(x1(q, z), v1(q, z)) = 0,
dq1/dz = (q_x dx1/dz + q_v dv1/dz) / D,  D = 1 - q_x dx1/dq - q_v dv1/dq.
So in reverse mode, with incoming adjoints (lx, lv, lr, lq) of (x1, v1, r1, q1),

    mu = lq + lx dx1/dq + lv dv1/dq + lr dr1/dq,     kappa = mu / D,
    lx <- lx + kappa q_x,   lv <- lv + kappa q_v,

and then the explicit formulas above are differentiated at fixed q = q1 (the partial
derivatives in q use d beta/dq = beta (psi(3-q) - ln h), dI/dq likewise with the
digamma function psi, and dH/dq from S'(q), the Horner sum with j du r^j, and
d/dq [1/expm1(q du)]). The order laws give (q_x, q_v) = (0, sech^2(v) sign(v)/2) for
``viscoelastic`` (q = 1/2 + tanh|v|/2; at v = 0, where |v| has no derivative, the
convention sign(0) = 0 is used: the mid-point of the one-sided derivatives, and
v = 0 exactly has measure zero along a trajectory), (+-x/L^2, 0) for the position laws
and (0, 0) for a constant order. The adjoint of the force F accumulates h lrhs over
the sub-steps of a control step; the action gradient is max_force * dJ/dF + 2 dt c_a a.
The gradient is checked against central finite differences in ``tests/test_controllers.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from scipy.optimize import minimize

from fracdamp_env.envs.reward import stage_cost_grad
from fracdamp_env.kernel.orders import order_grad
from fracdamp_env.kernel.rows import step_batch
from fracdamp_env.kernel.special import last_interval_dq, memory_vjp, memory_weights_dq, singular_integral_dq
from fracdamp_env.kernel.trapezoid import advance_modes_vjp, update_given_order_dq, update_given_order_vjp
from fracdamp_env.layout import OK, VI, YP, C, K, M, Q, R, T, V, X

from .base import Controller, ControllerError, Plant, plant_from_env

FAIL_PENALTY = 1e3  # cost (per unit of episode fraction left) of a trial plan whose rollout fails


@njit(cache=True)
def _forward(state0, params, law, a, f0, umax, nsub, h, nodes, traj):
    """Roll the solver out under actions ``a``; stores every sub-step state in ``traj``.

    Returns (status, n): status 0 and n = N on success, else the kernel status and the
    control step that failed. Steps with the kernel's own ``step_batch`` (one sub-step a call),
    so the rollout is the environment's solver.
    """
    n_steps = a.shape[0]
    traj[0, :] = state0
    buf = np.empty((1, state0.shape[0]))
    p2 = params.reshape(1, params.shape[0])
    force = np.empty(1)
    st = np.zeros(1, dtype=np.int64)
    for n in range(n_steps):
        force[0] = f0[n] + umax * a[n]
        for s in range(nsub):
            k = n * nsub + s
            buf[0, :] = traj[k]
            step_batch(buf, p2, force, law, 1, h, nodes, st)
            if st[0] != OK:
                return st[0], n
            traj[k + 1, :] = buf[0]
    return 0, n_steps


@njit(cache=True)
def _substep_vjp(pre, post, p, law, h, u0, du, nodes, lam):
    """Reverse-mode sub-step: overwrite ``lam`` (adjoint of ``post``) by the adjoint of ``pre``; return dJ/dF.

    Composed of the derivatives that stand next to the step itself: the q-derivatives of the
    memory part and of the last interval (:mod:`fracdamp_env.kernel.special`), of the step
    (:func:`fracdamp_env.kernel.trapezoid.update_given_order_dq`), the order law's gradient
    (:func:`fracdamp_env.kernel.orders.order_grad`, for the implicit function theorem), the step's
    reverse mode at a fixed order (``update_given_order_vjp``), the memory's (``memory_vjp``) and the
    mode advance's (``advance_modes_vjp``).
    """
    decay, cnew, cold = nodes[0], nodes[1], nodes[2]
    m = p[M]
    k = p[K]
    c = p[C]
    v = pre[V]
    v0 = pre[VI]
    t = pre[T]
    q0 = pre[Q]
    v1 = post[V]
    x1 = post[X]
    q1 = post[Q]
    lx1 = lam[X]
    lv1 = lam[V]
    lr1 = lam[R]
    lq1 = lam[Q]
    lyp_out = lam[YP]
    # q-dependent coefficients and their q-derivatives at q1.
    if q1 >= 1.0:
        beta = 1.0
        dbeta = 0.0
        S = 0.0
        E = 0.0
        r = 1.0
        dhist = 0.0
    else:
        beta, dbeta = last_interval_dq(q1, h)
        S, r, E, dhist = memory_weights_dq(post, q1, du, u0)
    A, dx1, dv1, dr1 = update_given_order_dq(m, k, c, h, v, v0, v1, q1, beta, dbeta, dhist,
                                             singular_integral_dq(t, h, q1, v0))
    # Implicit function theorem for q1 = qlaw(x1, v1).
    qx, qv = order_grad(law, p, x1, v1)
    if qx != 0.0 or qv != 0.0:
        D = 1.0 - qx * dx1 - qv * dv1
        kap = (lq1 + lx1 * dx1 + lv1 * dv1 + lr1 * dr1) / D
        lx1 += kap * qx
        lv1 += kap * qv
    # The step at fixed q1, the memory part, the mode advance.
    lX, lV, lF, lR, lrg, li0 = update_given_order_vjp(m, k, c, h, q1, beta, A, lx1, lv1, lr1, lyp_out)
    lQ = li0 * singular_integral_dq(t, h, q0, v0)
    if q1 < 1.0:
        memory_vjp(lam, lrg, S, r, E)
    lV, lYP = advance_modes_vjp(lam, h, decay, cnew, cold, lV)
    lam[X] = lX
    lam[V] = lV
    lam[YP] = lYP
    lam[R] = lR
    lam[Q] = lQ
    return lF


@njit(cache=True)
def _backward(traj, params, law, a, umax, nsub, h, u0, du, nodes, dt, wx, wv, ca, wn, grad):
    """Gradient dJ/da of the episode cost (exact for the discrete solver) into ``grad``."""
    n_steps = a.shape[0]
    lam = np.zeros(traj.shape[1])
    for n in range(n_steps - 1, -1, -1):
        post = traj[(n + 1) * nsub]
        gx, gv, ga = stage_cost_grad(post[X], post[V], a[n], wx, wv, ca, dt, wn)
        lam[X] += gx
        lam[V] += gv
        gf = 0.0
        for s in range(nsub - 1, -1, -1):
            k = n * nsub + s
            gf += _substep_vjp(traj[k], traj[k + 1], params, law, h, u0, du, nodes, lam)
        grad[n] = umax * gf + ga


class EpisodeProblem:
    """The episode cost J(a) of a :class:`Plant` from a solver state, with its exact gradient.

    Args:
        plant: the plant (law, parameters, nodes, weights, forcing of the N steps).
        state0: full solver row (``BatchSolver.get_state()[0]``) at the first step.
    """

    def __init__(self, plant: Plant, state0: np.ndarray) -> None:
        self.plant = plant
        self.state0 = np.array(state0, dtype=np.float64)
        n = plant.horizon
        self.traj = np.empty((n * plant.substeps + 1, self.state0.size))
        self.n_evals = 0

    def rollout(self, a: np.ndarray) -> tuple[int, int]:
        """Simulate under ``a`` (N,); returns (status, steps done) and fills ``self.traj``."""
        pl = self.plant
        nd = pl.nodes
        return _forward(self.state0, pl.params, pl.law_code, np.ascontiguousarray(a, dtype=np.float64),
                        pl.forcing, pl.max_force, pl.substeps, pl.h, nd.arrays, self.traj)

    def states(self) -> np.ndarray:
        """Solver rows at the control instants t_0..t_N of the last rollout, shape (N+1, ncols)."""
        return self.traj[:: self.plant.substeps]

    def cost(self, a: np.ndarray) -> float:
        """Episode cost J(a); inf if the rollout fails (order law off its guide, ...)."""
        st, _ = self.rollout(a)
        if st != OK:
            return math.inf
        s = self.states()
        return float(np.sum(self.plant.stage_cost(s[1:, X], s[1:, V], a)))

    def value_and_grad(self, a: np.ndarray) -> tuple[float, np.ndarray]:
        """(J(a), dJ/da) with the adjoint gradient; a failed rollout gets a large finite penalty."""
        self.n_evals += 1
        pl = self.plant
        nd = pl.nodes
        a = np.ascontiguousarray(a, dtype=np.float64)
        st, n_ok = self.rollout(a)
        if st != OK:
            return FAIL_PENALTY * (1.0 + (pl.horizon - n_ok) / pl.horizon), np.zeros_like(a)
        s = self.states()
        J = float(np.sum(pl.stage_cost(s[1:, X], s[1:, V], a)))
        g = np.empty_like(a)
        _backward(self.traj, pl.params, pl.law_code, a, pl.max_force, pl.substeps, pl.h, nd.u0, nd.du,
                  nd.arrays, pl.dt, pl.position_weight, pl.velocity_weight, pl.action_cost, pl.omega_n, g)
        return J, g


def projected_gradient_norm(a: np.ndarray, g: np.ndarray) -> float:
    """max_n |P(a - g) - a| with P the projection on [-1, 1]: zero exactly at a KKT point."""
    return float(np.max(np.abs(np.clip(a - g, -1.0, 1.0) - a))) if a.size else 0.0


@dataclass
class OptimalPlan:
    """The result of one open-loop optimisation (the best of its starting points).

    Attributes:
        actions: the optimal normalised actions a_n in [-1, 1], shape (N,).
        cost: J of the plan on the plant model (equal to the env's J up to float32 action rounding).
        pg_norm: max-norm of the projected gradient at the solution (first-order optimality).
        n_iter, n_evals: L-BFGS-B iterations and function/gradient evaluations (all starts).
        success, message: the optimiser's report for the best start.
        start_costs: the local optimum J reached from each starting point, in order.
    """

    actions: np.ndarray
    cost: float
    pg_norm: float
    n_iter: int
    n_evals: int
    success: bool
    message: str
    start_costs: tuple[float, ...] = ()

    @property
    def start_spread(self) -> float:
        """(max - min) / min of the starts' costs: how well the starting points agree."""
        if len(self.start_costs) < 2:
            return 0.0
        lo = min(self.start_costs)
        return (max(self.start_costs) - lo) / lo if lo > 0 else 0.0


def _start_point(a0: np.ndarray | str, n: int, seed: int) -> np.ndarray:
    if isinstance(a0, str):
        if a0 == "zero":
            return np.zeros(n)
        if a0 == "random":
            return np.random.default_rng(seed).uniform(-1.0, 1.0, n)
        raise ValueError(f"a starting point must be 'zero', 'random' or an array, got {a0!r}")
    start = np.asarray(a0, dtype=np.float64)
    if start.shape != (n,):
        raise ValueError(f"a starting point array must have shape ({n},), got {start.shape}")
    return np.clip(start, -1.0, 1.0)


def solve_episode(
    plant: Plant,
    state0: np.ndarray,
    a0: object = "zero",
    *,
    max_iter: int = 3000,
    pgtol: float = 1e-10,
    seed: int = 0,
) -> OptimalPlan:
    """Minimise J(a) over |a_n| <= 1 by L-BFGS-B with the adjoint gradient.

    Args:
        plant: the plant of the episode (see :func:`agents.base.plant_from_env`).
        state0: the solver row at the first step.
        a0: a starting point (``"zero"``, ``"random"``: uniform in [-1, 1] from ``seed``, the
            k-th random start of a list from ``seed + k``, or an array of N actions) or a
            list of them; the best local optimum is kept.
        max_iter: L-BFGS-B iteration limit per start.
        pgtol: stop when the projected gradient max-norm is below this.
    """
    n = plant.horizon
    starts = list(a0) if isinstance(a0, (list, tuple)) else [a0]
    if not starts:
        raise ValueError("'a0' must hold at least one starting point")
    if n == 0:
        return OptimalPlan(np.zeros(0), 0.0, 0.0, 0, 0, True, "empty horizon", (0.0,))
    prob = EpisodeProblem(plant, state0)
    best = None
    costs = []
    n_iter = 0
    n_random = 0
    for st in starts:
        start = _start_point(st, n, seed + n_random)
        n_random += isinstance(st, str) and st == "random"
        res = minimize(prob.value_and_grad, start, jac=True, method="L-BFGS-B", bounds=[(-1.0, 1.0)] * n,
                       options={"maxiter": max_iter, "maxcor": 30, "ftol": 1e-15, "gtol": pgtol, "maxls": 40})
        a = np.clip(res.x, -1.0, 1.0)
        J, g = prob.value_and_grad(a)
        costs.append(J)
        n_iter += int(res.nit)
        if best is None or J < best[1]:
            best = (a, J, projected_gradient_norm(a, g), bool(res.success), str(res.message))
    a, J, pg, ok, msg = best  # type: ignore[misc]
    return OptimalPlan(a, J, pg, n_iter, prob.n_evals, ok, msg, tuple(costs))


class OptimalControl(Controller):
    """The per-episode optimal open-loop force sequence, replayed as a controller.

    At the first step of an episode (solver time t = 0, or the first call) it reads the
    env's true solver state (``env.unwrapped.solver.get_state()``) and plant
    (:func:`agents.base.plant_from_env`, F0 included), solves :func:`solve_episode`,
    and then returns the planned action of the current step, indexed by the solver's
    time. It never looks at the observation. Plans are kept in ``self.plans``
    (one :class:`OptimalPlan` per episode) as convergence evidence.

    Args:
        env: the made env (single, not vectorised).
        starts: starting points of L-BFGS-B (see :func:`solve_episode`); the problem is
            mildly non-convex for the state-dependent orders, so the default runs two
            (zero and a seeded random sequence) and keeps the better local optimum.
        max_iter, pgtol: optimiser settings (see :func:`solve_episode`).
    """

    name = "optimal"
    needs_env = True

    def __init__(self, env: Any, *, starts: tuple = ("zero", "random"), max_iter: int = 3000,
                 pgtol: float = 1e-10) -> None:
        super().__init__(env)
        self.starts = tuple(starts)
        self.max_iter = max_iter
        self.pgtol = pgtol
        self.plans: list[OptimalPlan] = []
        self._plan: OptimalPlan | None = None
        self._first_step = 0
        self._state0: np.ndarray | None = None

    def reset(self) -> None:
        """Drop the current plan; the next call plans again."""
        self._plan = None
        self._state0 = None

    def plan(self) -> OptimalPlan:
        """Plan from the env's current state for the rest of its episode."""
        solver = self.env.unwrapped.solver
        if solver.scheme != "trapezoid":
            raise ControllerError(f"the optimal controller differentiates the trapezoidal step; the env uses "
                                  f"scheme={solver.scheme!r}: make it with scheme='trapezoid'")
        state0 = solver.get_state()[0]
        plant = plant_from_env(self.env)
        result = solve_episode(plant, state0, list(self.starts), max_iter=self.max_iter, pgtol=self.pgtol)
        self._plan = result
        self._state0 = state0
        self._first_step = int(round(state0[T] / solver.dt))
        self.plans.append(result)
        return result

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The planned action of the current step (plans first if a new episode started)."""
        solver = self.env.unwrapped.solver
        row = solver.state[0]
        n_now = int(round(row[T] / solver.dt))
        fresh = n_now == 0 and (self._state0 is None or not np.array_equal(row, self._state0))
        if self._plan is None or fresh or n_now < self._first_step:
            self.plan()
        i = n_now - self._first_step
        plan = self._plan
        if plan is None or i >= plan.actions.size:
            return np.zeros(1)
        return np.array([plan.actions[i]])
