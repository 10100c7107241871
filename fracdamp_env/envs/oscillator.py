"""The Gymnasium environment: one variable-order fractional oscillator controlled by a force."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ClosedEnvironmentError, ResetNeeded

from ..model.params import OscillatorParams
from ..solver.batch import BatchSolver
from ..util.validation import seed_value
from . import sensor_noise, starts, task_config
from .config import TERMINATION_REASONS, external_force
from .step import StepFunction
from .step_layout import INFO_HI, INFO_LO, RES_CODE, RES_F0, RES_REWARD


class FracVarOrderOscillatorEnv(gym.Env[np.ndarray, np.ndarray]):
    r"""Vibration control of a mass-spring-damper whose damper has a state-dependent fractional order.

    ## Description

    A mass m on a guide |x| <= L, a spring k = m omega_n^2 and a damper of force c D^{q} x, a Caputo
    derivative of variable order q = q(x, v) (c = 2 eta m omega_n^{3/2}; the paper's eq. of motion):

        m x'' + c D^{q} x + k x = F0(t) + u(t).

    The viscoelastic law q = 0.5 + 0.5 tanh|v| is viscoelastic at rest and viscous when fast; the
    viscous-viscoelastic law q = (1 + (x/L)^2)/2 depends on the position. The damper remembers the
    whole past motion, which the solver carries as a fixed set of exponential memory modes
    (:mod:`fracdamp_env.solver.batch`). One ``step`` advances the solver by ``dt`` with the force
    F_n = F0(t_n + dt/2) + u_n held over [t_n, t_n + dt), as ``fracdamp_env.simulate(..., control=F)``.

    | id                          | law          | eta  | forcing         | start               | dt, T    |
    |-----------------------------|--------------|------|-----------------|---------------------|----------|
    | `FracVarOrderOscillator-v0` | viscoelastic | 0.05 | none            | amplitude 0.2-0.5 m | 0.05, 10 |
    | `FracVarOrderPrecision-v0`  | viscoelastic | 0.5  | none            | box                 | 0.01, 6  |
    | `FracVarOrderImpulse-v0`    | visc.-visco. | 0.5  | 1 N s at t = 0  | rest, v0 = 1/m      | 0.05, 6  |
    | `FracVarOrderHarmonic-v0`   | viscoelastic | 0.5  | 0.5 sin(3 t) N  | amplitude 0.2-0.5 m | 0.05, 10 |
    | `FracVarOrderMemory-v0`     | viscoelastic | 1.77 | none (3 N act.) | amplitude 0.2-0.5 m | 0.05, 10 |
    | `FracVarOrderSeismic-v1`    | viscoelastic | 0.05 | ground motion   | rest                | 0.05, 20 |

    (dt the control interval and T the episode's ``horizon``, in s; ``max_episode_steps`` = T / dt.
    Why each task is posed as it is: ``docs/tasks.md``.) The paper's case 1 is
    ``gym.make("FracVarOrderPrecision-v0", x0_range=0.0, v0_range=1.0)``, case 2
    ``gym.make("FracVarOrderImpulse-v0", dt=0.01, max_episode_steps=600)``.

    ## Action Space

    `Box(-1, 1, (1,), float32)`: the control force u = a max_force (N). A finite action outside
    [-1, 1] is clipped; a non-finite one raises ValueError and leaves the state untouched.

    ## Observation Space

    ``observation="default"``: (x [m], v [m/s], q), float32, bounded by (L, vlim, 1); (x, v, q) is
    not a Markov state. ``observation="full"`` appends D^q x, the clock, v0, the previous solver
    step's velocity and the solver's memory modes, shape (8 + J,) (J = 40 memory nodes at the
    defaults), which makes it exactly Markov; ``scheme="am3"`` adds seven entries of the previous
    steps, ``forcing="seismic"`` the ground acceleration a_g(t_n) (and, when full, the ground
    filter's state), ``action_delay`` the pending actions. Layout and bounds of every entry:
    ``docs/environment.md``. Observations are clipped to the bounds; ``obs_noise_std > 0`` adds
    Gaussian noise to every physical entry, drawn as ``obs_noise_draw`` says (:mod:`.sensor_noise`).

    ## Rewards

    r_n = -(w_x x_{n+1}^2 + w_v (v_{n+1}/omega_n)^2 + rho a_n^2) dt (defaults w_x = w_v = 1,
    rho = 0.1): a Riemann sum of the continuous cost, so its meaning does not change with dt. The
    episode cost J = -sum r_n without penalty is what controllers are compared by (``info["cost"]``
    per step). On termination a penalty c_max max(T - t_n, dt) is subtracted (``info["penalty"]``),
    c_max = w_x L^2 + w_v (vlim/omega_n)^2 + rho the largest cost rate inside the bounds.

    ## Starting State

    With ``amplitude_range``: A ~ U(range), phi ~ U(0, 2 pi), x0 = A cos(phi), v0 = -A omega_n
    sin(phi). Otherwise x0 ~ U(``x0_range``) and v0 ~ U(``v0_range``) (defaults (-0.5, 0.5) m,
    (-1, 1) m/s). No past history; an impulse forcing adds impulse/m to v0.
    ``reset(options={"x0": x, "v0": v})`` sets either value exactly.

    ## Episode End

    Terminated, with ``info["termination"]`` the reason: ``"out_of_bounds"`` (|x| > L or |v| > vlim
    after a step), ``"left_guide"`` (a position law would leave its guide), ``"order_out_of_range"``,
    ``"non_finite_state"``, ``"order_iteration_diverged"`` (the solver rejected the step; the state
    stays at its last valid value). Truncated by Gymnasium's TimeLimit after T / dt steps; overriding
    ``dt`` at ``gym.make`` needs ``max_episode_steps=round(horizon / dt)`` to keep the duration.

    ## Information

    Floats ``t`` (s), ``q``, ``force`` (F_n, N), ``u`` (N), ``derivative`` (D^q x, m/s^q),
    ``energy`` (m v^2/2 + k x^2/2, J), ``cost``, ``penalty``; the seismic task's
    ``ground_acceleration`` (m/s^2); when terminated, ``termination`` (str) and ``termination_code`` (int,
    the key of ``fracdamp_env.envs.config.TERMINATION_REASONS``, the vector env's form).

    ## Arguments

    ``order_law`` ("viscoelastic", "viscous-viscoelastic", "viscoelastic-viscous", a constant order
    in [1e-6, 1] or a callable q(x, v)); the plant ``eta`` (0.5), ``omega_n`` (2.0 rad/s), ``mass``
    (1.0 kg), ``guide_length`` (L = 1.0 m); ``dt`` (0.01 s), ``max_force`` (1.0 N), ``action_delay``
    (0 decisions); the reward ``position_weight``, ``velocity_weight``, ``action_cost``; ``forcing``
    (None, "impulse", "harmonic", "seismic" or a callable F0(t), N) with ``impulse``,
    ``forcing_amplitude``, ``forcing_frequency``, ``forcing_phase`` and ``ground_frequency``,
    ``ground_damping``, ``ground_rms``, ``ground_envelope``; ``observation``, ``obs_noise_std``,
    ``obs_noise_draw`` ("shared" or "per_entry"); the
    starts ``eta_range``, ``omega_n_range``, ``x0_range``, ``v0_range``, ``amplitude_range``;
    ``velocity_limit`` (5.0 m/s), ``horizon`` (600 dt); the solver's ``substeps`` (default: the
    fewest that keep max |x - x_exact| <= 2e-4 max |x_exact|), ``accuracy`` and ``scheme``
    ("trapezoid" or "am3"); ``render_mode`` (None, "rgb_array", "human"). Units, defaults and the
    checks of each: ``docs/environment.md``. Invalid arguments raise ValueError (TypeError for a
    wrong type) naming the argument and its value.

    ## Version History

    * v0: the six tasks above. (``FracVarOrderOscillator-v0`` was redesigned once under the same
      version, before the project's versioning rule; its former configuration is
      ``FracVarOrderPrecision-v0``; see ``CHANGELOG.md``.)
    * ``FracVarOrderSeismic-v1``: x, v and q get the same noise in either observation mode for one seed;
      ``-v0`` (``obs_noise_draw="per_entry"``) stays registered (``CHANGELOG.md``).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"'render_mode' must be None or one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        self.render_mode = render_mode
        self.config = task_config.make_config(**kwargs)
        cfg = self.config
        self.params: OscillatorParams = cfg.plant
        self.solver = BatchSolver(cfg.order_law, 1, self.params, dt=cfg.stepping.dt, substeps=cfg.stepping.substeps,
                                  horizon=cfg.horizon, accuracy=cfg.stepping.accuracy, scheme=cfg.stepping.scheme)
        self.step_function = StepFunction(cfg, self.solver, vector=False)  # the step of the vector env, N = 1
        fn = self.step_function
        self.observation_space = spaces.Box(fn.low, fn.high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self._no_noise = np.zeros((0, fn.noise_dim))
        self._row0 = np.zeros(1, dtype=np.int64)
        self._noisy = cfg.sensors.noise_std > 0.0
        self._per_entry = cfg.sensors.noise_draw == "per_entry"
        self._spawns = self._noisy and not self._per_entry and fn.noise_dim > sensor_noise.SHARED
        self._episode_rng: np.random.Generator | None = None  # the noise of the full observation's other entries
        self._needs_reset = True
        self._closed = False
        self._renderer = None
        self.render_fps = self.metadata["render_fps"]

    # ------------------------------------------------------------------ API
    @property
    def pending_actions(self) -> np.ndarray:
        """The clipped actions given but not yet acting (``action_delay`` of them, oldest first; zeros after a
        reset): the next step applies the first."""
        return self.step_function.pending[0].copy()

    def external_force(self, t: float) -> float:
        """The external force F0(t) in N at time t in s (0 for t > 0 with an impulse forcing; with the seismic
        forcing -m a_g(t_n + dt/2) of this episode's ground motion on the control step [t_n, t_n + dt) holding t,
        0 beyond the horizon)."""
        if self.config.forcing.kind == "seismic":
            n = max(int(math.floor(float(t) / self.config.stepping.dt)), 0)
            return float(-self.config.plant.mass * self.step_function.ground.at(self._row0, np.array([n]))[0, 0])
        return float(external_force(self.config.forcing, float(t)))

    @property
    def ground_acceleration(self) -> float:
        """The seismic task's present ground acceleration a_g(t_n) in m/s^2 (what the observation shows; 0 without a
        seismic forcing)."""
        fn = self.step_function
        return float(fn.ground_row(1)[0]) if fn.ground is not None else 0.0

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        if self._closed:
            raise ClosedEnvironmentError("reset() on a closed env: make a new one with gym.make")
        cfg = self.config
        seed = seed_value("seed", seed)
        opts = starts.check_options(cfg, options)  # before anything is seeded or drawn
        super().reset(seed=seed)
        self.params = starts.sample_params(cfg, self.np_random)
        x0, v0 = starts.initial_state(cfg, self.np_random, self.params, opts)
        if self.step_function.ground is not None:  # the episode's ground motion, drawn after the start
            self.step_function.ground.set(self._row0, self.step_function.ground.draw([self.np_random]))
        if self._spawns:  # the full observation's other noisy entries (.sensor_noise); draws nothing
            self._episode_rng = sensor_noise.episode_generator(self.np_random)
        self.solver.set_params([self.params])
        if self.solver.reset(x0, v0)[0] != 0:
            raise self.solver.law.start_error(x0, v0)
        self._needs_reset = False
        obs, res = self.step_function.observe_rows(self._row0, self._noise())
        if self.render_mode == "human":
            self.render()
        return obs[0], _info(res)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Advance by dt under the action: the vector env's step (:class:`.step.StepFunction`) for N = 1."""
        if self._needs_reset:  # (also set by close(), so the open env's step tests one flag)
            if self._closed:
                raise ClosedEnvironmentError("step() on a closed env: make a new one with gym.make")
            raise ResetNeeded("Cannot call env.step() before calling env.reset()")
        fn = self.step_function
        # the common case without a call: a native float32/float64 array of shape (1,); anything else (another
        # byte order included, which the compiled step cannot read) is checked and converted there
        a = action if (type(action) is np.ndarray and action.shape == (1,)
                       and (action.dtype is _F32 or action.dtype is _F64)) else fn.actions("action", action)
        if self._noisy:  # checked before the noise is drawn (else the compiled step checks it first)
            fn.check_finite("action", a, action)
            noise = self._noise()
        else:
            noise = self._no_noise
        obs, res = fn.advance_single("action", a, action, noise)
        info = _info(res)
        if fn.ground is not None:
            info["ground_acceleration"] = -res[RES_F0, 0] / self.config.plant.mass  # a_g(t_n + dt/2) of the step
        code = int(res[RES_CODE, 0])
        if code:
            info["termination"] = TERMINATION_REASONS[code]
            info["termination_code"] = code  # the vector env's numeric form of the same reason
        if self.render_mode == "human":
            self.render()
        return obs[0], float(res[RES_REWARD, 0]), code != 0, False, info  # terminated: a termination code

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            spec_id = self.spec.id if self.spec is not None else "FracVarOrderOscillator-v0"
            gym.logger.warn(
                "You are calling render method without specifying any render mode. You can specify the "
                f'render_mode at initialization, e.g. gym.make("{spec_id}", render_mode="rgb_array")'
            )
            return None
        if self._renderer is None:
            from .rendering import OscillatorRenderer

            self._renderer = OscillatorRenderer(self.config.plant.guide_length, self.config.actuator.max_force,
                                                self.render_mode, self.render_fps)
        s, fn = self.solver, self.step_function
        t = float(fn.steps[0]) * self.config.stepping.dt
        return self._renderer.frame(float(s.x[0]), float(s.q[0]), float(fn.u[0]), t)

    def close(self) -> None:
        """Release the renderer; later ``reset`` and ``step`` calls raise ``ClosedEnvironmentError``, as
        Gymnasium's async vector env does."""
        self._closed = True
        self._needs_reset = True
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ internals
    def _noise(self) -> np.ndarray:
        """This step's observation noise, (1, dim), drawn as ``obs_noise_draw`` says (:mod:`.sensor_noise`), or
        none."""
        std = self.config.sensors.noise_std
        if std <= 0.0:
            return self._no_noise
        noise = np.empty((1, self.step_function.noise_dim))
        sensor_noise.draw_into(noise[0], self.np_random, self._episode_rng, std, self._per_entry)
        return noise

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_renderer"] = None  # pygame surfaces do not pickle; a new one is made on demand
        return state


_F32, _F64 = np.dtype(np.float32), np.dtype(np.float64)
"""The native float dtypes (numpy's singletons: an identity test is the cheapest check of the step's fast path)."""


def _info(res: np.ndarray) -> dict:
    """The single env's ``info`` from column 0 of a step's results: numpy float64 scalars by key
    (:data:`.step.INFO_KEYS`), in a literal dict (the quickest of the ways tried to build it)."""
    v = res[INFO_LO:INFO_HI, 0]
    return {"t": v[0], "q": v[1], "force": v[2], "u": v[3], "derivative": v[4], "energy": v[5], "cost": v[6],
            "penalty": v[7]}
