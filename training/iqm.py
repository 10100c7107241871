"""The interquartile mean of S across training seeds with rliable's stratified-bootstrap 95 % intervals,
and rliable's figure of them (the ``tune`` extra), for the tables of :mod:`training.benchmark`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fracdamp_env.util.extras import require_extra

IQM_REPS = 50_000
"""Bootstrap replications of the IQM intervals (rliable's default), drawn with numpy's generator seeded with 0."""


def iqm_intervals(scores: dict[str, np.ndarray], reps: int = IQM_REPS) -> dict[str, tuple[float, float, float]]:
    """IQM and its 95 % stratified-bootstrap interval per algorithm, from ``rliable`` (the ``tune`` extra).

    ``scores[algo]`` is a (runs, tasks) matrix, here (training seeds, evaluation episodes) of
    per-episode S: the IQM is taken over all its entries, and the bootstrap resamples the runs
    within each task (rliable's stratified bootstrap), ``reps`` times from numpy's generator seeded
    with 0 (the same intervals for the same scores; the global generator's state is restored).
    Returns {algo: (IQM, low, high)}.
    """
    require_extra("tune", "the IQM intervals of training.benchmark (rliable)")
    import warnings

    from rliable import library as rly
    from rliable import metrics

    out: dict[str, tuple[float, float, float]] = {}
    for algo, m in scores.items():
        m = np.asarray(m, dtype=float)
        if m.ndim != 2 or m.size == 0 or not np.all(np.isfinite(m)):
            raise ValueError(f"'scores' of {algo!r} must be a finite (runs, tasks) matrix, got shape {m.shape}")
        # rliable 1.2's StratifiedBootstrap draws its indices from numpy's global generator (its random_state
        # reaches arch only), so that one is seeded here, and put back as it was afterwards.
        state = np.random.get_state()
        try:
            np.random.seed(0)
            with warnings.catch_warnings():  # arch: "random_state is deprecated" (rliable passes one)
                warnings.simplefilter("ignore", FutureWarning)
                point, ci = rly.get_interval_estimates({algo: m}, lambda x: np.array([metrics.aggregate_iqm(x)]),
                                                       reps=int(reps), random_state=np.random.RandomState(0))
        finally:
            np.random.set_state(state)
        out[algo] = (float(point[algo][0]), float(ci[algo][0, 0]), float(ci[algo][1, 0]))
    return out


def plot_iqm(out: Path, env_id: str, iqm: dict[str, tuple[float, float, float]], n_seeds: int, episodes: int) -> None:
    """rliable's interval plot of the IQM of S per algorithm (``<out>/<env_id>_iqm.png``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import plot_utils

    algos = list(iqm)
    point = {a: np.array([iqm[a][0]]) for a in algos}
    interval = {a: np.array([[iqm[a][1]], [iqm[a][2]]]) for a in algos}
    fig, _ = plot_utils.plot_interval_estimates(point, interval, metric_names=[f"IQM of S, {env_id}"],
                                                algorithms=algos, xlabel=f"S ({n_seeds} seeds × {episodes} episodes)",
                                                subfigure_width=7.0, row_height=0.9, xlabel_y_coordinate=-0.25,
                                                max_ticks=4)
    fig.savefig(out / f"{env_id}_iqm.png", dpi=90, bbox_inches="tight")
    plt.close(fig)
