"""The criteria :mod:`training.evaluate` reports per episode: return, cost, ISE/IAE/ITAE, settling time, peak and
RMS values, and on a seismic task the structural-control criteria relative to the passive structure."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

SETTLING_FRACTION = 0.02
"""The settling band as a fraction of the initial amplitude (2 % settling time)."""


def absolute_acceleration(params: Any, x: float, info: dict) -> float:
    """The absolute acceleration x'' + a_g (m/s^2) of the mass just after a step (t_{n+1}, the force of the step
    still acting): m x'' = F - c D^q x - k x with F = info["force"] and D^q x = info["derivative"], and
    a_g = info["ground_acceleration"] of the step, so that with F = -m a_g + u it is (u - c D^q x - k x) / m,
    the acceleration a building's floor feels."""
    m, k, c = params.mass, params.stiffness, params.damping
    return float((info["force"] - c * info["derivative"] - k * x) / m + info["ground_acceleration"])


def structural_criteria(records: list[Any]) -> None:
    """The structural-control criteria of a seismic task into each record's metrics: peak and RMS relative
    displacement and peak absolute acceleration (``peak_x``, ``rms_x``, ``peak_acc``) and each of them relative to
    the passive structure's in the same episode (``*_rel``); the peak control force is ``max_u``."""
    passive = {r.episode: r for r in records if r.controller == "passive"}
    for r in records:
        r.metrics["rms_x"] = float(np.sqrt(np.mean(r.x[1:] ** 2)))
        r.metrics["peak_acc"] = float(np.max(np.abs(r.acc))) if r.acc is not None and r.acc.size else math.nan
    for r in records:
        p = passive[r.episode].metrics
        for k in ("peak_x", "rms_x", "peak_acc"):
            r.metrics[f"{k}_rel"] = r.metrics[k] / p[k] if p[k] > 0 else math.nan


def settling_time(t: np.ndarray, x: np.ndarray, band: float) -> float:
    """First time after which |x| <= band until the end of the record (NaN if the last sample is outside)."""
    if band <= 0.0:
        return math.nan
    outside = np.nonzero(np.abs(x) > band)[0]
    if outside.size == 0:
        return float(t[0])
    k = int(outside[-1]) + 1
    return float(t[k]) if k < t.size else math.nan


def episode_metrics(rec: Any, dt: float, omega_n: float) -> dict[str, float]:
    """The per-episode criteria of :mod:`training.evaluate` from one :class:`training.evaluate.EpisodeRecord`:
    return, J, ISE, IAE, ITAE (``dt`` the decision interval, s), the 2 % settling time t_s (amplitude from x0, v0
    and ``omega_n``, rad/s), peak |x| (m), RMS and max |u| (N)."""
    x1 = rec.x[1:]
    t1 = rec.t[1:]
    a0 = math.hypot(rec.x[0], rec.v[0] / omega_n)
    return {
        "return": rec.ret,
        "J": rec.cost,
        "ISE": float(dt * np.sum(x1**2)),
        "IAE": float(dt * np.sum(np.abs(x1))),
        "ITAE": float(dt * np.sum(t1 * np.abs(x1))),
        "t_s": settling_time(rec.t, rec.x, SETTLING_FRACTION * a0),
        "peak_x": float(np.max(np.abs(rec.x))),
        "rms_u": float(np.sqrt(np.mean(rec.u**2))) if rec.u.size else 0.0,
        "max_u": float(np.max(np.abs(rec.u))) if rec.u.size else 0.0,
    }
