"""One factory for every controller: ``make_controller(name, env, **kwargs)``.

The registry maps a name to a builder ``builder(env, **kwargs) -> controller``; a
controller is anything with SB3's ``predict(observation, state=None,
episode_start=None, deterministic=True) -> (action, state)`` (an SB3 model is one).
Adding a controller, e.g. a pretrained RL agent, is one entry::

    CONTROLLERS["sac"] = lambda env, **kw: load_pretrained("sac", env.spec.id, **kw)

or ``register_controller("sac", builder)`` from another module.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .base import check_env
from .classical import PassiveController, PDController
from .lqr import LQRController
from .optimal import OptimalControl
from .pretrained import available

Builder = Callable[..., Any]



def _pretrained(algo: str) -> Builder:
    def build(env: Any, **kwargs: Any) -> Any:
        from .pretrained import load_pretrained

        if kwargs:
            raise TypeError(f"pretrained {algo!r} takes no keyword arguments, got {sorted(kwargs)}")
        if env.spec is None:
            raise ValueError(f"pretrained {algo!r} is chosen by the env id: make 'env' with gym.make(id, ...); "
                             f"this {type(env.unwrapped).__name__} has no spec")
        agent = load_pretrained(algo, env.spec.id)
        model = getattr(getattr(agent, "policy", agent), "model", None)
        want = getattr(getattr(model, "observation_space", None), "shape", None)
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


CONTROLLERS: dict[str, Builder] = {
    "passive": PassiveController,
    "pd": PDController,
    "lqr": LQRController,
    "optimal": OptimalControl,
    # RL agents: the pretrained models of agents/pretrained/ (needs the ``train`` extra).
    **{algo: _pretrained(algo) for algo in ("sac", "td3", "ppo", "a2c", "ddpg", "tqc")},
}
# ... and the residual agents shipped there ("sac+lqr", ...).
CONTROLLERS.update({label: _pretrained(label) for label in sorted({a for a, _ in available()}) if "+" in label})


def register_controller(name: str, builder: Builder, *, overwrite: bool = False) -> None:
    """Add ``builder(env, **kwargs)`` under ``name`` (ValueError if taken, unless ``overwrite``)."""
    if not isinstance(name, str) or not name:
        raise TypeError(f"'name' must be a non-empty string, got {name!r}")
    if not callable(builder):
        raise TypeError(f"'builder' must be callable, got {builder!r}")
    if name in CONTROLLERS and not overwrite:
        raise ValueError(f"controller {name!r} is already registered")
    CONTROLLERS[name] = builder


def available_controllers() -> tuple[str, ...]:
    """The registered controller names."""
    return tuple(CONTROLLERS)


def make_controller(name: str, env: Any, **kwargs: Any) -> Any:
    """Build controller ``name`` for the made env ``env`` (its configuration is read).

    Raises ValueError naming ``name`` if it is not registered (the message lists the
    registered names) and TypeError if it is not a string.
    """
    if not isinstance(name, str):
        raise TypeError(f"'name' must be a string, got {name!r} ({type(name).__name__})")
    key = name.lower()
    if key not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; registered: {', '.join(CONTROLLERS)}")
    return CONTROLLERS[key](check_env(env, f"controller {name!r}"), **kwargs)
