"""The environment as data plus pure functions, shared by the single and the vector env.

Nothing here holds state: the configuration is the frozen :class:`.config.EnvConfig`; the
functions below map arrays over N environments (a batch of one for the single env) to forces,
costs, observations and termination codes. The physics itself is not here: both environments
advance a :class:`fracdamp_env.BatchSolver`, so the equations of motion exist once, in
:mod:`fracdamp_env.kernel`; the reward is :mod:`.reward`.

Conventions (per environment i, control step n, t_n = n dt):

* action a_n in [-1, 1] (clipped), control force u_n = a_n max_force (N);
* total force on [t_n, t_n + dt): F_n = F0(t_n + dt/2) + u_n, held constant (zero-order
  hold; F0 sampled at the midpoint of the interval). An impulse forcing is applied as
  the initial velocity v0 += impulse / mass instead;
* cost c_n = (w_x x_{n+1}^2 + w_v (v_{n+1}/omega_ref)^2 + rho a_n^2) dt, reward
  r_n = -c_n - penalty_n; omega_ref is the nominal ``omega_n`` (not the randomised one),
  so the cost function is the same in every episode;
* termination when the solver rejects a step (left_guide, order out of range,
  non-finite, no convergence: the state stays at its last valid value) or when
  |x| > guide_length or |v| > velocity_limit ("out_of_bounds"); the penalty is then
  the worst cost rate inside the bounds times the remaining horizon,
  penalty_n = c_max max(horizon - t_n, dt), c_max = w_x L^2 + w_v (v_lim/omega_ref)^2 + rho,
  so that leaving the admissible region never costs less than staying in it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..kernel.special import coefs_at, singular_at
from ..kernel.vmath import vlog
from ..model.layout import EP, FP, FPP, NON_FINITE, PHI, PHI0, RP, SP, VI, XP, YP, YPP, K, M, Q, R, T, V, X
from ..util.validation import real_array
from .reward import stage_cost, termination_penalty
from .task_config import N_FULL_SCALARS, OUT_OF_BOUNDS, EnvConfig, external_force


@njit(cache=True, error_model="numpy")
def _clip_into(a, out):
    """out[i] = a[i] clipped to [-1, 1] for the flat array ``a``; False if any entry is not finite."""
    ok = True
    for i in range(a.shape[0]):
        x = a[i]
        ok = ok and math.isfinite(x)
        out[i] = -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
    return ok


def clip_actions(actions: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Actions as float64 (N,) clipped to [-1, 1] (into ``out`` if given); ValueError naming 'actions' if any
    entry is not finite, TypeError if they are not numbers.

    One compiled pass for float32 and float64 arrays (about 3 us at N = 1024 against 19 us
    for the numpy expression), numpy for anything else.
    """
    a = actions if isinstance(actions, np.ndarray) and actions.dtype in (np.float32, np.float64) else (
        _numeric("actions", actions))
    flat = a.reshape(-1)
    if out is None or out.shape != flat.shape:
        out = np.empty(flat.shape)
    if not _clip_into(flat, out):
        raise ValueError(f"'actions' must be finite, got {np.asarray(actions)!r}")
    return out


def total_force(config: EnvConfig, t: np.ndarray, a: np.ndarray) -> np.ndarray:
    """F_n = F0(t_n + dt/2) + a_n max_force (N) over arrays t (s) and clipped actions a."""
    return external_force(config.forcing, t + 0.5 * config.dt) + config.max_force * a


def eval_constants(config: EnvConfig) -> np.ndarray:
    """The config as the constant vector read by :func:`evaluate`."""
    return np.array([config.position_weight, config.velocity_weight, config.action_cost, config.dt,
                     config.omega_n, config.guide_length, config.velocity_limit,
                     1.0 if config.observation == "full" else 0.0, 1.0 if config.scheme == "am3" else 0.0])


def observation_bounds(config: EnvConfig, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the observation (float32); see the env docstring for the layout."""
    L, vl = config.guide_length, config.velocity_limit
    if config.observation == "default":
        high = np.array([L, vl, 1.0])
        low = np.array([-L, -vl, 0.0])
    else:
        tmax = 10.0 * config.horizon
        dmax = 2.0 * vl * max(1.0, tmax)
        high = np.concatenate([[L, vl, 1.0, dmax, tmax, vl, vl, 2.0 * vl * tmax], np.full(n_modes, 2.0 * vl)])
        if config.scheme == "am3":
            fmax = config.max_force + (abs(config.forcing.amplitude) if config.forcing.kind == "harmonic" else 0.0)
            if config.forcing.kind == "callable":
                fmax = math.inf
            high = np.concatenate([high, [L, dmax, vl, dmax, dmax, fmax, fmax]])
        low = -high
        low[2] = 0.0
        low[4] = 0.0
    return low.astype(np.float32), high.astype(np.float32)


EVAL_COST, EVAL_CODE, EVAL_DERIV, EVAL_ENERGY = range(4)
"""Columns of the ``out`` array of :func:`evaluate`."""


@njit(inline="always", error_model="numpy")
def _observations(S, lo, n, d_, vi_, omega, noise, bounds, obs, full, am3):
    """Write the clipped (noisy) observations of rows lo:lo+n: entry k is scale * column + plus * v0
    (plus = 1 for the velocities y + v0; see the env docstring for the layout), or D^q x (``d_``)."""
    dim = obs.shape[1]
    noisy = noise.shape[0] > 0
    nm = omega.shape[0]
    for k in range(dim):
        # observation k is scale src + plus v0 (plus = 1 for the velocities y + v0), see the env docstring
        scale = 1.0
        plus = 0.0
        if k == 3 and full:
            src = d_
        else:
            c = X
            if k == 0:
                c = X
            elif k == 1:
                c = V
            elif k == 2:
                c = Q
            elif k == 4:
                c = T
            elif k == 5:
                c = VI
            elif k == 6:
                c = YP
                plus = 1.0
            elif k == 7:
                c = PHI0
            elif k < N_FULL_SCALARS + nm:
                c = PHI + k - N_FULL_SCALARS
                scale = omega[k - N_FULL_SCALARS]
            elif am3:
                e = k - N_FULL_SCALARS - nm
                c = (XP, RP, YPP, SP, EP, FP, FPP)[e]
                plus = 1.0 if e == 2 else 0.0
            src = S[c, lo:lo + n]
        blo = bounds[0, k]
        bhi = bounds[1, k]
        for i in range(n):
            val = scale * src[i] + plus * vi_[i]
            val = val + noise[lo + i, k] if noisy else val
            obs[lo + i, k] = blo if not (val >= blo) else (bhi if val > bhi else val)  # NaN -> lower bound




@njit(cache=True, nogil=True, error_model="numpy")
def evaluate_soa(S, P, status, a, const, omega, qpar, noise, bounds, obs, out, lo, hi):
    """Observation, cost, termination code, D^q x and energy of rows lo:hi after a step.

    ``S``/``P`` are the solver's column-major state and parameters
    (:attr:`fracdamp_env.BatchSolver.state_columns`, ``params_columns``: column i is
    oscillator i), ``status`` its step status (0 after a reset), ``a`` the clipped
    actions (0 after a reset), ``const`` from :func:`eval_constants`, ``omega`` the
    memory node frequencies, ``qpar`` the solver's node parameters (``nodes.qpar``, for
    the 1/Gamma(3-q) of D^q x), ``noise`` an (N, dim) array added to the observations
    (or an empty array for none) and ``bounds`` the (2, dim) observation bounds; these
    and ``obs``/``out`` are indexed by oscillator. Writes the clipped float32
    observations into ``obs[lo:hi]`` and cost, termination code, D^q x and energy into
    the columns of ``out[lo:hi]`` (N, 4). Loops run over rows innermost, so they
    vectorise; rows are independent and the GIL is released, so disjoint row blocks may
    be evaluated from several threads.
    """
    wx, wv, rho, dt, om, xl, vl, full = const[0], const[1], const[2], const[3], const[4], const[5], const[6], const[7]
    am3 = const[8] != 0.0
    n = hi - lo
    x_ = S[X, lo:hi]
    v_ = S[V, lo:hi]
    q_ = S[Q, lo:hi]
    t_ = S[T, lo:hi]
    vi_ = S[VI, lo:hi]
    r_ = S[R, lo:hi]
    m_ = P[M, lo:hi]
    k_ = P[K, lo:hi]
    d_ = np.empty(n)
    cost_ = np.empty(n)
    code_ = np.empty(n)
    en_ = np.empty(n)
    a_ = a[lo:hi]
    st_ = status[lo:hi]
    du, u0, lq = qpar[0], qpar[1], qpar[2]
    # contiguous arrays only, so that this loop vectorises; then the strided copy into out
    for i in range(n):
        x = x_[i]
        v = v_[i]
        q = q_[i]
        t = t_[i]
        gi = coefs_at(du, u0, lq, q)[3]
        d_[i] = singular_at(t, q, vi_[i], gi, vlog(t) if t > 0.0 else 0.0) + r_[i]
        ai = a_[i]
        st = st_[i]
        bad = not (math.isfinite(x) and math.isfinite(v))
        out_b = abs(x) > xl or abs(v) > vl
        code_[i] = st if st != 0 else (NON_FINITE if bad else (OUT_OF_BOUNDS if out_b else 0))
        cost_[i] = stage_cost(x, v, ai, wx, wv, rho, dt, om)
        en_[i] = 0.5 * m_[i] * v * v + 0.5 * k_[i] * x * x
    for i in range(n):
        out[lo + i, EVAL_COST] = cost_[i]
        out[lo + i, EVAL_CODE] = code_[i]
        out[lo + i, EVAL_DERIV] = d_[i]
        out[lo + i, EVAL_ENERGY] = en_[i]
    _observations(S, lo, n, d_, vi_, omega, noise, bounds, obs, full != 0.0, am3)


@njit(cache=True, nogil=True)
def evaluate(state, params, status, a, const, omega, qpar, noise, bounds, obs, out):
    """:func:`evaluate_soa` for row-major ``state``/``params`` (the solver's ``state``, ``params``
    or rows taken from them): the rows are copied into columns and evaluated; same outputs."""
    n = state.shape[0]
    S = np.empty((state.shape[1], n))
    P = np.empty((params.shape[1], n))
    for i in range(n):
        for c in range(state.shape[1]):
            S[c, i] = state[i, c]
        for c in range(params.shape[1]):
            P[c, i] = params[i, c]
    evaluate_soa(S, P, status, a, const, omega, qpar, noise, bounds, obs, out, 0, n)


def _numeric(name: str, value: object) -> np.ndarray:
    """``value`` as a float64 array, or TypeError naming ``name`` (strings, bools, complex, dicts, None, ...;
    :func:`fracdamp_env.util.validation.real_array`)."""
    return real_array(name, value)


def clip_action(action: object) -> float:
    """One action as a float clipped to [-1, 1] (the scalar case of :func:`clip_actions`)."""
    if isinstance(action, np.ndarray) and action.shape == (1,) and action.dtype.kind == "f":
        a = float(action[0])
    else:
        arr = _numeric("action", action)
        if arr.shape != (1,):
            raise ValueError(f"'action' must have shape (1,), got shape {arr.shape}")
        a = float(arr[0])
    if not math.isfinite(a):
        raise ValueError(f"'action' must be finite, got {action!r}")
    return -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)


# Rows of the float results of :func:`evaluate_step`: the reward, then the info arrays.
(RES_REWARD, RES_PENALTY, RES_T, RES_Q, RES_FORCE, RES_U, RES_DERIV, RES_ENERGY, RES_COST) = range(9)
# Rows of its flags: terminated, truncated, done (= terminated or truncated).
FLAG_TERM, FLAG_TRUNC, FLAG_DONE = range(3)


@njit(cache=True, nogil=True, error_model="numpy")
def evaluate_step(S, P, status, a, const, omega, qpar, noise, bounds, obs, out, steps, done_before, scal, res,
                  codes, flags, force, u, lo, hi):
    """:func:`evaluate_soa` for rows lo:hi of a vector step, then their rewards, flags and info values.

    After the observation pass (into ``obs``, ``out``), in one loop: ``steps`` (int64 step
    counts) is advanced by one; code = out's termination code, terminated = code != 0,
    penalty = :func:`penalty` for the terminated (scal = (dt, horizon, worst cost rate,
    max steps or -1); t_n = steps dt before the step), reward = -cost - penalty,
    truncated = steps >= max steps. Envs in ``done_before`` were reset instead of stepped
    (NEXT_STEP autoreset): reward, penalty and code 0, flags False. Writes the rows
    RES_* of ``res`` (reward, penalty, then the info arrays t = steps dt, q, force, u,
    D^q x, energy, cost), ``codes`` and the rows FLAG_* of the bool array ``flags``: the
    numbers of the numpy expressions of the single env. Blocks are independent and the
    GIL is released, like :func:`evaluate_soa`.
    """
    evaluate_soa(S, P, status, a, const, omega, qpar, noise, bounds, obs, out, lo, hi)
    dt, horizon, worst_rate, max_steps = scal[0], scal[1], scal[2], scal[3]
    # short loops over 1-D rows without branches, so that each vectorises
    ft, ftr, fd = flags[FLAG_TERM], flags[FLAG_TRUNC], flags[FLAG_DONE]
    for i in range(lo, hi):
        db = done_before[i]
        code = 0 if db else np.int64(out[i, EVAL_CODE])
        st = steps[i] + 1
        steps[i] = st
        tr = (not db) and max_steps >= 0.0 and st >= max_steps
        codes[i] = code
        ft[i] = code != 0
        ftr[i] = tr
        fd[i] = code != 0 or tr
    rw, pn = res[RES_REWARD], res[RES_PENALTY]
    for i in range(lo, hi):
        t_n = (steps[i] - 1) * dt
        p = termination_penalty(worst_rate, horizon, dt, t_n) if codes[i] != 0 else 0.0
        pn[i] = p
        rw[i] = 0.0 if done_before[i] else -out[i, EVAL_COST] - p
    tt = res[RES_T]
    for i in range(lo, hi):
        tt[i] = steps[i] * dt
    for row, src in ((RES_Q, S[Q]), (RES_FORCE, force), (RES_U, u)):
        dst = res[row]
        for i in range(lo, hi):
            dst[i] = src[i]
    for row, col in ((RES_DERIV, EVAL_DERIV), (RES_ENERGY, EVAL_ENERGY), (RES_COST, EVAL_COST)):
        dst = res[row]
        for i in range(lo, hi):
            dst[i] = out[i, col]


@njit(cache=True, parallel=True, nogil=True)
def evaluate_blocks(S, P, status, a, const, omega, qpar, noise, bounds, obs, out, steps, done_before, scal, res,
                    codes, flags, force, u, edges):
    """:func:`evaluate_step` on the row blocks edges[b]:edges[b+1], on numba's thread pool (the blocks
    that :meth:`fracdamp_env.BatchSolver.step_unchecked` passes to ``after_blocks``; same results as one block)."""
    for b in prange(edges.shape[0] - 1):
        evaluate_step(S, P, status, a, const, omega, qpar, noise, bounds, obs, out, steps, done_before, scal, res,
                      codes, flags, force, u, edges[b], edges[b + 1])


def penalty(config: EnvConfig, t_n: float) -> float:
    """Termination penalty c_max max(horizon - t_n, dt) of an episode ending in the step from t_n (s)
    (:func:`.reward.termination_penalty`)."""
    return float(termination_penalty(config.worst_cost_rate, config.horizon, config.dt, float(t_n)))
