"""The reward: the stage cost of a control step, its gradient, and the termination penalty.

The one definition of each, and of the default weights (:data:`POSITION_WEIGHT`,
:data:`VELOCITY_WEIGHT`, :data:`ACTION_COST`); the environments (compiled, :mod:`.step`), the PD tuning, the LQR
design, the optimal control and its adjoint (:mod:`agents`) all call these.

* stage cost c_n = (w_x x_{n+1}^2 + w_v (v_{n+1}/omega)^2 + rho a_n^2) dt, with the post-step state,
  the clipped normalised action a_n and the nominal omega_n: a Riemann sum of the continuous cost
  int (x^2 + (v/omega_n)^2 + rho a^2) dt, so its meaning does not change with dt; the reward is
  r_n = -c_n - penalty_n;
* the termination penalty c_max max(T - t_n, dt) for an episode that ends in the step from t_n,
  with c_max = w_x L^2 + w_v (v_lim/omega)^2 + rho the largest cost rate inside the bounds: leaving
  the admissible region never costs less than staying in it until the horizon T.

The functions take scalars (inside compiled loops) or numpy arrays (from Python).
"""

from __future__ import annotations

from numba import njit

from ..kernel import caching

caching.ready()  # numba's caches usable and current before the first compiled function is defined

POSITION_WEIGHT = 1.0
"""w_x, the default weight of x^2 in the stage cost (per m^2)."""
VELOCITY_WEIGHT = 1.0
"""w_v, the default weight of (v/omega_n)^2 in the stage cost (per m^2)."""
ACTION_COST = 0.1
"""rho, the default weight of the normalised action a^2 in the stage cost."""


@njit(cache=True, forceinline=True, error_model="numpy")
def stage_cost(x1, v1, a, wx, wv, rho, dt, omega):
    """c_n = (w_x x_{n+1}^2 + w_v (v_{n+1}/omega)^2 + rho a_n^2) dt (the env's -reward without a penalty)."""
    vs = v1 / omega
    return (wx * x1 * x1 + wv * vs * vs + rho * a * a) * dt


@njit(cache=True, forceinline=True, error_model="numpy")
def stage_cost_grad(x1, v1, a, wx, wv, rho, dt, omega):
    """(dc/dx_{n+1}, dc/dv_{n+1}, dc/da_n) of :func:`stage_cost`."""
    return 2.0 * dt * wx * x1, 2.0 * dt * wv * v1 / (omega * omega), 2.0 * dt * rho * a


def quadratic_weights(wx: float, wv: float, rho: float, dt: float, omega: float) -> tuple[float, float, float]:
    """(q_x, q_v, q_a) with :func:`stage_cost` = q_x x^2 + q_v v^2 + q_a a^2: the cost as a quadratic form (LQR)."""
    return dt * wx, dt * wv / omega**2, dt * rho


@njit(cache=True, forceinline=True, error_model="numpy")
def termination_penalty(worst_rate, horizon, dt, t_n):
    """c_max max(T - t_n, dt): the penalty of an episode that ends in the step from t_n (s)."""
    return worst_rate * max(horizon - t_n, dt)


def worst_cost_rate(wx: float, wv: float, rho: float, guide_length: float, velocity_limit: float,
                    omega: float) -> float:
    """c_max = w_x L^2 + w_v (v_lim/omega)^2 + rho: the largest cost per second inside |x| <= L, |v| <= v_lim."""
    return wx * guide_length**2 + wv * (velocity_limit / omega) ** 2 + rho
