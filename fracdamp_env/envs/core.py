"""The environment as data plus pure functions, shared by the single and the vector env.

Nothing here holds state: :class:`EnvConfig` is the frozen, validated configuration
built from the keyword arguments of ``gym.make``; the functions below map arrays over
N environments (a batch of one for the single env) to forces, costs, observations and
termination codes. The physics itself is not here: both environments advance a
:class:`fracdamp_env.BatchSolver`, so the equations of motion exist once, in
:mod:`fracdamp_env._kernel`.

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
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from .. import _kernel as kn
from .._validation import as_array, finite, non_negative, positive, positive_int
from ..laws import make_law
from ..solver import (
    DEFAULT_SUBSTEPS,
    MAX_SUBSTEPS,
    STATUS_MESSAGES,
    OscillatorParams,
    check_am3_step,
    check_scheme,
    default_substeps,
)

MAX_EPISODE_STEPS = 600
"""Default episode length in steps where no registration gives one (the vector env's default, and
``horizon`` = 600 dt): t in [0, 6] s at dt = 0.01 s, the paper's horizon."""
DEFAULT_X0_RANGE = (-0.5, 0.5)
DEFAULT_V0_RANGE = (-1.0, 1.0)

OUT_OF_BOUNDS = 5
TERMINATION_REASONS = {**STATUS_MESSAGES, OUT_OF_BOUNDS: "out_of_bounds"}
"""info["termination"] for each termination code (0 = not terminated)."""

OBSERVATIONS = ("default", "full")
FORCINGS = ("none", "impulse", "harmonic")
N_FULL_SCALARS = 8
"""Number of scalar entries of the "full" observation before the J scaled memory modes."""
N_AM3_EXTRAS = 7
"""Entries the "full" observation appends after the modes with ``scheme="am3"``: the
previous-step values that the two-step scheme reads (x_{n-1}, R_{n-1}, v_{n-2}, S_{n-1},
E_{n-1}, F_{n-1}, F_{n-2}; see :mod:`fracdamp_env._kernel`)."""


@dataclass(frozen=True)
class Forcing:
    """External force F0(t) (N), as data.

    Attributes:
        kind: ``"none"``, ``"impulse"`` (F0 = impulse * delta(t), applied as the initial
            velocity impulse / mass), ``"harmonic"`` (F0 = amplitude sin(frequency t + phase))
            or ``"callable"`` (F0 = func(t)).
        amplitude: harmonic amplitude A (N).
        frequency: harmonic angular frequency Omega (rad/s).
        phase: harmonic phase phi (rad).
        impulse: impulse magnitude (N s).
        func: the user's F0(t) for ``kind == "callable"``.
        limit: the largest |F0| (N) a callable may return (:func:`force_limit`).
    """

    kind: str = "none"
    amplitude: float = 0.5
    frequency: float = 2.0
    phase: float = 0.0
    impulse: float = 1.0
    func: Callable[[float], float] | None = field(default=None, compare=False)
    limit: float = math.inf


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
    """F0(t) in N for a scalar or an array of times t (s); the impulse contributes 0 for t >= 0."""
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
    TypeError naming the argument and the value. Units: SI (m, s, kg, N).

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
        substeps: solver sub-steps per control interval (4 for the trapezoidal
            scheme, 2 for am3 unless given).
        accuracy: solver memory preset (``"default"`` or ``"fine"``).
        scheme: solver time-stepping scheme, ``"trapezoid"`` (default) or ``"am3"``
            (third order, ~1.4x faster at the same accuracy; the ``"optimal"``
            controller, which differentiates the trapezoidal step, refuses it).
    """

    order_law: object = "viscoelastic"
    eta: float = 0.5
    omega_n: float = 2.0
    mass: float = 1.0
    guide_length: float = 1.0
    dt: float = 0.01
    max_force: float = 1.0
    action_cost: float = 0.1
    position_weight: float = 1.0
    velocity_weight: float = 1.0
    forcing: Forcing = field(default_factory=Forcing)
    observation: str = "default"
    obs_noise_std: float = 0.0
    eta_range: tuple[float, float] | None = None
    omega_n_range: tuple[float, float] | None = None
    x0_range: tuple[float, float] | None = DEFAULT_X0_RANGE
    v0_range: tuple[float, float] | None = DEFAULT_V0_RANGE
    amplitude_range: tuple[float, float] | None = None
    velocity_limit: float = 5.0
    horizon: float = 6.0
    substeps: int = DEFAULT_SUBSTEPS
    accuracy: str = "default"
    scheme: str = "trapezoid"

    @property
    def nominal_params(self) -> OscillatorParams:
        """The physical parameters without domain randomisation."""
        return OscillatorParams(self.mass, self.omega_n, self.eta, self.guide_length)

    @property
    def worst_cost_rate(self) -> float:
        """c_max: the largest cost per second inside the bounds, |x| <= L, |v| <= v_lim, |a| <= 1."""
        return (self.position_weight * self.guide_length**2
                + self.velocity_weight * (self.velocity_limit / self.omega_n) ** 2 + self.action_cost)


def make_config(
    order_law: object = "viscoelastic",
    eta: float = 0.5,
    omega_n: float = 2.0,
    mass: float = 1.0,
    guide_length: float = 1.0,
    dt: float = 0.01,
    max_force: float = 1.0,
    action_cost: float = 0.1,
    position_weight: float = 1.0,
    velocity_weight: float = 1.0,
    forcing: object = None,
    forcing_amplitude: float = 0.5,
    forcing_frequency: float | None = None,
    forcing_phase: float = 0.0,
    impulse: float = 1.0,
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
) -> EnvConfig:
    """Validate the environment kwargs and build the :class:`EnvConfig` (see its attributes).

    ``forcing`` is None / ``"none"``, ``"impulse"`` (magnitude ``impulse``, N s),
    ``"harmonic"`` (``forcing_amplitude`` N, ``forcing_frequency`` rad/s defaulting to
    ``omega_n``, ``forcing_phase`` rad) or a callable F0(t) -> N. Range kwargs accept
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
    if forcing is None or (isinstance(forcing, str) and forcing == "none"):
        frc = Forcing("none")
    elif callable(forcing):
        frc = Forcing("callable", func=forcing, limit=force_limit(params))  # type: ignore[arg-type]
    elif isinstance(forcing, str) and forcing in FORCINGS:
        freq = params.omega_n if forcing_frequency is None else positive("forcing_frequency", forcing_frequency)
        frc = Forcing(forcing, amplitude=finite("forcing_amplitude", forcing_amplitude), frequency=freq,
                      phase=finite("forcing_phase", forcing_phase), impulse=finite("impulse", impulse))
    else:
        raise ValueError(f"'forcing' must be None, one of {FORCINGS} or a callable F0(t), got {forcing!r}")
    if observation not in OBSERVATIONS:
        raise ValueError(f"'observation' must be one of {OBSERVATIONS}, got {observation!r}")
    L = params.guide_length
    omega_r = _range("omega_n_range", omega_n_range, lower=0.0, strict_lower=True)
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
        if max(abs(v_extent[0] + kick), abs(v_extent[1] + kick)) > velocity_limit:
            raise ValueError(f"'impulse' = {frc.impulse!r} N s gives an initial velocity beyond "
                             f"'velocity_limit' = {velocity_limit!r} m/s")
    if law.has_guide:
        for x in x_extent:
            law.checked(x, 0.0)  # the position laws must be defined at the initial positions
    horizon = positive("horizon", MAX_EPISODE_STEPS * dt if horizon is None else horizon)
    substeps = default_substeps(check_scheme(scheme), dt) if substeps is None else positive_int("substeps", substeps)
    if substeps > MAX_SUBSTEPS:
        raise ValueError(f"'substeps' must be at most {MAX_SUBSTEPS}, got {substeps!r}")
    if accuracy not in ("default", "fine"):
        raise ValueError(f"'accuracy' must be 'default' or 'fine', got {accuracy!r}")
    eta_r = _range("eta_range", eta_range, lower=0.0)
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
    weights = (non_negative("position_weight", position_weight), non_negative("velocity_weight", velocity_weight),
               non_negative("action_cost", action_cost))
    worst = weights[0] * L**2 + weights[1] * (velocity_limit / params.omega_n) ** 2 + weights[2]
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
    )


# ---------------------------------------------------------------------- episode start
def uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    """``float(rng.uniform(*bounds))`` bit for bit, at a third of its cost (about 1.5 us against 5).

    numpy draws a uniform as low + (high - low) * random(); tests/test_env.py checks that
    this stays so. The vector env draws every autoreset's start through it, env by env.
    """
    lo, hi = bounds
    return lo + (hi - lo) * rng.random()


def sample_params(config: EnvConfig, rng: np.random.Generator) -> OscillatorParams:
    """The episode's physical parameters: eta then omega_n drawn uniformly if they have ranges."""
    eta = config.eta if config.eta_range is None else uniform(rng, config.eta_range)
    omega_n = config.omega_n if config.omega_n_range is None else uniform(rng, config.omega_n_range)
    return OscillatorParams(config.mass, omega_n, eta, config.guide_length)


def check_options(config: EnvConfig, options: object, num: int | None = None) -> dict[str, object]:
    """The validated ``reset`` options: {"x0": ..., "v0": ...} with either key optional.

    For the single env (``num`` None) each value is a finite number; for a vector env of
    ``num`` envs a number or an array of shape (num,). |x0| <= L and |v0| <= v_lim are
    required. Raises TypeError / ValueError naming ``options`` or the key, before anything is
    drawn or reset, so a refused reset changes nothing.
    """
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(f"'options' must be a dict with the keys 'x0' and/or 'v0', got {options!r}")
    unknown = set(options) - {"x0", "v0"}
    if unknown:
        raise ValueError(f"'options' accepts the keys 'x0' and 'v0', got {sorted(unknown, key=str)!r}")
    out: dict[str, object] = {}
    for key, bound, bname in (("x0", config.guide_length, "guide_length"), ("v0", config.velocity_limit,
                                                                            "velocity_limit")):
        if key not in options:
            continue
        label = key if num is None else f"options['{key}']"
        val = finite(key, options[key]) if num is None else as_array(label, options[key], (num,))
        worst = float(np.max(np.abs(val)))
        if worst > bound:
            raise ValueError(f"'{label}' must satisfy |{key}| <= {bname} = {bound!r}, got {worst!r}")
        out[key] = val
    return out


def initial_state(config: EnvConfig, rng: np.random.Generator, params: OscillatorParams,
                  options: dict | None = None) -> tuple[float, float]:
    """(x0, v0) of an episode: uniform draws, plus impulse / mass for an impulse forcing.

    The draws are x0 then v0 from ``x0_range``, ``v0_range``, or, with ``amplitude_range``,
    the amplitude A then the phase phi ~ U(0, 2 pi), x0 = A cos(phi), v0 = -A omega_n sin(phi)
    with the episode's omega_n (``params``).

    ``options`` (from :func:`check_options`, one float per key) overrides either value exactly
    (the draws are still made, so the random stream does not depend on the options); the
    impulse is then not added to an explicit v0.
    """
    if config.amplitude_range is not None:
        amp = uniform(rng, config.amplitude_range)
        phase = uniform(rng, (0.0, 2.0 * math.pi))
        x0 = amp * math.cos(phase)
        v0 = -amp * params.omega_n * math.sin(phase)
    else:
        x0 = uniform(rng, config.x0_range)  # type: ignore[arg-type]
        v0 = uniform(rng, config.v0_range)  # type: ignore[arg-type]
    if config.forcing.kind == "impulse":
        v0 += config.forcing.impulse / params.mass
    if options:
        x0 = float(options.get("x0", x0))  # type: ignore[arg-type]
        v0 = float(options.get("v0", v0))  # type: ignore[arg-type]
    return x0, v0


# ---------------------------------------------------------------------- step
@njit(cache=True, error_model="numpy")
def _clip_into(a, out):
    """out[i] = a[i] clipped to [-1, 1] for the flat array ``a``; False if any entry is not finite."""
    ok = True
    for i in range(a.shape[0]):
        x = a[i]
        ok = ok and math.isfinite(x)
        out[i] = -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
    return ok


def clip_actions(actions: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Actions as float64 (N,) clipped to [-1, 1] (into ``out`` if given); ValueError naming 'actions' if any
    entry is not finite, TypeError if they are not numbers.

    One compiled pass for float32 and float64 arrays (about 3 us at N = 1024 against 19 us
    for the numpy expression), numpy for anything else.
    """
    a = actions if isinstance(actions, np.ndarray) and actions.dtype in (np.float32, np.float64) else (
        _numeric("actions", actions))
    flat = a.reshape(-1)
    if out is None or out.shape != flat.shape:
        out = np.empty(flat.shape)
    if not _clip_into(flat, out):
        raise ValueError(f"'actions' must be finite, got {np.asarray(actions)!r}")
    return out


def total_force(config: EnvConfig, t: np.ndarray, a: np.ndarray) -> np.ndarray:
    """F_n = F0(t_n + dt/2) + a_n max_force (N) over arrays t (s) and clipped actions a."""
    return external_force(config.forcing, t + 0.5 * config.dt) + config.max_force * a


def eval_constants(config: EnvConfig) -> np.ndarray:
    """The config as the constant vector read by :func:`evaluate`."""
    return np.array([config.position_weight, config.velocity_weight, config.action_cost, config.dt,
                     config.omega_n, config.guide_length, config.velocity_limit,
                     1.0 if config.observation == "full" else 0.0, 1.0 if config.scheme == "am3" else 0.0])


def observation_bounds(config: EnvConfig, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the observation (float32); see the env docstring for the layout."""
    L, vl = config.guide_length, config.velocity_limit
    if config.observation == "default":
        high = np.array([L, vl, 1.0])
        low = np.array([-L, -vl, 0.0])
    else:
        tmax = 10.0 * config.horizon
        dmax = 2.0 * vl * max(1.0, tmax)
        high = np.concatenate([[L, vl, 1.0, dmax, tmax, vl, vl, 2.0 * vl * tmax], np.full(n_modes, 2.0 * vl)])
        if config.scheme == "am3":
            fmax = config.max_force + (abs(config.forcing.amplitude) if config.forcing.kind == "harmonic" else 0.0)
            if config.forcing.kind == "callable":
                fmax = math.inf
            high = np.concatenate([high, [L, dmax, vl, dmax, dmax, fmax, fmax]])
        low = -high
        low[2] = 0.0
        low[4] = 0.0
    return low.astype(np.float32), high.astype(np.float32)


EVAL_COST, EVAL_CODE, EVAL_DERIV, EVAL_ENERGY = range(4)
"""Columns of the ``out`` array of :func:`evaluate`."""


@njit(cache=True, nogil=True, error_model="numpy")
def evaluate_soa(S, P, status, a, const, omega, qpar, noise, bounds, obs, out, lo, hi):
    """Observation, cost, termination code, D^q x and energy of rows lo:hi after a step.

    ``S``/``P`` are the solver's column-major state and parameters
    (:attr:`fracdamp_env.BatchSolver.state_columns`, ``params_columns``: column i is
    oscillator i), ``status`` its step status (0 after a reset), ``a`` the clipped
    actions (0 after a reset), ``const`` from :func:`eval_constants`, ``omega`` the
    memory node frequencies, ``qpar`` the solver's node parameters (``nodes.qpar``, for
    the 1/Gamma(3-q) of D^q x), ``noise`` an (N, dim) array added to the observations
    (or an empty array for none) and ``bounds`` the (2, dim) observation bounds; these
    and ``obs``/``out`` are indexed by oscillator. Writes the clipped float32
    observations into ``obs[lo:hi]`` and cost, termination code, D^q x and energy into
    the columns of ``out[lo:hi]`` (N, 4). Loops run over rows innermost, so they
    vectorise; rows are independent and the GIL is released, so disjoint row blocks may
    be evaluated from several threads.
    """
    wx, wv, rho, dt, om, xl, vl, full = const[0], const[1], const[2], const[3], const[4], const[5], const[6], const[7]
    am3 = const[8] != 0.0
    dim = obs.shape[1]
    n = hi - lo
    x_ = S[kn.X, lo:hi]
    v_ = S[kn.V, lo:hi]
    q_ = S[kn.Q, lo:hi]
    t_ = S[kn.T, lo:hi]
    vi_ = S[kn.VI, lo:hi]
    r_ = S[kn.R, lo:hi]
    m_ = P[kn.M, lo:hi]
    k_ = P[kn.K, lo:hi]
    d_ = np.empty(n)
    cost_ = np.empty(n)
    code_ = np.empty(n)
    en_ = np.empty(n)
    a_ = a[lo:hi]
    st_ = status[lo:hi]
    du, u0, lq = qpar[0], qpar[1], qpar[2]
    # contiguous arrays only, so that this loop vectorises; then the strided copy into out
    for i in range(n):
        x = x_[i]
        v = v_[i]
        q = q_[i]
        t = t_[i]
        gi = kn.coefs_at(du, u0, lq, q)[3]
        d_[i] = kn.singular_at(t, q, vi_[i], gi, kn.vlog(t) if t > 0.0 else 0.0) + r_[i]
        vs = v / om
        ai = a_[i]
        st = st_[i]
        bad = not (math.isfinite(x) and math.isfinite(v))
        out_b = abs(x) > xl or abs(v) > vl
        code_[i] = st if st != 0 else (kn.NON_FINITE if bad else (OUT_OF_BOUNDS if out_b else 0))
        cost_[i] = (wx * x * x + wv * vs * vs + rho * ai * ai) * dt
        en_[i] = 0.5 * m_[i] * v * v + 0.5 * k_[i] * x * x
    for i in range(n):
        out[lo + i, EVAL_COST] = cost_[i]
        out[lo + i, EVAL_CODE] = code_[i]
        out[lo + i, EVAL_DERIV] = d_[i]
        out[lo + i, EVAL_ENERGY] = en_[i]
    noisy = noise.shape[0] > 0
    nm = omega.shape[0]
    for k in range(dim):
        # observation k is scale src + plus v0 (plus = 1 for the velocities y + v0), see the env docstring
        scale = 1.0
        plus = 0.0
        if k == 3 and full != 0.0:
            src = d_
        else:
            c = kn.X
            if k == 0:
                c = kn.X
            elif k == 1:
                c = kn.V
            elif k == 2:
                c = kn.Q
            elif k == 4:
                c = kn.T
            elif k == 5:
                c = kn.VI
            elif k == 6:
                c = kn.YP
                plus = 1.0
            elif k == 7:
                c = kn.PHI0
            elif k < N_FULL_SCALARS + nm:
                c = kn.PHI + k - N_FULL_SCALARS
                scale = omega[k - N_FULL_SCALARS]
            elif am3:
                e = k - N_FULL_SCALARS - nm
                c = (kn.XP, kn.RP, kn.YPP, kn.SP, kn.EP, kn.FP, kn.FPP)[e]
                plus = 1.0 if e == 2 else 0.0
            src = S[c, lo:hi]
        blo = bounds[0, k]
        bhi = bounds[1, k]
        for i in range(n):
            val = scale * src[i] + plus * vi_[i]
            val = val + noise[lo + i, k] if noisy else val
            obs[lo + i, k] = blo if not (val >= blo) else (bhi if val > bhi else val)  # NaN -> lower bound


@njit(cache=True, nogil=True)
def evaluate(state, params, status, a, const, omega, qpar, noise, bounds, obs, out):
    """:func:`evaluate_soa` for row-major ``state``/``params`` (the solver's ``state``, ``params``
    or rows taken from them): the rows are copied into columns and evaluated; same outputs."""
    n = state.shape[0]
    S = np.empty((state.shape[1], n))
    P = np.empty((params.shape[1], n))
    for i in range(n):
        for c in range(state.shape[1]):
            S[c, i] = state[i, c]
        for c in range(params.shape[1]):
            P[c, i] = params[i, c]
    evaluate_soa(S, P, status, a, const, omega, qpar, noise, bounds, obs, out, 0, n)


def _numeric(name: str, value: object) -> np.ndarray:
    """``value`` as a float64 array, or TypeError naming ``name`` (strings, dicts, None, ...)."""
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"'{name}' must be numbers, got {value!r} ({type(value).__name__})") from None


def clip_action(action: object) -> float:
    """One action as a float clipped to [-1, 1] (the scalar case of :func:`clip_actions`)."""
    if isinstance(action, np.ndarray) and action.shape == (1,) and action.dtype.kind == "f":
        a = float(action[0])
    else:
        arr = _numeric("action", action)
        if arr.shape != (1,):
            raise ValueError(f"'action' must have shape (1,), got shape {arr.shape}")
        a = float(arr[0])
    if not math.isfinite(a):
        raise ValueError(f"'action' must be finite, got {action!r}")
    return -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)


# Rows of the float results of :func:`evaluate_step`: the reward, then the info arrays.
(RES_REWARD, RES_PENALTY, RES_T, RES_Q, RES_FORCE, RES_U, RES_DERIV, RES_ENERGY, RES_COST) = range(9)
# Rows of its flags: terminated, truncated, done (= terminated or truncated).
FLAG_TERM, FLAG_TRUNC, FLAG_DONE = range(3)


@njit(cache=True, nogil=True, error_model="numpy")
def evaluate_step(S, P, status, a, const, omega, qpar, noise, bounds, obs, out, steps, done_before, scal, res,
                  codes, flags, force, u, lo, hi):
    """:func:`evaluate_soa` for rows lo:hi of a vector step, then their rewards, flags and info values.

    After the observation pass (into ``obs``, ``out``), in one loop: ``steps`` (int64 step
    counts) is advanced by one; code = out's termination code, terminated = code != 0,
    penalty = :func:`penalty` for the terminated (scal = (dt, horizon, worst cost rate,
    max steps or -1); t_n = steps dt before the step), reward = -cost - penalty,
    truncated = steps >= max steps. Envs in ``done_before`` were reset instead of stepped
    (NEXT_STEP autoreset): reward, penalty and code 0, flags False. Writes the rows
    RES_* of ``res`` (reward, penalty, then the info arrays t = steps dt, q, force, u,
    D^q x, energy, cost), ``codes`` and the rows FLAG_* of the bool array ``flags``: the
    numbers of the numpy expressions of the single env. Blocks are independent and the
    GIL is released, like :func:`evaluate_soa`.
    """
    evaluate_soa(S, P, status, a, const, omega, qpar, noise, bounds, obs, out, lo, hi)
    dt, horizon, worst_rate, max_steps = scal[0], scal[1], scal[2], scal[3]
    # short loops over 1-D rows without branches, so that each vectorises
    ft, ftr, fd = flags[FLAG_TERM], flags[FLAG_TRUNC], flags[FLAG_DONE]
    for i in range(lo, hi):
        db = done_before[i]
        code = 0 if db else np.int64(out[i, EVAL_CODE])
        st = steps[i] + 1
        steps[i] = st
        tr = (not db) and max_steps >= 0.0 and st >= max_steps
        codes[i] = code
        ft[i] = code != 0
        ftr[i] = tr
        fd[i] = code != 0 or tr
    rw, pn = res[RES_REWARD], res[RES_PENALTY]
    for i in range(lo, hi):
        t_n = (steps[i] - 1) * dt
        p = worst_rate * max(horizon - t_n, dt) if codes[i] != 0 else 0.0
        pn[i] = p
        rw[i] = 0.0 if done_before[i] else -out[i, EVAL_COST] - p
    tt = res[RES_T]
    for i in range(lo, hi):
        tt[i] = steps[i] * dt
    for row, src in ((RES_Q, S[kn.Q]), (RES_FORCE, force), (RES_U, u)):
        dst = res[row]
        for i in range(lo, hi):
            dst[i] = src[i]
    for row, col in ((RES_DERIV, EVAL_DERIV), (RES_ENERGY, EVAL_ENERGY), (RES_COST, EVAL_COST)):
        dst = res[row]
        for i in range(lo, hi):
            dst[i] = out[i, col]


@njit(cache=True, parallel=True, nogil=True)
def evaluate_blocks(S, P, status, a, const, omega, qpar, noise, bounds, obs, out, steps, done_before, scal, res,
                    codes, flags, force, u, edges):
    """:func:`evaluate_step` on the row blocks edges[b]:edges[b+1], on numba's thread pool (the blocks
    that :meth:`fracdamp_env.BatchSolver.compiled_blocks` gives; same results as one block)."""
    for b in prange(edges.shape[0] - 1):
        evaluate_step(S, P, status, a, const, omega, qpar, noise, bounds, obs, out, steps, done_before, scal, res,
                      codes, flags, force, u, edges[b], edges[b + 1])


def penalty(config: EnvConfig, t_start: np.ndarray) -> np.ndarray:
    """Termination penalty c_max max(horizon - t_n, dt) for episodes ending in the step from t_n."""
    return config.worst_cost_rate * np.maximum(config.horizon - t_start, config.dt)
