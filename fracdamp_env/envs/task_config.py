"""The ``gym.make`` kwargs checked and grouped into :class:`.config.EnvConfig` (:func:`make_config`).

Every argument is checked (ValueError / TypeError naming it and its value) before anything is built; the
configuration's parts and their meaning are documented in :mod:`.config`.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from ..model.params import (
    MAX_SUBSTEPS,
    OscillatorParams,
    check_am3_step,
    check_scheme,
    resolved_substeps,
    warn_coarse_substeps,
)
from ..solver.laws import OrderLaw, make_law
from ..util.validation import finite, non_negative, positive, positive_int
from .config import (
    DEFAULT_V0_RANGE,
    DEFAULT_X0_RANGE,
    FORCINGS,
    MAX_EPISODE_STEPS,
    NOISE_DRAWS,
    OBSERVATIONS,
    VELOCITY_LIMIT_FACTOR,
    Actuator,
    EnvConfig,
    Forcing,
    Reward,
    Sensors,
    Start,
    Stepping,
    force_limit,
)
from .ground_motion import GroundMotion
from .reward import ACTION_COST, POSITION_WEIGHT, VELOCITY_WEIGHT, worst_cost_rate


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
    obs_noise_draw: str = "shared",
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
    """Validate the environment kwargs and build the :class:`.config.EnvConfig` (see its parts' attributes).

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
    dt, velocity_limit = _time_step_and_speed(dt, horizon, velocity_limit, params)
    frc = _forcing(forcing, forcing_amplitude, forcing_frequency, forcing_phase, impulse, params,
                   (ground_frequency, ground_damping, ground_rms, ground_envelope))
    if observation not in OBSERVATIONS:
        raise ValueError(f"'observation' must be one of {OBSERVATIONS}, got {observation!r}")
    if obs_noise_draw not in NOISE_DRAWS:
        raise ValueError(f"'obs_noise_draw' must be one of {NOISE_DRAWS}, got {obs_noise_draw!r}")
    omega_r = _range("omega_n_range", omega_n_range, lower=0.0, strict_lower=True)
    x0r, v0r, ampr = _starts(x0_range, v0_range, amplitude_range, omega_r, velocity_limit, params, frc, law)
    horizon = positive("horizon", MAX_EPISODE_STEPS * dt if horizon is None else horizon)
    stepping, eta_r = _stepping(scheme, substeps, accuracy, dt, horizon, params, law, eta_range, omega_r)
    actuator = _actuator(max_force, action_delay, frc, params, dt, horizon)
    reward = _reward(position_weight, velocity_weight, action_cost, params, velocity_limit, horizon)
    return EnvConfig(
        order_law=order_law,
        plant=params,
        forcing=frc,
        reward=reward,
        start=Start(eta_range=eta_r, omega_n_range=omega_r, x0_range=x0r, v0_range=v0r, amplitude_range=ampr),
        actuator=actuator,
        sensors=Sensors(observation=observation, noise_std=non_negative("obs_noise_std", obs_noise_std),
                        noise_draw=obs_noise_draw),
        stepping=stepping,
        velocity_limit=velocity_limit,
        horizon=horizon,
    )


def _time_step_and_speed(dt: object, horizon: object, velocity_limit: object,
                         params: OscillatorParams) -> tuple[float, float]:
    """``dt`` (s) and ``velocity_limit`` (m/s) checked: positive, a default horizon that stays finite, and a
    velocity limit the observation bounds and the cost rate can represent."""
    dt = positive("dt", dt)
    if horizon is None and not math.isfinite(MAX_EPISODE_STEPS * dt):
        raise ValueError(f"'dt' = {dt!r} s is too long: the default horizon {MAX_EPISODE_STEPS} dt overflows")
    velocity_limit = positive("velocity_limit", velocity_limit)
    if velocity_limit > VELOCITY_LIMIT_FACTOR * params.omega_n * params.guide_length:
        raise ValueError(f"'velocity_limit' = {velocity_limit!r} m/s is beyond {VELOCITY_LIMIT_FACTOR:g} omega_n L = "
                         f"{VELOCITY_LIMIT_FACTOR * params.omega_n * params.guide_length:.3g} m/s, a million times the "
                         "speed of the undamped oscillation that reaches the end of the guide: the observation bounds "
                         "and the worst cost rate would leave the floating-point range")
    return dt, velocity_limit


def _stepping(scheme: object, substeps: object, accuracy: object, dt: float, horizon: float,
              params: OscillatorParams, law: OrderLaw, eta_range: object,
              omega_r: tuple[float, float] | None) -> tuple[Stepping, tuple[float, float] | None]:
    """The :class:`.config.Stepping` (substeps resolved for the documented accuracy over the stiffest episode the
    ``eta_range`` and ``omega_n`` range allow, a coarser explicit choice warned about) and the checked
    ``eta_range``."""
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
    return Stepping(dt=dt, substeps=substeps, accuracy=accuracy, scheme=scheme), eta_r


def _actuator(max_force: object, action_delay: object, frc: Forcing, params: OscillatorParams, dt: float,
              horizon: float) -> Actuator:
    """The :class:`.config.Actuator`: ``max_force`` (N) and the harmonic amplitude within the representable force,
    the ``action_delay`` in decisions."""
    max_force = positive("max_force", max_force)
    limit = force_limit(params)
    for name, f in (("max_force", max_force), ("forcing_amplitude", frc.amplitude if frc.kind == "harmonic" else 0.0)):
        if abs(f) > limit:
            raise ValueError(f"'{name}' = {f!r} N is beyond {limit:.3g} N, a million times the spring's force k L at "
                             "the end of the guide: the states and rewards would leave the floating-point range")
    return Actuator(max_force=max_force, delay=_action_delay(action_delay, dt, horizon))


def _reward(position_weight: object, velocity_weight: object, action_cost: object, params: OscillatorParams,
            velocity_limit: float, horizon: float) -> Reward:
    """The :class:`.config.Reward` weights, non-negative and with a worst cost over the horizon that stays
    finite."""
    weights = (non_negative("position_weight", position_weight), non_negative("velocity_weight", velocity_weight),
               non_negative("action_cost", action_cost))
    worst = worst_cost_rate(*weights, params.guide_length, velocity_limit, params.omega_n)
    if not worst * horizon < 1e300:
        raise ValueError(f"'position_weight', 'velocity_weight', 'action_cost' = {weights!r} make the worst cost over "
                         f"the horizon, {worst * horizon:.3g}, too large to stay finite")
    return Reward(position_weight=weights[0], velocity_weight=weights[1], action_cost=weights[2])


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
