"""The Gymnasium environment: one variable-order fractional oscillator controlled by a force."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from ..model.params import OscillatorParams
from ..solver.batch import BatchSolver
from ..util.validation import seed_value
from . import starts, task_config
from .config import TERMINATION_REASONS, external_force
from .step import StepFunction
from .step_layout import INFO_HI, INFO_LO, RES_CODE, RES_F0, RES_REWARD


class FracVarOrderOscillatorEnv(gym.Env[np.ndarray, np.ndarray]):
    r"""Vibration control of a mass-spring-damper whose damper has a state-dependent fractional order.

    ## Description

    A mass m on a guide |x| <= L is held by a spring k = m omega_n^2 and a damper whose
    force is c D^{q(t)} x, a Caputo derivative of variable order q(t) = q(x(t), v(t))
    (c = 2 eta m omega_n^{3/2}):

        m x'' + c D^{q} x + k x = F0(t) + u(t).

    With the viscoelastic law q = 0.5 + 0.5 tanh|v| the damper is viscoelastic at rest
    (q = 1/2) and viscous when moving fast (q -> 1); with the viscous-viscoelastic law
    q = (1 + (x/L)^2)/2 it depends on the position and is defined only on the guide.
    The damper has memory: the force depends on the whole past motion, which the solver
    carries as a fixed set of exponential memory modes (see :mod:`fracdamp_env.solver.batch`).
    The agent applies a bounded force u to bring the mass to rest at x = 0. The default
    actuator (``max_force = 1`` N) is weaker than the spring at the largest initial
    displacement (k x = 2 N at x = 0.5 m), so it saturates and control is a real problem.

    One ``step`` advances the solver by ``dt`` (in ``substeps`` internal steps) with the
    total force F_n = F0(t_n + dt/2) + u_n held constant over [t_n, t_n + dt) (zero-order
    hold; the external force is sampled at the midpoint), exactly as
    ``fracdamp_env.simulate(..., control=F)`` does.

    Registered ids (TimeLimit ``max_episode_steps`` = horizon / dt; why each is posed as it
    is: ``docs/tasks.md``):

    | id                          | law         | eta  | forcing         | start               | dt, T    |
    |-----------------------------|-------------|------|-----------------|---------------------|----------|
    | `FracVarOrderOscillator-v0` | viscoelast. | 0.05 | none            | amplitude 0.2-0.5 m | 0.05, 10 |
    | `FracVarOrderPrecision-v0`  | viscoelast. | 0.5  | none            | box, see below      | 0.01, 6  |
    | `FracVarOrderImpulse-v0`    | visc.-visco.| 0.5  | 1 N s at t = 0  | rest, v0 = 1/m      | 0.05, 6  |
    | `FracVarOrderHarmonic-v0`   | viscoelast. | 0.5  | 0.5 sin(3 t) N  | amplitude 0.2-0.5 m | 0.05, 10 |
    | `FracVarOrderMemory-v0`     | viscoelast. | 1.77 | none (3 N act.) | amplitude 0.2-0.5 m | 0.05, 10 |
    | `FracVarOrderSeismic-v0`    | viscoelast. | 0.05 | ground motion   | rest                | 0.05, 20 |

    (laws: viscoelastic, viscous-viscoelastic; dt, the control interval, and T, the episode's
    duration ``horizon``, in s.)

    The flagship, ``FracVarOrderOscillator-v0``, has an oscillation to suppress: left alone, the
    paper's lightest damper (eta = 0.05) lets the mass ring through the whole episode, while good
    control settles it in about 4 s (J_optimal / J_passive ~ 0.25 on the evaluation episodes); a
    decision every 0.05 s lets gamma = 0.99 see 5 s, one and a half periods 2 pi / omega_n. The
    precision task is the flagship before the redesign: the eta = 0.5 damper itself brings the mass
    to rest within a period, so every controller lies within 13 % of the optimum in cost. On the
    harmonic task no linear feedback of the state reaches the optimum: the force above resonance is
    cancelled only by a policy that knows the time (``observation="full"``).

    The paper's case 1 is ``gym.make("FracVarOrderPrecision-v0", x0_range=0.0, v0_range=1.0)``
    (dt = 0.01 s over 6 s); case 2 is ``gym.make("FracVarOrderImpulse-v0", dt=0.01,
    max_episode_steps=600)``.

    The seismic task shakes the light damper's structure with a random Kanai-Tajimi ground
    acceleration a_g drawn every episode (F0 = -m a_g, x relative to the ground;
    :mod:`.ground_motion`), its actuator acting one decision late (``action_delay=1``) and its
    sensors noisy (``obs_noise_std=0.01``); its observation appends a_g(t_n) (below).

    ## Action Space

    `Box(-1, 1, (1,), float32)`; the control force is u = a max_force (N). A finite action
    outside [-1, 1] is clipped; a non-finite action raises ValueError and leaves the
    state untouched.

    | Num | Action                          | Min  | Max |
    |-----|---------------------------------|------|-----|
    | 0   | normalised control force a      | -1.0 | 1.0 |

    ## Observation Space

    `observation="default"`: `Box` of shape (3,), float32:

    | Num | Observation      | Min   | Max   | Unit |
    |-----|------------------|-------|-------|------|
    | 0   | position x       | -L    | L     | m    |
    | 1   | velocity v       | -vlim | vlim  | m/s  |
    | 2   | damper order q   | 0     | 1     | -    |

    (x, v, q) is not a Markov state: the damper remembers the past. `observation="full"`
    appends the fractional derivative and the solver's memory, shape (8 + J,) with J
    the number of memory nodes (40 at the defaults), which makes it exactly Markov
    (up to float32 rounding; the next state is a function of it, the action and the
    physical parameters):

    | Num   | Observation                                         | Bound (+-)            | Unit   |
    |-------|-----------------------------------------------------|-----------------------|--------|
    | 3     | D^q x, the damper's fractional derivative           | 2 vlim max(1, 10 T)   | m/s^q  |
    | 4     | t, time since the episode start (0 to 10 T)         | 10 T                  | s      |
    | 5     | v0, the initial velocity of the episode             | vlim                  | m/s    |
    | 6     | v(t - dt/substeps), velocity one solver step ago    | vlim                  | m/s    |
    | 7     | Phi_0 = int_0^{t-h} (v - v0) ds, lumped slow memory | 2 vlim 10 T           | m      |
    | 8+j   | omega_j Phi_j, memory mode j scaled by its node     | 2 vlim                | m/s    |

    With ``scheme="am3"`` seven entries follow, the values of the previous steps that the
    two-step scheme reads (shape (15 + J,)): x one solver step ago (bound L, m), its
    regular part R of D^q x (2 vlim max(1, 10 T)), v two solver steps ago (vlim), the
    singular part S and its change E (2 vlim max(1, 10 T)), and the total forces of the
    last two solver steps (max_force plus the harmonic amplitude, unbounded for a
    callable forcing; N).

    With ``forcing="seismic"`` the present ground acceleration a_g(t_n) (m/s^2, bound 10
    ``ground_rms``) follows the default observation (shape (4,)); the full observation appends
    a_g(t_n) and the ground filter's state (x_f, x_f') scaled by sigma_g / s
    (:func:`.ground_motion.draw_record`) after its other entries, then the pending actions of an
    ``action_delay``. These entries get no observation noise.

    where T is the ``horizon`` and Phi_j = int_0^{t-h} exp(-omega_j (t - s)) (v(s) - v0) ds
    (omega_j: ``env.unwrapped.solver.nodes.omega``); omega_j Phi_j is a weighted average
    of past velocities. Observations are clipped to the bounds (only the terminal
    observation of an episode that left them can be affected). With ``obs_noise_std > 0``
    every entry gets independent Gaussian noise from ``np_random`` before the clipping.

    ## Rewards

    r_n = -(w_x x_{n+1}^2 + w_v (v_{n+1}/omega_n)^2 + rho a_n^2) dt, with the clipped
    action a_n, the nominal omega_n and defaults w_x = w_v = 1, rho = 0.1: a Riemann sum
    of the continuous cost int (x^2 + (v/omega_n)^2 + rho a^2) dt, so its meaning does not
    change with dt. The episode cost J = -sum r_n (without the termination penalty) is
    what controllers are compared by; ``info["cost"]`` holds each step's share.

    On termination a penalty c_max max(T - t_n, dt) is subtracted, where
    c_max = w_x L^2 + w_v (vlim/omega_n)^2 + rho is the largest cost rate inside the
    bounds: leaving the admissible region never costs less than any way of staying in
    it until the horizon T. It is reported in ``info["penalty"]``.

    ## Starting State

    With ``amplitude_range`` (the flagship and the harmonic task: (0.2, 0.5) m): an amplitude
    A ~ U(``amplitude_range``) and a phase phi ~ U(0, 2 pi), x0 = A cos(phi), v0 = -A omega_n
    sin(phi), the state of the undamped oscillation A cos(omega_n t + phi), so that every episode
    starts with the same kind of oscillation to suppress and none starts at rest. Otherwise
    x0 ~ U(``x0_range``) (default (-0.5, 0.5) m) and v0 ~ U(``v0_range``) (default (-1, 1) m/s).
    Draws come from ``np_random``; there is no past history; an impulse forcing adds impulse/m
    to v0. ``reset(options={"x0": x, "v0": v})`` sets either value exactly (the impulse is then
    not added; |x| <= L and |v| <= vlim are required).

    ## Episode End

    Terminated (``info["termination"]`` gives the reason):
    * ``"out_of_bounds"``: |x| > L or |v| > vlim after a step;
    * ``"left_guide"``: a position law would leave its guide; the step is rejected and
      the state stays at its last valid value;
    * ``"order_out_of_range"``, ``"non_finite_state"``, ``"order_iteration_diverged"``:
      the solver rejected the step (same handling).

    Truncated: after ``horizon / dt`` steps (the registered ``max_episode_steps``, 200 on the
    flagship: 10 s) by Gymnasium's TimeLimit; the environment itself never truncates.
    Overriding ``dt`` at ``gym.make`` does not change the registered step count: pass
    ``max_episode_steps=round(horizon / dt)`` too to keep the episode's duration.

    ## Information

    ``info`` holds floats: ``t`` (s), ``q``, ``force`` (total applied force F_n, N), ``u``
    (control force, N), ``derivative`` (D^q x, m/s^q), ``energy`` (m v^2/2 + k x^2/2, J;
    the damper's stored memory energy is not included), ``cost`` and ``penalty``; plus
    ``termination`` (str) when terminated. At reset force = u = cost = penalty = 0.

    ## Arguments

    Defaults below are those of the class; the registered ids set some of them (table above).

    * `order_law`: ``"viscoelastic"`` (default), ``"viscous-viscoelastic"``,
      ``"viscoelastic-viscous"``, a constant order in [1e-6, 1] or a callable q(x, v).
    * `eta`: damping ratio, c = 2 eta m omega_n^1.5 (default 0.5; the flagship 0.05).
    * `omega_n`: natural angular frequency in rad/s (default 2.0), also the velocity
      scale of the cost.
    * `mass`: mass in kg (default 1.0).
    * `guide_length`: guide half-length L in m (default 1.0): position bound.
    * `dt`: control interval in s (default 0.01; the flagship 0.05).
    * `max_force`: actuator force at |a| = 1 in N (default 1.0).
    * `position_weight`, `velocity_weight`, `action_cost`: w_x, w_v, rho (1, 1, 0.1).
    * `forcing`: None (default), ``"impulse"``, ``"harmonic"``, ``"seismic"`` or a callable F0(t) in N.
    * `ground_frequency`, `ground_damping`, `ground_rms`, `ground_envelope`: the seismic forcing's
      omega_g in rad/s (15.6), zeta_g (0.6), RMS ground acceleration sigma_g in m/s^2 (0.5; the
      registered task 1.0) and envelope (t_rise s, t_strong s, decay 1/s) ((2, 8, 0.5));
      ``info["ground_acceleration"]`` is the a_g(t_n + dt/2) (m/s^2) of each step.
    * `impulse`: impulse magnitude in N s for ``forcing="impulse"`` (default 1.0).
    * `forcing_amplitude`, `forcing_frequency`, `forcing_phase`: A in N (0.5), Omega in
      rad/s (default: omega_n) and phi in rad (0) of F0 = A sin(Omega t + phi).
    * `observation`: ``"default"`` or ``"full"``.
    * `obs_noise_std`: standard deviation of the observation noise (default 0).
    * `eta_range`, `omega_n_range`: (low, high) for per-episode uniform randomisation of
      eta and omega_n (default None: fixed). eta is drawn before omega_n.
    * `x0_range`, `v0_range`: (low, high) or a number for the initial state (default None:
      (-0.5, 0.5) m and (-1, 1) m/s unless `amplitude_range` is given).
    * `amplitude_range`: (low, high) or a number, the initial amplitude A in m (default None);
      exclusive with `x0_range` and `v0_range`.
    * `velocity_limit`: vlim in m/s (default 5.0).
    * `horizon`: T in s (default 600 dt; registered: the episode's duration): memory span of
      the solver and the termination penalty's horizon.
    * `substeps`: solver sub-steps per dt (default: the fewest that keep the documented accuracy,
      max |x - x_exact| <= 2e-4 max |x_exact| over the horizon, for the stiffest plant the ranges allow:
      steps of 2.5 ms on the paper's plant, 4 at dt = 0.01 s and 20 at dt = 0.05 s, shorter at high
      omega_n or strong damping, 5 ms with am3; a coarser explicit value warns); `accuracy`:
      ``"default"`` or ``"fine"`` (memory presets; a fractional damper beyond c/m = 1e3, resp. 2e4,
      is refused, see :data:`fracdamp_env.model.params.MEMORY_LIMIT`).
    * `scheme`: ``"trapezoid"`` (default) or ``"am3"``, the solver's time stepping (third
      order, about 1.4x faster at the same accuracy; see :class:`fracdamp_env.BatchSolver`).
    * `action_delay`: actuator delay d in whole control steps (default 0): the action given at step
      n acts on [t_{n+d}, t_{n+d+1}), the first d steps of an episode apply a = 0, and the cost's
      rho a^2 and ``info["u"]`` are of the action that acts. With ``observation="full"`` the d
      pending actions (clipped, oldest first, in [-1, 1], without observation noise) follow the
      other entries, so the observation stays Markov; ``env.unwrapped.pending_actions`` holds them.
    * `render_mode`: None, ``"rgb_array"`` or ``"human"`` (pygame, the ``render`` extra).

    Invalid arguments raise ValueError (TypeError for a wrong type) naming the argument
    and the value.

    ## Version History

    * v0 (2026-12, the task redesign): ``FracVarOrderOscillator-v0`` became the eta = 0.05 task
      with decisions every 0.05 s over 10 s and amplitude starts; the earlier configuration
      (eta = 0.5, dt = 0.01 s, 600 steps, box starts) is ``FracVarOrderPrecision-v0``; the impulse
      task decides every 0.05 s; the harmonic task is forced at 3 rad/s over 10 s (it was the
      resonant 0.5 sin(2 t) N at dt = 0.01 s over 6 s, ``gym.make("FracVarOrderHarmonic-v0",
      forcing_frequency=2.0, dt=0.01, horizon=6.0, amplitude_range=None, max_episode_steps=600)``).
    * v0: Initial version.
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
        self._needs_reset = True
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
        cfg = self.config
        seed = seed_value("seed", seed)
        opts = starts.check_options(cfg, options)  # before anything is seeded or drawn
        super().reset(seed=seed)
        self.params = starts.sample_params(cfg, self.np_random)
        x0, v0 = starts.initial_state(cfg, self.np_random, self.params, opts)
        if self.step_function.ground is not None:  # the episode's ground motion, drawn after the start
            self.step_function.ground.set(self._row0, self.step_function.ground.draw([self.np_random]))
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
        if self._needs_reset:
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
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ internals
    def _noise(self) -> np.ndarray:
        """This step's observation noise, (1, dim) drawn from ``np_random`` (or none)."""
        std = self.config.sensors.noise_std
        return self.np_random.normal(0.0, std, size=(1, self.step_function.noise_dim)) if std > 0.0 else self._no_noise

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
