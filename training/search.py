"""Hyperparameter search: train every configuration of a grid and rank it on validation episodes.

    python -m training.search --algo sac --env FracVarOrderOscillator-v0 --timesteps 20000 \
        --grid "learning_rate=[3e-4, 1e-3]" "gamma=[0.98, 0.99]" "env_kwargs.observation=['default', 'full']" \
        [--seeds 0] [--episodes 10] [--out docs/search]

Each ``--grid`` entry is ``key=LIST`` with a Python literal list of the values to try; a
dotted key reaches into a mapping of the yml (``policy_kwargs.net_arch``,
``env_kwargs.observation``). Every point of the product of the lists is trained from the
``training/hyperparams/<algo>.yml`` entry of the env with those keys overridden
(:func:`training.train.train`, with its training and validation seeds), once per ``--seeds``
entry, and scored on ``--episodes`` search episodes, reset with seeds 20_000, 20_001, ...
(:data:`training.hyperparameters.SEARCH_SEED`): disjoint from training, from the checkpoint
validation (10_000 + seed) and from the evaluation episodes of the tables (0..19), so the
search does not select on the episodes it reports. The score is the mean over those episodes
of S = (J_passive - J) / (J_passive - J_optimal); the passive and optimal costs of the
search episodes are computed once and kept in ``<out>/references_<env>.json``.

The models go to ``--runs-dir`` (``runs/search/<algo>/<hash of the point>/``). Results are
appended, one row per trained run, to ``<out>/search_<algo>_<env>.csv`` (so an
interrupted search keeps what it did and a re-run skips points already there), and the
table of all rows so far, best first, is rewritten to ``search_<algo>_<env>.md`` with the
command lines that produced it.
"""

from __future__ import annotations

import argparse
import ast
import copy
import csv
import hashlib
import itertools
import json
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from .hyperparameters import SEARCH_SEED, load_hyperparams

FIELDS = ("point", "seed", "S_mean", "S_std", "J_mean", "timesteps", "wall_clock_s", "selected_timestep", "params")


def parse_grid(items: list[str]) -> dict[str, list[Any]]:
    """``["key=[v1, v2]", ...]`` -> {key: [v1, v2]}; ValueError naming the entry for anything else."""
    grid: dict[str, list[Any]] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ValueError(f"'--grid' entries must be key=[values], got {item!r}")
        try:
            values = ast.literal_eval(raw)
        except (ValueError, SyntaxError) as exc:
            raise ValueError(f"'--grid' entry {item!r}: the values must be a Python literal list") from exc
        if not isinstance(values, list) or not values:
            raise ValueError(f"'--grid' entry {item!r}: the values must be a non-empty list")
        grid[key] = values
    return grid


def points(grid: dict[str, list[Any]]) -> list[dict[str, Any]]:
    """Every combination of the grid's values, as {key: value} (one point with no keys for an empty grid)."""
    keys = list(grid)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(grid[k] for k in keys))]


def apply_point(hp: dict[str, Any], point: dict[str, Any]) -> dict[str, Any]:
    """A copy of the yml mapping ``hp`` with the point's (dotted) keys set."""
    out = copy.deepcopy(hp)
    for key, value in point.items():
        node = out
        *parents, last = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ValueError(f"'{key}': {p!r} is not a mapping in the hyperparameters")
        node[last] = value
    return out


def point_label(point: dict[str, Any]) -> str:
    """A short, stable text for a grid point (also the key of the results file)."""
    return json.dumps(point, sort_keys=True) if point else "{}"


def reference_costs(env_id: str, env_kwargs: dict, seeds: list[int], cache: Path) -> dict[str, list[float]]:
    """Episode costs J of the passive and optimal controllers on ``seeds`` (cached in ``cache``).

    Neither reads the observation, so ``observation`` and ``obs_noise_std`` are left out of the key.
    """
    env_kwargs = {k: v for k, v in env_kwargs.items() if k not in ("observation", "obs_noise_std")}
    key = hashlib.sha1(json.dumps([env_id, env_kwargs, seeds], sort_keys=True, default=str).encode()).hexdigest()
    data = json.loads(cache.read_text()) if cache.exists() else {}
    if key not in data:
        from .evaluate import evaluate

        res = evaluate(env_id, ["passive", "optimal"], n_episodes=len(seeds), seed=seeds[0], env_kwargs=env_kwargs,
                       out_dir=None, plot=False, progress=False, verbose=False)
        data[key] = {"env_id": env_id, "env_kwargs": env_kwargs, "seeds": seeds,
                     "passive": res.costs("passive").tolist(), "optimal": res.costs("optimal").tolist()}
        cache.write_text(json.dumps(data, indent=1, default=str))
    return data[key]


def score(env_id: str, env_kwargs: dict, agent: Any, seeds: list[int], ref: dict[str, list[float]]) -> dict[str, float]:
    """Mean and std over ``seeds`` of S and J for ``agent`` (anything with SB3's predict)."""
    import gymnasium as gym

    from .evaluate import rollout

    env = gym.make(env_id, **env_kwargs)
    try:
        costs = np.array([rollout(env, "agent", agent, i, s).cost for i, s in enumerate(seeds)])
    finally:
        env.close()
    jp, jo = np.array(ref["passive"]), np.array(ref["optimal"])
    s = (jp - costs) / (jp - jo)
    return {"S_mean": float(s.mean()), "S_std": float(s.std()), "J_mean": float(costs.mean())}


def _read_rows(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _write_markdown(path: Path, algo: str, env_id: str, rows: list[dict[str, Any]], commands: list[str]) -> None:
    by_point: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_point.setdefault(r["point"], []).append(r)
    ranked = sorted(by_point.items(), key=lambda kv: -np.mean([float(r["S_mean"]) for r in kv[1]]))
    lines = [f"**Search: {algo} on {env_id}** — S on the search episodes (seeds {SEARCH_SEED}..., disjoint from "
             "training, checkpoint validation and the evaluation seeds 0..19); one row per grid point, S as mean ± "
             "std over its training seeds of each run's mean over the episodes (the one run's mean for one seed); "
             "best first.", "",
             "| grid point | S | per seed | J | timesteps | wall-clock [s] |", "|---|---|---|---|---|---|"]
    for label, rs in ranked:
        ss = np.array([float(r["S_mean"]) for r in rs])
        walls = np.array([float(r["wall_clock_s"]) for r in rs])
        per_seed = ", ".join(f"s{r['seed']}: {float(r['S_mean']):.3f}" for r in rs)
        score = f"{ss.mean():.3f} ± {ss.std():.3f}" if ss.size > 1 else f"{ss[0]:.3f}"
        lines.append(f"| `{label}` | {score} | {per_seed} "
                     f"| {np.mean([float(r['J_mean']) for r in rs]):.4f} | {rs[0]['timesteps']} | {walls.mean():.0f} |")
    lines += ["", "Commands:", ""] + [f"    {c}" for c in commands]
    path.write_text("\n".join(lines) + "\n")


def search(algo: str, env_id: str, grid: dict[str, list[Any]], *, seeds: tuple[int, ...] = (0,),
           timesteps: int | None = None, episodes: int = 10, out: str | Path = "docs/search",
           runs_dir: str | Path = "runs/search", command: str = "") -> list[dict[str, Any]]:
    """Train and score every grid point (see the module docstring); returns the rows of this env's file."""
    from agents.pretrained import load_model

    from .train import train

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / f"search_{algo}_{env_id}.csv"
    cmd_path = out / f"search_{algo}_{env_id}.commands"
    commands = cmd_path.read_text().splitlines() if cmd_path.exists() else []
    if command and command not in commands:
        commands.append(command)
        cmd_path.write_text("\n".join(commands) + "\n")
    base = load_hyperparams(algo, env_id)
    search_seeds = [SEARCH_SEED + i for i in range(episodes)]
    done = {(r["point"], int(r["seed"])) for r in _read_rows(csv_path)}
    for point in points(grid):
        hp = apply_point(base, point)
        label = point_label(point)
        env_kwargs = hp.get("env_kwargs", {})
        ref = reference_costs(env_id, env_kwargs, search_seeds, out / f"references_{env_id}.json")
        for seed in seeds:
            if (label, seed) in done:
                print(f"{label} seed {seed}: already in {csv_path.name}", flush=True)
                continue
            t0 = time.perf_counter()
            _, run_dir, info = train(algo, env_id, seed=seed, timesteps=timesteps, hyperparams=hp,
                                     save_dir=Path(runs_dir) / algo / hashlib.sha1(label.encode()).hexdigest()[:10],
                                     log_dir=None, progress_bar=False)
            agent = load_model(algo, run_dir / "model.zip", run_dir / "obs_norm.json")
            sc = score(env_id, info["env_kwargs"], agent, search_seeds, ref)
            row = {"point": label, "seed": seed, **{k: round(v, 5) for k, v in sc.items()},
                   "timesteps": info["timesteps"], "wall_clock_s": info["wall_clock_s"],
                   "selected_timestep": info.get("selected_timestep"), "params": json.dumps(hp, sort_keys=True)}
            new = not csv_path.exists()
            with csv_path.open("a", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=FIELDS)
                if new:
                    w.writeheader()
                w.writerow(row)
            print(f"{label} seed {seed}: S = {sc['S_mean']:.3f} ± {sc['S_std']:.3f} "
                  f"({info['wall_clock_s']} s training, {time.perf_counter() - t0:.0f} s in all)", flush=True)
    rows = _read_rows(csv_path)
    _write_markdown(out / f"search_{algo}_{env_id}.md", algo, env_id, rows, commands)
    return rows


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--algo", required=True)
    ap.add_argument("--env", default="FracVarOrderOscillator-v0")
    ap.add_argument("--grid", nargs="*", default=[], metavar="KEY=[VALUES]")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--timesteps", type=int, default=None, help="override the yml budget n_timesteps")
    ap.add_argument("--episodes", type=int, default=10, help="search episodes per run (seeds 20_000...)")
    ap.add_argument("--out", default="docs/search", help="folder of the results tables")
    ap.add_argument("--runs-dir", default="runs/search", help="folder of the trained models")
    a = ap.parse_args(argv)
    args = argv if argv is not None else sys.argv[1:]
    cmd = "python -m training.search " + " ".join(f'"{x}"' if ("'" in x and '"' not in x) else shlex.quote(x)
                                                   for x in args)
    search(a.algo, a.env, parse_grid(a.grid), seeds=tuple(a.seeds), timesteps=a.timesteps, episodes=a.episodes,
           out=a.out, runs_dir=a.runs_dir, command=cmd)


if __name__ == "__main__":
    main()
