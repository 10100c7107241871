"""The runs of :mod:`training.benchmark`: every (algorithm, seed) trained, sequentially or as Ray tasks, or read back
from its run folder, and the trained controller of a run."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from .train import train


def train_run(label: str, env_id: str, seed: int, env_kwargs: dict | None, timesteps: int | None,
              runs_dir: str) -> tuple[str, dict[str, Any]]:
    """Train one (algorithm, id, seed) of the benchmark; returns (run directory, run info).

    A pure function of its arguments (the run's seeds, one torch thread): the unit of work of
    the sequential loop and of a Ray task alike.
    """
    algo, _, base = label.partition("+")
    _, run_dir, info = train(algo, env_id, env_kwargs=env_kwargs, seed=seed, timesteps=timesteps,
                             save_dir=Path(runs_dir) / "models", log_dir=Path(runs_dir) / "tb", residual=base or None,
                             progress_bar=False)
    return str(run_dir), info


def train_on_ray(jobs: list[tuple[str, int]], env_id: str, env_kwargs: dict | None, timesteps: int | None,
                  runs_dir: str, address: str | None) -> list[tuple[str, dict[str, Any]]]:
    """The jobs as Ray tasks with one CPU each, results in the jobs' order (a failed run raises here)."""
    import ray

    from .ray_cluster import ray_init

    if not ray.is_initialized():
        ray_init(address, None)
    task = ray.remote(num_cpus=1, max_retries=0)(train_run)
    refs = [task.remote(label, env_id, seed, env_kwargs, timesteps, runs_dir) for label, seed in jobs]
    return ray.get(refs)


def collect_runs(env_id: str, algos: tuple[str, ...], seeds: tuple[int, ...], *, timesteps: int | None,
                 env_kwargs: dict | None, runs_dir: str | Path, reuse: bool, use_ray: bool,
                 address: str | None) -> dict[str, list[dict[str, Any]]]:
    """Every (algorithm, seed) run of :func:`training.benchmark.benchmark`, trained (sequentially or as Ray tasks)
    or, with ``reuse``, read from ``<runs_dir>/models``: per algorithm label, its runs' seed, directory, run info
    and SB3 algorithm."""
    models = Path(runs_dir) / "models"
    done: dict[tuple[str, int], tuple[Path, dict[str, Any]]] = {}
    jobs = []
    for label in algos:
        for seed in seeds:
            run_dir = models / f"{label}_{env_id}_s{seed}"
            found = reusable(run_dir, label, env_id, seed, timesteps, env_kwargs) if reuse else None
            if found is not None:
                done[label, seed] = run_dir, found
                print(f"{label} seed {seed}: reusing {run_dir}", flush=True)
            else:
                jobs.append((label, seed))
    if jobs and (use_ray or address):
        trained = train_on_ray(jobs, env_id, env_kwargs, timesteps, str(Path(runs_dir).resolve()), address)
    else:
        trained = (train_run(label, env_id, seed, env_kwargs, timesteps, str(runs_dir)) for label, seed in jobs)
    for (label, seed), (run_dir, info) in zip(jobs, trained, strict=True):
        done[label, seed] = Path(run_dir), info
        print(f"{label} seed {seed}: {info['timesteps']} steps in {info['wall_clock_s']} s", flush=True)
    return {label: [{"seed": seed, "dir": done[label, seed][0], "info": done[label, seed][1],
                     "algo": label.partition("+")[0]} for seed in seeds] for label in algos}


def reusable(run_dir: Path, label: str, env_id: str, seed: int, timesteps: int | None,
             env_kwargs: dict | None) -> dict[str, Any] | None:
    """The run info of ``run_dir`` if it is a complete run (:func:`training.run_folder.check_complete`) of the
    budget this benchmark asks for (``timesteps``, else the yml's), else None, saying why where the folder exists:
    an interrupted, older-format or other-budget run is trained again, never averaged in."""
    from .run_folder import RunFolderError, check_complete

    if not run_dir.exists():
        return None
    try:
        if label == "apg":  # the budget is the entry's n_timesteps (the env steps a run takes may exceed it)
            from .apg_method import resolve_apg

            budget = resolve_apg(env_id, seed=seed, timesteps=timesteps, env_kwargs=env_kwargs)["hp"]["n_timesteps"]
            check_complete(run_dir, timesteps=budget)
            info = yaml.safe_load((run_dir / "config.yml").read_text())
            recorded = (info.get("hyperparams") or {}).get("n_timesteps")
        else:
            from .train import resolve_run

            algo, _, base = label.partition("+")
            budget = resolve_run(algo, env_id, seed=seed, timesteps=timesteps, env_kwargs=env_kwargs,
                                 residual=base or None)["timesteps"]
            check_complete(run_dir, timesteps=budget)
            info = yaml.safe_load((run_dir / "config.yml").read_text())
            recorded = info.get("timesteps")
        if recorded is None or int(recorded) != int(budget):
            raise RunFolderError(f"{run_dir} was trained for {recorded} steps, not the {budget} asked for")
    except RunFolderError as e:
        print(f"{label} seed {seed}: not reusing it ({e}); training it again", flush=True)
        return None
    return info


def run_agent(run: dict[str, Any]) -> Any:
    """The trained controller of one benchmark run (an entry of :func:`collect_runs`): its APG policy or its SB3
    model with its observation normalisation, residual base and frame stack."""
    from agents.apg import load_apg
    from agents.pretrained import load_model

    if run["algo"] == "apg":
        return load_apg(run["dir"] / "model.pt")
    return load_model(run["algo"], run["dir"] / "model.zip", run["dir"] / "obs_norm.json",
                      residual=run["info"].get("residual"), frame_stack=run["info"].get("frame_stack"),
                      normalize=run["info"].get("normalize"))


def run_kwargs(rs: list[dict[str, Any]]) -> dict:
    """The env configuration the seeds of one algorithm share (ValueError if they differ)."""
    kw = {yaml.safe_dump(r["info"]["env_kwargs"]) for r in rs}
    if len(kw) != 1:
        raise ValueError(f"the seeds of one algorithm must share one env configuration, got {kw}")
    return rs[0]["info"]["env_kwargs"]
