"""The compiled half of a step (numba): forces, observation, cost, termination, reward, and one entry per path.

:func:`_forces_into` turns the actions into forces; :func:`observe` the solver's state into observations, costs,
termination codes, D^q x and energies; :func:`after_step` adds the penalties, rewards, flags and info values;
:func:`_compiled_steps` joins them around the kernel's step, one compiled function per path of
:meth:`fracdamp_env.BatchSolver.step_plan` (rows, block, threads) and per scheme. Arrays are indexed by
oscillator (the solver's column-major storage: column i is oscillator i); the rows of the constants, results and
flags are named in :mod:`.step_layout`. Loops run over rows innermost, so they vectorise; rows are independent
and the GIL is released, so disjoint row blocks may be evaluated from several threads.

The compiled steps take their arrays one by one, not bundled: numba's dispatch types a tuple argument in Python,
element by element (a tuple of 8 arrays cost 0.9 us against 0.65 us for the 8 arrays), so a bundle would slow
the single env's step; inside compiled code the arrays travel as they are.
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
from .config import N_FULL_SCALARS, OUT_OF_BOUNDS
from .reward import stage_cost, termination_penalty
from .step_layout import (
    C_AM3,
    C_DT,
    C_FULL,
    C_H,
    C_HAS_F0,
    C_HORIZON,
    C_L,
    C_LAW,
    C_MAX_FORCE,
    C_MAX_STEPS,
    C_NSUB,
    C_OMEGA,
    C_RHO,
    C_VLIM,
    C_WORST,
    C_WV,
    C_WX,
    FLAG_DONE,
    FLAG_TERM,
    FLAG_TRUNC,
    RES_A,
    RES_CODE,
    RES_COST,
    RES_DERIV,
    RES_ENERGY,
    RES_F0,
    RES_FORCE,
    RES_PENALTY,
    RES_Q,
    RES_REWARD,
    RES_T,
    RES_U,
)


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


ENV_STEPS = {scheme: _compiled_steps(scheme == "am3") for scheme in ("trapezoid", "am3")}
"""The env's compiled steps by scheme, then by path (:func:`_compiled_steps`)."""
