"""Registration of the environment family with Gymnasium (run when ``fracdamp_env`` is imported)."""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from .core import MAX_EPISODE_STEPS

ENTRY_POINT = "fracdamp_env.envs.oscillator:FracVarOrderOscillatorEnv"
VECTOR_ENTRY_POINT = "fracdamp_env.envs.vector:FracVarOrderOscillatorVectorEnv"

ENV_KWARGS: dict[str, dict] = {
    # free oscillation of the viscoelastic damper from a random state
    "FracVarOrderOscillator-v0": {"order_law": "viscoelastic"},
    # the paper's case 2: viscous-viscoelastic damper on the guide L = 1, at rest, hit by 1 N s at t = 0
    "FracVarOrderImpulse-v0": {"order_law": "viscous-viscoelastic", "guide_length": 1.0, "forcing": "impulse",
                               "impulse": 1.0, "x0_range": 0.0, "v0_range": 0.0},
    # vibration suppression under a persistent resonant excitation 0.5 sin(2 t) N
    "FracVarOrderHarmonic-v0": {"order_law": "viscoelastic", "forcing": "harmonic", "forcing_amplitude": 0.5,
                                "forcing_frequency": 2.0, "forcing_phase": 0.0},
}
ENV_IDS = tuple(ENV_KWARGS)


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` (single and vector entry points); idempotent."""
    for env_id, kwargs in ENV_KWARGS.items():
        if env_id in registry:
            continue
        register(id=env_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
                 max_episode_steps=MAX_EPISODE_STEPS, kwargs=dict(kwargs))


register_envs()
