"""Run by tests/compat/test_wheel.py in a virtual environment where the wheel is installed (not the checkout):
make, reset and step the flagship, load the shipped SAC agent and score it on its 20 recorded evaluation episodes.
Prints one JSON line: where each package was imported from, the step's reward, the agent's mean return and the
one its yml records."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import yaml

import agents
import fracdamp_env
import training
from agents.pretrained import PRETRAINED_DIR, load_pretrained
from training.evaluate import evaluate
from training.references import stored_optimal_costs

ENV = "FracVarOrderOscillator-v0"
env = gym.make(ENV)
obs, _ = env.reset(seed=0)
_, reward, *_ = env.step(np.zeros(1, np.float32))
meta = yaml.safe_load((PRETRAINED_DIR / f"sac_{ENV}.yml").read_text())
ev, kw = meta["evaluation"], meta["env_kwargs"]
res = evaluate(ENV, [("sac", load_pretrained("sac", ENV))], n_episodes=ev["episodes"], seed=ev["seed"], out_dir=None,
               env_kwargs=kw, plot=False, progress=False, verbose=False,
               optimal_costs=stored_optimal_costs(ENV, ev["seed"], ev["episodes"], kw))
row = next(r for r in res.summary if r["controller"] == "sac")
print(json.dumps({"files": [m.__file__ for m in (fracdamp_env, agents, training)], "reward": float(reward),
                  "return_mean": row["return_mean"], "recorded": ev["mean_return"], "S": row["S_mean"],
                  "recorded_S": ev["S"], "gymnasium": gym.__version__, "numpy": np.__version__}))
