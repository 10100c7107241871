"""Controllers of the fractional oscillator: passive, tuned PD, FOPID, LQR, MPC, the optimal-control bound, RL agents.

Every controller has Stable-Baselines3's ``predict(observation, state=None,
episode_start=None, deterministic=True) -> (action, state)``; build one with
``make_controller(name, env, **kwargs)``.
"""

from pathlib import Path as _Path

from fracdamp_env.solver.compiled import PACKAGE_DIR as _FRACDAMP_DIR
from fracdamp_env.solver.compiled import prepare_caches as _prepare_caches

# numba's caches of this package (which inlines the kernel) usable and current before its compiled functions are
# defined: their stamp covers fracdamp_env's sources and these
_prepare_caches("agents", _Path(__file__).parent, [_FRACDAMP_DIR, _Path(__file__).parent])

from .base import Controller, ControllerError, Plant, plant_from_env, plant_from_solver  # noqa: E402
from .classical import PassiveController, PDController  # noqa: E402
from .factory import CONTROLLERS, available_controllers, make_controller, register_controller  # noqa: E402
from .fopid import FOPIDController  # noqa: E402
from .lqr import LQRController, continuous_lqr_gain, linear_model  # noqa: E402
from .mpc import MPCController  # noqa: E402
from .optimal import OptimalControl, OptimalPlan, solve_episode  # noqa: E402
from .pretrained import PretrainedAgent, load_pretrained  # noqa: E402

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
