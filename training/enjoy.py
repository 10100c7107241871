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
    """Roll out the agent for ``episodes`` episodes; returns the episode returns.

    ValueError / TypeError naming the argument, before a window opens, for a count < 1, a seed
    outside [0, 2**32 - 1], an unknown algorithm, or a ``model_path`` that is not an SB3 zip of
    ``algo`` (:func:`agents.pretrained.check_model_zip`).
    """
    import gymnasium as gym
    import numpy as np
    import yaml

    import fracdamp_env  # noqa: F401
    from agents.pretrained import ALGOS, check_model_zip, load_model, load_pretrained

    from .hyperparameters import count, seed_arg

    episodes = count("episodes", episodes)
    seed = seed_arg("seed", seed)
    if algo not in ALGOS:
        raise ValueError(f"'algo' must be one of {ALGOS}, got {algo!r}")
    if model_path is not None:
        check_model_zip(model_path, algo, "'model_path'")
    if model_path is None:
        agent = load_pretrained(algo, env_id)
    else:  # a run folder of training.train (a config.yml beside): complete, and its config says how the policy saw
        cfg = Path(model_path).with_name("config.yml")  # its observations (normalised, stacked)
        conf = {}
        if cfg.exists():
            from .run_folder import check_complete

            check_complete(Path(model_path).parent)
            conf = yaml.safe_load(cfg.read_text()) or {}
        agent = load_model(algo, Path(model_path), Path(model_path).with_name("obs_norm.json"),
                           frame_stack=conf.get("frame_stack"), normalize=conf.get("normalize"))
    env = gym.make(env_id, render_mode="rgb_array" if video_dir else "human")
    if video_dir:
        env = gym.wrappers.RecordVideo(env, video_dir, episode_trigger=lambda i: True, name_prefix=f"{algo}-{env_id}")
    returns = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        done, total = False, 0.0
        state, start = None, np.array([True])  # (a recurrent policy's LSTM state, carried through the episode)
        if hasattr(agent, "reset"):
            agent.reset()
        while not done:
            action, state = agent.predict(obs, state=state, episode_start=start, deterministic=True)
            start = np.array([False])
            obs, r, term, trunc, _ = env.step(action)
            total += float(r)
            done = term or trunc
        returns.append(total)
        print(f"episode {ep}: return {total:.5f}")
    env.close()
    return returns


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    from agents.pretrained import ALGOS, check_model_zip, pretrained_path

    from .cli import env_id, model_zip, positive_int, preflight, seed_int

    ap = argparse.ArgumentParser(prog="python -m training.enjoy", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--algo", default="sac", choices=ALGOS)
    ap.add_argument("--env", default="FracVarOrderOscillator-v0", type=env_id)
    ap.add_argument("--episodes", type=positive_int, default=1)
    ap.add_argument("--seed", type=seed_int, default=0)
    ap.add_argument("--video-dir", default=None)
    ap.add_argument("--model", default=None, type=model_zip,
                    help="a model.zip from training.train instead of the shipped one")
    a = ap.parse_args(argv)
    if a.model is not None:
        preflight(ap, "--model", check_model_zip, a.model, a.algo, "")
    elif not pretrained_path(a.algo, a.env).exists():
        ap.error(f"argument --algo: no shipped {a.algo} model for --env {a.env}; give one with --model")
    run(a.algo, a.env, episodes=a.episodes, seed=a.seed, video_dir=a.video_dir, model_path=a.model)


if __name__ == "__main__":
    main()
