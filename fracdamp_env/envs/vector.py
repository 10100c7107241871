"""N variable-order oscillators as one natively batched Gymnasium ``VectorEnv``."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.error import ClosedEnvironmentError, ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..solver.batch import BatchSolver
from ..util.validation import positive_int, seed_value
from . import sensor_noise, starts, task_config
from .config import MAX_EPISODE_STEPS
from .step import StepFunction
from .step_layout import C_MAX_STEPS, FLAG_DONE, FLAG_TERM, FLAG_TRUNC, INFO_ROWS, N_RES, RES_CODE, RES_F0, RES_REWARD

NOISE_BLOCK = 16
"""Steps of the full observation's noise (beyond x, v, q) that each env draws ahead in one call."""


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
    * autoreset in one of Gymnasium's three modes, ``autoreset_mode=`` at ``make_vec`` (an
      ``AutoresetMode`` or its value, e.g. ``"same_step"``; also the attribute ``autoreset_mode``
      and ``metadata["autoreset_mode"]``), exactly as ``SyncVectorEnv`` of single envs does it:
      NEXT_STEP (the default, as ``CartPoleVectorEnv``): the step after an env terminated or
      truncated resets it, ignores its action and returns its reset observation with reward 0
      and both flags False; SAME_STEP: the step that ends an episode resets the env at once and
      returns the reset observation, the last one in ``info["final_obs"]`` (object array, None
      elsewhere) and that step's info in ``info["final_info"]``, with their masks; DISABLED: an
      env that ended must be reset with ``reset(options={"reset_mask": mask})`` (bool array of
      shape (N,)) before the next step (ResetNeeded otherwise);
    * ``info`` holds only numeric arrays of shape (N,), each with its ``_key`` mask, in every step and every
      autoreset mode (``final_info`` included), so TorchRL, skrl and Tianshou read them as specs of fixed
      dtype: ``t, q, force, u, derivative, energy, cost, penalty`` (float64) and ``termination_code`` (int64,
      0 where not terminated; its mask ``_termination_code`` marks the envs that terminated); the reason's
      name is :data:`fracdamp_env.envs.config.TERMINATION_REASONS` ``[code]``, the single env's
      ``info["termination"]``;
    * ``render()`` (``render_mode="rgb_array"``) returns a list of N frames, one per env,
      each (240, 600, 3) uint8, as ``CartPoleVectorEnv`` does (not tiled);
    * ``reset(options={"x0": ..., "v0": ...})`` takes scalars or arrays of shape (N,).

    From ``BatchSolver.parallel_min_rows`` (256) envs on, the plants are stepped on
    ``BatchSolver.threads`` threads (the CPUs this process may use, at most 8; set
    FRACDAMP_THREADS to change it; numba's thread pool, or a Python one where that cannot
    run, see FRACDAMP_THREADING in the README), with results bit-identical to one thread.
    A step is :class:`fracdamp_env.envs.step.StepFunction`, the single env's step for N envs;
    the autoreset is added on top, here.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = MAX_EPISODE_STEPS,
                 render_mode: str | None = None, autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 **kwargs: Any) -> None:
        self.num_envs = positive_int("num_envs", num_envs)
        self.max_episode_steps = None if max_episode_steps is None else positive_int(
            "max_episode_steps", max_episode_steps)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"'render_mode' must be None or one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        self.render_mode = render_mode
        mode = _autoreset_mode(autoreset_mode)
        self.config = task_config.make_config(**kwargs)
        cfg = self.config
        n = self.num_envs
        self.params = [cfg.plant] * n
        self.solver = BatchSolver(cfg.order_law, n, cfg.plant, dt=cfg.stepping.dt, substeps=cfg.stepping.substeps,
                                  horizon=cfg.horizon, accuracy=cfg.stepping.accuracy, scheme=cfg.stepping.scheme)
        self.step_function = StepFunction(cfg, self.solver, self.max_episode_steps)
        fn = self.step_function
        self.single_observation_space = spaces.Box(fn.low, fn.high, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self._rngs: list[np.random.Generator] | None = None
        self._ended = np.zeros(n, dtype=bool)  # envs whose episode ended in the last step and are not reset yet
        self._never = np.zeros(n, dtype=bool)  # (writable, as _ended: a read-only array is another type to numba,
        # and the compiled step would be compiled twice)
        self._obs = np.zeros((n, fn.dim), np.float32)  # the last observations (a masked reset keeps the others)
        self._no_noise = np.zeros((0, fn.noise_dim))
        self._ones = np.ones(n, dtype=bool)
        self._ones.setflags(write=False)  # the info masks of every step: read-only, so no caller can change them
        self._rows = np.arange(n)
        self._randomised = cfg.start.eta_range is not None or cfg.start.omega_n_range is not None
        self._shared_noise = cfg.sensors.noise_std > 0.0 and cfg.sensors.noise_draw == "shared"
        self._spawns = self._shared_noise and fn.noise_dim > sensor_noise.SHARED
        # each env's generator of the full observation's other noisy entries (.sensor_noise), made at its resets,
        # and its next NOISE_BLOCK draws of them drawn ahead in one call (the same numbers as one call a step)
        self._episode_rngs: list[np.random.Generator | None] = [None] * n
        self._ahead = np.zeros((n, NOISE_BLOCK, max(fn.noise_dim - sensor_noise.SHARED, 0))) if self._spawns else None
        self._ahead_at = np.full(n, NOISE_BLOCK, dtype=np.int64)
        self._renderers: list | None = None
        self._needs_reset = True
        self.autoreset_mode = mode

    @property
    def autoreset_mode(self) -> AutoresetMode:
        """Gymnasium's autoreset mode of this env (also ``metadata["autoreset_mode"]``); settable, e.g. by the
        SB3 adapter, which resets in the step that ends an episode (SAME_STEP)."""
        return self._autoreset_mode

    @autoreset_mode.setter
    def autoreset_mode(self, mode: AutoresetMode | str) -> None:
        mode = _autoreset_mode(mode)
        self._autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self._ended[:] = False
        self._needs_reset = True

    @property
    def pending_actions(self) -> np.ndarray:
        """(N, action_delay) clipped actions given but not yet acting, oldest first (zeros after a reset)."""
        return self.step_function.pending.copy()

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
    def _draw_starts(self, rows: np.ndarray, options: dict | None = None) -> tuple:
        """Draw the parameters, initial states and (the seismic task) ground motions of ``rows`` from their own
        generators, changing nothing else.

        Returns (params, x0, v0, ground records or None, the episode noise generators of :mod:`.sensor_noise`
        or None). If a draw raises (a callable law undefined at the drawn
        start), the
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
        nominal = cfg.plant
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
        fn = self.step_function
        ground = fn.ground.draw([rngs[i] for i in rows]) if fn.ground is not None else None
        episode_rngs = ([sensor_noise.episode_generator(rngs[i], f"np_randoms[{i}]") for i in rows]
                        if self._spawns else None)
        return plist, x0, v0, ground, episode_rngs

    def _apply_starts(self, rows: np.ndarray, plist: list, x0: np.ndarray, v0: np.ndarray,
                      ground: np.ndarray | None = None, episode_rngs: list | None = None) -> None:
        """Reset ``rows`` to the starts of :meth:`_draw_starts`."""
        if ground is not None:
            self.step_function.ground.set(rows, ground)
        if episode_rngs is not None:
            for k, i in enumerate(rows):
                self._episode_rngs[i] = episode_rngs[k]
            self._ahead_at[rows] = NOISE_BLOCK  # (drawn at the first use)
        for k, i in enumerate(rows):
            self.params[i] = plist[k]
        self.solver.set_params(plist, rows)
        bad = np.flatnonzero(self.solver.reset(x0, v0, rows))
        if bad.size:
            raise self.solver.law.start_error(float(x0[bad[0]]), float(v0[bad[0]]))

    def _noise(self, rows: np.ndarray) -> np.ndarray:
        """Observation noise (N, dim) with the rows ``rows`` drawn from their own generators as ``obs_noise_draw``
        says (:mod:`.sensor_noise`), the other rows zero (or none)."""
        std = self.config.sensors.noise_std
        if std <= 0.0:
            return self._no_noise
        dim = self.step_function.noise_dim
        noise = np.zeros((self.num_envs, dim))
        rngs = self.np_randoms
        if not self._spawns:  # every entry from np_random ("per_entry", or "shared" with only x, v, q observed)
            for i in rows:
                noise[i] = rngs[i].normal(0.0, std, size=dim)
            return noise
        shared = sensor_noise.SHARED
        for i in rows:
            noise[i, :shared] = rngs[i].normal(0.0, std, size=shared)
        at = self._ahead_at
        for i in rows[at[rows] >= NOISE_BLOCK]:  # the rows whose numbers drawn ahead are used up
            self._ahead[i] = self._episode_rngs[i].normal(0.0, std, size=self._ahead.shape[1:])  # type: ignore
            at[i] = 0
        noise[rows, shared:] = self._ahead[rows, at[rows]]  # type: ignore[index]
        at[rows] += 1
        return noise

    def _observe_reset(self, rows: np.ndarray, obs: np.ndarray, res: np.ndarray) -> None:
        """Observations and results (the info of a reset) of the just reset ``rows`` into ``obs`` and ``res``."""
        noise = self._noise(rows)
        o, r = self.step_function.observe_rows(rows, noise[rows] if noise.shape[0] else noise)
        obs[rows] = o
        res[:, rows] = r

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Reset every env, or with ``options={"reset_mask": mask}`` only the envs where the bool array ``mask``
        (N,) is True (the others keep their state and observation; ``seed``, if given, seeds only those)."""
        if self.closed:
            raise ClosedEnvironmentError("reset() on a closed vector env: make a new one with gym.make_vec")
        n = self.num_envs
        opts = dict(options) if isinstance(options, dict) else options
        mask = _reset_mask(opts.pop("reset_mask"), n) if isinstance(opts, dict) and "reset_mask" in opts else None
        seeds = self._check_seed(seed)  # all checked before anything is seeded or drawn
        opts = starts.check_options(self.config, opts or None, n)
        if mask is None:
            self._seed(seeds)
            rows = self._rows
        else:
            rows = np.flatnonzero(mask)
            if seeds is not None:
                rngs = self.np_randoms
                for i in rows:
                    if seeds[i] is not None:
                        rngs[i] = seeding.np_random(seeds[i])[0]
        self._apply_starts(rows, *self._draw_starts(rows, opts))
        self._ended[rows] = False
        self._needs_reset = False
        obs = self._obs.copy() if mask is not None else np.empty_like(self._obs)
        res = np.zeros((N_RES, n))
        self._observe_reset(rows, obs, res)
        self._obs = obs
        return obs, self._info(res, self._ones if mask is None else mask)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """One step of every env under ``actions`` (N, 1) or (N,), with the autoreset of :attr:`autoreset_mode`."""
        if self._needs_reset:  # (also set by close(), so the open env's step tests one flag)
            if self.closed:
                raise ClosedEnvironmentError("step() on a closed vector env: make a new one with gym.make_vec")
            raise ResetNeeded("Cannot call step() before calling reset()")
        mode = self.autoreset_mode
        if mode == AutoresetMode.DISABLED and self._ended.any():
            raise ResetNeeded(f"envs {np.flatnonzero(self._ended).tolist()} ended: reset them with "
                              "reset(options={'reset_mask': mask}) before the next step (autoreset_mode=DISABLED)")
        n = self.num_envs
        fn = self.step_function
        a = fn.actions("actions", actions)
        fn.check_finite("actions", a, actions)  # before anything is drawn or stepped
        fn.const[C_MAX_STEPS] = -1.0 if self.max_episode_steps is None else float(self.max_episode_steps)
        next_step = mode == AutoresetMode.NEXT_STEP
        done_before = self._ended if next_step else self._never
        any_done = next_step and bool(done_before.any())
        if any_done:  # the autoreset's draws first: if one raises, nothing has been stepped yet
            rows = np.flatnonzero(done_before)
            drawn = self._draw_starts(rows)
        active = np.flatnonzero(~done_before) if any_done else self._rows
        noise = self._noise(active)
        obs, res, flags = fn.advance("actions", a, actions, done_before, noise)
        done = flags[FLAG_DONE]
        terminated = flags[FLAG_TERM]
        if any_done:
            self._apply_starts(rows, *drawn)
            self._observe_reset(rows, obs, res)
        info_extra = None
        if mode == AutoresetMode.SAME_STEP and done.any():
            rows = np.flatnonzero(done)
            final_obs = np.full(n, None, dtype=object)
            for i in rows:
                final_obs[i] = obs[i].copy()
            final_info = self._info(res.copy(), done.copy(), terminated.copy())
            reward = res[RES_REWARD].copy()  # the ending step's rewards, not the reset's 0
            self._apply_starts(rows, *self._draw_starts(rows))
            self._observe_reset(rows, obs, res)
            res[RES_REWARD] = reward
            info_extra = {"final_obs": final_obs, "_final_obs": done.copy(), "final_info": final_info,
                          "_final_info": done.copy()}
            terminated_now = terminated & ~done
        else:
            terminated_now = terminated
        self._ended = done.copy() if mode != AutoresetMode.SAME_STEP else self._ended
        self._obs = obs
        info = self._info(res, self._ones, terminated_now)
        if info_extra is not None:
            info.update(info_extra)
        return obs, res[RES_REWARD], terminated, flags[FLAG_TRUNC], info

    def _info(self, res: np.ndarray, mask: np.ndarray, terminated: np.ndarray | None = None) -> dict[str, Any]:
        """The info dict from the rows of ``res`` (:data:`.step.INFO_ROWS`), each with the mask ``_key``, and
        ``termination_code`` (int64, 0 where not terminated) with its mask ``_termination_code`` (the envs that
        terminated); the seismic task adds ``ground_acceleration``, a_g(t_n + dt/2) of the step (0 at a reset).
        Every value is a numeric array: no client has to read an object array."""
        info: dict[str, Any] = {}
        for key, row in INFO_ROWS:
            info[key] = res[row]
            info["_" + key] = mask
        if self.step_function.ground is not None:
            info["ground_acceleration"] = -res[RES_F0] / self.config.plant.mass
            info["_ground_acceleration"] = mask
        if terminated is None or not terminated.any():
            info["termination_code"] = np.zeros(self.num_envs, dtype=np.int64)
            info["_termination_code"] = np.zeros(self.num_envs, dtype=bool)
        else:
            info["termination_code"] = np.where(terminated, res[RES_CODE], 0.0).astype(np.int64)
            info["_termination_code"] = terminated.copy()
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

            self._renderers = [OscillatorRenderer(self.config.plant.guide_length, self.config.actuator.max_force,
                                                  "rgb_array", self.metadata["render_fps"])
                               for _ in range(self.num_envs)]
        s, fn = self.solver, self.step_function
        t = fn.steps * self.config.stepping.dt
        return [r.frame(float(s.x[i]), float(s.q[i]), float(fn.u[i]), float(t[i]))
                for i, r in enumerate(self._renderers)]

    def close_extras(self, **kwargs: Any) -> None:
        """Release the renderers; ``close()`` then marks the env closed: ``reset`` and ``step`` raise
        ``ClosedEnvironmentError``, as Gymnasium's async vector env does."""
        self._renderers = None
        self._needs_reset = True

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_renderers"] = None
        return state


def _autoreset_mode(mode: object) -> AutoresetMode:
    """``mode`` as an AutoresetMode (the enum, its value "SameStep" or its name "same_step", any case); ValueError /
    TypeError naming
    'autoreset_mode' otherwise."""
    if isinstance(mode, AutoresetMode):
        return mode
    if not isinstance(mode, str):
        raise TypeError(f"'autoreset_mode' must be an AutoresetMode or one of "
                        f"{[m.value for m in AutoresetMode]}, got {mode!r}")
    key = mode.replace("_", "").lower()
    for m in AutoresetMode:
        if key == m.value.lower():
            return m
    raise ValueError(f"'autoreset_mode' must be one of {[m.value for m in AutoresetMode]} (or their names, e.g. "
                     f"'same_step'), got {mode!r}")


def _reset_mask(mask: object, n: int) -> np.ndarray:
    """``options["reset_mask"]`` checked as Gymnasium checks it: a bool numpy array of shape (n,) with a True."""
    if not isinstance(mask, np.ndarray):
        raise TypeError(f"'reset_mask' must be a numpy array, got {type(mask).__name__}")
    if mask.shape != (n,):
        raise ValueError(f"'reset_mask' must have shape ({n},), got shape {mask.shape}")
    if mask.dtype != np.bool_:
        raise TypeError(f"'reset_mask' must have dtype bool, got {mask.dtype}")
    if not mask.any():
        raise ValueError(f"'reset_mask' must contain at least one True value, got {mask!r}")
    return mask.copy()
