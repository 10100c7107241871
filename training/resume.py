"""What an interrupted run keeps and how it goes on: :func:`save_interrupted` on SIGINT, :func:`resume_model` for
``python -m training.train ... --resume``.

On SIGINT :func:`training.train.train` saves into the run's staging folder, which becomes ``<name>.interrupted/``
(never taken as complete): ``model.zip``, the observation normalisation (``vecnormalize.pkl``), an off-policy
algorithm's replay buffer (``replay_buffer.pkl``), ``evaluations.npz`` so far (with the kept checkpoint, ``best/``)
and ``config.yml`` with ``complete: false`` and ``interrupted_at_timestep``. ``--resume`` checks that this folder
is of the same run (algorithm, id, env kwargs, seed, budget, hyperparameters), loads all of it and trains the
remaining steps; the run is then written as a complete one with ``resumed_at_timestep`` in its config. A resumed
run is not the uninterrupted run (the interrupted episode and the generators' states are not restored), and its
config says so.
"""

from __future__ import annotations

import json
import pickle
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import yaml


class ResumeError(ValueError):
    """There is no interrupted run to resume, or it is of another run (the message names the folder and why)."""


SAME_RUN = ("algo", "env_id", "env_kwargs", "seed", "timesteps", "n_envs", "normalize", "frame_stack", "residual",
            "hyperparams")
"""The config entries an interrupted run must share with the run that resumes it."""


def save_interrupted(model: Any, venv: Any, folder: Path, info: dict[str, Any]) -> None:
    """Save what :func:`resume_model` needs into ``folder`` (the staging folder of the interrupted run)."""
    model.save(folder / "model.zip")
    from stable_baselines3.common.vec_env import unwrap_vec_normalize

    vn = unwrap_vec_normalize(venv)
    if vn is not None:
        vn.save(str(folder / "vecnormalize.pkl"))
    if getattr(model, "replay_buffer", None) is not None:
        model.save_replay_buffer(folder / "replay_buffer.pkl")
    (folder / "config.yml").write_text(yaml.safe_dump(json.loads(json.dumps(info, default=str)), sort_keys=False))


def check_interrupted(folder: Path, info: dict[str, Any]) -> dict[str, Any]:
    """The config of the interrupted run in ``folder`` if it is the run described by ``info`` (the
    :func:`training.runs.run_info` of the run to resume); :class:`ResumeError` naming the folder and the first entry
    that differs otherwise, or if there is nothing to resume."""
    cfg_path = folder / "config.yml"
    if not (folder / "model.zip").is_file() or not cfg_path.is_file():
        raise ResumeError(f"nothing to resume: {folder} holds no interrupted run (model.zip and config.yml); "
                         "train without --resume")
    saved = yaml.safe_load(cfg_path.read_text()) or {}
    if saved.get("complete") is not False or "interrupted_at_timestep" not in saved:
        raise ResumeError(f"{folder} is not an interrupted run (its config.yml has no interrupted_at_timestep)")
    mine = json.loads(json.dumps(info, default=str))
    for key in SAME_RUN:
        if saved.get(key) != mine.get(key):
            raise ResumeError(f"{folder} is another run: its {key} is {saved.get(key)!r}, this run's "
                             f"{mine.get(key)!r}; train without --resume (or with that run's arguments)")
    return saved


def resume_model(cls: Any, folder: Path, venv: Any, callback: Any, stage: Path, tb: str | None) -> Any:
    """The interrupted model of ``folder`` loaded onto ``venv`` (its normalisation statistics and replay buffer
    restored), with the validation ``callback``'s curve, best score and schedule carried on, and the kept
    checkpoint copied into ``stage``."""
    from stable_baselines3.common.vec_env import unwrap_vec_normalize

    model = cls.load(str(folder / "model.zip"), env=venv, device="cpu", tensorboard_log=tb)
    vn = unwrap_vec_normalize(venv)
    if vn is not None and (folder / "vecnormalize.pkl").exists():
        with open(folder / "vecnormalize.pkl", "rb") as fh:
            saved = pickle.load(fh)  # (SB3's own file, written by this run)
        vn.obs_rms, vn.ret_rms = saved.obs_rms, saved.ret_rms
    if getattr(model, "replay_buffer", None) is not None and (folder / "replay_buffer.pkl").exists():
        model.load_replay_buffer(folder / "replay_buffer.pkl")
    ev = folder / "evaluations.npz"
    if ev.exists():
        with np.load(ev) as d:
            callback.timesteps = [int(t) for t in d["timesteps"]]
            callback.results = [list(map(float, r)) for r in d["results"]]
            callback.lengths = [list(map(int, r)) for r in d["ep_lengths"]]
        if callback.results:
            means = [float(np.mean(r)) for r in callback.results]
            callback.best_mean = max(means)
    if (folder / "best").is_dir() and callback.best_dir is not None:
        shutil.copytree(folder / "best", callback.best_dir, dirs_exist_ok=True)
        callback.best_timestep = callback.timesteps[int(np.argmax([np.mean(r) for r in callback.results]))] \
            if callback.results else None
    callback.n_calls = int(model.num_timesteps) // max(int(venv.num_envs), 1)  # the validation schedule goes on
    return model
