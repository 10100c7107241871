"""Watch, or record a video of, a pretrained (or freshly trained) agent.

    python -m training.enjoy --algo sac --env FracVarOrderOscillator-v0 [--episodes 1]
        [--video-dir videos] [--model runs/models/sac_FracVarOrderOscillator-v0_s0/model.zip] [--seed 0]

Without ``--video-dir`` it opens a pygame window (render_mode="human"); with it, it
records ``rgb_array`` frames through ``gymnasium.wrappers.RecordVideo`` (needs moviepy).
Prints the return and the episode cost of each episode.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def run(algo: str, env_id: str, *, episodes: int = 1, seed: int = 0, video_dir: str | None = None,
        model_path: str | None = None) -> list[float]:
    """Roll out the agent for ``episodes`` episodes; returns the episode returns."""
    import gymnasium as gym

    import fracdamp_env  # noqa: F401
    from agents.pretrained import load_model, load_pretrained

    if episodes < 1:
        raise ValueError(f"'episodes' must be >= 1, got {episodes!r}")
    agent = load_pretrained(algo, env_id) if model_path is None else load_model(
        algo, Path(model_path), Path(model_path).with_name("obs_norm.json"))
    env = gym.make(env_id, render_mode="rgb_array" if video_dir else "human")
    if video_dir:
        env = gym.wrappers.RecordVideo(env, video_dir, episode_trigger=lambda i: True, name_prefix=f"{algo}-{env_id}")
    returns = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        done, total = False, 0.0
        while not done:
            action, _ = agent.predict(obs, deterministic=True)
            obs, r, term, trunc, _ = env.step(action)
            total += float(r)
            done = term or trunc
        returns.append(total)
        print(f"episode {ep}: return {total:.5f}")
    env.close()
    return returns


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--algo", default="sac")
    ap.add_argument("--env", default="FracVarOrderOscillator-v0")
    ap.add_argument("--episodes", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--video-dir", default=None)
    ap.add_argument("--model", default=None, help="a model.zip from training.train instead of the shipped one")
    a = ap.parse_args(argv)
    run(a.algo, a.env, episodes=a.episodes, seed=a.seed, video_dir=a.video_dir, model_path=a.model)


if __name__ == "__main__":
    main()
