"""Policies trained by analytic policy gradients (``python -m training.train --algo apg``): the torch policy and
its loadable agent (needs torch).

:class:`APGPolicy` maps the default observation (x, v, q) (m, m/s, -), and optionally the sine and cosine of
the episode clock at given angular frequencies, to a normalised action a in [-1, 1] (tanh output); float64.
:class:`APGAgent` wraps one with SB3's ``predict(observation, state, episode_start, deterministic)``: the
evaluation harness runs it as it runs the other agents. With clock features the agent's ``state`` is the
step count of each episode (SB3's recurrent convention: pass the returned state back, ``episode_start``
resets it), so it needs every step of an episode in order; without them it is a plain feedback law.

A model is a ``.pt`` file holding only tensors and plain data (``torch.load(weights_only=True)``): the
weights, the architecture, the observation shift and scale and the clock frequencies; the shipped ones are
``agents/pretrained/apg_<env_id>.pt`` beside a ``.yml`` with their training configuration and evaluation score.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fracdamp_env.util.extras import require_extra

from .base import check_observation
from .pretrained import PRETRAINED_DIR

require_extra("train", "the APG agents (torch)")
import torch  # noqa: E402  (after the check, which names the extra if torch is missing)
from torch import nn  # noqa: E402

ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU}
"""Hidden-layer activations by name."""
OBS_DIM = 3
"""The default observation (x, v, q)."""


def check_arch(net_arch: object, activation: object, clock_frequencies: object) -> tuple[list[int], str, list[float]]:
    """(net_arch, activation, clock_frequencies) of an APG policy, checked: ValueError naming the argument for
    widths that are not ints >= 1, an activation not in :data:`ACTIVATIONS` or frequencies that are not
    finite and positive."""
    if not isinstance(net_arch, (list, tuple)) or not all(
            isinstance(w, int) and not isinstance(w, bool) and w >= 1 for w in net_arch):
        raise ValueError(f"'net_arch' must be a list of layer widths >= 1, got {net_arch!r}")
    if activation not in ACTIVATIONS:
        raise ValueError(f"'activation' must be one of {sorted(ACTIVATIONS)}, got {activation!r}")
    if not isinstance(clock_frequencies, (list, tuple)) or not all(
            isinstance(w, (int, float)) and not isinstance(w, bool) and np.isfinite(w) and w > 0
            for w in clock_frequencies):
        raise ValueError(f"'clock_frequencies' must be a list of finite angular frequencies > 0 (rad/s), "
                         f"got {clock_frequencies!r}")
    return [int(w) for w in net_arch], str(activation), [float(w) for w in clock_frequencies]


class APGPolicy(nn.Module):
    """a = tanh(MLP(features)) in [-1, 1], float64.

    features = ((x, v, q) - obs_shift) / obs_scale, then sin(w t) and cos(w t) for each w of
    ``clock_frequencies`` (rad/s; t the episode time in s, given to :meth:`forward`).

    Args:
        net_arch: hidden layer widths.
        activation: hidden activation name (:data:`ACTIVATIONS`).
        clock_frequencies: angular frequencies (rad/s) of the clock features (empty: none).
        obs_shift, obs_scale: (3,) shift and positive scale of the observation (its units).
    """

    def __init__(self, net_arch: list[int] = (32, 32), activation: str = "tanh",
                 clock_frequencies: list[float] = (), obs_shift: Any = (0.0, 0.0, 0.0),
                 obs_scale: Any = (1.0, 1.0, 1.0)) -> None:
        super().__init__()
        net_arch, activation, clock_frequencies = check_arch(list(net_arch), activation, list(clock_frequencies))
        shift = torch.as_tensor(np.asarray(obs_shift, dtype=np.float64))
        scale = torch.as_tensor(np.asarray(obs_scale, dtype=np.float64))
        if shift.shape != (OBS_DIM,) or scale.shape != (OBS_DIM,):
            raise ValueError(f"'obs_shift' and 'obs_scale' must have shape ({OBS_DIM},), got {tuple(shift.shape)} "
                             f"and {tuple(scale.shape)}")
        if not (torch.all(torch.isfinite(shift)) and torch.all(torch.isfinite(scale)) and torch.all(scale > 0)):
            raise ValueError(f"'obs_scale' must be finite and > 0 and 'obs_shift' finite, got {scale.tolist()} "
                             f"and {shift.tolist()}")
        self.net_arch, self.activation, self.clock_frequencies = net_arch, activation, clock_frequencies
        self.register_buffer("obs_shift", shift)
        self.register_buffer("obs_scale", scale)
        self.register_buffer("omega", torch.tensor(clock_frequencies, dtype=torch.float64))
        layers: list[nn.Module] = []
        width = OBS_DIM + 2 * len(clock_frequencies)
        for w in net_arch:
            layers += [nn.Linear(width, w), ACTIVATIONS[activation]()]
            width = w
        layers.append(nn.Linear(width, 1))
        self.net = nn.Sequential(*layers).double()

    @property
    def uses_clock(self) -> bool:
        """True when the policy reads the episode time (clock features)."""
        return bool(self.clock_frequencies)

    def forward(self, obs: torch.Tensor, t: torch.Tensor | float | None = None) -> torch.Tensor:
        """Actions (n, 1) in [-1, 1] for observations (n, 3) at episode times ``t`` (s; a scalar or (n,);
        needed only with clock features)."""
        z = (obs.to(torch.float64) - self.obs_shift) / self.obs_scale
        if self.uses_clock:
            if t is None:
                raise ValueError("'t' (the episode time, s) is needed: the policy has clock features")
            tt = torch.as_tensor(t, dtype=torch.float64).reshape(-1, 1).expand(z.shape[0], 1)
            phase = tt * self.omega
            z = torch.cat([z, torch.sin(phase), torch.cos(phase)], dim=1)
        return torch.tanh(self.net(z))

    def spec(self) -> dict[str, Any]:
        """The constructor arguments, as plain data."""
        return {"net_arch": list(self.net_arch), "activation": self.activation,
                "clock_frequencies": list(self.clock_frequencies), "obs_shift": self.obs_shift.tolist(),
                "obs_scale": self.obs_scale.tolist()}


def save_policy(policy: APGPolicy, path: str | Path, dt: float) -> Path:
    """Write ``policy`` (its :meth:`APGPolicy.spec`, weights and the control interval ``dt`` in s) to ``path``."""
    path = Path(path)
    torch.save({"format": "apg-1", "spec": policy.spec(), "dt": float(dt),
                "state_dict": {k: v.detach().clone() for k, v in policy.state_dict().items()}}, path)
    return path


def load_policy(path: str | Path) -> tuple[APGPolicy, float]:
    """(the policy, its control interval dt in s) saved by :func:`save_policy`; ValueError naming 'path'
    if it is not such a file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"'path' = {str(path)!r} is not a file")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001  (any unreadable file)
        raise ValueError(f"'path' = {str(path)!r} cannot be read as an APG policy ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != "apg-1":
        raise ValueError(f"'path' = {str(path)!r} is not an APG policy saved by agents.apg.save_policy")
    policy = APGPolicy(**data["spec"])
    policy.load_state_dict(data["state_dict"])
    policy.eval()
    return policy, float(data["dt"])


class APGAgent:
    """An :class:`APGPolicy` with SB3's ``predict``; ``dt`` (s) the control interval of its clock.

    ``predict`` takes one observation (3,) or a batch (n, 3) and returns float32 actions (1,) or (n, 1)
    and the state: None without clock features, else the per-episode step counts (n,) after this step
    (None or ``episode_start`` true starts an episode at t = 0).
    """

    def __init__(self, policy: APGPolicy, dt: float) -> None:
        if not isinstance(policy, APGPolicy):
            raise TypeError(f"'policy' must be an APGPolicy, got {type(policy).__name__}")
        if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
            raise ValueError(f"'dt' must be a finite number > 0 (s), got {dt!r}")
        self.policy = policy.eval()
        self.dt = float(dt)

    def reset(self) -> None:
        """Nothing to forget: the clock travels in ``predict``'s state."""

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """SB3-compatible action(s) in [-1, 1] and state (module docstring); ``deterministic`` is ignored
        (the policy is deterministic). ValueError / TypeError naming 'observation' or 'state'."""
        obs = check_observation(observation, (OBS_DIM,))
        batch = obs.reshape(-1, OBS_DIM)
        n = batch.shape[0]
        steps = None
        if self.policy.uses_clock:
            steps = np.zeros(n, dtype=np.int64) if state is None else np.asarray(state, dtype=np.int64).reshape(-1)
            if steps.shape != (n,):
                raise ValueError(f"'state' must be the step counts of the {n} episodes, got {state!r}")
            if episode_start is not None:
                start = np.asarray(episode_start, dtype=bool).reshape(-1)
                steps = np.where(np.broadcast_to(start, (n,)), 0, steps)
        with torch.no_grad():
            t = None if steps is None else torch.from_numpy(steps * self.dt)
            a = self.policy(torch.from_numpy(batch), t).numpy()
        a = np.clip(a, -1.0, 1.0).astype(np.float32)
        return (a.reshape(1) if obs.ndim == 1 else a), (None if steps is None else steps + 1)


def apg_path(env_id: str) -> Path:
    """The shipped APG policy of ``env_id`` (it may not exist)."""
    return PRETRAINED_DIR / f"apg_{env_id}.pt"


def load_apg(path: str | Path) -> APGAgent:
    """The :class:`APGAgent` of a policy file written by :func:`save_policy` (e.g. a run's ``model.pt``)."""
    policy, dt = load_policy(path)
    return APGAgent(policy, dt)


def load_pretrained_apg(env_id: str) -> APGAgent:
    """The shipped APG agent of ``env_id``; ValueError naming it when there is none."""
    path = apg_path(env_id)
    if not path.exists():
        shipped = sorted(p.stem.removeprefix("apg_") for p in PRETRAINED_DIR.glob("apg_*.pt"))
        raise ValueError(f"no pretrained APG policy for 'env_id' = {env_id!r}; shipped for: {shipped}")
    return load_apg(path)
