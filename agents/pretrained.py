"""Pretrained Stable-Baselines3 agents shipped with the package (``agents/pretrained/``).

Each agent is ``<label>_<env_id>.zip`` (the SB3 model, without replay buffer), an
optional ``<label>_<env_id>.obs_norm.json`` with the observation normalisation of
VecNormalize (mean, var, epsilon, clip), and ``<label>_<env_id>.yml`` with the resolved
training configuration, the ``env_kwargs`` it expects (e.g. ``observation: full``) and its
evaluation score. ``label`` is the SB3 algorithm name, or ``<algo>+<base>`` for a
residual agent on top of a classical controller (:mod:`agents.residual`).

Agents with memory: a ``recurrentppo`` model (sb3-contrib's RecurrentPPO, an LSTM policy) carries its
LSTM state through SB3's ``predict(obs, state, episode_start)``, which :func:`training.evaluate.rollout`
threads through an episode; an agent trained on ``frame_stack: k`` stacked observations (RL Zoo's key,
SB3's ``VecFrameStack``) stacks the env's observations itself (:class:`PretrainedAgent`), so both play the
plain env of the id.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from fracdamp_env.util.extras import require_extra

PRETRAINED_DIR = Path(__file__).with_name("pretrained")
ALGOS = ("sac", "td3", "ppo", "a2c", "ddpg", "tqc", "recurrentppo")
"""The Stable-Baselines3 (and sb3-contrib) algorithms a pretrained agent or a training run may use
(``recurrentppo``: sb3-contrib's RecurrentPPO, RL Zoo's ``ppo_lstm``)."""


def algo_class(algo: str):
    """The SB3 (or sb3-contrib) class for ``algo`` (one of :data:`ALGOS`); needs the ``train`` extra."""
    if algo not in ALGOS:
        raise ValueError(f"'algo' must be one of {ALGOS}, got {algo!r}")
    require_extra("train", f"the {algo.upper()} agents")
    if algo == "tqc":
        from sb3_contrib import TQC

        return TQC
    if algo == "recurrentppo":
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO
    import stable_baselines3 as sb3

    return {"sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO, "a2c": sb3.A2C, "ddpg": sb3.DDPG}[algo]


def pretrained_path(algo: str, env_id: str) -> Path:
    """Path of the shipped model zip for ``algo`` on ``env_id`` (it may not exist)."""
    return PRETRAINED_DIR / f"{algo}_{env_id}.zip"


def available() -> list[tuple[str, str]]:
    """The (algo, env_id) pairs that have a shipped model."""
    out = []
    for p in sorted(PRETRAINED_DIR.glob("*.zip")):
        algo, _, env_id = p.stem.partition("_")
        out.append((algo, env_id))
    return out


class PretrainedAgent:
    """An SB3 model plus its observation normalisation, with SB3's ``predict`` signature.

    Attributes:
        model: the SB3 algorithm instance.
        obs_norm: dict with mean, var, epsilon, clip (or None).
        frame_stack: k when the model was trained on the last k observations stacked (SB3's
            ``VecFrameStack`` after ``VecNormalize``, RL Zoo's ``frame_stack`` key), else None. The agent then
            takes the env's single observations and stacks their normalised values itself, oldest first,
            with zeros before the episode's first observation (Gymnasium's
            ``FrameStackObservation(env, k, padding_type="zero")``, flattened); the frames restart at
            :meth:`reset` and where ``episode_start`` is true.
    """

    def __init__(self, model: Any, obs_norm: dict | None = None, frame_stack: int | None = None) -> None:
        import numbers

        if frame_stack is not None and (isinstance(frame_stack, bool) or not isinstance(frame_stack, numbers.Integral)
                                        or frame_stack < 1):
            raise ValueError(f"'frame_stack' must be an integer >= 1 or None, got {frame_stack!r}")
        shape = getattr(getattr(model, "observation_space", None), "shape", None)
        k = None if frame_stack is None or int(frame_stack) == 1 else int(frame_stack)
        if k is not None and (shape is None or len(shape) != 1 or shape[0] % k):
            raise ValueError(f"'frame_stack' = {k} does not divide the model's observation shape {shape}")
        self.model = model
        self.obs_norm = obs_norm
        self.frame_stack = k
        self._frames: np.ndarray | None = None

    @property
    def observation_space(self) -> Any:
        """The space of one env observation the agent takes (the model's, or one frame of it when stacking)."""
        space = self.model.observation_space
        if self.frame_stack is None:
            return space
        import gymnasium as gym

        n = space.shape[0] // self.frame_stack
        return gym.spaces.Box(space.low[-n:], space.high[-n:], dtype=space.dtype)

    def reset(self) -> None:
        """Forget the stacked frames (the next observation starts an episode)."""
        self._frames = None

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """Apply the training-time observation normalisation (identity without one)."""
        if self.obs_norm is None:
            return obs
        n = self.obs_norm
        z = (np.asarray(obs, dtype=np.float64) - n["mean"]) / np.sqrt(n["var"] + n["epsilon"])
        return np.clip(z, -n["clip"], n["clip"]).astype(np.float32)

    def _stacked(self, obs: np.ndarray, episode_start: Any) -> np.ndarray:
        """The last ``frame_stack`` normalised observations, (k n,) or (rows, k n), with ``obs`` the newest."""
        batch = obs.ndim == 2
        rows = np.atleast_2d(obs).astype(np.float32)
        n = rows.shape[1]
        if self._frames is None or self._frames.shape[0] != rows.shape[0]:
            self._frames = np.zeros((rows.shape[0], n * self.frame_stack), dtype=np.float32)
        elif episode_start is not None:
            start = np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (rows.shape[0],))
            self._frames[start] = 0.0
        self._frames = np.roll(self._frames, -n, axis=1)
        self._frames[:, -n:] = rows
        return self._frames.copy() if batch else self._frames[0].copy()

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Action in [-1, 1] for ``observation``; same signature and return as SB3's predict (a recurrent
        model's LSTM state goes in ``state`` and comes back with the action).

        ValueError / TypeError naming 'observation' for a non-numeric or non-finite one, or one whose
        shape is neither the agent's observation shape nor a batch of them.
        """
        from .base import check_observation, observation_shape

        obs = self.normalize(check_observation(observation, observation_shape(self)))
        if self.frame_stack is not None:
            obs = self._stacked(np.asarray(obs), episode_start)
        return self.model.predict(obs, state=state, episode_start=episode_start,
                                  deterministic=deterministic)


def save_obs_norm(vecnormalize: Any, path: Path) -> None:
    """Write the observation statistics of an SB3 VecNormalize to JSON."""
    rms = vecnormalize.obs_rms
    data = {"mean": rms.mean.tolist(), "var": rms.var.tolist(), "epsilon": float(vecnormalize.epsilon),
            "clip": float(vecnormalize.clip_obs)}
    Path(path).write_text(json.dumps(data))


def load_obs_norm(path: Path) -> dict | None:
    """Read the JSON written by :func:`save_obs_norm`, or the observation statistics of a VecNormalize
    saved by SB3 or RL Zoo (``vecnormalize.pkl``, a pickle: load only files you trust). None if absent."""
    path = Path(path)
    if not path.exists():
        return None
    if path.suffix == ".pkl":
        import pickle

        with path.open("rb") as fh:
            vn = pickle.load(fh)  # (SB3's own format, as VecNormalize.load reads it)
        rms = vn.obs_rms
        return {"mean": np.asarray(rms.mean), "var": np.asarray(rms.var), "epsilon": float(vn.epsilon),
                "clip": float(vn.clip_obs)}
    label = f"the observation normalisation {str(path)!r}"
    try:
        d = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{label} cannot be read as JSON ({exc}): copy it again from its run folder") from None
    if not isinstance(d, dict) or not {"mean", "var", "epsilon", "clip"} <= d.keys():
        raise ValueError(f"{label} must hold 'mean', 'var', 'epsilon' and 'clip', got "
                         f"{sorted(d) if isinstance(d, dict) else type(d).__name__}")
    try:
        mean, var = np.asarray(d["mean"], dtype=np.float64), np.asarray(d["var"], dtype=np.float64)
        eps, clip = float(d["epsilon"]), float(d["clip"])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{label} holds a non-numeric entry ({exc})") from None
    if mean.ndim != 1 or mean.shape != var.shape or not mean.size:
        raise ValueError(f"{label}: 'mean' and 'var' must be vectors of one length, got shapes {mean.shape} and "
                         f"{var.shape}")
    if not (np.isfinite(mean).all() and np.isfinite(var).all() and (var >= 0).all() and eps > 0 and clip > 0):
        raise ValueError(f"{label} holds a non-finite or negative statistic")
    return {"mean": mean, "var": var, "epsilon": eps, "clip": clip}


_POLICY_FAMILY = {"sac": "sac", "td3": "td3", "ddpg": "td3", "ppo": "common", "a2c": "common", "tqc": "tqc",
                  "recurrentppo": "common.recurrent"}
"""Algorithm -> the package of its policy class in a saved zip (``stable_baselines3.<family>.policies``,
``sb3_contrib.common.recurrent.policies``): DDPG saves TD3's policy, PPO and A2C the common ActorCriticPolicy,
so those pairs are told apart only by SB3."""


def check_model_zip(zip_path: str | Path, algo: str | None = None, name: str = "'zip_path'") -> Path:
    """``zip_path`` as a Path if it is a model zip saved by Stable-Baselines3 (of ``algo`` when given), else
    ValueError naming ``name`` (and 'algo').

    The path is used as given (SB3's ``load`` would also try ``<path>.zip``); the zip must hold SB3's
    ``data`` record with a policy class, whose package must be that of ``algo``'s policies
    (a SAC zip is refused for ``algo = "ppo"``, not half-loaded).
    """
    import zipfile

    path = Path(zip_path)
    label = f"{name} = {str(path)!r}" if name else repr(str(path))
    if not path.is_file():
        raise ValueError(f"{label} is not a file")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{label} is not a zip file (a model saved by Stable-Baselines3 is one)")
    try:
        with zipfile.ZipFile(path) as zf:
            data = json.loads(zf.read("data")) if "data" in zf.namelist() else None
    except (zipfile.BadZipFile, OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{label} cannot be read as a Stable-Baselines3 model ({exc})") from None
    module = data.get("policy_class", {}).get("__module__") if isinstance(data, dict) else None
    if not isinstance(module, str):
        raise ValueError(f"{label} is not a model saved by Stable-Baselines3 (no 'data' record with a policy class)")
    if algo is not None:
        if algo not in ALGOS:
            raise ValueError(f"'algo' must be one of {ALGOS}, got {algo!r}")
        family = ".".join(module.split(".")[1:-1]) if module.count(".") >= 2 else module
        if family != _POLICY_FAMILY[algo]:
            saved = [a for a, f in _POLICY_FAMILY.items() if f == family]
            raise ValueError(f"{label} holds a {module} policy ({' or '.join(saved) or 'unknown algorithm'}), "
                             f"not one of 'algo' = {algo!r}")
    return path


def load_model(algo: str, zip_path: Path, obs_norm_path: Path | None = None, residual: dict | None = None,
               frame_stack: int | None = None, normalize: bool | None = None):
    """Load an SB3 model zip (CPU) and its optional observation normalisation (``obs_norm.json``, or the
    ``vecnormalize.pkl`` of an SB3 or RL-Zoo run); ``frame_stack``: the k of a model trained on k stacked
    observations (:class:`PretrainedAgent`; ValueError naming it unless it divides the model's input).

    The zip is checked first (:func:`check_model_zip`: it exists as given, is SB3's, of ``algo``), and the
    normalisation against what the run recorded: ``normalize`` True (False) with the file missing (present), or a
    file whose length is not the model's observation width, raises ValueError naming the file.
    With ``residual = {"base": name, "scale": s}`` the policy is wrapped in
    :class:`agents.residual.ResidualAgent` (bind it to an env before use).
    """
    cls = algo_class(algo)
    model = cls.load(str(check_model_zip(zip_path, algo)), device="cpu")
    norm = load_obs_norm(obs_norm_path) if obs_norm_path else None
    if normalize and norm is None:
        raise ValueError(f"the model {str(zip_path)!r} was trained on normalised observations (normalize: true) but "
                         f"its normalisation {str(obs_norm_path)!r} is missing: without it the policy sees raw "
                         "observations and scores far lower; copy it from the run folder")
    if normalize is False and norm is not None:
        raise ValueError(f"the model {str(zip_path)!r} was trained without observation normalisation (normalize: "
                         f"false), but {str(obs_norm_path)!r} exists: a file of another run, remove it")
    if norm is not None:
        width = int(np.prod(model.observation_space.shape)) // (frame_stack or 1)
        if norm["mean"].size != width:
            raise ValueError(f"the observation normalisation {str(obs_norm_path)!r} has {norm['mean'].size} "
                             f"entries, the model's observations {width}: a file of another run")
    agent = PretrainedAgent(model, norm, frame_stack)
    if residual:
        from .residual import ResidualAgent

        return ResidualAgent(agent, **residual)
    return agent


def load_pretrained(algo: str, env_id: str) -> PretrainedAgent:
    """The shipped agent for ``algo`` on ``env_id``; ValueError naming both if there is none."""
    path = pretrained_path(algo, env_id)
    if not path.exists():
        raise ValueError(
            f"no pretrained model for 'algo' = {algo!r} on 'env_id' = {env_id!r}; available: {available()}"
        )
    require_extra("train", f"the pretrained {algo!r} agents")
    meta_path = path.with_suffix(".yml")
    meta = {}
    if meta_path.exists():
        import yaml

        meta = yaml.safe_load(meta_path.read_text()) or {}
    config = meta.get("config") or {}
    return load_model(meta.get("algo", algo.partition("+")[0]), path, path.with_suffix(".obs_norm.json"),
                      residual=meta.get("residual"), frame_stack=config.get("frame_stack"),
                      normalize=config.get("normalize"))
