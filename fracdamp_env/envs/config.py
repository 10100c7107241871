"""The environment's configuration as frozen data: :class:`EnvConfig`, grouped as the plant, its forcing, the
reward, the episode start, the actuator, the sensors and the solver's stepping.

:func:`fracdamp_env.envs.task_config.make_config` builds it from the ``gym.make`` kwargs, checking each (ValueError
/ TypeError naming the argument and its value); the defaults live there (the reward weights' in :mod:`.reward`),
not here. :class:`Forcing` is the external force F0(t) as data and :func:`external_force` evaluates it. The
conventions of a step are in :mod:`.step`, the reward in :mod:`.reward`, the episode start in :mod:`.starts`.
Units: SI (m, s, kg, N).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..model.layout import STATUS_MESSAGES
from ..model.params import OscillatorParams
from ..util.validation import finite
from .ground_motion import GroundMotion
from .reward import worst_cost_rate

MAX_EPISODE_STEPS = 600
"""Default episode length in steps where no registration gives one (the vector env's default, and
``horizon`` = 600 dt): t in [0, 6] s at dt = 0.01 s, the paper's horizon."""
DEFAULT_X0_RANGE = (-0.5, 0.5)
DEFAULT_V0_RANGE = (-1.0, 1.0)

OUT_OF_BOUNDS = 5
TERMINATION_REASONS = {**STATUS_MESSAGES, OUT_OF_BOUNDS: "out_of_bounds"}
"""info["termination"] for each termination code (0 = not terminated)."""

OBSERVATIONS = ("default", "full")
NOISE_DRAWS = ("shared", "per_entry")
"""How the observation noise is drawn (``obs_noise_draw``): ``"shared"`` draws the noise of x, v and q, the
entries every observation shows, from ``np_random`` in every observation mode and the full observation's other
entries from a second generator seeded from ``np_random`` at each reset, so that both modes see the same noise on
(x, v, q) for one seed; ``"per_entry"`` draws every observed entry from ``np_random`` in turn, so the modes' noise
streams part after the first step (``FracVarOrderSeismic-v0``)."""
FORCINGS = ("none", "impulse", "harmonic", "seismic")
N_FULL_SCALARS = 8
"""Number of scalar entries of the "full" observation before the J scaled memory modes."""
N_AM3_EXTRAS = 7
"""Entries the "full" observation appends after the modes with ``scheme="am3"``: the
previous-step values that the two-step scheme reads (x_{n-1}, R_{n-1}, v_{n-2}, S_{n-1},
E_{n-1}, F_{n-1}, F_{n-2}; see :mod:`fracdamp_env.model.layout`)."""


@dataclass(frozen=True)
class Forcing:
    """External force F0(t) (N), as data.

    Attributes:
        kind: ``"none"``, ``"impulse"`` (F0 = impulse * delta(t), applied as the initial
            velocity impulse / mass), ``"harmonic"`` (F0 = amplitude sin(frequency t + phase)),
            ``"seismic"`` (F0 = -m a_g(t), a random ground motion drawn every episode,
            :mod:`.ground_motion`) or ``"callable"`` (F0 = func(t)).
        amplitude: harmonic amplitude A (N).
        frequency: harmonic angular frequency Omega (rad/s).
        phase: harmonic phase phi (rad).
        impulse: impulse magnitude (N s).
        func: the user's F0(t) for ``kind == "callable"``.
        limit: the largest |F0| (N) a callable may return (:func:`force_limit`).
        ground: the :class:`.ground_motion.GroundMotion` of ``kind == "seismic"``, else None.
    """

    kind: str = "none"
    amplitude: float = 0.5
    frequency: float = 2.0
    phase: float = 0.0
    impulse: float = 1.0
    func: Callable[[float], float] | None = field(default=None, compare=False)
    limit: float = math.inf
    ground: GroundMotion | None = None


@dataclass(frozen=True)
class Reward:
    """The stage cost's weights (:mod:`.reward`): c = (w_x x^2 + w_v (v/omega_n)^2 + rho a^2) dt.

    Attributes:
        position_weight: w_x, the weight of x^2 (per m^2).
        velocity_weight: w_v, the weight of (v / omega_n)^2.
        action_cost: rho, the weight of a^2.
    """

    position_weight: float
    velocity_weight: float
    action_cost: float


@dataclass(frozen=True)
class Start:
    """How an episode starts: the per-episode parameters and the initial state (:mod:`.starts`).

    Attributes:
        eta_range, omega_n_range: uniform ranges of eta and omega_n drawn every episode, or None (the plant's
            nominal values).
        x0_range, v0_range: uniform ranges of the initial position (m) and velocity (m/s); None when
            ``amplitude_range`` sets the start instead.
        amplitude_range: uniform range of the initial amplitude A (m), or None. With it the start is
            x0 = A cos(phi), v0 = -A omega_n sin(phi), phi ~ U(0, 2 pi): the state of the undamped
            oscillation x = A cos(omega_n t + phi), so every episode starts with the energy k A^2 / 2 of an
            amplitude A in the range.
    """

    eta_range: tuple[float, float] | None
    omega_n_range: tuple[float, float] | None
    x0_range: tuple[float, float] | None
    v0_range: tuple[float, float] | None
    amplitude_range: tuple[float, float] | None


@dataclass(frozen=True)
class Actuator:
    """The control force.

    Attributes:
        max_force: the force at |a| = 1 (N).
        delay: whole control steps d between an action and its force (default 0): the action given at step n
            acts on [t_{n+d}, t_{n+d+1}); the d pending actions (zeros after a reset) are appended to the
            ``"full"`` observation.
    """

    max_force: float
    delay: int = 0


@dataclass(frozen=True)
class Sensors:
    """What the agent observes.

    Attributes:
        observation: ``"default"`` (x, v, q) or ``"full"`` (the Markov state, see the env's docstring).
        noise_std: standard deviation of the Gaussian noise added to the solver's entries of every observation
            (drawn from ``np_random``); 0 for none.
        noise_draw: how that noise is drawn, one of :data:`NOISE_DRAWS`.
    """

    observation: str
    noise_std: float
    noise_draw: str = "shared"


@dataclass(frozen=True)
class Stepping:
    """How the solver steps the plant.

    Attributes:
        dt: the control interval (s).
        substeps: solver sub-steps per control interval (by default the fewest that keep the documented accuracy
            for the stiffest plant the ranges allow, :func:`fracdamp_env.model.params.resolved_substeps`).
        accuracy: the memory nodes' preset, ``"default"`` or ``"fine"``.
        scheme: ``"trapezoid"`` (the default) or ``"am3"`` (third order).
    """

    dt: float
    substeps: int
    accuracy: str
    scheme: str


@dataclass(frozen=True)
class EnvConfig:
    """Validated configuration of the environments (all the kwargs of ``gym.make``), grouped.

    Attributes:
        order_law: the damper's order law: a name of :data:`fracdamp_env.LAW_NAMES`, a constant order in (0, 1]
            or a callable q(x, v).
        plant: the nominal physical parameters (:class:`fracdamp_env.OscillatorParams`: mass, omega_n, eta,
            guide half-length L; c = 2 eta m omega_n^1.5). omega_n is also omega_ref of the velocity cost; L
            bounds the observation and the episode for every law, and is the domain of the position laws.
        forcing: the external force (:class:`Forcing`).
        reward: the stage cost's weights (:class:`Reward`).
        start: the episode's randomisation and initial state (:class:`Start`).
        actuator: the control force (:class:`Actuator`).
        sensors: the observation (:class:`Sensors`).
        stepping: the solver's steps (:class:`Stepping`).
        velocity_limit: the velocity bound v_lim (m/s) of the observation and of the episode.
        horizon: the episode's horizon (s): the span the solver's memory nodes resolve and the termination
            penalty's; 600 dt by default.
    """

    order_law: object
    plant: OscillatorParams
    forcing: Forcing
    reward: Reward
    start: Start
    actuator: Actuator
    sensors: Sensors
    stepping: Stepping
    velocity_limit: float
    horizon: float

    @property
    def worst_cost_rate(self) -> float:
        """c_max: the largest cost per second inside the bounds, |x| <= L, |v| <= v_lim, |a| <= 1."""
        r = self.reward
        return worst_cost_rate(r.position_weight, r.velocity_weight, r.action_cost, self.plant.guide_length,
                               self.velocity_limit, self.plant.omega_n)


VELOCITY_LIMIT_FACTOR = 1e6
"""``velocity_limit`` is refused beyond VELOCITY_LIMIT_FACTOR omega_n L (m/s), as forces are beyond
:data:`FORCE_LIMIT` k L."""

FORCE_LIMIT = 1e6
"""Forces (N) are refused beyond FORCE_LIMIT k L, the spring's force at the end of the guide times a million
(:func:`force_limit`): beyond it one step leaves any physical scale and the rewards the floating-point range."""


def force_limit(params: OscillatorParams) -> float:
    """The largest admissible force magnitude in N, FORCE_LIMIT k L at the nominal parameters."""
    return FORCE_LIMIT * params.stiffness * params.guide_length


def _callable_force(forcing: Forcing, t: float) -> float:
    """F0(t) of a callable forcing, finite and within its limit, or ValueError naming 'forcing(t)'."""
    f = finite("forcing(t)", forcing.func(t))  # type: ignore[misc]
    if abs(f) > forcing.limit:
        raise ValueError(f"'forcing(t)' returned {f!r} N at t = {t!r}, beyond the {forcing.limit:.3g} N of "
                         "force_limit")
    return f


def external_force(forcing: Forcing, t: np.ndarray | float) -> np.ndarray | float:
    """F0(t) in N for a scalar or an array of times t (s); the impulse contributes 0 for t >= 0. A seismic
    forcing is a record drawn per episode: ask the env (``env.unwrapped.external_force``)."""
    if forcing.kind == "seismic":
        raise ValueError("a 'seismic' forcing is drawn per episode: F0(t) is the env's external_force(t)")
    if forcing.kind == "harmonic":
        if isinstance(t, float):
            return forcing.amplitude * math.sin(forcing.frequency * t + forcing.phase)
        return forcing.amplitude * np.sin(forcing.frequency * np.asarray(t, dtype=np.float64) + forcing.phase)
    if forcing.kind == "callable":
        if isinstance(t, float):
            return _callable_force(forcing, t)
        ts = np.asarray(t, dtype=np.float64)
        return np.array([_callable_force(forcing, float(s)) for s in ts.ravel()]).reshape(ts.shape)
    if isinstance(t, float):
        return 0.0
    return np.zeros(np.shape(t))


