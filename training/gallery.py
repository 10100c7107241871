"""The manual's task pages: each registered task moving, left alone beside its best controller.

    python -m training.gallery [--env ID ...] [--out docs/gallery] [--every 2]

For every id: evaluation episode 0 (``reset(seed=0)``) played by the passive controller and by the best
causal controller of the id's benchmark table (``docs/benchmark/<id>.csv``: the highest mean S, the clairvoyant
optimum left out), rendered with ``render_mode="rgb_array"`` (Gymnasium's ``RenderCollection``), the two films
stacked (passive above) into ``<out>/<id>.gif`` at the env's decision rate, and ``<out>/<id>.md``, the task's
page. Needs the ``train`` extra (matplotlib's Pillow writes the GIF; pygame draws the frames).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Any

import numpy as np

from fracdamp_env.util.extras import require_extra

BENCHMARK_DIR = Path(__file__).resolve().parents[1] / "docs" / "benchmark"
"""Where the benchmark tables that name each id's best controller are read."""

SEED = 0
"""The episode shown: evaluation episode 0 of every table."""


def best_controller(env_id: str, tables: Path = BENCHMARK_DIR) -> tuple[str, float]:
    """The controller with the highest mean S in ``<tables>/<env_id>.csv`` (the optimum left out), with that S."""
    path = Path(tables) / f"{env_id}.csv"
    if not path.exists():
        raise ValueError(f"'env_id' = {env_id!r} has no benchmark table {path}")
    with open(path, newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["algo"] not in ("optimal", "passive") and "+" not in r["algo"]]
    best = max(rows, key=lambda r: float(r["S_mean"]))
    return best["algo"], float(best["S_mean"])


def film(env_id: str, controller: str) -> tuple[list[np.ndarray], Any]:
    """The rgb frames (H, W, 3) of episode :data:`SEED` of ``env_id`` under ``controller`` (a
    :func:`agents.make_controller` name), from the reset's frame on, and the episode's record."""
    import gymnasium as gym
    from gymnasium.wrappers import RenderCollection

    from agents import make_controller

    from .evaluate import rollout

    env = RenderCollection(gym.make(env_id, render_mode="rgb_array"))
    try:
        ctrl = make_controller(controller, env)
        rec = rollout(env, controller, ctrl, 0, SEED)
        return list(env.render()), rec
    finally:
        env.close()


def write_gif(path: Path, top: list[np.ndarray], bottom: list[np.ndarray], fps: float, every: int) -> Path:
    """The two films stacked (``top`` above ``bottom``), every ``every``-th frame at ``fps / every`` frames per
    second, as a looping GIF at ``path`` (a shorter film holds its last frame)."""
    require_extra("plots", "writing the gallery's GIFs")
    from PIL import Image

    n = max(len(top), len(bottom))
    frames = []
    for k in range(0, n, every):
        a, b = top[min(k, len(top) - 1)], bottom[min(k, len(bottom) - 1)]
        frames.append(Image.fromarray(np.concatenate([a, b], axis=0)).convert("P", palette=Image.Palette.ADAPTIVE))
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(round(1000 * every / fps)), loop=0,
                   optimize=True)
    return path


def page(env_id: str, best: str, s_best: float, passive: Any, controlled: Any) -> str:
    """The markdown of one task's page: the GIF, what it shows, the two episodes' costs and the command."""
    return (f"# {env_id}\n\n"
            f"![{env_id}: passive above, {best} below]({env_id}.gif)\n\n"
            f"Evaluation episode 0 (`reset(seed={SEED})`), rendered with `render_mode=\"rgb_array\"`: above, the "
            f"passive damper alone; below, `{best}`, the best causal controller of the "
            f"[benchmark table](../benchmark/{env_id}.md) (mean S = {s_best:.3f} over its 20 evaluation "
            "episodes). The damper's colour is its order q (blue 0, red 1), the arrow the control force.\n\n"
            "| controller | episode cost J | peak abs(x) [m] |\n|---|---|---|\n"
            f"| passive | {passive.cost:.4f} | {passive.metrics['peak_x']:.3f} |\n"
            f"| {best} | {controlled.cost:.4f} | {controlled.metrics['peak_x']:.3f} |\n\n"
            "Made by:\n\n```bash\n"
            f"python -m training.gallery --env {env_id}\n```\n")


def gallery(env_ids: list[str], out: str | Path = "docs/gallery", every: int = 2) -> list[Path]:
    """Each id's GIF and page into ``out`` (see the module docstring); returns the pages written."""
    import gymnasium as gym

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pages = []
    for env_id in env_ids:
        best, s_best = best_controller(env_id)
        top, passive = film(env_id, "passive")
        bottom, controlled = film(env_id, best)
        dt = gym.spec(env_id).kwargs.get("dt", 0.01)
        write_gif(out / f"{env_id}.gif", top, bottom, fps=1.0 / dt, every=every)
        path = out / f"{env_id}.md"
        path.write_text(page(env_id, best, s_best, passive, controlled))
        pages.append(path)
        print(f"{env_id}: passive J = {passive.cost:.4f}, {best} J = {controlled.cost:.4f} -> {path}", flush=True)
    return pages


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point (see the module docstring)."""
    from fracdamp_env.envs import ENV_IDS

    from .cli import env_id, existing_dir_or_new, positive_int

    ap = argparse.ArgumentParser(prog="python -m training.gallery", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", nargs="+", type=env_id, default=list(ENV_IDS))
    ap.add_argument("--out", type=existing_dir_or_new, default=Path("docs/gallery"))
    ap.add_argument("--every", type=positive_int, default=2, help="keep every N-th frame")
    a = ap.parse_args(argv)
    gallery(a.env, a.out, a.every)


if __name__ == "__main__":
    main()
