"""Argument checks shared by the solver and the environments.

Every check raises ``ValueError`` (or ``TypeError`` for a wrong type) whose message
names the argument and the offending value, and never uses ``assert`` (which
vanishes under ``python -O``).
"""

from __future__ import annotations

import math
import numbers

import numpy as np


def as_real(name: str, value: object) -> float:
    """Return ``value`` as a Python float, or raise TypeError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"'{name}' must be a real number, got {value!r} ({type(value).__name__})")
    return float(value)


def finite(name: str, value: object) -> float:
    """Return ``value`` as a float, raising ValueError if it is NaN or infinite."""
    v = as_real(name, value)
    if not math.isfinite(v):
        raise ValueError(f"'{name}' must be finite, got {v!r}")
    return v


def positive(name: str, value: object) -> float:
    """Return ``value`` as a float, raising ValueError unless it is finite and > 0."""
    v = finite(name, value)
    if v <= 0.0:
        raise ValueError(f"'{name}' must be positive, got {v!r}")
    return v


def non_negative(name: str, value: object) -> float:
    """Return ``value`` as a float, raising ValueError unless it is finite and >= 0."""
    v = finite(name, value)
    if v < 0.0:
        raise ValueError(f"'{name}' cannot be negative, got {v!r}")
    return v


def positive_int(name: str, value: object) -> int:
    """Return ``value`` as an int, raising unless it is an integer >= 1."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        raise TypeError(f"'{name}' must be an integer, got {value!r} ({type(value).__name__})")
    v = int(value)
    if v < 1:
        raise ValueError(f"'{name}' must be >= 1, got {v!r}")
    return v


def finite_array(name: str, value: object, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """Return ``value`` as a float64 array, raising if non-finite or of the wrong shape."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"'{name}' must be an array of real numbers, got {value!r}") from exc
    if shape is not None and arr.shape != shape:
        raise ValueError(f"'{name}' must have shape {shape}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)].ravel()[0]
        raise ValueError(f"'{name}' must be finite, got a value {bad!r}")
    return arr


def step_grid(t_final: object, dt: object) -> tuple[float, float, int]:
    """Validate a horizon ``t_final`` (s) and step ``dt`` (s); return (t_final, dt, n) with n dt = t_final.

    Raises ValueError naming the argument when dt <= 0, t_final < dt, or t_final is not
    a whole number of steps.
    """
    dt = positive("dt", dt)
    t_final = positive("t_final", t_final)
    if t_final < dt:
        raise ValueError(f"'t_final' must be >= dt = {dt!r}, got {t_final!r}")
    n = int(round(t_final / dt))
    if abs(n * dt - t_final) > 1e-9 * t_final:
        raise ValueError(f"'t_final' = {t_final!r} must be a whole number of steps dt = {dt!r}")
    return t_final, dt, n
