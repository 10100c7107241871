"""The sensors' Gaussian noise: how each observation's noise is drawn (``obs_noise_draw``, :data:`.config.NOISE_DRAWS`).

With ``"shared"`` the noise of x, v and q, the entries every observation mode shows (:data:`SHARED`), comes from
the env's ``np_random`` in every mode, and the full observation's other entries from an episode generator spawned
from ``np_random`` at each reset (:func:`episode_generator`: numpy's ``Generator.spawn``, which draws nothing from
it). So one seed gives the same draws from ``np_random`` in either mode: the same noise on (x, v, q), the same
later episodes, and in the default observation the numbers of ``"per_entry"``. With ``"per_entry"``
(``FracVarOrderSeismic-v0``) every observed entry is drawn from ``np_random`` in turn: the full observation draws
more numbers per step, so its stream, and every later draw, parts from the default observation's after the
first step.
"""

from __future__ import annotations

import numpy as np

SHARED = 3
"""The observed entries of every mode that get noise: x (m), v (m/s) and q, the first three of each observation."""


def episode_generator(rng: np.random.Generator, name: str = "np_random") -> np.random.Generator:
    """The generator of one episode's noise on the full observation's other entries: a child of ``rng``'s seed
    sequence (``Generator.spawn``), made at each reset of a ``"shared"`` noisy env with a full observation. It
    draws nothing from ``rng``, so the default observation, which needs none, sees the same stream.

    Raises ValueError naming ``name`` when ``rng`` cannot spawn (a generator made without a seed sequence)."""
    try:
        return rng.spawn(1)[0]
    except (TypeError, ValueError, AttributeError) as exc:
        raise ValueError(f"{name!r} = {rng!r} cannot spawn the full observation's noise generator ({exc}); "
                         "seed the env with reset(seed=...) or give it a generator made by "
                         "numpy.random.default_rng") from exc


def draw_into(out: np.ndarray, rng: np.random.Generator, episode: np.random.Generator | None, std: float,
              per_entry: bool) -> None:
    """Fill the row ``out`` (one observation's noise, its width the observed solver entries) with N(0, std^2)
    draws: all from ``rng`` with ``per_entry``, else its first :data:`SHARED` from ``rng`` and the rest from
    ``episode`` (:func:`episode_generator`)."""
    dim = out.shape[0]
    if per_entry:
        out[:] = rng.normal(0.0, std, size=dim)
        return
    out[:SHARED] = rng.normal(0.0, std, size=SHARED)
    if dim > SHARED:
        out[SHARED:] = episode.normal(0.0, std, size=dim - SHARED)  # type: ignore[union-attr]
