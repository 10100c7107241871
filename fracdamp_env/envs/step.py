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
from typing import Any

import numpy as np
from numba import njit, prange

from ..kernel.block import step_block
from ..kernel.options import scheme_njit
from ..kernel.rows import scalar_row_am3, scalar_row_trapezoid, step_columns
from ..kernel.special import caputo_derivative
from ..model.layout import (
    EP,
    FP,
    FPP,
    NODE_OMEGA,
    NODE_QPAR,
    NON_FINITE,
    PHI,
    PHI0,
    RP,
    SP,
    VI,
    XP,
    YP,
    YPP,
    K,
    M,
    Q,
    R,
    T,
    V,
    X,
)
from ..util.thread_choice import run_compiled
from ..util.validation import real_array
from .config import N_FULL_SCALARS, OUT_OF_BOUNDS, EnvConfig, external_force
from .ground_motion import GroundRecords
from .reward import stage_cost, termination_penalty

# The constant vector of a step (:func:`step_constants`), by name.
(C_WX, C_WV, C_RHO, C_DT, C_OMEGA, C_L, C_VLIM, C_FULL, C_AM3, C_HORIZON, C_WORST, C_MAX_STEPS, C_MAX_FORCE,
 C_LAW, C_NSUB, C_H, C_HAS_F0) = range(17)

# Rows of the float results of a step (:func:`after_step`): the reward, the info values (rows INFO_LO:INFO_HI,
# in the order of INFO_KEYS), the termination code, the clipped action and the external force F0 (input).
(RES_REWARD, RES_T, RES_Q, RES_FORCE, RES_U, RES_DERIV, RES_ENERGY, RES_COST, RES_PENALTY, RES_CODE, RES_A,
 RES_F0) = range(12)
N_RES = 12
INFO_KEYS = ("t", "q", "force", "u", "derivative", "energy", "cost", "penalty")
"""The ``info`` keys of a step: the rows RES_T..RES_PENALTY of the results, in this order."""
INFO_LO, INFO_HI = RES_T, RES_PENALTY + 1
INFO_ROWS = tuple(zip(INFO_KEYS, range(INFO_LO, INFO_HI), strict=True))
"""(key, row of the results) of each ``info`` value."""
# Rows of its flags: terminated, truncated, done (= terminated or truncated).
FLAG_TERM, FLAG_TRUNC, FLAG_DONE = range(3)


def step_constants(config: EnvConfig, solver: object, max_episode_steps: int | None) -> np.ndarray:
    """The config and the solver's step as the constant vector of a step, read by name (``C_*``): the reward
    weights, dt, the reference omega, the bounds, the observation kind, the scheme, the horizon, the worst cost
    rate, the step limit (-1: none, the single env's TimeLimit truncates), max_force, the law code, the
    sub-step count and size, and whether F0 is non-zero after t = 0 (a harmonic or callable forcing)."""
    w = config.reward
    return np.array([w.position_weight, w.velocity_weight, w.action_cost, config.stepping.dt,
                     config.plant.omega_n, config.plant.guide_length, config.velocity_limit,
                     1.0 if config.sensors.observation == "full" else 0.0,
                     1.0 if config.stepping.scheme == "am3" else 0.0,
                     config.horizon, config.worst_cost_rate,
                     -1.0 if max_episode_steps is None else float(max_episode_steps), config.actuator.max_force,
                     float(solver.law.code), float(solver.substeps), solver.h,  # type: ignore[attr-defined]
                     1.0 if config.forcing.kind in ("harmonic", "callable", "seismic") else 0.0])


@njit(cache=True, forceinline=True, error_model="numpy")
def _forces_into(actions, const, res, force, u, lo, hi):
    """The clipped actions, the control u = max_force a and the total force F = F0 + u of rows lo:hi into
    ``res[RES_A]``, ``u`` and ``force`` (F0 from ``res[RES_F0]`` when ``const[C_HAS_F0]``, else 0); False, with
    nothing written, if an action is not finite: the check comes first, so a refused action writes nothing.
    The one definition of the force of a step, F_n = F0(t_n + dt/2) + max_force a_n."""
    for i in range(lo, hi):
        if not math.isfinite(actions[i]):
            return False
    mf = const[C_MAX_FORCE]
    f0 = const[C_HAS_F0] != 0.0
    a_, f0_ = res[RES_A], res[RES_F0]
    for i in range(lo, hi):
        x = actions[i]
        a = -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
        a_[i] = a
        ui = mf * a
        u[i] = ui
        force[i] = (f0_[i] if f0 else 0.0) + ui
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def forces_into(actions, const, res, force, u):
    """:func:`_forces_into` for all rows (the path of a Python order law or of several threads)."""
    return _forces_into(actions, const, res, force, u, 0, actions.shape[0])


def action_array(name: str, actions: object, shape: tuple[int, ...]) -> np.ndarray:
    """``actions`` as a float32/float64 array of one of the shapes ``shape`` (single env: (1,); vector env:
    (N, 1) or (N,)), flattened; TypeError naming ``name`` if they are not real numbers, ValueError for another
    shape (finiteness is checked by :func:`forces_into`). Nothing is written."""
    if isinstance(actions, np.ndarray) and actions.dtype in (np.float32, np.float64):
        a = actions
    else:
        try:
            np.shape(actions)
        except ValueError:  # ragged nested sequences
            raise TypeError(f"'{name}' must be an array of shape {shape[0]}, got {actions!r}") from None
        a = real_array(name, actions)
    if a.shape not in shape:
        raise ValueError(f"'{name}' must have shape {shape[0]}, got shape {a.shape}")
    return a.reshape(-1)


def midpoint_external_force(config: EnvConfig, steps: np.ndarray) -> np.ndarray:
    """F0(t_n + dt/2) (N) of the steps n = ``steps`` (t_n = n dt): the external part of the force of a step
    (:func:`forces_into` adds max_force a)."""
    return external_force(config.forcing, steps * config.stepping.dt + 0.5 * config.stepping.dt)


def observation_bounds(config: EnvConfig, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the observation (float32); see the env docstring for the layout."""
    L, vl = config.plant.guide_length, config.velocity_limit
    if config.sensors.observation == "default":
        high = np.array([L, vl, 1.0])
        low = np.array([-L, -vl, 0.0])
    else:
        tmax = 10.0 * config.horizon
        dmax = 2.0 * vl * max(1.0, tmax)
        high = np.concatenate([[L, vl, 1.0, dmax, tmax, vl, vl, 2.0 * vl * tmax], np.full(n_modes, 2.0 * vl)])
        if config.stepping.scheme == "am3":
            f0_max = abs(config.forcing.amplitude) if config.forcing.kind == "harmonic" else 0.0
            fmax = config.actuator.max_force + f0_max
            if config.forcing.kind in ("callable", "seismic"):
                fmax = math.inf
            high = np.concatenate([high, [L, dmax, vl, dmax, dmax, fmax, fmax]])
        low = -high
        low[2] = 0.0
        low[4] = 0.0
    return low.astype(np.float32), high.astype(np.float32)


@njit(cache=True, forceinline=True, error_model="numpy")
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
def observe(S, P, status, const, omega, qpar, noise, bounds, obs, res, lo, hi):
    """Observation, cost, termination code, D^q x and energy of rows lo:hi after a step (or a reset).

    ``S``/``P`` are the solver's column-major state and parameters
    (:attr:`fracdamp_env.BatchSolver.state_columns`, ``params_columns``: column i is
    oscillator i), ``status`` its step status (0 after a reset), ``const`` from
    :func:`step_constants`, ``omega`` the memory node frequencies, ``qpar`` the solver's node
    parameters (``nodes.qpar``, for :func:`fracdamp_env.kernel.special.caputo_derivative`),
    ``noise`` an (N, dim) array added to the observations (or an empty array for none) and
    ``bounds`` the (2, dim) observation bounds; these and ``obs``/``res`` are indexed by oscillator.
    Reads the clipped actions from ``res[RES_A]`` (0 after a reset); writes the clipped float32
    observations into ``obs[lo:hi]`` and cost, code, D^q x and energy into the rows RES_COST,
    RES_CODE, RES_DERIV, RES_ENERGY of ``res``. Loops run over rows innermost, so they vectorise;
    rows are independent and the GIL is released, so disjoint row blocks may be evaluated from
    several threads.
    """
    wx, wv, rho, dt, om, xl, vl = const[C_WX], const[C_WV], const[C_RHO], const[C_DT], const[C_OMEGA], const[C_L], \
        const[C_VLIM]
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
    a_ = res[RES_A, lo:hi]
    st_ = status[lo:hi]
    # contiguous arrays only, so that this loop vectorises; then the copy into res
    for i in range(n):
        x = x_[i]
        v = v_[i]
        d_[i] = caputo_derivative(t_[i], q_[i], vi_[i], r_[i], qpar)
        st = st_[i]
        bad = not (math.isfinite(x) and math.isfinite(v))
        out_b = abs(x) > xl or abs(v) > vl
        code_[i] = st if st != 0 else (NON_FINITE if bad else (OUT_OF_BOUNDS if out_b else 0))
        cost_[i] = stage_cost(x, v, a_[i], wx, wv, rho, dt, om)
        en_[i] = 0.5 * m_[i] * v * v + 0.5 * k_[i] * x * x
    # element by element: a slice assignment would compile numba's shape check and its formatted message
    cost, code, deriv, energy = res[RES_COST], res[RES_CODE], res[RES_DERIV], res[RES_ENERGY]
    for i in range(n):
        cost[lo + i] = cost_[i]
        code[lo + i] = code_[i]
        deriv[lo + i] = d_[i]
        energy[lo + i] = en_[i]
    _observations(S, lo, n, d_, vi_, omega, noise, bounds, obs, const[C_FULL] != 0.0, const[C_AM3] != 0.0)


@njit(cache=True, nogil=True)
def observe_copy(state, params, const, omega, qpar, noise, bounds, obs, res):
    """:func:`observe` for row-major ``state``/``params`` (rows taken from the solver's, e.g. those just reset),
    status 0 and no action: the rows are copied into columns and observed; ``obs``/``res`` as there."""
    n = state.shape[0]
    S = np.empty((state.shape[1], n))
    P = np.empty((params.shape[1], n))
    for i in range(n):
        for c in range(state.shape[1]):
            S[c, i] = state[i, c]
        for c in range(params.shape[1]):
            P[c, i] = params[i, c]
    res[RES_A, :] = 0.0
    lo = np.int64(0)  # not the literal 0, which would compile a second observe
    observe(S, P, np.zeros(n, np.int64), const, omega, qpar, noise, bounds, obs, res, lo, n)


@njit(inline="always", error_model="numpy")
def after_step(S, P, status, const, omega, qpar, noise, bounds, obs, res, flags, steps, done_before, force, u, lo,
               hi):
    """:func:`observe` for rows lo:hi of a step, then their rewards, flags and info values.

    After the observation pass, in one loop: ``steps`` (int64 step counts) is advanced by one;
    terminated = code != 0, penalty = :func:`.reward.termination_penalty` for the terminated
    (t_n = steps dt before the step), reward = -cost - penalty, truncated = steps >= the step
    limit (C_MAX_STEPS; -1: none). Rows in ``done_before`` were reset instead of stepped
    (NEXT_STEP autoreset): reward, penalty and code 0, flags False. Writes the rows RES_* of
    ``res`` (reward, penalty, code, then the info arrays t = steps dt, q, force, u, D^q x,
    energy, cost) and the rows FLAG_* of the bool array ``flags``. Blocks are independent and the
    GIL is released, like :func:`observe`.
    """
    observe(S, P, status, const, omega, qpar, noise, bounds, obs, res, lo, hi)
    dt, horizon, worst_rate, max_steps = const[C_DT], const[C_HORIZON], const[C_WORST], const[C_MAX_STEPS]
    # short loops over 1-D rows without branches, so that each vectorises
    ft, ftr, fd = flags[FLAG_TERM], flags[FLAG_TRUNC], flags[FLAG_DONE]
    cd = res[RES_CODE]
    for i in range(lo, hi):
        db = done_before[i]
        code = 0.0 if db else cd[i]
        st = steps[i] + 1
        steps[i] = st
        tr = (not db) and max_steps >= 0.0 and st >= max_steps
        cd[i] = code
        ft[i] = code != 0.0
        ftr[i] = tr
        fd[i] = code != 0.0 or tr
    rw, pn, cost = res[RES_REWARD], res[RES_PENALTY], res[RES_COST]
    for i in range(lo, hi):
        t_n = (steps[i] - 1) * dt
        p = termination_penalty(worst_rate, horizon, dt, t_n) if cd[i] != 0.0 else 0.0
        pn[i] = p
        rw[i] = 0.0 if done_before[i] else -cost[i] - p
    tt = res[RES_T]
    for i in range(lo, hi):
        tt[i] = steps[i] * dt
    for row, src in ((RES_Q, S[Q]), (RES_FORCE, force), (RES_U, u)):
        dst = res[row]
        for i in range(lo, hi):
            dst[i] = src[i]


def _block_after(am3: bool) -> Any:
    """The block of a threaded step (:func:`_compiled_steps`' ``threads``) of one scheme, compiled on its first
    call."""

    @scheme_njit(am3, cache=True, nogil=True, error_model="numpy")
    def block_after(S, P, const, nodes, status, bounds, steps, force, u, res, flags, done_before, noise, obs, lo,
                    hi):
        """Rows lo:hi under the forces already set: the batch loops, then :func:`after_step` (a block of
        ``threads``)."""
        step_block(S, P, force, np.int64(const[C_LAW]), np.int64(const[C_NSUB]), const[C_H], nodes, status, lo, hi,
                   am3)
        after_step(S, P, status, const, nodes[NODE_OMEGA], nodes[NODE_QPAR], noise, bounds, obs, res, flags, steps,
                   done_before, force, u, lo, hi)

    return block_after


_block_after_trapezoid = _block_after(False)
_block_after_am3 = _block_after(True)


def _compiled_steps(am3: bool) -> dict[str, Any]:
    """The env's step of one scheme on each compiled path of :meth:`fracdamp_env.BatchSolver.step_plan`, by path
    name ("rows", "block", "threads"), each compiled on its first call. ``am3`` is a closure constant, so numba
    types only that scheme's kernel, and a path compiles only its own: the single env never compiles the batch
    loops, and a batch on one thread never compiles the threaded step. Each returns False, with nothing written,
    for a non-finite action (:func:`_forces_into` checks them all first), else True.

    The closures capture nothing but ``am3``, a constant; the compiled functions they call are module globals
    chosen by it: numba keys a closure's cache entry by the pickle of its captured values, and a captured
    compiled function pickles differently in every process, so its cache would never be found again."""

    @scheme_njit(am3, cache=True, nogil=True, error_model="numpy")
    def rows(S, P, const, nodes, status, bounds, steps, force, u, res, flags, done_before, noise, actions, obs, lo,
             hi):
        """Rows lo:hi: the forces, the kernel's row-by-row step (:func:`.rows.step_columns`), :func:`after_step`."""
        if not _forces_into(actions, const, res, force, u, lo, hi):
            return False
        law, nsub, h = np.int64(const[C_LAW]), np.int64(const[C_NSUB]), const[C_H]
        if am3:
            step_columns(scalar_row_am3, S, P, force, law, nsub, h, nodes, status, lo, hi)
        else:
            step_columns(scalar_row_trapezoid, S, P, force, law, nsub, h, nodes, status, lo, hi)
        after_step(S, P, status, const, nodes[NODE_OMEGA], nodes[NODE_QPAR], noise, bounds, obs, res, flags, steps,
                   done_before, force, u, lo, hi)
        return True

    @scheme_njit(am3, cache=True, nogil=True, error_model="numpy")
    def block(S, P, const, nodes, status, bounds, steps, force, u, res, flags, done_before, noise, actions, obs,
              lo, hi):
        """Rows lo:hi: the forces, the kernel's batch loops (:func:`.block.step_block`), :func:`after_step`."""
        if not _forces_into(actions, const, res, force, u, lo, hi):
            return False
        step_block(S, P, force, np.int64(const[C_LAW]), np.int64(const[C_NSUB]), const[C_H], nodes, status, lo, hi,
                   am3)
        after_step(S, P, status, const, nodes[NODE_OMEGA], nodes[NODE_QPAR], noise, bounds, obs, res, flags, steps,
                   done_before, force, u, lo, hi)
        return True

    @scheme_njit(am3, cache=True, nogil=True, parallel=True, error_model="numpy")
    def threads(S, P, const, nodes, status, bounds, steps, force, u, res, flags, done_before, noise, actions, obs,
                edges):
        """Every row's force, then the blocks edges[b]:edges[b+1] (:func:`block_after`) on numba's thread pool;
        rows are independent, so the results are those of one block, bit for bit."""
        if not _forces_into(actions, const, res, force, u, 0, actions.shape[0]):
            return False
        for b in prange(edges.shape[0] - 1):
            if am3:
                _block_after_am3(S, P, const, nodes, status, bounds, steps, force, u, res, flags, done_before, noise,
                                 obs, edges[b], edges[b + 1])
            else:
                _block_after_trapezoid(S, P, const, nodes, status, bounds, steps, force, u, res, flags, done_before,
                                       noise, obs, edges[b], edges[b + 1])
        return True

    return {"rows": rows, "block": block, "threads": threads}


_ENV_STEPS = {scheme: _compiled_steps(scheme == "am3") for scheme in ("trapezoid", "am3")}
"""The env's compiled steps by scheme, then by path (:func:`_compiled_steps`)."""


class StepFunction:
    """The step of N environments, defined once: the single env is the case N = 1, the vector env adds its
    autoreset on top.

    A step is, per env i (the conventions of the module docstring): the action checked and clipped and the
    force F = F0(t + dt/2) + max_force a (:func:`_forces_into`), the solver's step under it, then
    :func:`after_step` (observation, cost, termination, penalty, reward, truncation and the info values).
    The solver decides how its rows are stepped (:meth:`fracdamp_env.BatchSolver.step_plan`); on its compiled
    paths (row by row, the vectorised loops, several blocks on numba's thread pool) the whole step is one
    compiled call (:func:`_compiled_steps`); on the others (a Python order law, a Python thread pool) it goes
    through :meth:`fracdamp_env.BatchSolver.step_unchecked`, with :func:`after_step` on each block.

    Attributes (one entry per env): ``steps`` the step counts since the last reset (int64), ``force`` and
    ``u`` the total and the control force of the last step (N); ``const`` the constant vector
    (:func:`step_constants`), ``bounds`` the (2, dim) observation bounds. ``vector``: the actions of a
    vector env, (N, 1) or (N,), else the single env's (1,).
    """

    def __init__(self, config: EnvConfig, solver: object, max_episode_steps: int | None = None,
                 vector: bool = True) -> None:
        n = solver.num  # type: ignore[attr-defined]
        self.config = config
        self.solver = solver
        self.num = n
        self.const = step_constants(config, solver, max_episode_steps)
        low, high = observation_bounds(config, solver.nodes.n_modes)  # type: ignore[attr-defined]
        self.bounds = np.stack([low, high]).astype(np.float64)  # the compiled observation's (no pending actions)
        self.noise_dim = low.size
        self.delay = config.actuator.delay
        self.pending = np.zeros((n, self.delay))  # the actions still to act, oldest first (action_delay)
        self._show_pending = self.delay > 0 and config.sensors.observation == "full"
        motion = config.forcing.ground
        # a seismic task's per-episode ground motions, else None
        self.ground = None if motion is None else GroundRecords(motion, n, config.stepping.dt, config.horizon,
                                                                 config.sensors.observation)
        if self.ground is not None:
            gb = self.ground.bounds
            low, high = np.concatenate([low, -gb]), np.concatenate([high, gb])
        if self._show_pending:
            low = np.concatenate([low, np.full(self.delay, -1.0, np.float32)])
            high = np.concatenate([high, np.ones(self.delay, np.float32)])
        self._extras = self.ground is not None or self._show_pending
        self._slow = self._extras or self.delay > 0  # the step does more than the solver's part
        self.low, self.high = low, high
        self.dim = low.size
        self.omega = solver.nodes.omega  # type: ignore[attr-defined]
        self.steps = np.zeros(n, dtype=np.int64)
        self._rows_all = np.arange(n)
        self.force = np.zeros(n)
        self.u = np.zeros(n)
        self._has_f0 = config.forcing.kind in ("harmonic", "callable")
        self._shapes = ((n, 1), (n,)) if vector else ((1,),)  # the vector env's actions, or the single env's
        self._steps = _ENV_STEPS[config.stepping.scheme]
        # the solver's arrays, which it never re-binds (its state is copied into them): read once, not per step
        self._S, self._P = solver.state_columns, solver.params_columns  # type: ignore[attr-defined]
        self._status, self._nodes = solver.last_status, solver.nodes.arrays  # type: ignore[attr-defined]
        # the single env: its results and flags go into the same arrays every step (its info copies the values
        # out; a vector env hands its result rows to the caller, so it allocates them per step), and its step
        # takes the same path every time when the solver says so (one row: always row by row)
        self._single = not vector
        self._res = np.zeros((N_RES, n))
        self._flags = np.zeros((3, n), dtype=bool)
        fixed = solver.fixed_step_plan()  # type: ignore[attr-defined]
        self._fixed_kernel = self._steps.get(fixed) if (self._single and fixed is not None) else None
        self.never_done = np.zeros(n, dtype=bool)
        """The ``done_before`` of a step that steps every env (pass this very array: the single env's step then
        takes its fixed path)."""
        self._fixed_head = (self._S, self._P, self.const, self._nodes, self._status, self.bounds, self.steps,
                            self.force, self.u, self._res, self._flags, self.never_done)

    def actions(self, name: str, actions: object) -> np.ndarray:
        """``actions`` as a flat float array (:func:`action_array`: (1,) for one env, (N, 1) or (N,) for N),
        TypeError / ValueError naming ``name`` (finiteness is checked by :meth:`advance` or :meth:`check_finite`).
        A vector env's are float64 (float32 converts exactly), so its compiled steps, which hold the batch loops,
        are compiled for one action type; the single env keeps float32 as given (its row step is quick to
        compile, and the conversion would be a tenth of a microsecond of every step)."""
        a = action_array(name, actions, self._shapes)
        return a if self._single else a.astype(np.float64, copy=False)

    @staticmethod
    def check_finite(name: str, a: np.ndarray, raw: object) -> None:
        """ValueError naming ``name`` if the flat actions ``a`` (from :meth:`actions`) are not all finite: for
        callers that draw from a generator (noise, an autoreset) before the step itself checks them."""
        if not np.isfinite(a).all():
            raise ValueError(f"'{name}' must be finite, got {raw!r}")

    def advance(self, name: str, a: np.ndarray, raw: object, done_before: np.ndarray,
                noise: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The step of all N envs under the flat actions ``a`` (:meth:`actions`; ``raw`` as given, for the
        error): returns (observations (N, dim) float32, results (N_RES, N), rows RES_*, flags (3, N) bool, rows
        FLAG_*). ``done_before`` (N,) bool: envs whose step is ignored (reward 0, flags False; the vector env
        resets them after); ``noise`` (N, dim) or (0, dim) for none. A non-finite action raises ValueError
        naming ``name`` before anything is written."""
        if not self._slow:
            return self._advance_now(name, a, raw, done_before, noise)
        acting = a
        if self.delay:  # the oldest pending action acts (clipped when it was given), ``a`` joins the queue
            self.check_finite(name, a, raw)
            acting = self.pending[:, 0].copy()
        obs, res, flags = self._advance_now(name, acting, raw, done_before, noise)
        if self.delay:
            new = np.clip(a, -1.0, 1.0)
            self.pending[:, :-1] = self.pending[:, 1:]
            self.pending[:, -1] = new
        return self._with_extras(obs, self._rows_all), res, flags

    def _advance_now(self, name: str, a: np.ndarray, raw: object, done_before: np.ndarray,
                     noise: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`advance` of the solver's part: the step under the actions ``a`` themselves."""
        n = self.num
        res, flags = (self._res, self._flags) if self._single else (np.empty((N_RES, n)), np.empty((3, n), bool))
        if self.ground is not None:
            res[RES_F0] = -self.config.plant.mass * self.ground_row(0)
        elif self._has_f0:
            res[RES_F0] = midpoint_external_force(self.config, self.steps)
        obs = np.empty((n, self.noise_dim), np.float32)
        if self._fixed_kernel is not None and done_before is self.never_done:
            # the single env: one path, and every array but the noise, the action and the observation fixed
            if not self._fixed_kernel(*self._fixed_head, noise, a, obs, 0, n):
                raise ValueError(f"'{name}' must be finite, got {raw!r}")
            return obs, res, flags
        force, u = self.force, self.u
        path, edges = self.solver.step_plan()  # type: ignore[attr-defined]
        args = (self._S, self._P, self.const, self._nodes, self._status, self.bounds, self.steps, force, u, res, flags,
                done_before, noise, a, obs)
        if path == "rows" or path == "block":
            if not self._steps[path](*args, 0, n):
                raise ValueError(f"'{name}' must be finite, got {raw!r}")
            return obs, res, flags
        if path == "threads":
            ok = [True]

            def call() -> None:
                ok[0] = self._steps["threads"](*args, edges)

            if run_compiled(call):
                if not ok[0]:
                    raise ValueError(f"'{name}' must be finite, got {raw!r}")
                return obs, res, flags
        # a Python order law or the Python thread pool: the solver steps, after_step follows block by block
        if not forces_into(a, self.const, res, force, u):
            raise ValueError(f"'{name}' must be finite, got {raw!r}")
        qpar = self._nodes[NODE_QPAR]
        self.solver.step_unchecked(force, after=lambda i, j: after_step(  # type: ignore[attr-defined]
            self._S, self._P, self._status, self.const, self.omega, qpar, noise, self.bounds, obs, res, flags,
            self.steps, done_before, force, u, i, j))
        return obs, res, flags

    def ground_row(self, col: int, rows: np.ndarray | None = None) -> np.ndarray:
        """Column ``col`` of each env's ground-motion record at its current step (:func:`.ground_motion.draw_record`'s
        columns: 0 the plant's a_g(t_n + dt/2), 1 the observed a_g(t_n)); zeros beyond the horizon."""
        rows = self._rows_all if rows is None else rows
        return self.ground.at(rows, self.steps[rows])[:, col]  # type: ignore[union-attr]

    @property
    def record(self) -> np.ndarray:
        """The ground-motion records (N, steps + 1, 4) of a seismic task (:class:`.ground_motion.GroundRecords`)."""
        return self.ground.record  # type: ignore[union-attr]

    def _with_extras(self, obs: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The observations ``obs`` of ``rows`` with what follows the solver's entries: the seismic task's ground
        motion at t_n (a_g, and with the full observation the filter state), then, in the full observation, the
        pending actions of a delay; without noise (the sensors' noise is on the solver's entries), clipped."""
        if not self._extras:
            return obs
        parts = [obs]
        if self.ground is not None:
            parts.append(self.ground.at(rows, self.steps[rows])[:, self.ground.shown].astype(np.float32))
        if self._show_pending:
            parts.append(self.pending[rows].astype(np.float32))
        return np.clip(np.concatenate(parts, axis=1), self.low, self.high)

    def observe_rows(self, rows: np.ndarray, noise: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(observations (m, dim) float32, results (N_RES, m)) of the just reset ``rows`` (m of them): their step
        counts, forces and controls set to 0, the info values of a reset (cost and penalty 0, no action).
        ``noise`` (m, dim), or (0, dim) for none."""
        s = self.solver
        self.steps[rows] = 0
        self.u[rows] = 0.0
        self.force[rows] = 0.0
        self.pending[rows] = 0.0
        m = rows.size
        obs = np.empty((m, self.noise_dim), np.float32)
        res = np.zeros((N_RES, m))
        if m == self.num and (m == 1 or np.array_equal(rows, np.arange(m))):
            # every row, in order: observed in place on the solver's columns, with the step's own compiled
            # observe (the single env's reset then compiles nothing of its own: 7.5 s of a cold first step)
            observe(s.state_columns, s.params_columns, np.zeros(m, np.int64), self.const,  # type: ignore
                    self.omega, s.nodes.qpar, noise, self.bounds, obs, res, 0, m)  # type: ignore[attr-defined]
        else:
            observe_copy(s.state[rows], s.params[rows], self.const, self.omega,  # type: ignore[attr-defined]
                         s.nodes.qpar, noise, self.bounds, obs, res)  # type: ignore[attr-defined]
        res[RES_COST] = 0.0  # no step, no cost
        res[RES_CODE] = 0.0
        res[RES_Q] = s.state[rows, Q]  # type: ignore[attr-defined]
        return self._with_extras(obs, rows), res
