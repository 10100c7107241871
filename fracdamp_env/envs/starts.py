"""The start of an episode: the physical parameters and the initial state drawn from ``np_random``.

Shared by the single and the vector env (each env of a vector env draws from its own generator),
so env i of a vector env reset with ``seed=s`` starts as a single env reset with ``seed=s + i``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..model.params import OscillatorParams
from ..util.validation import as_array, finite
from .config import EnvConfig


def uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    """``float(rng.uniform(*bounds))`` bit for bit, at a third of its cost (about 1.5 us against 5).

    numpy draws a uniform as low + (high - low) * random(); tests/envs/test_env.py checks that
    this stays so. The vector env draws every autoreset's start through it, env by env.
    """
    lo, hi = bounds
    return lo + (hi - lo) * rng.random()


def sample_params(config: EnvConfig, rng: np.random.Generator) -> OscillatorParams:
    """The episode's physical parameters: eta then omega_n drawn uniformly if they have ranges."""
    eta = config.plant.eta if config.start.eta_range is None else uniform(rng, config.start.eta_range)
    omega_n = config.plant.omega_n if config.start.omega_n_range is None else uniform(rng, config.start.omega_n_range)
    return OscillatorParams(config.plant.mass, omega_n, eta, config.plant.guide_length)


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
    for key, bound, bname in (("x0", config.plant.guide_length, "guide_length"), ("v0", config.velocity_limit,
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
    if config.start.amplitude_range is not None:
        amp = uniform(rng, config.start.amplitude_range)
        phase = uniform(rng, (0.0, 2.0 * math.pi))
        x0 = amp * math.cos(phase)
        v0 = -amp * params.omega_n * math.sin(phase)
    else:
        x0 = uniform(rng, config.start.x0_range)  # type: ignore[arg-type]
        v0 = uniform(rng, config.start.v0_range)  # type: ignore[arg-type]
    if config.forcing.kind == "impulse":
        v0 += config.forcing.impulse / params.mass
    if options:
        x0 = float(options.get("x0", x0))  # type: ignore[arg-type]
        v0 = float(options.get("v0", v0))  # type: ignore[arg-type]
    return x0, v0
