"""The registry of controllers by name: ``make_controller(name, env, **kwargs)``.

It maps a name to a builder ``builder(env, **kwargs) -> controller``; a controller is anything
with SB3's ``predict(observation, state=None, episode_start=None, deterministic=True) -> (action,
state)`` (an SB3 model is one). The registry imports no controller: :mod:`agents.factory` fills it
with the shipped ones when :mod:`agents` is imported, and other code adds its own with
:func:`register_controller`. Code that builds a controller by name (the residual agents' base)
asks here, so it never imports the factory.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .base import check_env

Builder = Callable[..., Any]

CONTROLLERS: dict[str, Builder] = {}
"""name -> builder(env, **kwargs); filled by :mod:`agents.factory`."""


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
    registered names), TypeError if it is not a string or ``env`` is not a single
    fracdamp_env environment.
    """
    if not isinstance(name, str):
        raise TypeError(f"'name' must be a string, got {name!r} ({type(name).__name__})")
    key = name.lower()
    if key not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; registered: {', '.join(CONTROLLERS)}")
    return CONTROLLERS[key](check_env(env, f"controller {name!r}"), **kwargs)
