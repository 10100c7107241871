"""The data of a step: the constant vector, the rows of the results and flags, the observation bounds.

The compiled step (:mod:`.step_compiled`) and the Python around it (:mod:`.step`) exchange a few arrays whose
rows are named here: the constants of an env (:class:`StepConstants`, packed into one float vector read by the
``C_*`` indices), the float results of a step (``RES_*``: the reward, the info values, the termination code, the
clipped action, F0) and its flags (``FLAG_*``). The conventions of a step are in :mod:`.step`'s docstring.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..util.validation import real_array
from .config import EnvConfig, external_force


class StepConstants(NamedTuple):
    """The constants of a step, in the order of the ``C_*`` indices (the compiled step reads them by index from
    ``np.array(StepConstants(...))``): the reward weights w_x, w_v, rho; dt (s); the reference omega_n (rad/s);
    the bounds L (m) and v_lim (m/s); 1.0 for the full observation; 1.0 for the am3 scheme; the horizon (s); the
    worst cost rate c_max; the step limit (-1: none, the single env's TimeLimit truncates); max_force (N); the
    order law's code; the sub-step count and size h (s); 1.0 where F0 is non-zero after t = 0."""

    position_weight: float
    velocity_weight: float
    action_cost: float
    dt: float
    omega_ref: float
    guide_length: float
    velocity_limit: float
    full: float
    am3: float
    horizon: float
    worst_cost_rate: float
    max_steps: float
    max_force: float
    law: float
    substeps: float
    h: float
    has_f0: float


(C_WX, C_WV, C_RHO, C_DT, C_OMEGA, C_L, C_VLIM, C_FULL, C_AM3, C_HORIZON, C_WORST, C_MAX_STEPS, C_MAX_FORCE,
 C_LAW, C_NSUB, C_H, C_HAS_F0) = range(len(StepConstants._fields))
"""Indices of the constant vector of a step: the fields of :class:`StepConstants`, in order."""

# Rows of the float results of a step (:func:`after_step`): the reward, the info values (rows INFO_LO:INFO_HI,
# in the order of INFO_KEYS), the termination code, the clipped action and the external force F0 (input).
(RES_REWARD, RES_T, RES_Q, RES_FORCE, RES_U, RES_DERIV, RES_ENERGY, RES_COST, RES_PENALTY, RES_CODE, RES_A,
 RES_F0) = range(12)
N_RES = 12
INFO_KEYS = ("t", "q", "force", "u", "derivative", "energy", "cost", "penalty")
"""The ``info`` keys of a step: the rows RES_T..RES_PENALTY of the results, in this order."""
INFO_LO, INFO_HI = RES_T, RES_PENALTY + 1
INFO_ROWS = tuple(zip(INFO_KEYS, range(INFO_LO, INFO_HI), strict=True))
"""(key, row of the results) of each ``info`` value."""
# Rows of its flags: terminated, truncated, done (= terminated or truncated).
FLAG_TERM, FLAG_TRUNC, FLAG_DONE = range(3)


def step_constants(config: EnvConfig, solver: object, max_episode_steps: int | None) -> np.ndarray:
    """The config and the solver's step as the constant vector of a step (:class:`StepConstants`, read by the
    ``C_*`` indices)."""
    w = config.reward
    const = StepConstants(
        position_weight=w.position_weight, velocity_weight=w.velocity_weight, action_cost=w.action_cost,
        dt=config.stepping.dt, omega_ref=config.plant.omega_n, guide_length=config.plant.guide_length,
        velocity_limit=config.velocity_limit, full=1.0 if config.sensors.observation == "full" else 0.0,
        am3=1.0 if config.stepping.scheme == "am3" else 0.0, horizon=config.horizon,
        worst_cost_rate=config.worst_cost_rate,
        max_steps=-1.0 if max_episode_steps is None else float(max_episode_steps),
        max_force=config.actuator.max_force, law=float(solver.law.code),  # type: ignore[attr-defined]
        substeps=float(solver.substeps), h=solver.h,  # type: ignore[attr-defined]
        has_f0=1.0 if config.forcing.kind in ("harmonic", "callable", "seismic") else 0.0)
    return np.array(const, dtype=np.float64)


def action_array(name: str, actions: object, shape: tuple[int, ...]) -> np.ndarray:
    """``actions`` as a float32/float64 array of one of the shapes ``shape`` (single env: (1,); vector env:
    (N, 1) or (N,)), flattened; TypeError naming ``name`` if they are not real numbers, ValueError for another
    shape (finiteness is checked by :func:`forces_into`). Nothing is written."""
    if isinstance(actions, np.ndarray) and actions.dtype in (np.float32, np.float64):
        a = actions
    else:
        try:
            np.shape(actions)
        except ValueError:  # ragged nested sequences
            raise TypeError(f"'{name}' must be an array of shape {shape[0]}, got {actions!r}") from None
        a = real_array(name, actions)
    if a.shape not in shape:
        raise ValueError(f"'{name}' must have shape {shape[0]}, got shape {a.shape}")
    return a.reshape(-1)


def midpoint_external_force(config: EnvConfig, steps: np.ndarray) -> np.ndarray:
    """F0(t_n + dt/2) (N) of the steps n = ``steps`` (t_n = n dt): the external part of the force of a step
    (:func:`forces_into` adds max_force a)."""
    return external_force(config.forcing, steps * config.stepping.dt + 0.5 * config.stepping.dt)


def observation_bounds(config: EnvConfig, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the observation (float32); see the env docstring for the layout."""
    L, vl = config.plant.guide_length, config.velocity_limit
    if config.sensors.observation == "default":
        high = np.array([L, vl, 1.0])
        low = np.array([-L, -vl, 0.0])
    else:
        tmax = 10.0 * config.horizon
        dmax = 2.0 * vl * max(1.0, tmax)
        high = np.concatenate([[L, vl, 1.0, dmax, tmax, vl, vl, 2.0 * vl * tmax], np.full(n_modes, 2.0 * vl)])
        if config.stepping.scheme == "am3":
            f0_max = abs(config.forcing.amplitude) if config.forcing.kind == "harmonic" else 0.0
            fmax = config.actuator.max_force + f0_max
            if config.forcing.kind in ("callable", "seismic"):
                fmax = math.inf
            high = np.concatenate([high, [L, dmax, vl, dmax, dmax, fmax, fmax]])
        low = -high
        low[2] = 0.0
        low[4] = 0.0
    return low.astype(np.float32), high.astype(np.float32)
