"""Controllers of the fractional oscillator: passive, tuned PD, FOPID, LQR, MPC, the optimal-control bound, RL agents.

Every controller has Stable-Baselines3's ``predict(observation, state=None,
episode_start=None, deterministic=True) -> (action, state)``; build one with
``make_controller(name, env, **kwargs)``.
"""

from .base import Controller, ControllerError, Plant, plant_from_env, plant_from_solver
from .classical import PassiveController, PDController
from .factory import CONTROLLERS, available_controllers, make_controller, register_controller
from .fopid import FOPIDController
from .lqr import LQRController, continuous_lqr_gain, linear_model
from .mpc import MPCController
from .optimal import OptimalControl, OptimalPlan, solve_episode
from .pretrained import PretrainedAgent, load_pretrained


def _guard_caches() -> None:
    """Drop the cached machine code of this package if it or fracdamp_env changed (it inlines the kernel)."""
    from pathlib import Path

    import fracdamp_env
    from fracdamp_env.util import cache as _cache

    from . import classical, fopid, optimal

    _cache.guard("agents", [classical, fopid, optimal], [Path(fracdamp_env.__file__).parent, Path(__file__).parent])


_guard_caches()

__all__ = [
    "CONTROLLERS",
    "Controller",
    "ControllerError",
    "FOPIDController",
    "LQRController",
    "MPCController",
    "OptimalControl",
    "OptimalPlan",
    "PDController",
    "PassiveController",
    "PretrainedAgent",
    "Plant",
    "available_controllers",
    "continuous_lqr_gain",
    "linear_model",
    "load_pretrained",
    "make_controller",
    "plant_from_env",
    "plant_from_solver",
    "register_controller",
    "solve_episode",
]
