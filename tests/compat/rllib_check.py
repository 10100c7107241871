"""Run by tests/compat/test_rllib.py with the compatibility environment's interpreter (RLlib pins gymnasium 1.2.2):
RLlib's PPO on a Ray cluster at ``--address``, with 2 env runners, once on the single env (Gymnasium's
SyncVectorEnv of one env per runner) and once on the native vector env (``gym_env_vectorize_mode=
"vector_entry_point"``, 4 plants per runner, short episodes that end at staggered steps, terminations included).

After 3 training iterations each env runner samples again; every complete episode it returns is replayed in a single
env started at the episode's exact start (read from the plant in RLlib's ``on_episode_start`` callback) under the
episode's actions: observations, rewards and the episode's end must match, so no transition is fake (an ignored
autoreset step) and every return is the env's. A third run puts the native vector env in SAME_STEP, which RLlib
does not expect: there the replay must find wrong episodes, so the check can fail. Prints one JSON line."""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np
import ray
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.callbacks.callbacks import RLlibCallback

import fracdamp_env  # noqa: F401  (the replay below makes the ids by name in this process)

SHORT = {"guide_length": 0.3, "x0_range": (-0.28, 0.28), "v0_range": (-0.8, 0.8), "max_episode_steps": 40}
"""Episodes of at most 40 steps from starts near the guide's end: truncations and terminations at staggered steps."""


def _plant(env, env_index: int):
    """The plant (the single env's or the native vector env's) and the row of env ``env_index`` in its solver."""
    base = env.unwrapped
    if hasattr(base, "envs"):  # SyncVectorEnv of single envs
        return base.envs[env_index].unwrapped, 0
    return base, env_index


class RecordStart(RLlibCallback):
    """Keeps each episode's exact start (x0, v0) in its ``custom_data``, read from the plant right after the reset."""

    def on_episode_start(self, *, episode, env_runner=None, metrics_logger=None, env=None, env_index=0, rl_module=None,
                         **kwargs):
        plant, row = _plant(env, env_index)
        episode.custom_data["start"] = (float(plant.solver.x[row]), float(plant.solver.v[row]))


def _episodes(runner) -> list[dict]:
    """One env runner's episodes of a fresh sample (``force_reset``: every episode starts in it, none is the tail of an
    earlier sample's) as plain arrays: complete ones only, with their recorded start."""
    out = []
    for ep in runner.sample(num_timesteps=400, explore=True, random_actions=False, force_reset=True):
        if not ep.is_done or "start" not in ep.custom_data:
            continue
        out.append({"start": ep.custom_data["start"], "obs": np.asarray(ep.get_observations()),
                    "actions": np.asarray(ep.get_actions()), "rewards": np.asarray(ep.get_rewards()),
                    "terminated": bool(ep.is_terminated), "truncated": bool(ep.is_truncated),
                    "return": float(ep.get_return())})
    return out


def _replay(env_id: str, kwargs: dict, ep: dict) -> dict:
    """The episode replayed in a single env from its start under its actions (clipped to [-1, 1] as RLlib sends
    them): the largest observation and reward differences and whether it ended at the same step in the same way."""
    env = gym.make(env_id, **kwargs)
    x0, v0 = ep["start"]
    obs, _ = env.reset(options={"x0": x0, "v0": v0})
    obs_err = [float(np.max(np.abs(obs - ep["obs"][0])))]
    rew_err, ended, rewards = [], None, []
    for k, a in enumerate(ep["actions"]):
        obs, r, term, trunc, _ = env.step(np.clip(np.asarray(a, np.float32).reshape(1), -1.0, 1.0))
        obs_err.append(float(np.max(np.abs(obs - ep["obs"][k + 1]))))
        rew_err.append(abs(r - float(ep["rewards"][k])))
        rewards.append(r)
        if term or trunc:
            ended = (k + 1, bool(term), bool(trunc))
            break
    return {"obs_err": max(obs_err), "reward_err": max(rew_err),
            "same_end": ended == (len(ep["actions"]), ep["terminated"], ep["truncated"] and not ep["terminated"]),
            "return_err": abs(sum(rewards) - ep["return"])}


def run(label: str, env_id: str, env_config: dict, mode: str, num_envs: int) -> dict:
    """PPO for 3 iterations of 800 steps on ``env_id``, then the replay check of each runner's new episodes."""
    config = (PPOConfig()
              .environment(f"fracdamp_env:{env_id}", env_config=env_config)
              .env_runners(num_env_runners=2, num_envs_per_env_runner=num_envs, gym_env_vectorize_mode=mode,
                           num_cpus_per_env_runner=0.5)
              .learners(num_learners=0)
              .training(train_batch_size_per_learner=800, minibatch_size=200, num_epochs=2)
              .callbacks(RecordStart)
              .debugging(seed=0))
    algo = config.build_algo()
    try:
        results = [algo.train() for _ in range(3)]
        per_runner = algo.env_runner_group.foreach_env_runner(_episodes, local_env_runner=False)
        runner_types = algo.env_runner_group.foreach_env_runner(lambda r: type(r.env.unwrapped).__name__,
                                                                local_env_runner=False)
    finally:
        algo.stop()
    episodes = [ep for eps in per_runner for ep in eps]
    replays = [_replay(env_id, {k: v for k, v in env_config.items() if k != "autoreset_mode"}, ep) for ep in episodes]
    last = results[-1]
    return {"label": label, "env_id": env_id, "mode": mode, "num_envs": num_envs, "runners": len(per_runner),
            "runner_envs": runner_types,
            "iterations": len(results),
            "steps_sampled": int(last["num_env_steps_sampled_lifetime"]),
            "return_mean": float(last["env_runners"]["episode_return_mean"]),
            "episodes": len(episodes), "terminated": sum(ep["terminated"] for ep in episodes),
            "lengths": sorted({len(ep["actions"]) for ep in episodes}),
            "max_obs_err": max((r["obs_err"] for r in replays), default=None),
            "max_reward_err": max((r["reward_err"] for r in replays), default=None),
            "max_return_err": max((r["return_err"] for r in replays), default=None),
            "all_same_end": all(r["same_end"] for r in replays)}


def main() -> None:
    """Join the cluster at ``--address``, run both checks and print their results as one JSON line."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--address", required=True)
    args = parser.parse_args()
    ray.init(address=args.address, log_to_driver=False)
    try:
        out = [run("single", "FracVarOrderOscillator-v0", {}, "sync", 1),
               run("vector", "FracVarOrderPrecision-v0", SHORT, "vector_entry_point", 4),
               # the control: RLlib assumes NEXT_STEP, so under SAME_STEP the replay must find the episodes wrong
               run("vector-same-step", "FracVarOrderPrecision-v0", {**SHORT, "autoreset_mode": "same_step"},
                   "vector_entry_point", 4)]
    finally:
        ray.shutdown()
    print("RLLIB_RESULT " + json.dumps({"ray": ray.__version__, "gymnasium": gym.__version__, "runs": out}))


if __name__ == "__main__":
    main()
