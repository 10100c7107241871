"""The optional extras of the distribution, and the one message for a missing one.

The core (``pip install fracdamp_env``) holds the solver and the environments. What needs more names its extra
through :func:`require_extra` before it imports anything of it, so a user without the extra reads which one to
install instead of ``No module named 'yaml'``:

======== ===================================================================== ===================================
extra    needed by                                                             import names checked
======== ===================================================================== ===================================
train    ``training`` (``python -m training.*``), pretrained RL and APG agents stable_baselines3, torch, yaml
         (``make_controller("sac", env)``), the torch plant, the SB3 adapter
tune     ``training.tune``, ``training.benchmark --ray``, RL Zoo, rliable      ray, optuna, rl_zoo3, rliable
plots    ``python -m fracdamp_env.paper.reproduce``, the benchmark's figures    matplotlib
render   ``render_mode="human"`` / ``"rgb_array"``                              pygame
offline  ``training.datasets`` (Minari datasets), ``training.offline`` (BC,    minari, h5py, torchrl, tensordict,
         TD3+BC, the distilled MPC)                                            torch
======== ===================================================================== ===================================

``tests/meta/test_extras.py`` checks that every extra here is one of ``pyproject.toml`` and holds the distributions
of its import names.
"""

from __future__ import annotations

import importlib.util

from gymnasium.error import DependencyNotInstalled

EXTRAS: dict[str, tuple[str, ...]] = {
    "train": ("stable_baselines3", "torch", "yaml"),
    "tune": ("ray", "optuna", "rl_zoo3", "rliable"),
    "plots": ("matplotlib",),
    "render": ("pygame",),
    "offline": ("minari", "h5py", "torchrl", "tensordict", "torch"),
}
"""Each extra -> the import names :func:`require_extra` checks for it."""


class MissingExtraError(DependencyNotInstalled, ModuleNotFoundError):
    """An optional extra of the distribution is not installed; the message says which, and the pip command.
    (Gymnasium's DependencyNotInstalled, as its environments raise for a missing pygame, and a
    ModuleNotFoundError.)"""


def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a parent that fails to import, or a module set to None in sys.modules
        return False


def require_extra(extra: str, what: str) -> None:
    """Raise :class:`MissingExtraError` naming ``extra`` and ``what`` needs it if any of its import names
    (:data:`EXTRAS`) cannot be found; nothing is imported. ValueError naming 'extra' for an unknown extra."""
    if extra not in EXTRAS:
        raise ValueError(f"'extra' must be one of {sorted(EXTRAS)}, got {extra!r}")
    missing = [m for m in EXTRAS[extra] if not _installed(m)]
    if missing:
        raise MissingExtraError(f"{what} needs the '{extra}' extra, which is not installed (missing: "
                                f"{', '.join(missing)}): pip install 'fracdamp_env[{extra}]'", name=missing[0])
