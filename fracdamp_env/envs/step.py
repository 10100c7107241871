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

from typing import NamedTuple

import numpy as np

from ..model.layout import NODE_QPAR, Q
from ..util.thread_choice import run_compiled
from .config import EnvConfig
from .ground_motion import GroundRecords
from .step_compiled import ENV_STEPS, after_step, forces_into, observe, observe_copy
from .step_layout import (
    FLAG_DONE,
    FLAG_TERM,
    FLAG_TRUNC,
    N_RES,
    RES_CODE,
    RES_COST,
    RES_F0,
    RES_Q,
    RES_REWARD,
    action_array,
    midpoint_external_force,
    observation_bounds,
    step_constants,
)


class StepResult(NamedTuple):
    """What a step of N envs returns (:meth:`StepFunction.advance`): the observations (N, dim) float32, the float
    results (N_RES, N) by ``RES_*`` row of :mod:`.step_layout` (the reward, the info values, the termination code,
    ...), and the flags (3, N) bool by ``FLAG_*`` row."""

    observations: np.ndarray
    results: np.ndarray
    flags: np.ndarray

    @property
    def rewards(self) -> np.ndarray:
        """The rewards (N,)."""
        return self.results[RES_REWARD]

    @property
    def terminated(self) -> np.ndarray:
        """Whether each env's episode terminated (N,) bool."""
        return self.flags[FLAG_TERM]

    @property
    def truncated(self) -> np.ndarray:
        """Whether each env's episode was truncated (N,) bool."""
        return self.flags[FLAG_TRUNC]

    @property
    def done(self) -> np.ndarray:
        """Terminated or truncated (N,) bool."""
        return self.flags[FLAG_DONE]

    @property
    def codes(self) -> np.ndarray:
        """The termination codes (N,) as floats (0: not terminated)."""
        return self.results[RES_CODE]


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
        self._steps = ENV_STEPS[config.stepping.scheme]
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
                noise: np.ndarray) -> StepResult:
        """The step of all N envs under the flat actions ``a`` (:meth:`actions`; ``raw`` as given, for the
        error), as a :class:`StepResult` (observations, results by ``RES_*`` row, flags by ``FLAG_*`` row).
        ``done_before`` (N,) bool: envs whose step is ignored (reward 0, flags False; the vector env resets them
        after); ``noise`` (N, dim) or (0, dim) for none. A non-finite action raises ValueError naming ``name``
        before anything is written."""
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
        return StepResult(self._with_extras(obs, self._rows_all), res, flags)

    def advance_single(self, name: str, a: np.ndarray, raw: object, noise: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The single env's step (N = 1, stepped): (observations (1, dim) float32, results (N_RES, 1)) as a plain
        pair, its flags left out (it terminated where ``results[RES_CODE]`` is non-zero). Building the named
        :class:`StepResult` of :meth:`advance` costs about 0.2 us, 2 % of this step; the one path of a single row
        (:meth:`fracdamp_env.BatchSolver.fixed_step_plan`) is one compiled call with every array but the noise,
        the action and the observation bound once."""
        if self._fixed_kernel is None or self._slow:
            step = self.advance(name, a, raw, self.never_done, noise)
            return step.observations, step.results
        res = self._res
        if self._has_f0:
            res[RES_F0] = midpoint_external_force(self.config, self.steps)
        obs = np.empty((1, self.noise_dim), np.float32)
        if not self._fixed_kernel(*self._fixed_head, noise, a, obs, 0, 1):
            raise ValueError(f"'{name}' must be finite, got {raw!r}")
        return obs, res

    def _advance_now(self, name: str, a: np.ndarray, raw: object, done_before: np.ndarray,
                     noise: np.ndarray) -> StepResult:
        """:meth:`advance` of the solver's part: the step under the actions ``a`` themselves."""
        n = self.num
        res, flags = (self._res, self._flags) if self._single else (np.empty((N_RES, n)), np.empty((3, n), bool))
        if self.ground is not None:
            res[RES_F0] = -self.config.plant.mass * self.ground_row(0)
        elif self._has_f0:
            res[RES_F0] = midpoint_external_force(self.config, self.steps)
        obs = np.empty((n, self.noise_dim), np.float32)
        force, u = self.force, self.u
        path, edges = self.solver.step_plan()  # type: ignore[attr-defined]
        args = (self._S, self._P, self.const, self._nodes, self._status, self.bounds, self.steps, force, u, res, flags,
                done_before, noise, a, obs)
        if path == "rows" or path == "block":
            if not self._steps[path](*args, 0, n):
                raise ValueError(f"'{name}' must be finite, got {raw!r}")
            return StepResult(obs, res, flags)
        if path == "threads":
            ok = [True]

            def call() -> None:
                ok[0] = self._steps["threads"](*args, edges)

            if run_compiled(call):
                if not ok[0]:
                    raise ValueError(f"'{name}' must be finite, got {raw!r}")
                return StepResult(obs, res, flags)
        # a Python order law or the Python thread pool: the solver steps, after_step follows block by block
        if not forces_into(a, self.const, res, force, u):
            raise ValueError(f"'{name}' must be finite, got {raw!r}")
        qpar = self._nodes[NODE_QPAR]
        self.solver.step_unchecked(force, after=lambda i, j: after_step(  # type: ignore[attr-defined]
            self._S, self._P, self._status, self.const, self.omega, qpar, noise, self.bounds, obs, res, flags,
            self.steps, done_before, force, u, i, j))
        return StepResult(obs, res, flags)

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
