"""The environment's configuration as frozen, validated data: :class:`EnvConfig` from the ``gym.make`` kwargs.

:func:`make_config` checks every argument (ValueError / TypeError naming it and its value) and
builds the :class:`EnvConfig` both environments read; :class:`Forcing` is the external force
F0(t) as data and :func:`external_force` evaluates it. The conventions of a step are in
:mod:`.step`, the reward in :mod:`.reward`, the episode start in :mod:`.starts`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..model.layout import STATUS_MESSAGES
from ..model.params import (
    MAX_SUBSTEPS,
    OscillatorParams,
    check_am3_step,
    check_scheme,
    resolved_substeps,
    warn_coarse_substeps,
)
from ..solver.laws import make_law
from ..util.validation import finite, non_negative, positive, positive_int
from .ground_motion import GroundMotion
from .reward import ACTION_COST, POSITION_WEIGHT, VELOCITY_WEIGHT, worst_cost_rate

MAX_EPISODE_STEPS = 600
"""Default episode length in steps where no registration gives one (the vector env's default, and
``horizon`` = 600 dt): t in [0, 6] s at dt = 0.01 s, the paper's horizon."""
DEFAULT_X0_RANGE = (-0.5, 0.5)
DEFAULT_V0_RANGE = (-1.0, 1.0)

OUT_OF_BOUNDS = 5
TERMINATION_REASONS = {**STATUS_MESSAGES, OUT_OF_BOUNDS: "out_of_bounds"}
"""info["termination"] for each termination code (0 = not terminated)."""

OBSERVATIONS = ("default", "full")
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


def _range(name: str, value: object, *, lower: float, upper: float = math.inf,
           strict_lower: bool = False) -> tuple[float, float] | None:
    """A validated (lo, hi) pair with lower <= lo <= hi <= upper, a number meaning (v, v), or None."""
    if value is None:
        return None
    if isinstance(value, (numbers.Real, np.floating, np.integer)) and not isinstance(value, bool):
        lo = hi = finite(name, value)
    else:
        try:
            lo_raw, hi_raw = value  # type: ignore[misc]
        except (TypeError, ValueError) as exc:
            raise ValueError(f"'{name}' must be None, a number or a pair (low, high), got {value!r}") from exc
        lo, hi = finite(name, lo_raw), finite(name, hi_raw)
    if lo > hi:
        raise ValueError(f"'{name}' must have low <= high, got {value!r}")
    if lo < lower or (strict_lower and lo <= lower) or hi > upper:
        lo_b = "(" if strict_lower else "["
        raise ValueError(f"'{name}' must lie in {lo_b}{lower!r}, {upper!r}], got {value!r}")
    return (lo, hi)


@dataclass(frozen=True)
class EnvConfig:
    """Validated configuration of the environments (all the kwargs of ``gym.make``).

    Build it with :func:`make_config`, which checks every field and raises ValueError /
    TypeError naming the argument and the value; the defaults live there (the reward weights'
    in :mod:`.reward`), not here. Units: SI (m, s, kg, N).

    Attributes:
        order_law: the damper's order law: a name of :data:`fracdamp_env.LAW_NAMES`, a
            constant order in (0, 1] or a callable q(x, v).
        eta: damping ratio (c = 2 eta m omega_n^1.5); the nominal value if ``eta_range``.
        omega_n: natural angular frequency (rad/s); the nominal value if
            ``omega_n_range``; also omega_ref of the velocity cost.
        mass: mass m (kg).
        guide_length: guide half-length L (m): the position bound of the observation
            and of the episode for every law, and the domain of the position laws.
        dt: control interval (s).
        max_force: actuator force at |a| = 1 (N).
        action_cost: rho, weight of a^2 in the cost.
        position_weight: w_x, weight of x^2 (1/m^2 ... i.e. per m^2).
        velocity_weight: w_v, weight of (v / omega_n)^2.
        forcing: the external force :class:`Forcing`.
        observation: ``"default"`` (x, v, q) or ``"full"`` (Markov state, see the env docs).
        obs_noise_std: standard deviation of the Gaussian noise added to every
            observation entry (drawn from ``np_random``); 0 for none.
        eta_range, omega_n_range: per-episode uniform ranges of eta and omega_n, or None.
        x0_range, v0_range: uniform ranges of the initial position (m) and velocity (m/s);
            None when ``amplitude_range`` sets the start instead.
        amplitude_range: uniform range of the initial amplitude A (m), or None. With it the
            start is x0 = A cos(phi), v0 = -A omega_n sin(phi), phi ~ U(0, 2 pi): the state of
            the undamped oscillation x = A cos(omega_n t + phi), so every episode starts with
            the energy k A^2 / 2 of an amplitude A in the range.
        velocity_limit: velocity bound v_lim (m/s) of the observation and of the episode.
        horizon: episode horizon (s) used for the memory nodes of the solver and for the
            termination penalty; defaults to 600 dt.
        substeps: solver sub-steps per control interval: unless given, the fewest that keep the
            documented accuracy for the stiffest plant the ranges allow
            (:func:`fracdamp_env.model.params.resolved_substeps`; 4 per 0.01 s for the trapezoidal scheme and 2
            for am3 on the paper's plant).
        accuracy: solver memory preset (``"default"`` or ``"fine"``).
        scheme: solver time-stepping scheme, ``"trapezoid"`` (default) or ``"am3"``
            (third order, ~1.4x faster at the same accuracy).
        action_delay: actuator delay in whole control steps d (default 0): the action given at step n
            is applied on the interval [t_{n+d}, t_{n+d+1}); the d pending actions (zeros after a
            reset) are appended to the ``"full"`` observation.
    """

    order_law: object
    eta: float
    omega_n: float
    mass: float
    guide_length: float
    dt: float
    max_force: float
    action_cost: float
    position_weight: float
    velocity_weight: float
    forcing: Forcing
    observation: str
    obs_noise_std: float
    eta_range: tuple[float, float] | None
    omega_n_range: tuple[float, float] | None
    x0_range: tuple[float, float] | None
    v0_range: tuple[float, float] | None
    amplitude_range: tuple[float, float] | None
    velocity_limit: float
    horizon: float
    substeps: int
    accuracy: str
    scheme: str
    action_delay: int = 0

    @property
    def nominal_params(self) -> OscillatorParams:
        """The physical parameters without domain randomisation."""
        return OscillatorParams(self.mass, self.omega_n, self.eta, self.guide_length)

    @property
    def worst_cost_rate(self) -> float:
        """c_max: the largest cost per second inside the bounds, |x| <= L, |v| <= v_lim, |a| <= 1."""
        return worst_cost_rate(self.position_weight, self.velocity_weight, self.action_cost, self.guide_length,
                               self.velocity_limit, self.omega_n)


def _ground(frequency: object, damping: object, rms: object, envelope: object) -> GroundMotion:
    """The validated :class:`.ground_motion.GroundMotion` of the ``ground_*`` kwargs."""
    try:
        rise_raw, strong_raw, decay_raw = envelope  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ValueError(f"'ground_envelope' must be (t_rise, t_strong, decay), got {envelope!r}") from None
    rise, strong = positive("ground_envelope", rise_raw), positive("ground_envelope", strong_raw)
    decay = positive("ground_envelope", decay_raw)
    if strong < rise:
        raise ValueError(f"'ground_envelope' must have t_rise <= t_strong, got {envelope!r}")
    return GroundMotion(positive("ground_frequency", frequency), positive("ground_damping", damping),
                        positive("ground_rms", rms), rise, strong, decay)


def _forcing(forcing: object, amplitude: object, frequency: object, phase: object, impulse: object,
             params: OscillatorParams, ground: tuple = ()) -> Forcing:
    """The validated :class:`Forcing` of the ``forcing*``, ``impulse`` and ``ground_*`` kwargs."""
    if forcing is None or (isinstance(forcing, str) and forcing == "none"):
        return Forcing("none")
    if callable(forcing):
        return Forcing("callable", func=forcing, limit=force_limit(params))  # type: ignore[arg-type]
    if isinstance(forcing, str) and forcing == "seismic":
        return Forcing("seismic", ground=_ground(*ground))
    if isinstance(forcing, str) and forcing in FORCINGS:
        freq = params.omega_n if frequency is None else positive("forcing_frequency", frequency)
        return Forcing(forcing, amplitude=finite("forcing_amplitude", amplitude), frequency=freq,
                       phase=finite("forcing_phase", phase), impulse=finite("impulse", impulse))
    raise ValueError(f"'forcing' must be None, one of {FORCINGS} or a callable F0(t), got {forcing!r}")


def _range_corners(params: OscillatorParams, eta_r: tuple[float, float] | None,
                   omega_r: tuple[float, float] | None) -> list[OscillatorParams]:
    """The parameters of every corner of the ``eta_range`` x ``omega_n_range`` box (the nominal ones without
    ranges), each checked as :class:`OscillatorParams` checks the nominal ones, so that a range whose episodes
    :func:`fracdamp_env.envs.starts.sample_params` could not build (k = m omega_n^2 or c = 2 eta m omega_n^1.5
    beyond the floating-point range) is refused here, naming the range, and never at a ``reset`` or inside the
    vector env's autoreset. k and c grow with eta and omega_n, so the corners bound every draw."""
    etas = (params.eta,) if eta_r is None else eta_r
    omegas = (params.omega_n,) if omega_r is None else omega_r
    out = []
    for e in etas:
        for w in omegas:
            try:
                out.append(OscillatorParams(params.mass, w, e, params.guide_length))
            except ValueError as exc:
                names = [n for n, r in (("eta_range", eta_r), ("omega_n_range", omega_r)) if r is not None]
                raise ValueError(f"{' and '.join(repr(n) for n in names)} = "
                                 f"{', '.join(repr(r) for r in (eta_r, omega_r) if r is not None)} reach "
                                 f"eta = {e!r}, omega_n = {w!r}: {exc}") from None
    return out


def _starts(x0_range: object, v0_range: object, amplitude_range: object, omega_r: tuple[float, float] | None,
            velocity_limit: float, params: OscillatorParams, frc: Forcing, law: object) -> tuple:
    """(x0_range, v0_range, amplitude_range) validated: either the box or the amplitude, inside the bounds
    with the impulse's kick, and on the guide of a position law."""
    L = params.guide_length
    ampr = _range("amplitude_range", amplitude_range, lower=0.0, upper=L)
    if ampr is not None:
        if x0_range is not None or v0_range is not None:
            raise ValueError(f"'amplitude_range' = {amplitude_range!r} sets the initial state: leave 'x0_range' "
                             f"and 'v0_range' at None, got {x0_range!r}, {v0_range!r}")
        x0r = v0r = None
        omega_max = params.omega_n if omega_r is None else omega_r[1]
        if ampr[1] * omega_max > velocity_limit:
            raise ValueError(f"'amplitude_range' = {amplitude_range!r} m at omega_n up to {omega_max!r} rad/s gives "
                             f"initial velocities beyond 'velocity_limit' = {velocity_limit!r} m/s")
        x_extent, v_extent = (-ampr[1], ampr[1]), (-ampr[1] * omega_max, ampr[1] * omega_max)
    else:
        x0r = _range("x0_range", DEFAULT_X0_RANGE if x0_range is None else x0_range, lower=-L, upper=L)
        v0r = _range("v0_range", DEFAULT_V0_RANGE if v0_range is None else v0_range, lower=-velocity_limit,
                     upper=velocity_limit)
        x_extent, v_extent = x0r, v0r
    if frc.kind == "impulse":
        kick = frc.impulse / params.mass
        if max(abs(v_extent[0] + kick), abs(v_extent[1] + kick)) > velocity_limit:  # type: ignore[index]
            raise ValueError(f"'impulse' = {frc.impulse!r} N s gives an initial velocity beyond "
                             f"'velocity_limit' = {velocity_limit!r} m/s")
    if law.has_guide:  # type: ignore[attr-defined]
        for x in x_extent:  # type: ignore[union-attr]
            law.checked(x, 0.0)  # type: ignore[attr-defined]  (the position laws must be defined at the starts)
    return x0r, v0r, ampr


def make_config(
    order_law: object = "viscoelastic",
    eta: float = 0.5,
    omega_n: float = 2.0,
    mass: float = 1.0,
    guide_length: float = 1.0,
    dt: float = 0.01,
    max_force: float = 1.0,
    action_cost: float = ACTION_COST,
    position_weight: float = POSITION_WEIGHT,
    velocity_weight: float = VELOCITY_WEIGHT,
    forcing: object = None,
    forcing_amplitude: float = 0.5,
    forcing_frequency: float | None = None,
    forcing_phase: float = 0.0,
    impulse: float = 1.0,
    ground_frequency: float = 15.6,
    ground_damping: float = 0.6,
    ground_rms: float = 0.5,
    ground_envelope: tuple = (2.0, 8.0, 0.5),
    observation: str = "default",
    obs_noise_std: float = 0.0,
    eta_range: object = None,
    omega_n_range: object = None,
    x0_range: object = None,
    v0_range: object = None,
    amplitude_range: object = None,
    velocity_limit: float = 5.0,
    horizon: float | None = None,
    substeps: int | None = None,
    accuracy: str = "default",
    scheme: str = "trapezoid",
    action_delay: int = 0,
) -> EnvConfig:
    """Validate the environment kwargs and build the :class:`EnvConfig` (see its attributes).

    ``forcing`` is None / ``"none"``, ``"impulse"`` (magnitude ``impulse``, N s),
    ``"harmonic"`` (``forcing_amplitude`` N, ``forcing_frequency`` rad/s defaulting to
    ``omega_n``, ``forcing_phase`` rad), ``"seismic"`` (F0 = -m a_g, the ground motion of
    :mod:`.ground_motion`: ``ground_frequency`` omega_g rad/s, ``ground_damping`` zeta_g,
    ``ground_rms`` sigma_g m/s^2, ``ground_envelope`` (t_rise s, t_strong s, decay 1/s)) or a
    callable F0(t) -> N. Range kwargs accept
    None, a number (a fixed value) or a pair (low, high). The start is drawn either from
    ``x0_range`` x ``v0_range`` (defaults (-0.5, 0.5) m and (-1, 1) m/s) or, with
    ``amplitude_range``, as an amplitude and a uniform phase; giving both is an error.
    """
    params = OscillatorParams(mass=mass, omega_n=omega_n, eta=eta, guide_length=guide_length)
    try:
        law = make_law(order_law, params.guide_length)
    except (TypeError, ValueError) as exc:  # make_law names its argument 'law'
        raise type(exc)(f"'order_law': {exc}") from exc
    dt = positive("dt", dt)
    if horizon is None and not math.isfinite(MAX_EPISODE_STEPS * dt):
        raise ValueError(f"'dt' = {dt!r} s is too long: the default horizon {MAX_EPISODE_STEPS} dt overflows")
    velocity_limit = positive("velocity_limit", velocity_limit)
    if velocity_limit > VELOCITY_LIMIT_FACTOR * params.omega_n * params.guide_length:
        raise ValueError(f"'velocity_limit' = {velocity_limit!r} m/s is beyond {VELOCITY_LIMIT_FACTOR:g} omega_n L = "
                         f"{VELOCITY_LIMIT_FACTOR * params.omega_n * params.guide_length:.3g} m/s, a million times the "
                         "speed of the undamped oscillation that reaches the end of the guide: the observation bounds "
                         "and the worst cost rate would leave the floating-point range")
    frc = _forcing(forcing, forcing_amplitude, forcing_frequency, forcing_phase, impulse, params,
                   (ground_frequency, ground_damping, ground_rms, ground_envelope))
    if observation not in OBSERVATIONS:
        raise ValueError(f"'observation' must be one of {OBSERVATIONS}, got {observation!r}")
    L = params.guide_length
    omega_r = _range("omega_n_range", omega_n_range, lower=0.0, strict_lower=True)
    x0r, v0r, ampr = _starts(x0_range, v0_range, amplitude_range, omega_r, velocity_limit, params, frc, law)
    horizon = positive("horizon", MAX_EPISODE_STEPS * dt if horizon is None else horizon)
    check_scheme(scheme)
    substeps = None if substeps is None else positive_int("substeps", substeps)
    if substeps is not None and substeps > MAX_SUBSTEPS:
        raise ValueError(f"'substeps' must be at most {MAX_SUBSTEPS}, got {substeps!r}")
    if accuracy not in ("default", "fine"):
        raise ValueError(f"'accuracy' must be 'default' or 'fine', got {accuracy!r}")
    eta_r = _range("eta_range", eta_range, lower=0.0)
    corners = _range_corners(params, eta_r, omega_r)
    names = ("eta" if eta_r is None else "eta_range", "omega_n" if omega_r is None else "omega_n_range")
    resolved = resolved_substeps(scheme, dt, horizon, corners, law.q_range, accuracy, names)
    if substeps is None:
        substeps = resolved
    else:
        warn_coarse_substeps(substeps, resolved, scheme, dt)
    if scheme == "am3":  # the stiffest episode the ranges allow must be resolved by the step
        w_max = params.omega_n if omega_r is None else omega_r[1]
        eta_max = params.eta if eta_r is None else eta_r[1]
        check_am3_step(dt / substeps, horizon, w_max, 2.0 * eta_max * w_max**1.5, dt)
    max_force = positive("max_force", max_force)
    limit = force_limit(params)
    for name, f in (("max_force", max_force), ("forcing_amplitude", frc.amplitude if frc.kind == "harmonic" else 0.0)):
        if abs(f) > limit:
            raise ValueError(f"'{name}' = {f!r} N is beyond {limit:.3g} N, a million times the spring's force k L at "
                             "the end of the guide: the states and rewards would leave the floating-point range")
    delay = _action_delay(action_delay, dt, horizon)
    weights = (non_negative("position_weight", position_weight), non_negative("velocity_weight", velocity_weight),
               non_negative("action_cost", action_cost))
    worst = worst_cost_rate(*weights, L, velocity_limit, params.omega_n)
    if not worst * horizon < 1e300:
        raise ValueError(f"'position_weight', 'velocity_weight', 'action_cost' = {weights!r} make the worst cost over "
                         f"the horizon, {worst * horizon:.3g}, too large to stay finite")
    return EnvConfig(
        order_law=order_law,
        eta=params.eta,
        omega_n=params.omega_n,
        mass=params.mass,
        guide_length=L,
        dt=dt,
        max_force=max_force,
        action_cost=weights[2],
        position_weight=weights[0],
        velocity_weight=weights[1],
        forcing=frc,
        observation=observation,
        obs_noise_std=non_negative("obs_noise_std", obs_noise_std),
        eta_range=eta_r,
        omega_n_range=omega_r,
        x0_range=x0r,
        v0_range=v0r,
        amplitude_range=ampr,
        velocity_limit=velocity_limit,
        horizon=horizon,
        substeps=substeps,
        accuracy=accuracy,
        scheme=scheme,
        action_delay=delay,
    )


def _action_delay(action_delay: object, dt: float, horizon: float) -> int:
    """``action_delay`` as a non-negative int of control steps shorter than the episode, or TypeError /
    ValueError naming it."""
    if isinstance(action_delay, bool) or not isinstance(action_delay, (numbers.Integral, np.integer)):
        raise TypeError(f"'action_delay' must be a non-negative int (control steps), got {action_delay!r}")
    d = int(action_delay)
    if d < 0:
        raise ValueError(f"'action_delay' must be >= 0 control steps, got {action_delay!r}")
    if d * dt >= horizon:
        raise ValueError(f"'action_delay' = {d!r} steps of dt = {dt!r} s is not shorter than the horizon "
                         f"{horizon!r} s: no action would ever act")
    return d
