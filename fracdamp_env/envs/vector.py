"""N variable-order oscillators as one natively batched Gymnasium ``VectorEnv``."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..solver.batch import BatchSolver
from ..util.validation import positive_int, seed_value
from . import starts
from . import step as core
from . import task_config as config


class FracVarOrderOscillatorVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~fracdamp_env.envs.oscillator.FracVarOrderOscillatorEnv` stepped in batch.

    Create it with ``gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point",
    **kwargs)``; every kwarg of the single environment is accepted and means the same
    (see its docstring for the spaces, reward, termination and arguments). All N plants
    share one :class:`fracdamp_env.BatchSolver` (one compiled kernel call per step) and
    the functions of :mod:`fracdamp_env.envs.step`, so the physics and the
    reward/observation/termination rules are those of the single env: env i of a vector
    env reset with ``seed=s`` behaves exactly as a single env reset with ``seed=s + i``
    (a list of N seeds is also accepted), including the per-episode randomisation and
    the observation noise, each env drawing from its own generator.

    Differences from the single env:

    * truncation after ``max_episode_steps`` (from the registration: horizon / dt, 200 on the
      flagship; 600 when the class is built directly) is done here,
      since no TimeLimit wrapper is applied to vector envs;
    * autoreset in Gymnasium's NEXT_STEP mode (as ``CartPoleVectorEnv``): the step after
      an env terminated or truncated resets it, ignores its action and returns its
      reset observation with reward 0 and both flags False;
    * ``info`` holds arrays of shape (N,) for ``t, q, force, u, derivative, energy, cost,
      penalty`` with their ``_key`` masks, and ``termination`` (object array of str, ""
      where not terminated) with the mask ``_termination``;
    * ``render()`` (``render_mode="rgb_array"``) returns a list of N frames, one per env,
      each (240, 600, 3) uint8, as ``CartPoleVectorEnv`` does (not tiled);
    * ``reset(options={"x0": ..., "v0": ...})`` takes scalars or arrays of shape (N,).

    From ``BatchSolver.parallel_min_rows`` (256) envs on, the plants are stepped on
    ``BatchSolver.threads`` threads (the CPUs this process may use, at most 8; set
    FRACDAMP_THREADS to change it; numba's thread pool, or a Python one where that cannot
    run, see FRACDAMP_THREADING in the README), with results bit-identical to one thread.
    Observations, rewards, flags and the info arrays of a step come from one compiled pass
    per block of envs (:func:`fracdamp_env.envs.step.evaluate_step`).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = config.MAX_EPISODE_STEPS,
                 render_mode: str | None = None, **kwargs: Any) -> None:
        self.num_envs = positive_int("num_envs", num_envs)
        self.max_episode_steps = None if max_episode_steps is None else positive_int(
            "max_episode_steps", max_episode_steps)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"'render_mode' must be None or one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        self.render_mode = render_mode
        self.config = config.make_config(**kwargs)
        cfg = self.config
        n = self.num_envs
        self.params = [cfg.nominal_params] * n
        self.solver = BatchSolver(cfg.order_law, n, cfg.nominal_params, dt=cfg.dt, substeps=cfg.substeps,
                                  horizon=cfg.horizon, accuracy=cfg.accuracy, scheme=cfg.scheme)
        low, high = core.observation_bounds(cfg, self.solver.nodes.n_modes)
        self._bounds = np.stack([low, high]).astype(np.float64)
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self._const = core.eval_constants(cfg)
        self._omega = self.solver.nodes.omega
        self._rngs: list[np.random.Generator] | None = None
        self._steps = np.zeros(n, dtype=np.int64)
        self._prev_done = np.zeros(n, dtype=bool)
        self._out = np.zeros((n, 4))
        self._force = np.zeros(n)
        self._u = np.zeros(n)
        self._a = np.zeros(n)  # the clipped actions of the current step (scratch)
        self._scal = np.array([cfg.dt, cfg.horizon, cfg.worst_cost_rate, -1.0])  # for core.evaluate_step
        self._no_noise = np.zeros((0, low.size))
        self._ones = np.ones(n, dtype=bool)
        self._ones.setflags(write=False)  # the info masks of every step: read-only, so no caller can change them
        self._no_term = np.full(n, "", dtype=object)
        # info["termination"] by code: one fancy index instead of a loop over the terminated envs
        self._reasons = np.array([config.TERMINATION_REASONS.get(c, "") if c else ""
                                  for c in range(max(config.TERMINATION_REASONS) + 1)], dtype=object)
        self._rows = np.arange(n)
        self._has_f0 = cfg.forcing.kind in ("harmonic", "callable")
        self._randomised = cfg.eta_range is not None or cfg.omega_n_range is not None
        self._renderers: list | None = None
        self._needs_reset = True

    # ------------------------------------------------------------------ seeding
    @property
    def np_randoms(self) -> list[np.random.Generator]:
        """The per-env generators (env i: seeded with seed + i)."""
        if self._rngs is None:
            self._rngs = [seeding.np_random(None)[0] for _ in range(self.num_envs)]
        return self._rngs

    def _check_seed(self, seed: object) -> list[int | None] | None:
        """The per-env seeds of ``reset(seed=...)`` (None: keep the generators), or an error naming 'seed'."""
        if seed is None:
            return None
        if isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs:
                raise ValueError(f"'seed' must be an int or a list of {self.num_envs} seeds, got {seed!r}")
            return [seed_value("seed", s) for s in seed]
        first = seed_value("seed", seed)
        return [first + i for i in range(self.num_envs)]  # type: ignore[operator]

    def _seed(self, seeds: list[int | None] | None) -> None:
        if seeds is None:
            return
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        self._np_random, self._np_random_seed = seeding.np_random(seeds[0])

    # ------------------------------------------------------------------ reset / step
    def _draw_starts(self, rows: np.ndarray, options: dict | None = None) -> tuple[list, np.ndarray, np.ndarray]:
        """Draw the parameters and initial states of ``rows`` from their own generators, changing nothing else.

        Returns (params, x0, v0). If a draw raises (a callable law undefined at the drawn start), the
        generators of ``rows`` are put back as they were, so a refused reset or step has changed nothing.
        """
        cfg = self.config
        x0 = np.empty(rows.size)
        v0 = np.empty(rows.size)
        opts: list[dict | None] = [None] * rows.size
        if options:  # validated by starts.check_options: arrays of shape (num_envs,)
            opts = [{k: float(a[i]) for k, a in options.items()} for i in rows]  # type: ignore[index]
        rngs = self.np_randoms
        saved = [rngs[i].bit_generator.state for i in rows]
        plist = []
        nominal = cfg.nominal_params
        law = self.solver.law
        try:
            for k, i in enumerate(rows):
                p = starts.sample_params(cfg, rngs[i]) if self._randomised else nominal  # (no draws without ranges)
                x0[k], v0[k] = starts.initial_state(cfg, rngs[i], p, opts[k])
                if law.func is not None:  # a callable law must be defined at the start (named laws: make_config)
                    law.checked(x0[k], v0[k])
                plist.append(p)
        except Exception:
            for i, st in zip(rows, saved, strict=True):
                rngs[i].bit_generator.state = st
            raise
        return plist, x0, v0

    def _apply_starts(self, rows: np.ndarray, plist: list, x0: np.ndarray, v0: np.ndarray) -> None:
        """Reset ``rows`` to the starts of :meth:`_draw_starts`."""
        for k, i in enumerate(rows):
            self.params[i] = plist[k]
        self.solver.set_params(plist, rows)
        bad = np.flatnonzero(self.solver.reset(x0, v0, rows))
        if bad.size:
            raise self.solver.law.start_error(float(x0[bad[0]]), float(v0[bad[0]]))
        self._steps[rows] = 0
        self._u[rows] = 0.0
        self._force[rows] = 0.0

    def _start_rows(self, rows: np.ndarray, options: dict | None = None) -> None:
        """Draw parameters and initial states of ``rows`` from their own generators and reset them."""
        self._apply_starts(rows, *self._draw_starts(rows, options))

    def _noise(self, rows: np.ndarray) -> np.ndarray:
        std = self.config.obs_noise_std
        if std <= 0.0:
            return self._no_noise
        noise = np.zeros((self.num_envs, self._bounds.shape[1]))
        rngs = self.np_randoms
        for i in rows:
            noise[i] = rngs[i].normal(0.0, std, size=self._bounds.shape[1])
        return noise

    def _observe_rows(self, rows: np.ndarray, obs: np.ndarray) -> None:
        """Observations and info columns of freshly reset ``rows`` (no action, no status)."""
        s = self.solver
        m = rows.size
        noise = self._noise(rows)
        sub_obs = np.empty((m, obs.shape[1]), np.float32)
        sub_out = np.empty((m, 4))
        core.evaluate(s.state[rows], s.params[rows], np.zeros(m, np.int64), np.zeros(m), self._const, self._omega,
                      s.nodes.qpar, noise[rows] if noise.shape[0] else noise, self._bounds, sub_obs, sub_out)
        sub_out[:, core.EVAL_COST] = 0.0  # as the single env's reset info: no step, no cost
        obs[rows] = sub_obs
        self._out[rows] = sub_out

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict | None = None) -> tuple[np.ndarray, dict]:
        seeds = self._check_seed(seed)  # both checked before anything is seeded or drawn
        opts = starts.check_options(self.config, options, self.num_envs)
        self._seed(seeds)
        rows = np.arange(self.num_envs)
        self._start_rows(rows, opts)
        self._prev_done[:] = False
        self._needs_reset = False
        obs = np.empty((self.num_envs, self._bounds.shape[1]), np.float32)
        self._observe_rows(rows, obs)
        n = self.num_envs
        res = np.zeros((9, n))
        self._reset_info(res, rows)
        return obs, self._info(res, np.zeros(n, np.int64), np.zeros(n, dtype=bool))

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        if self._needs_reset:
            raise ResetNeeded("Cannot call step() before calling reset()")
        cfg = self.config
        n = self.num_envs
        try:
            shape = np.shape(actions)
        except ValueError:  # ragged nested sequences
            raise TypeError(f"'actions' must be an array of shape ({n}, 1), got {actions!r}") from None
        if shape not in ((n, 1), (n,)):
            raise ValueError(f"'actions' must have shape ({n}, 1), got shape {shape}")
        a = core.clip_actions(actions, self._a)
        np.multiply(cfg.max_force, a, out=self._u)
        if self._has_f0:
            self._force[:] = core.total_force(cfg, self._steps * cfg.dt, a)
        else:  # F0 = 0 for t > 0: the force of core.total_force, 0 + max_force a
            np.add(0.0, self._u, out=self._force)
        s = self.solver
        done_before = self._prev_done
        any_done = done_before.any()
        active = np.flatnonzero(~done_before) if any_done else self._rows
        if any_done:  # the autoreset's draws first: if one raises, nothing has been stepped yet
            rows = np.flatnonzero(done_before)
            drawn = self._draw_starts(rows)
        noise = self._noise(active)
        obs = np.empty((n, self._bounds.shape[1]), np.float32)
        res = np.empty((9, n))
        flags = np.empty((3, n), dtype=bool)
        codes = np.empty(n, dtype=np.int64)
        status = s.last_status
        qpar = s.nodes.qpar
        S, P = s.state_columns, s.params_columns
        scal = self._scal
        scal[3] = -1.0 if self.max_episode_steps is None else float(self.max_episode_steps)

        args = (S, P, status, a, self._const, self._omega, qpar, noise, self._bounds, obs, self._out, self._steps,
                done_before, scal, res, codes, flags, self._force, self._u)
        # observations, rewards and flags block by block: on numba's thread pool when the solver stepped the
        # blocks there (after_blocks), else in the thread that stepped each block (after)
        s.step_unchecked(self._force, after=lambda i, j: core.evaluate_step(*args, i, j),
                         after_blocks=lambda edges: core.evaluate_blocks(*args, edges))
        if any_done:
            self._apply_starts(rows, *drawn)
            self._observe_rows(rows, obs)
            self._reset_info(res, rows)
        terminated = flags[core.FLAG_TERM]
        self._prev_done = flags[core.FLAG_DONE]
        return obs, res[core.RES_REWARD], terminated, flags[core.FLAG_TRUNC], self._info(res, codes, terminated)

    def _reset_info(self, res: np.ndarray, rows: np.ndarray) -> None:
        """The info rows of ``res`` (:func:`core.evaluate_step`'s layout) for freshly reset ``rows``,
        as the single env's reset info: t, q, force, u, D^q x, energy, cost from the reset state."""
        res[core.RES_T, rows] = self._steps[rows] * self.config.dt
        res[core.RES_Q, rows] = self.solver.q[rows]
        res[core.RES_FORCE, rows] = self._force[rows]
        res[core.RES_U, rows] = self._u[rows]
        res[core.RES_DERIV, rows] = self._out[rows, core.EVAL_DERIV]
        res[core.RES_ENERGY, rows] = self._out[rows, core.EVAL_ENERGY]
        res[core.RES_COST, rows] = self._out[rows, core.EVAL_COST]

    def _info(self, res: np.ndarray, codes: np.ndarray, terminated: np.ndarray) -> dict[str, Any]:
        """The info dict of a step from the rows of ``res`` (:func:`core.evaluate_step`), with the ``_key`` masks."""
        ones = self._ones
        info: dict[str, Any] = {"t": res[core.RES_T], "q": res[core.RES_Q], "force": res[core.RES_FORCE],
                                "u": res[core.RES_U], "derivative": res[core.RES_DERIV],
                                "energy": res[core.RES_ENERGY], "cost": res[core.RES_COST],
                                "penalty": res[core.RES_PENALTY]}
        for key in list(info):
            info["_" + key] = ones
        mask = terminated.copy()
        info["termination"] = self._reasons[codes] if mask.any() else self._no_term.copy()
        info["_termination"] = mask
        return info

    # ------------------------------------------------------------------ rendering
    def render(self) -> list[np.ndarray] | None:
        """A list of N rgb frames (one per env, (240, 600, 3) uint8) in ``rgb_array`` mode."""
        if self.render_mode is None:
            from gymnasium import logger

            logger.warn("You are calling render method without specifying any render mode, e.g. "
                        'gym.make_vec("FracVarOrderOscillator-v0", num_envs=2, render_mode="rgb_array")')
            return None
        if self._renderers is None:
            from .rendering import OscillatorRenderer

            self._renderers = [OscillatorRenderer(self.config.guide_length, self.config.max_force,
                                                  "rgb_array", self.metadata["render_fps"])
                               for _ in range(self.num_envs)]
        s = self.solver
        t = self._steps * self.config.dt
        return [r.frame(float(s.x[i]), float(s.q[i]), float(self._u[i]), float(t[i]))
                for i, r in enumerate(self._renderers)]

    def close_extras(self, **kwargs: Any) -> None:
        self._renderers = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_renderers"] = None
        return state
