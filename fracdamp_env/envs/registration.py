"""Registration of the environment family with Gymnasium (run when ``fracdamp_env`` is imported).

Every id is the same environment class with other ``gym.make`` defaults (the kwargs below);
its TimeLimit is ``horizon / dt`` steps, so an episode lasts ``horizon`` seconds. Overriding
``dt`` at ``gym.make`` keeps the registered step count (Gymnasium's TimeLimit counts steps):
pass ``max_episode_steps=round(horizon / dt)`` with it to keep the duration. Why each task is
posed as it is: ``docs/tasks.md``.
"""

from __future__ import annotations

import math

from gymnasium.envs.registration import register, registry

ENTRY_POINT = "fracdamp_env.envs.oscillator:FracVarOrderOscillatorEnv"
VECTOR_ENTRY_POINT = "fracdamp_env.envs.vector:FracVarOrderOscillatorVectorEnv"

ENV_KWARGS: dict[str, dict] = {
    # The flagship: the paper's lightest damper (eta = 0.05) rings for the whole 10 s episode when
    # left alone; a decision every 0.05 s (20 solver steps of 2.5 ms), so gamma = 0.99 spans 5 s,
    # one and a half periods; every episode starts with an amplitude of 0.2-0.5 m at a random phase.
    "FracVarOrderOscillator-v0": {"order_law": "viscoelastic", "eta": 0.05, "dt": 0.05, "horizon": 10.0,
                                  "amplitude_range": (0.2, 0.5)},
    # The precision task (the flagship's former configuration): eta = 0.5 damps the mass within a period,
    # so control gains little (J_optimal / J_passive ~ 0.87), at dt = 0.01 s over the paper's 6 s.
    "FracVarOrderPrecision-v0": {"order_law": "viscoelastic", "eta": 0.5, "dt": 0.01, "horizon": 6.0},
    # The paper's case 2 as a control task: viscous-viscoelastic damper on the guide L = 1, at rest, hit by
    # 1 N s at t = 0 (one deterministic episode), decisions every 0.05 s over the paper's 6 s.
    "FracVarOrderImpulse-v0": {"order_law": "viscous-viscoelastic", "guide_length": 1.0, "forcing": "impulse",
                               "impulse": 1.0, "x0_range": 0.0, "v0_range": 0.0, "dt": 0.05, "horizon": 6.0},
    # A task where linear feedback is not enough: the eta = 0.5 damper driven by 0.5 sin(3 t) N, above
    # resonance (omega_n = 2 rad/s), where feedback gains cannot reject the force but a policy that
    # knows the time (observation="full") can cancel it; starts as the flagship's.
    "FracVarOrderHarmonic-v0": {"order_law": "viscoelastic", "eta": 0.5, "forcing": "harmonic",
                                "forcing_amplitude": 0.5, "forcing_frequency": 3.0, "forcing_phase": 0.0,
                                "dt": 0.05, "horizon": 10.0, "amplitude_range": (0.2, 0.5)},
    # The memory task: the paper's heaviest damper (eta = sqrt(pi), section 6) with a 3 N actuator, otherwise
    # the flagship. The damper's history decides the control: the LQR / MPC on the full solver state beat the
    # best tuned memoryless feedback of (x, v, q) by 0.15-0.17 in S (benchmarks/memory_gap.py, docs/tasks.md).
    "FracVarOrderMemory-v0": {"order_law": "viscoelastic", "eta": math.sqrt(math.pi), "max_force": 3.0,
                              "dt": 0.05, "horizon": 10.0, "amplitude_range": (0.2, 0.5)},
    # Vibration control under random ground motion: the flagship's light damper as one structural mode (period
    # pi s, a tall building's first mode) at rest, shaken by a Kanai-Tajimi ground acceleration on firm soil
    # (omega_g = 15.6 rad/s, zeta_g = 0.6) of RMS 1 m/s^2 in the strong phase (PGA about 0.3 g), drawn every
    # episode; the actuator acts one decision (0.05 s) late and the sensors have 1 cm (1 cm/s) noise, the same
    # on (x, v, q) in either observation mode for one seed (obs_noise_draw="shared"). 20 s.
    "FracVarOrderSeismic-v1": {"order_law": "viscoelastic", "eta": 0.05, "forcing": "seismic",
                               "ground_frequency": 15.6, "ground_damping": 0.6, "ground_rms": 1.0,
                               "ground_envelope": (2.0, 8.0, 0.5), "x0_range": 0.0, "v0_range": 0.0,
                               "dt": 0.05, "horizon": 20.0, "action_delay": 1, "obs_noise_std": 0.01},
}
ENV_IDS = tuple(ENV_KWARGS)
"""The current tasks: the suite that the benchmark, the gallery and the tables cover."""

LEGACY_ENV_KWARGS: dict[str, dict] = {
    # The seismic task before its noise was drawn alike in every observation mode: every observed entry from
    # np_random in turn, so "default" and "full" see different noise after the first step. Kept for the users
    # and models that depend on it (agents/pretrained ships its v0 agents); CHANGELOG.md says what moved.
    "FracVarOrderSeismic-v0": {**ENV_KWARGS["FracVarOrderSeismic-v1"], "obs_noise_draw": "per_entry"},
}
LEGACY_IDS = tuple(LEGACY_ENV_KWARGS)
"""Earlier versions of the tasks, still registered (``gym.make`` works, nothing else runs them by default)."""

REGISTERED_IDS = ENV_IDS + LEGACY_IDS
"""Every id this package registers: :data:`ENV_IDS` and :data:`LEGACY_IDS`."""


def registered_kwargs(env_id: str) -> dict:
    """The ``gym.make`` defaults of a registered id (a copy); KeyError for another id."""
    return dict(ENV_KWARGS[env_id] if env_id in ENV_KWARGS else LEGACY_ENV_KWARGS[env_id])


def max_episode_steps(env_id: str) -> int:
    """The registered TimeLimit of ``env_id``: its horizon / dt control steps."""
    kw = registered_kwargs(env_id)
    return int(round(kw["horizon"] / kw["dt"]))


def register_envs() -> None:
    """Register every id of :data:`REGISTERED_IDS` (single and vector entry points); idempotent."""
    for env_id in REGISTERED_IDS:
        kwargs = registered_kwargs(env_id)
        if env_id in registry:
            continue
        register(id=env_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
                 max_episode_steps=max_episode_steps(env_id), kwargs=dict(kwargs))


register_envs()
