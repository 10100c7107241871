"""Argument types and checks shared by the command lines (``training.train``, ``evaluate``, ``benchmark``,
``enjoy``, ``tune`` and ``benchmarks.soak``).

Each function of the first group is an argparse ``type=``: it converts the text of one flag or
raises ``argparse.ArgumentTypeError``, so argparse itself answers ``argument --n-envs: must be
an integer >= 1, got '0'`` with the usage line and exit status 2, before any work is done. A
check that needs several flags together (a ``--conf-file`` entry for ``--env``, a model zip for
``--algo``) runs in :func:`preflight`, which answers the same way. So a bad flag never leaves a
run folder behind nor costs a tuning or a training.
"""

from __future__ import annotations

import argparse
import json
import math
import socket
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn, TypeVar

from .hyperparameters import MAX_SEED

T = TypeVar("T")

PROBE_TIMEOUT_S = 3.0
"""How long :func:`check_ray_address` waits for a TCP connection to a Ray cluster's address."""


def _fail(msg: str) -> NoReturn:
    raise argparse.ArgumentTypeError(msg)


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        _fail(f"must be an integer, got {text!r}")


def positive_int(text: str) -> int:
    """An integer >= 1 (a count: steps, episodes, envs, trials)."""
    v = _integer(text)
    if v < 1:
        _fail(f"must be an integer >= 1, got {text!r}")
    return v


def seed_int(text: str) -> int:
    """A seed: an integer in [0, 2**32 - 1] (:data:`MAX_SEED`)."""
    v = _integer(text)
    if not 0 <= v <= MAX_SEED:
        _fail(f"must be an integer in [0, {MAX_SEED}] (2**32 - 1), got {text!r}")
    return v


def positive_float(text: str) -> float:
    """A finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        _fail(f"must be a number, got {text!r}")
    if not (math.isfinite(v) and v > 0.0):
        _fail(f"must be a finite number > 0, got {text!r}")
    return v


def json_object(text: str) -> dict[str, Any]:
    """A JSON object (``'{"eta": 0.3}'``), as a dict."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        _fail(f"must be a JSON object such as '{{\"eta\": 0.3}}', got {text!r} ({exc.msg} at char {exc.pos})")
    if not isinstance(value, dict):
        _fail(f"must be a JSON object such as '{{\"eta\": 0.3}}', got {text!r} ({type(value).__name__})")
    return value


def json_list(text: str) -> list[Any]:
    """A JSON list (``'[{"gamma": 0.99}]'``)."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        _fail(f"must be a JSON list, got {text!r} ({exc.msg} at char {exc.pos})")
    if not isinstance(value, list):
        _fail(f"must be a JSON list, got {text!r} ({type(value).__name__})")
    return value


def key_value(text: str) -> str:
    """A ``key=value`` item (the value is parsed later as a Python literal); the text is returned."""
    key, eq, _ = text.partition("=")
    if not eq or not key.strip():
        _fail(f"entries must be key=value, got {text!r}")
    return text


def env_id(text: str) -> str:
    """A registered Gymnasium id (this package's ids are registered on import)."""
    import gymnasium as gym

    import fracdamp_env  # noqa: F401  (registers the ids)
    from fracdamp_env.envs import REGISTERED_IDS

    if text not in gym.envs.registry:
        _fail(f"unknown env id {text!r}; this package registers: {', '.join(REGISTERED_IDS)}")
    return text


def env_id_or_all(text: str) -> str:
    """``all`` or a registered id (:func:`env_id`)."""
    return text if text == "all" else env_id(text)


def controller_name(text: str) -> str:
    """A controller name registered in :mod:`agents` (passive, pd, lqr, optimal, sac, ...)."""
    from agents import available_controllers

    names = available_controllers()
    if text.lower() not in names:
        _fail(f"unknown controller {text!r}; registered: {', '.join(names)}")
    return text


def agent_label(text: str) -> str:
    """An SB3 algorithm name, ``apg`` (analytic policy gradients, :mod:`training.apg`) or ``<algo>+<base>`` (a
    residual agent on a registered controller)."""
    from agents.pretrained import ALGOS

    if text == "apg":
        return text
    algo, plus, base = text.partition("+")
    if algo not in ALGOS:
        _fail(f"must be one of {', '.join(ALGOS)}, apg or <algo>+<controller>, got {text!r}")
    if plus:
        controller_name(base)
    return text


def existing_dir_or_new(text: str) -> Path:
    """A folder path that is not an existing file (it is created when needed)."""
    p = Path(text)
    if p.exists() and not p.is_dir():
        _fail(f"must be a folder, but {text!r} is a file")
    return p


def check_writable(path: str | Path, need_bytes: int = 0) -> Path:
    """``path`` (a folder, made when needed) if a file can be created there and its filesystem has ``need_bytes``
    free; ValueError saying which otherwise. Checked on the nearest existing folder, by creating and removing a
    file (permissions alone do not show a read-only filesystem)."""
    import os
    import shutil
    import tempfile

    p = Path(path)
    base = p
    while not base.exists():
        base = base.parent
    if not base.is_dir():
        raise ValueError(f"{str(p)!r}: {str(base)!r} is a file, not a folder")
    try:
        fd, name = tempfile.mkstemp(prefix=".write-check-", dir=base)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise ValueError(f"{str(p)!r} cannot be written ({exc.strerror or exc}): choose another folder") from None
    free = shutil.disk_usage(base).free
    if free < need_bytes:
        raise ValueError(f"{str(p)!r}: its filesystem has {free / 2**20:.0f} MiB free, and this needs about "
                         f"{need_bytes / 2**20:.0f} MiB: free some space or choose another folder")
    return p


def conf_file(text: str) -> Path:
    """An RL-Zoo hyperparameter file: readable UTF-8 YAML mapping env ids to mappings
    (:func:`training.hyperparameters.read_zoo_table`)."""
    from .hyperparameters import read_zoo_table

    try:
        read_zoo_table(text, name="")
    except (ValueError, TypeError) as exc:
        _fail(str(exc))
    return Path(text)


def model_zip(text: str) -> Path:
    """A model zip saved by Stable-Baselines3 (:func:`agents.pretrained.check_model_zip`), used as given
    (SB3 itself would also try ``<text>.zip``)."""
    from agents.pretrained import check_model_zip

    try:
        return check_model_zip(text, name="")
    except (ValueError, TypeError) as exc:
        _fail(str(exc))


def ray_address(text: str) -> str:
    """A running Ray cluster's address, ``host:port`` or ``ray://host:port`` (probed,
    :func:`check_ray_address`), or ``auto``."""
    try:
        return check_ray_address(text, name="")
    except ValueError as exc:
        _fail(str(exc))


def _named(name: str, value: object) -> str:
    return f"{name} = {value!r}: " if name else ""


def check_ray_address(address: str, name: str = "'address'", timeout: float = PROBE_TIMEOUT_S) -> str:
    """``address`` if a TCP connection to its host:port opens within ``timeout`` s, else ValueError naming ``name``.

    Ray retries an address where nothing listens for about 90 s ("Failed to connect to GCS"); this
    probe answers in at most ``timeout``. ``auto`` (Ray finds the local cluster itself) is not probed.
    """
    if not isinstance(address, str) or not address.strip():
        raise ValueError(f"{_named(name, address)}must be host:port, ray://host:port or auto")
    if address == "auto":
        return address
    hostport = address.removeprefix("ray://")
    host, colon, port_text = hostport.rpartition(":")
    host = host.strip("[]")  # [::1]:6379
    if not colon or not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise ValueError(f"{_named(name, address)}must be host:port (a port in 1..65535), ray://host:port or auto")
    try:
        with socket.create_connection((host, int(port_text)), timeout=timeout):
            pass
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise ValueError(f"{_named(name, address)}no Ray cluster answers at {host}:{port_text} ({why}, "
                         f"probed for at most {timeout:g} s); start one there (ray start --head "
                         f"--port={port_text}) or leave the address out for a local instance") from None
    return address


def preflight(parser: argparse.ArgumentParser, flag: str | None, check: Callable[..., T], *args: Any,
              **kwargs: Any) -> T:
    """``check(*args, **kwargs)``; a ValueError / TypeError it raises becomes ``parser.error`` (usage, the
    message prefixed with ``argument <flag>:``, exit status 2), as a bad ``type=`` would."""
    try:
        return check(*args, **kwargs)
    except (ValueError, TypeError) as exc:
        parser.error(f"argument {flag}: {exc}" if flag else str(exc))
