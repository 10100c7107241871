"""The shipped controllers, registered by name in :mod:`agents.registry`: ``make_controller(name, env)``.

``"passive"``, ``"pd"``, ``"lqr"``, ``"optimal"``, ``"fopid"``, ``"mpc"``, and the pretrained RL agents of
``agents/pretrained/`` (``"sac"``, ``"td3"``, ``"ppo"``, ... and the residual ones shipped there,
``"sac+lqr"``; ``"recurrentppo"``, an LSTM policy), the APG policies there (``"apg"``,
:mod:`agents.apg`) and the distilled MPC (``"mpc-distilled"``, :mod:`agents.mlp_policy`). Adding a controller
is one entry::

    register_controller("mine", lambda env, **kw: MyController(env, **kw))
"""

from __future__ import annotations

from typing import Any

from .classical import PassiveController, PDController
from .fopid import FOPIDController
from .lqr import LQRController
from .mpc import MPCController
from .optimal import OptimalControl
from .pretrained import available, load_pretrained
from .registry import CONTROLLERS, Builder, available_controllers, make_controller, register_controller

__all__ = ["CONTROLLERS", "available_controllers", "make_controller", "register_controller"]


def _pretrained(algo: str) -> Builder:
    def build(env: Any, **kwargs: Any) -> Any:
        if kwargs:
            raise TypeError(f"pretrained {algo!r} takes no keyword arguments, got {sorted(kwargs)}")
        if env.spec is None:
            raise ValueError(f"pretrained {algo!r} is chosen by the env id: make 'env' with gym.make(id, ...); "
                             f"this {type(env.unwrapped).__name__} has no spec")
        agent = load_pretrained(algo, env.spec.id)
        # (the agent's own space: one frame of a frame-stacking agent, the model's otherwise)
        inner = getattr(agent, "policy", agent)
        want = getattr(getattr(inner, "observation_space", None), "shape", None)
        if want is not None and env.observation_space.shape != want:
            raise ValueError(
                f"pretrained {algo!r} expects observations of shape {want}, the env gives "
                f"{env.observation_space.shape}: make the env with the env_kwargs recorded in "
                f"agents/pretrained/{algo}_{env.spec.id}.yml (e.g. observation='full')"
            )
        if hasattr(agent, "bind"):  # residual agents build their base controller on the env
            agent.bind(env)
        return agent

    build.__doc__ = f"The shipped pretrained {algo.upper()} agent for ``env.spec.id`` (agents/pretrained/)."
    return build


def _shipped_id(env: Any, label: str, kwargs: dict[str, Any]) -> str:
    """The id that chooses a shipped file for ``env``: TypeError for keyword arguments, ValueError for an env made
    without a spec, each naming ``label``."""
    if kwargs:
        raise TypeError(f"{label} takes no keyword arguments, got {sorted(kwargs)}")
    if env.spec is None:
        raise ValueError(f"{label} is chosen by the env id: make 'env' with gym.make(id, ...); "
                         f"this {type(env.unwrapped).__name__} has no spec")
    return env.spec.id


def _apg(env: Any, **kwargs: Any) -> Any:
    """The shipped APG policy for ``env.spec.id`` (agents/pretrained/apg_<id>.pt; needs torch)."""
    _shipped_id(env, "pretrained 'apg'", kwargs)
    from .apg import OBS_DIM, load_pretrained_apg

    agent = load_pretrained_apg(env.spec.id)
    if env.observation_space.shape != (OBS_DIM,):
        raise ValueError(f"pretrained 'apg' observes (x, v, q), the env gives {env.observation_space.shape}: "
                         f"make the env with the env_kwargs recorded in agents/pretrained/apg_{env.spec.id}.yml")
    dt = float(env.unwrapped.config.stepping.dt)
    if agent.policy.uses_clock and abs(dt - agent.dt) > 1e-12 * agent.dt:
        raise ValueError(f"pretrained 'apg' counts time in steps of {agent.dt} s, the env's dt is {dt} s")
    return agent


def _distilled(env: Any, **kwargs: Any) -> Any:
    """The shipped distilled MPC of ``env.spec.id`` (agents/pretrained/mpc-distilled_<id>.npz, numpy only)."""
    _shipped_id(env, "'mpc-distilled'", kwargs)
    from .mlp_policy import distilled_path, load_mlp_policy

    path = distilled_path(env.spec.id)
    if not path.is_file():
        raise ValueError(f"no distilled MPC is shipped for {env.spec.id!r} ({path}): train one with python -m "
                         f"training.offline --env {env.spec.id} --algos distill --update-pretrained (needs its "
                         "expert dataset, python -m training.datasets)")
    agent = load_mlp_policy(path)
    if env.observation_space.shape != agent.mean.shape:
        raise ValueError(f"'mpc-distilled' observes {agent.mean.shape}, the env gives {env.observation_space.shape}: "
                         "make the env with its registered observation")
    return agent


_SHIPPED: dict[str, Builder] = {
    "passive": PassiveController,
    "pd": PDController,
    "lqr": LQRController,
    "optimal": OptimalControl,
    "fopid": FOPIDController,
    "mpc": MPCController,
    # RL agents: the pretrained models of agents/pretrained/ (needs the ``train`` extra).
    **{algo: _pretrained(algo) for algo in ("sac", "td3", "ppo", "a2c", "ddpg", "tqc", "recurrentppo")},
    # analytic policy gradients through the plant (training/apg.py): agents/pretrained/apg_<id>.pt
    "apg": _apg,
    # the MPC distilled into a small network (training/offline.py): agents/pretrained/mpc-distilled_<id>.npz
    "mpc-distilled": _distilled,
}
# ... and the residual agents shipped there ("sac+lqr", ...).
_SHIPPED.update({label: _pretrained(label) for label in sorted({a for a, _ in available()}) if "+" in label})
for _name, _builder in _SHIPPED.items():
    register_controller(_name, _builder, overwrite=True)
