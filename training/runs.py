"""A training run's folder: made and removed on failure, the model saved with its normalisation, and what
``config.yml`` records."""

from __future__ import annotations

import contextlib
import platform
from pathlib import Path
from typing import Any


@contextlib.contextmanager
def removed_on_failure(run_dir: Path, log_dir: Path | None, tb_prefix: str):
    """Remove, if the body raises, the folders it made: ``run_dir`` (and the parents it needed), and the new
    TensorBoard run folders ``log_dir/<tb_prefix>N`` (and ``log_dir`` itself if it was made)."""
    def first_missing(path: Path) -> Path | None:
        top = None
        while not path.exists():
            top, path = path, path.parent
        return top

    run_top = first_missing(run_dir)
    log_top = first_missing(log_dir) if log_dir is not None else None
    tb_before = set(log_dir.glob(f"{tb_prefix}*")) if log_dir is not None and log_top is None else set()
    try:
        yield
    except Exception:
        import shutil

        if run_top is not None:
            shutil.rmtree(run_top, ignore_errors=True)
        if log_top is not None:
            shutil.rmtree(log_top, ignore_errors=True)
        elif log_dir is not None:
            for d in set(log_dir.glob(f"{tb_prefix}*")) - tb_before:
                shutil.rmtree(d, ignore_errors=True)
        raise


def save_run(model: Any, venv: Any, callback: Any, run_dir: Path, normalize: bool) -> int | None:
    """Save the model (and the observation normalisation) to ``run_dir``; with a best checkpoint kept by
    the validation, that one replaces the last. Returns the chosen step (None: the last)."""
    model.save(run_dir / "model.zip")
    if normalize:
        from stable_baselines3.common.vec_env import unwrap_vec_normalize

        from agents.pretrained import save_obs_norm

        vn = unwrap_vec_normalize(venv)  # (under a VecFrameStack when stacking)
        vn.save(str(run_dir / "vecnormalize.pkl"))
        save_obs_norm(vn, run_dir / "obs_norm.json")
    if callback.best_dir is None or callback.best_timestep is None:
        return None
    import shutil

    for f in callback.best_dir.iterdir():
        shutil.copy(f, run_dir / f.name)
    return callback.best_timestep


def run_info(algo: str, env_id: str, plan: dict[str, Any], wall: float, selected: int | None) -> dict[str, Any]:
    """What ``config.yml`` records of a run of ``plan`` (:func:`training.train.resolve_run`; everything needed to
    reproduce it): ``wall`` the training's seconds, ``selected`` the timestep of the kept checkpoint."""
    import stable_baselines3
    import torch

    return {
        "algo": algo,
        "residual": plan["residual"],
        "env_id": env_id,
        "env_kwargs": plan["env_kwargs"],
        "seed": plan["seed"],
        "timesteps": plan["timesteps"],
        "n_envs": plan["n_envs"],
        "normalize": plan["normalize"],
        "frame_stack": plan["frame_stack"],
        "hyperparams": plan["raw"],
        "wall_clock_s": round(wall, 1),
        "selected_timestep": selected,
        "versions": {"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
                     "python": platform.python_version()},
        "machine": f"{platform.machine()}, {cpu_count()} CPU cores",
    }


def cpu_count() -> int:
    """The CPUs this process may run on (its affinity mask where the platform has one, else os.cpu_count())."""
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def check_env_kwargs(env_id: str, env_kwargs: dict[str, Any]) -> None:
    """Make (and close) one ``gym.make(env_id, **env_kwargs)``: its TypeError / ValueError names the bad kwarg."""
    import gymnasium as gym

    import fracdamp_env  # noqa: F401  (registers the ids)

    gym.make(env_id, **env_kwargs).close()


def tensorboard_dir(log_dir: str | Path | None) -> str | None:
    """``log_dir`` as the TensorBoard folder of a run, or None without one (or without tensorboard installed)."""
    if log_dir is None:
        return None
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return None
    return str(log_dir)
