"""Argument checks shared by the solver and the environments.

Every check raises ``ValueError`` (or ``TypeError`` for a wrong type) whose message
names the argument and the offending value, and never uses ``assert`` (which
vanishes under ``python -O``).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

MAX_STEPS = 10**9
"""The most steps one ``simulate`` call takes (a longer grid is refused, not overflowed)."""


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


def seed_value(name: str, value: object) -> int | None:
    """A reset seed: None or an integer >= 0 (as a Python int), else TypeError / ValueError naming ``name``."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        raise TypeError(f"'{name}' must be None or an integer >= 0, got {value!r} ({type(value).__name__})")
    if int(value) < 0:
        raise ValueError(f"'{name}' must be None or an integer >= 0, got {int(value)!r}")
    return int(value)


def real_array(name: str, value: object) -> np.ndarray:
    """``value`` as a float64 array of real numbers, or TypeError naming ``name``.

    Only real numbers are numbers here: integer and floating arrays (and sequences of Python
    ints and floats) convert; strings (``"0.3"``, which ``np.asarray(..., dtype=float)`` would
    parse), booleans, complex numbers (whose imaginary part numpy would drop), None, dicts and
    ragged sequences are refused. No copy is made of a float64 array. The one conversion of the
    package's array arguments: :func:`finite_array`, the envs' actions and reset options.
    """
    try:
        arr = value if isinstance(value, np.ndarray) else np.asarray(value)
    except (TypeError, ValueError):  # ragged nested sequences
        raise TypeError(f"'{name}' must be an array of real numbers, got {value!r}") from None
    kind = arr.dtype.kind
    if kind == "O" and all(isinstance(v, (numbers.Real, np.floating, np.integer)) and not isinstance(v, bool)
                           for v in arr.ravel()):
        kind = "f"  # e.g. Fractions or mixed Python numbers: convert below
    if kind not in "fiu":
        raise TypeError(f"'{name}' must be an array of real numbers, got {value!r} (dtype {arr.dtype})")
    try:
        return arr.astype(np.float64, copy=False)
    except (TypeError, ValueError, OverflowError):
        raise TypeError(f"'{name}' must be an array of real numbers, got {value!r}") from None


def finite_array(name: str, value: object, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """Return ``value`` as a float64 array (:func:`real_array`), raising if non-finite or of the wrong shape."""
    arr = real_array(name, value)
    if shape is not None and arr.shape != shape:
        raise ValueError(f"'{name}' must have shape {shape}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)].ravel()[0]
        raise ValueError(f"'{name}' must be finite, got a value {bad!r}")
    return arr


def as_array(name: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a finite float64 array broadcast to ``shape`` (a copy), or an error naming ``name``.

    A scalar or any shape that broadcasts (e.g. (1,)) is accepted; anything else raises
    ValueError with the shapes, a non-numeric value TypeError (:func:`finite_array`).
    """
    arr = finite_array(name, value)
    try:
        return np.array(np.broadcast_to(arr, shape), dtype=np.float64)
    except ValueError as exc:
        raise ValueError(f"'{name}' must be a number or have shape {shape}, got shape {arr.shape}") from exc


def index_array(name: str, value: object, n: int) -> np.ndarray:
    """``value`` as a 1-D int64 array of distinct indices in [0, n), or an error naming ``name``.

    Negative indices are refused (no wrap-around), as are booleans, floats and repeats:
    the compiled kernels write these rows unchecked.
    """
    arr = np.asarray(value)
    if arr.dtype == np.bool_ or not np.issubdtype(arr.dtype, np.integer):
        if arr.size == 0 and arr.dtype == np.float64:  # np.asarray([]) is float64: an empty selection
            arr = arr.astype(np.int64)
        else:
            raise TypeError(f"'{name}' must be an array of integer indices, got {value!r} (dtype {arr.dtype})")
    if arr.ndim == 0:
        arr = arr.reshape(1)
    elif arr.ndim != 1:
        raise ValueError(f"'{name}' must be one-dimensional, got shape {arr.shape}")
    bad = arr[(arr < 0) | (arr >= n)]
    if bad.size:
        raise ValueError(f"'{name}' must hold indices in [0, {n}), got {int(bad[0])!r}")
    if np.unique(arr).size != arr.size:
        raise ValueError(f"'{name}' must not repeat an index, got {arr.tolist()!r}")
    return arr.astype(np.int64)


def env_int(name: str, default: int, minimum: int) -> int:
    """The environment variable ``name`` as an integer >= ``minimum`` (``default`` if unset or empty)."""
    import os

    raw = os.environ.get(name, "").strip()
    if not raw:
        return default
    try:
        v = int(raw)
    except ValueError:
        raise ValueError(f"the environment variable {name} must be an integer >= {minimum}, got {raw!r}") from None
    if v < minimum:
        raise ValueError(f"the environment variable {name} must be an integer >= {minimum}, got {raw!r}")
    return v


def step_grid(t_final: object, dt: object) -> tuple[float, float, int]:
    """Validate a horizon ``t_final`` (s) and step ``dt`` (s); return (t_final, dt, n) with n dt = t_final.

    Raises ValueError naming the argument when dt <= 0, t_final < dt, or t_final is not
    a whole number of steps.
    """
    dt = positive("dt", dt)
    t_final = positive("t_final", t_final)
    if t_final < dt:
        raise ValueError(f"'t_final' must be >= dt = {dt!r}, got {t_final!r}")
    if t_final / dt > MAX_STEPS:
        raise ValueError(f"'t_final' = {t_final!r} is {t_final / dt:.3g} steps of dt = {dt!r}; at most {MAX_STEPS} "
                         "are simulated in one call")
    n = int(round(t_final / dt))
    if abs(n * dt - t_final) > 1e-9 * t_final:
        raise ValueError(f"'t_final' = {t_final!r} must be a whole number of steps dt = {dt!r}")
    return t_final, dt, n
