"""Gymnasium environments of the variable-order fractional oscillator.

* :mod:`.task_config`: the validated configuration (the ``gym.make`` kwargs) as frozen data;
* :mod:`.starts`: the episode start (parameters and initial state drawn from ``np_random``);
* :mod:`.reward`: the stage cost, its gradient and the termination penalty;
* :mod:`.step`: the pure, batched functions of a step (forces, observations, costs,
  termination) that both environments use;
* :mod:`.oscillator`: :class:`FracVarOrderOscillatorEnv`, the single environment;
* :mod:`.vector`: :class:`FracVarOrderOscillatorVectorEnv`, N environments in one batch;
* :mod:`.sb3`: the vector env as a Stable-Baselines3 ``VecEnv`` (needs the ``train`` extra);
* :mod:`.rendering`: pygame drawing (needs the ``render`` extra);
* :mod:`.sensor_noise`: how the observation noise is drawn;
* :mod:`.registration`: the registered ids (the current tasks and the earlier versions kept).

The environment classes are imported lazily, so ``import fracdamp_env`` stays light.
"""

from __future__ import annotations

from .registration import ENV_IDS, LEGACY_IDS, REGISTERED_IDS, register_envs

__all__ = ["ENV_IDS", "LEGACY_IDS", "REGISTERED_IDS", "FracVarOrderOscillatorEnv", "FracVarOrderOscillatorVectorEnv",
           "register_envs"]


def __getattr__(name: str):
    if name == "FracVarOrderOscillatorEnv":
        from .oscillator import FracVarOrderOscillatorEnv

        return FracVarOrderOscillatorEnv
    if name == "FracVarOrderOscillatorVectorEnv":
        from .vector import FracVarOrderOscillatorVectorEnv

        return FracVarOrderOscillatorVectorEnv
    raise AttributeError(f"module 'fracdamp_env.envs' has no attribute {name!r}")
