"""Random ground motion for the seismic task: Kanai-Tajimi filtered white noise under a time envelope.

The oscillator is one structural mode on moving ground: with x the displacement relative to the ground
the base excitation is the external force F0(t) = -m a_g(t). The ground acceleration is the standard
synthetic model of earthquake engineering (Kanai 1957, Tajimi 1960; the envelope of Jennings, Housner
and Tsai 1968):

    x_f'' + 2 zeta_g omega_g x_f' + omega_g^2 x_f = -w(t)          (the soil filter, at rest at t = 0)
    a_g(t) = sigma_g e(t) a~(t),   a~ = -(2 zeta_g omega_g x_f' + omega_g^2 x_f) / s

with w white noise, piecewise constant over half control steps dt/2 (the filter is stepped exactly on
that grid, a zero-order hold of the noise), s the stationary standard deviation of that discrete
process (so that a~ has unit variance once stationary and sigma_g is the RMS ground acceleration of
the strong phase), and the envelope

    e(t) = (t / t_rise)^2 for t < t_rise,   1 up to t_strong,   exp(-decay (t - t_strong)) after.

One record per episode is drawn at reset from the env's ``np_random`` (after the start), as normal
variates, one per half step: the same seed gives the same ground motion in the single env, in env i of
a vector env reset with seed - i, and in every controller's evaluation. The plant feels
a_g(t_n + dt/2) over [t_n, t_n + dt) (the env's midpoint convention for F0); the agent sees a_g(t_n),
the present ground acceleration, never the future.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg as sla


@dataclass(frozen=True)
class GroundMotion:
    """The parameters of the random ground motion (SI units).

    Attributes:
        frequency: omega_g, the soil filter's natural frequency (rad/s).
        damping: zeta_g, its damping ratio.
        rms: sigma_g, the RMS ground acceleration of the strong phase (m/s^2).
        rise, strong, decay: the envelope's t_rise (s), t_strong (s) and decay rate (1/s).
    """

    frequency: float
    damping: float
    rms: float
    rise: float
    strong: float
    decay: float

    def envelope(self, t: np.ndarray) -> np.ndarray:
        """e(t) of the module docstring at the times ``t`` (s), in [0, 1]."""
        t = np.asarray(t, dtype=np.float64)
        ramp = np.minimum(t / self.rise, 1.0) ** 2
        return np.where(t <= self.strong, ramp, np.exp(-self.decay * np.maximum(t - self.strong, 0.0)))


@lru_cache(maxsize=32)
def filter_matrices(frequency: float, damping: float, delta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(Ad, Bd, C, s) of the soil filter stepped exactly over ``delta`` seconds with the noise held:
    state s_f = (x_f, x_f'), s_{k+1} = Ad s_k + Bd w_k, a~ = C s / s with w_k ~ N(0, 1) and s the stationary
    standard deviation of C s_f (a discrete Lyapunov equation)."""
    w, z = frequency, damping
    F = np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]])
    G = np.array([[0.0], [-1.0]])
    big = np.zeros((3, 3))
    big[:2, :2] = F
    big[:2, 2:] = G
    E = sla.expm(big * delta)
    Ad, Bd = E[:2, :2], E[:2, 2]
    C = np.array([-w * w, -2.0 * z * w])
    P = sla.solve_discrete_lyapunov(Ad, np.outer(Bd, Bd))
    s = math.sqrt(float(C @ P @ C))
    return Ad, Bd, C, s


def draw_record(motion: GroundMotion, rng: np.random.Generator, dt: float, n_steps: int) -> np.ndarray:
    """One episode's ground motion on the half-step grid: array (n_steps, 4) with, per control step n,
    a_g(t_n + dt/2) (the plant's, m/s^2), a_g(t_n) (the observed one, m/s^2) and the filter state
    (x_f, x_f') at t_n scaled by sigma_g / s (m s^2 / s^2 and m / s^2 per s: with the envelope e(t_n) known from t
    this is the Markov state of the ground motion, a_g(t_n) = e(t_n) C (x_f, x_f') in these units).
    Draws 2 n_steps normal variates from ``rng``."""
    Ad, Bd, C, s = filter_matrices(motion.frequency, motion.damping, 0.5 * dt)
    noise = rng.standard_normal(2 * n_steps)
    states = np.empty((2 * n_steps + 1, 2))
    st = np.zeros(2)
    states[0] = st
    for k in range(2 * n_steps):
        st = Ad @ st + Bd * noise[k]
        states[k + 1] = st
    t = 0.5 * dt * np.arange(2 * n_steps + 1)
    scale = motion.rms * motion.envelope(t) / s
    acc = (states @ C) * scale
    out = np.empty((n_steps, 4))
    out[:, 0] = acc[1::2][:n_steps]
    out[:, 1] = acc[0:-1:2][:n_steps]
    out[:, 2:] = states[0:-1:2][:n_steps] * (motion.rms / s)
    return out


def ground_bounds(motion: GroundMotion, dt: float) -> np.ndarray:
    """Observation bounds (+-) of :func:`draw_record`'s four columns: ten standard deviations of the stationary
    strong phase (a_g: 10 sigma_g; the filter state: 10 sigma_g sqrt(P_kk) / s), which a Gaussian never reaches."""
    Ad, Bd, _, s = filter_matrices(motion.frequency, motion.damping, 0.5 * dt)
    P = sla.solve_discrete_lyapunov(Ad, np.outer(Bd, Bd))
    sd = motion.rms / s * np.sqrt(np.diag(P))
    return 10.0 * np.array([motion.rms, motion.rms, sd[0], sd[1]])


class GroundRecords:
    """The ground-motion records of N envs, one per episode (:func:`draw_record`'s columns per control step, and a
    last row of zeros for the steps beyond the horizon), read at each env's step count.

    Args:
        motion: the ground motion's parameters.
        num: the number of envs.
        dt: the control interval (s).
        horizon: the episode's duration (s): the record has round(horizon / dt) steps.
        observation: the env's observation kind: ``"default"`` shows a_g(t_n), ``"full"`` also the filter state.
    """

    def __init__(self, motion: GroundMotion, num: int, dt: float, horizon: float, observation: str) -> None:
        self.motion = motion
        self.dt = dt
        self.n_steps = int(round(horizon / dt))
        self.record = np.zeros((num, self.n_steps + 1, 4))
        self.shown = slice(1, 2) if observation == "default" else slice(1, 4)  # the observed columns
        self.bounds = ground_bounds(motion, dt)[self.shown].astype(np.float32)

    def at(self, rows: np.ndarray, steps: np.ndarray) -> np.ndarray:
        """The records' rows (len(rows), 4) of ``rows`` at their step counts ``steps`` (zeros beyond the horizon)."""
        return self.record[rows, np.minimum(steps, self.n_steps)]

    def draw(self, rngs: list) -> np.ndarray:
        """The records (len(rngs), steps + 1, 4) of a reset, one per generator of ``rngs`` (drawn after the start's
        draws); stored by :meth:`set`."""
        out = np.zeros((len(rngs), self.n_steps + 1, 4))
        for k, rng in enumerate(rngs):
            out[k, :-1] = draw_record(self.motion, rng, self.dt, self.n_steps)
        return out

    def set(self, rows: np.ndarray, records: np.ndarray) -> None:
        """Store the records of :meth:`draw` for ``rows``."""
        self.record[rows] = records
