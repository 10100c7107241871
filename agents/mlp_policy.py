"""A small deterministic MLP policy, numpy only at inference: the offline baselines and the distilled MPC.

:mod:`training.offline` trains them (behaviour cloning, TD3+BC, the MPC distilled by DAgger); the shipped
distilled MPC of an id is ``agents/pretrained/mpc-distilled_<env_id>.npz`` (``make_controller("mpc-distilled",
env)``). The file holds the layers' weights and the observation normalisation; its ``.json`` the training record.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .pretrained import PRETRAINED_DIR


def distilled_path(env_id: str) -> Path:
    """Where the distilled MPC of ``env_id`` is shipped: ``agents/pretrained/mpc-distilled_<env_id>.npz``."""
    return PRETRAINED_DIR / f"mpc-distilled_{env_id}.npz"


class MLPPolicy:
    """A deterministic MLP policy a = tanh(W_L ... relu(W_1 (obs - mean) / std + b_1) ... + b_L), numpy only.

    ``predict`` follows SB3's signature: one observation (d,) gives an action (1,), a batch (n, d) gives (n, 1).
    """

    def __init__(self, weights: list[np.ndarray], biases: list[np.ndarray], mean: np.ndarray, std: np.ndarray,
                 meta: dict[str, Any] | None = None) -> None:
        self.weights = [np.asarray(w, dtype=np.float64) for w in weights]
        self.biases = [np.asarray(b, dtype=np.float64) for b in biases]
        self.mean = np.asarray(mean, dtype=np.float64)
        self.std = np.asarray(std, dtype=np.float64)
        self.meta = dict(meta or {})

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The action(s) of ``obs`` (d,) or (n, d), in [-1, 1]."""
        h = (np.asarray(obs, dtype=np.float64) - self.mean) / self.std
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = h @ w + b
            h = np.tanh(h) if i == last else np.maximum(h, 0.0)
        return h

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3's ``predict``: (action as float32, None)."""
        a = self.act(observation).astype(np.float32)
        return (a.reshape(1) if np.ndim(observation) == 1 else a.reshape(-1, 1)), None

    def save(self, path: str | Path) -> Path:
        """Write the weights and normalisation to ``path`` (.npz, renamed into place) and the metadata beside it
        (``.json``)."""
        path = Path(path)
        tmp = path.with_name(f".{path.stem}.tmp.npz")
        arrays = {"mean": self.mean, "std": self.std, "n_layers": np.array(len(self.weights))}
        arrays.update({f"w{i}": w for i, w in enumerate(self.weights)})
        arrays.update({f"b{i}": b for i, b in enumerate(self.biases)})
        np.savez(tmp, **arrays)
        tmp.replace(path)
        meta = path.with_name(f".{path.stem}.tmp.json")
        meta.write_text(json.dumps(self.meta, indent=1, sort_keys=True, default=str))
        meta.replace(path.with_suffix(".json"))
        return path


def load_mlp_policy(path: str | Path) -> MLPPolicy:
    """The :class:`MLPPolicy` saved at ``path`` (.npz, with its .json); FileNotFoundError naming it, ValueError
    for a file that is not one."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no offline policy at {path}")
    try:
        with np.load(path) as z:
            n = int(z["n_layers"])
            ws = [z[f"w{i}"] for i in range(n)]
            bs = [z[f"b{i}"] for i in range(n)]
            mean, std = z["mean"], z["std"]
    except (KeyError, ValueError, OSError) as e:
        raise ValueError(f"{path} is not an offline policy file ({e})") from None
    meta_path = path.with_suffix(".json")
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    return MLPPolicy(ws, bs, mean, std, meta)
