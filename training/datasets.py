"""Offline datasets of every task in Minari's format: ``python -m training.datasets --env ID [ID ...] | all``.

Each dataset ``fracdamp/<env_id>/<kind>-v0`` holds whole episodes of one behaviour policy on the registered env
(:data:`KINDS`):

* ``random``: actions uniform in [-1, 1];
* ``medium``: the tuned PD law (:class:`agents.PDController`) with Gaussian exploration noise of std
  :data:`MEDIUM_NOISE` on its action, clipped to [-1, 1];
* ``expert``: the MPC (:class:`agents.MPCController`, the id's tuned horizon), deterministic;
* ``mixed``: the medium episodes of even index and the expert episodes of odd index (the same seeds).

Episode i of every kind is ``reset(seed=DATASET_SEED_BASE + i)`` (:data:`DATASET_SEED_BASE`, disjoint from the
evaluation, validation, search, held-out, training and PD-tuning seeds), and the noise of episode i is drawn from
a generator seeded with that seed too, so a dataset does not depend on the number of worker processes. The
episodes of a dataset number ``ceil(steps / max_episode_steps)``.

Minari's reference scores are this project's: ``ref_min_score`` is the passive controller's mean return and
``ref_max_score`` the optimal control's (:class:`agents.OptimalControl`, clairvoyant), both on the dataset's own
episodes (the same seeds), so ``minari.get_normalized_score(dataset, R)`` of a policy's mean return R on those
episodes is the S of the mean costs, (mean J_passive - mean J) / (mean J_passive - mean J_optimal) (the
``S_of_means`` of :func:`training.evaluate.evaluate`), for a policy that never terminates (a termination's
penalty is in the return, not in J). The benchmark tables' S is the mean of the per-episode S, another average.

Storage: Minari's root (``MINARI_DATASETS_PATH``, else ``~/.minari/datasets``), or ``--root``. A dataset is
written into a staging root beside it and moved into place whole, so an interrupted run leaves no dataset that
:func:`load_dataset` would take. The datasets are written with ``minari.create_dataset_from_buffers``, Minari's
own writer (its ``DataCollector`` wrapper needs jax, the ``minari[create]`` extra, for the same files).
Needs the ``offline`` extra (``pip install 'fracdamp_env[offline]'``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import time
import warnings
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

NAMESPACE = "fracdamp"
KINDS = ("random", "medium", "expert", "mixed")
DATASET_SEED_BASE = 3_000_000
"""Seed of episode 0 of every dataset (the others follow); see :mod:`training.hyperparameters` for the rest."""
DEFAULT_STEPS = 100_000
MEDIUM_NOISE = 0.3
"""Standard deviation of the medium policy's Gaussian action noise (actions in [-1, 1])."""
NOISE_SEED_BASE = 5_000_000
"""The noise seeds of a behaviour policy reset without a seed (its evaluation on the benchmark's episodes)."""
CHUNK = 8
"""Episodes per task of a worker process."""
POLICIES = {
    "random": "uniform random actions in [-1, 1]",
    "medium": f"the tuned PD law (agents.PDController) + N(0, {MEDIUM_NOISE}^2) action noise, clipped",
    "expert": "the MPC (agents.MPCController, the id's tuned horizon and iterations), deterministic",
    "mixed": "medium episodes of even index, expert episodes of odd index",
}


class DatasetMissing(FileNotFoundError):
    """A dataset that is not generated yet; the message gives the command that generates it."""


def dataset_id(env_id: str, kind: str) -> str:
    """Minari's id of the ``kind`` dataset of ``env_id``: ``fracdamp/<env_id>/<kind>-v0``."""
    if kind not in KINDS:
        raise ValueError(f"'kind' must be one of {KINDS}, got {kind!r}")
    return f"{NAMESPACE}/{env_id}/{kind}-v0"


def n_episodes(env_id: str, steps: int) -> int:
    """Episodes of at least ``steps`` steps in all: ceil(steps / the id's max_episode_steps)."""
    from fracdamp_env.envs.registration import max_episode_steps

    return max(1, math.ceil(int(steps) / max_episode_steps(env_id)))


def episode_seeds(n: int) -> list[int]:
    """The reset seeds of a dataset's ``n`` episodes (:data:`DATASET_SEED_BASE` on)."""
    return [DATASET_SEED_BASE + i for i in range(int(n))]


def datasets_root(root: str | Path | None = None) -> Path:
    """``root``, else Minari's (``MINARI_DATASETS_PATH``, else ``~/.minari/datasets``)."""
    if root is not None:
        return Path(root)
    env = os.environ.get("MINARI_DATASETS_PATH")
    return Path(env) if env else Path.home() / ".minari" / "datasets"


def _minari():
    from fracdamp_env.util.extras import require_extra

    require_extra("offline", "training.datasets")
    import minari

    return minari


def load_dataset(env_id: str, kind: str, root: str | Path | None = None) -> Any:
    """The ``kind`` dataset of ``env_id`` (a ``minari.MinariDataset``) from ``root`` (:func:`datasets_root`).

    Raises :class:`DatasetMissing` naming the command that generates it when it is not there (after putting back
    a dataset that a killed writer had renamed aside, :func:`_recover`)."""
    minari = _minari()
    did = dataset_id(env_id, kind)
    base = datasets_root(root)
    if base.is_dir():
        _recover(base, base / did)
    if not (base / did / "data" / "metadata.json").is_file():
        flag = "" if root is None else f" --root {root}"
        raise DatasetMissing(f"dataset {did!r} is not in {base}: generate it with "
                             f"python -m training.datasets --env {env_id} --kinds {kind}{flag}")
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(base)
    try:
        return minari.load_dataset(did)
    finally:
        _restore_env(old)


def _restore_env(old: str | None) -> None:
    if old is None:
        os.environ.pop("MINARI_DATASETS_PATH", None)
    else:
        os.environ["MINARI_DATASETS_PATH"] = old


# ---------------------------------------------------------------------------------------------- the rollouts
class UniformPolicy:
    """Actions uniform in [-1, 1] from a generator seeded per episode (:meth:`reset`)."""

    def __init__(self) -> None:
        self.rng = np.random.default_rng(0)

    def reset(self, seed: int) -> None:
        """Seed the episode's draws."""
        self.rng = np.random.default_rng(seed)

    def predict(self, obs: np.ndarray, **_: Any) -> tuple[np.ndarray, None]:
        """One uniform action, shape (1,)."""
        return self.rng.uniform(-1.0, 1.0, 1), None


class NoisyPolicy:
    """``base``'s action plus N(0, std^2) noise from a generator seeded per episode, clipped to [-1, 1]."""

    def __init__(self, base: Any, std: float) -> None:
        self.base, self.std = base, float(std)
        self.rng = np.random.default_rng(0)
        self._resets = 0

    def reset(self, seed: int | None = None) -> None:
        """Seed the episode's noise (``seed``; None: :data:`NOISE_SEED_BASE` + the number of earlier resets, as
        an evaluation's resets give) and reset the base controller."""
        self.rng = np.random.default_rng(NOISE_SEED_BASE + self._resets if seed is None else seed)
        self._resets += 1
        if hasattr(self.base, "reset"):
            self.base.reset()

    def predict(self, obs: np.ndarray, **kw: Any) -> tuple[np.ndarray, None]:
        """The noisy, clipped action, shape (1,)."""
        a, _ = self.base.predict(obs, deterministic=True)
        return np.clip(np.asarray(a, dtype=float).reshape(1) + self.rng.normal(0.0, self.std, 1), -1.0, 1.0), None


def behaviour_policy(kind: str, env: Any) -> Any:
    """The policy that generates ``kind`` on the made env ``env`` (not ``mixed``, which is assembled)."""
    from agents import make_controller

    if kind == "random":
        return UniformPolicy()
    if kind == "medium":
        return NoisyPolicy(make_controller("pd", env), MEDIUM_NOISE)
    if kind == "expert":
        return make_controller("mpc", env)
    raise ValueError(f"'kind' must be one of {KINDS[:3]} for a behaviour policy, got {kind!r}")


def record_episode(env: Any, policy: Any, seed: int) -> dict[str, Any]:
    """One episode of ``policy`` from ``env.reset(seed=seed)``: observations (n + 1, d), actions (n, 1) float32 (as
    given to the env), rewards (n,), the termination and truncation flags, the return and the cost J."""
    from agents.base import check_action

    obs, _ = env.reset(seed=seed)
    if isinstance(policy, (UniformPolicy, NoisyPolicy)):
        policy.reset(seed)
    elif hasattr(policy, "reset"):
        policy.reset()
    observations, actions, rewards, terms, truncs = [obs], [], [], [], []
    cost = 0.0
    start = np.array([True])
    while True:
        a, _ = policy.predict(obs, episode_start=start, deterministic=True)
        start = np.array([False])
        a = check_action("behaviour policy", a, env.action_space.shape).astype(np.float32)
        obs, r, terminated, truncated, info = env.step(a)
        observations.append(obs)
        actions.append(a)
        rewards.append(float(r))
        terms.append(bool(terminated))
        truncs.append(bool(truncated))
        cost += float(info["cost"])
        if terminated or truncated:
            break
    return {"seed": int(seed), "observations": np.array(observations, dtype=np.float32),
            "actions": np.array(actions, dtype=np.float32), "rewards": np.array(rewards),
            "terminations": np.array(terms), "truncations": np.array(truncs),
            "return": float(np.sum(rewards)), "cost": cost}


_MADE: dict[tuple[str, str], tuple[Any, Any]] = {}
"""The env and behaviour policy of each (id, kind) in this process (the PD's tuning is done once)."""


def _collect(env_id: str, kind: str, seeds: Sequence[int]) -> tuple[list[dict[str, Any]], float]:
    """Worker task: the episodes of ``seeds`` (:func:`record_episode`) and the seconds they took (the policy's
    construction included, the first time in a process)."""
    import gymnasium as gym

    import fracdamp_env  # noqa: F401  (registers the ids)

    t0 = time.perf_counter()
    if (env_id, kind) not in _MADE:
        env = gym.make(env_id)
        _MADE[env_id, kind] = env, behaviour_policy(kind, env)
    env, policy = _MADE[env_id, kind]
    eps = [record_episode(env, policy, s) for s in seeds]
    return eps, time.perf_counter() - t0


def _reference_returns(env_id: str, seeds: Sequence[int]) -> tuple[list[float], list[float], float]:
    """Worker task: the passive and the optimal control's returns on ``seeds``, and the seconds they took."""
    import gymnasium as gym

    import fracdamp_env  # noqa: F401
    from agents import make_controller
    from training.evaluate import rollout

    t0 = time.perf_counter()
    env = gym.make(env_id)
    try:
        passive, optimal = make_controller("passive", env), make_controller("optimal", env)
        rp = [rollout(env, "passive", passive, i, s).ret for i, s in enumerate(seeds)]
        ro = [rollout(env, "optimal", optimal, i, s).ret for i, s in enumerate(seeds)]
    finally:
        env.close()
    return rp, ro, time.perf_counter() - t0


def _chunks(seeds: list[int], size: int = CHUNK) -> list[list[int]]:
    return [seeds[i:i + size] for i in range(0, len(seeds), size)]


def _run(fn: Any, jobs: list[tuple], workers: int, desc: str, total: int, progress: bool) -> list[Any]:
    """``fn(*job)`` for every job, on ``workers`` processes (1: here), in the jobs' order, with a progress bar
    counting the episodes (each job's last argument is its seed list)."""
    from tqdm.auto import tqdm

    bar = tqdm(total=total, desc=desc, disable=not progress, unit="ep")
    out: list[Any] = [None] * len(jobs)
    try:
        if workers <= 1:
            for i, job in enumerate(jobs):
                out[i] = fn(*job)
                bar.update(len(job[-1]))
        else:
            import multiprocessing as mp

            with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
                futures = {pool.submit(fn, *job): i for i, job in enumerate(jobs)}
                from concurrent.futures import as_completed

                for f in as_completed(futures):
                    out[futures[f]] = f.result()
                    bar.update(len(jobs[futures[f]][-1]))
    finally:
        bar.close()
    return out


# ---------------------------------------------------------------------------------------------- generation
def references(env_id: str, seeds: list[int], workers: int = 1, progress: bool = False) -> dict[str, Any]:
    """Minari's reference scores of the episodes ``seeds``: the passive and optimal mean returns (and the lists)."""
    parts = _run(_reference_returns, [(env_id, c) for c in _chunks(seeds)], workers, f"{env_id} references",
                 len(seeds), progress)
    rp = [r for p in parts for r in p[0]]
    ro = [r for p in parts for r in p[1]]
    return {"ref_min_score": float(np.mean(rp)), "ref_max_score": float(np.mean(ro)), "passive_returns": rp,
            "optimal_returns": ro, "seconds": float(sum(p[2] for p in parts))}


def collect(env_id: str, kind: str, seeds: list[int], workers: int = 1,
            progress: bool = False) -> tuple[list[dict[str, Any]], float]:
    """The episodes of ``kind`` (not ``mixed``) on ``seeds``, in seed order, and the core-seconds they took."""
    parts = _run(_collect, [(env_id, kind, c) for c in _chunks(seeds)], workers, f"{env_id} {kind}", len(seeds),
                 progress)
    return [e for p in parts for e in p[0]], float(sum(p[1] for p in parts))


def mixed_episodes(medium: list[dict[str, Any]], expert: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The ``mixed`` episodes: medium's of even index, expert's of odd index (both on the same seeds)."""
    if [e["seed"] for e in medium] != [e["seed"] for e in expert]:
        raise ValueError("'medium' and 'expert' must hold the same episodes (seeds) to be mixed")
    return [(medium if i % 2 == 0 else expert)[i] for i in range(len(medium))]


def episodes_of(dataset: Any) -> list[dict[str, Any]]:
    """A loaded dataset's episodes as :func:`record_episode` dicts (the seeds from the episodes' metadata)."""
    out = []
    metas = dataset.storage.get_episode_metadata(dataset.episode_indices)
    for ep, meta in zip(dataset.iterate_episodes(), metas, strict=True):
        r = np.asarray(ep.rewards, dtype=float)
        out.append({"seed": int(meta.get("seed")), "observations": np.asarray(ep.observations),
                    "actions": np.asarray(ep.actions), "rewards": r, "terminations": np.asarray(ep.terminations),
                    "truncations": np.asarray(ep.truncations), "return": float(r.sum()), "cost": math.nan})
    return out


def write_dataset(env_id: str, kind: str, episodes: list[dict[str, Any]], refs: dict[str, Any],
                  root: str | Path | None = None, seconds: float | None = None) -> Path:
    """Write ``episodes`` as the Minari dataset :func:`dataset_id` under ``root`` (staged, moved into place whole;
    a dataset there before is replaced only once the new one is complete); returns its folder."""
    import gymnasium as gym

    import fracdamp_env  # noqa: F401
    from training.run_folder import swap_in

    minari = _minari()
    from minari.data_collector import EpisodeBuffer

    base = datasets_root(root)
    base.mkdir(parents=True, exist_ok=True)
    did = dataset_id(env_id, kind)
    _recover(base, base / did)
    stage = base / f".staging-{os.getpid()}"
    shutil.rmtree(stage, ignore_errors=True)
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(stage)
    try:
        buffers = [EpisodeBuffer(id=i, seed=e["seed"], observations=e["observations"], actions=e["actions"],
                                 rewards=list(e["rewards"]), terminations=list(e["terminations"]),
                                 truncations=list(e["truncations"])) for i, e in enumerate(episodes)]
        returns = [e["return"] for e in episodes]
        desc = (f"{POLICIES[kind]}. {len(episodes)} episodes, reset(seed={episodes[0]['seed']} + i) of the registered "
                f"{env_id}; mean return {np.mean(returns):.6g}. ref_min_score / ref_max_score: the passive and the "
                "optimal control's mean returns on the same episodes, so the normalised score of a mean return is "
                "the S of the mean costs." + (f" Generated in {seconds:.0f} core-seconds." if seconds else ""))
        env = gym.make(env_id)
        try:
            with warnings.catch_warnings():  # the project has no contact address to give Minari
                warnings.filterwarnings("ignore", message="`author_email` is set to None")
                minari.create_dataset_from_buffers(
                    did, buffers, env=env, eval_env=env_id, algorithm_name=f"{kind}: {POLICIES[kind]}",
                    author="fracdamp_env",
                    code_permalink="fracdamp_env: training/datasets.py (python -m training.datasets)",
                    ref_min_score=refs["ref_min_score"], ref_max_score=refs["ref_max_score"], description=desc,
                    requirements=["fracdamp_env"])
        finally:
            env.close()
        final = base / did
        final.parent.mkdir(parents=True, exist_ok=True)
        for meta in ((NAMESPACE,), (NAMESPACE, env_id)):  # Minari's namespace records, where missing
            src = stage.joinpath(*meta, "namespace_metadata.json")
            dst = base.joinpath(*meta, "namespace_metadata.json")
            if src.is_file() and not dst.is_file():
                shutil.copyfile(src, dst)
        swap_in(stage / did, final)
        return final
    finally:
        _restore_env(old)
        shutil.rmtree(stage, ignore_errors=True)


def _recover(base: Path, final: Path) -> None:
    """What a killed writer left: staging roots of dead processes are removed, and a dataset renamed aside by
    :func:`training.run_folder.swap_in` just before the kill is put back where no dataset replaced it."""
    from training.run_folder import process_alive

    for p in base.glob(".staging-*"):
        pid = p.name.rpartition("-")[2]
        if pid.isdigit() and not process_alive(int(pid)):
            shutil.rmtree(p, ignore_errors=True)
    for p in sorted(final.parent.glob(f".{final.name}.old-*")) if final.parent.is_dir() else []:
        pid = p.name.rpartition("-")[2]
        if pid.isdigit() and not process_alive(int(pid)):
            if final.exists():
                shutil.rmtree(p, ignore_errors=True)
            else:
                os.rename(p, final)


def generate(env_id: str, kinds: Sequence[str] = KINDS, steps: int = DEFAULT_STEPS, root: str | Path | None = None,
             workers: int = 1, progress: bool = True, episodes: int | None = None) -> list[dict[str, Any]]:
    """Generate the ``kinds`` datasets of ``env_id`` (``episodes`` episodes, else enough for ``steps`` steps);
    returns one summary row per dataset (episodes, steps, mean return, normalised score, core-seconds)."""
    for k in kinds:
        if k not in KINDS:
            raise ValueError(f"'kinds' entries must be among {KINDS}, got {k!r}")
    n = int(episodes) if episodes is not None else n_episodes(env_id, steps)
    if n < 1:
        raise ValueError(f"'episodes' must be >= 1, got {episodes!r}")
    seeds = episode_seeds(n)
    refs = references(env_id, seeds, workers, progress)
    got: dict[str, tuple[list[dict[str, Any]], float]] = {}
    for k in [k for k in ("random", "medium", "expert") if k in kinds or ("mixed" in kinds and k != "random")]:
        if k not in kinds:  # mixed needs medium and expert: from disk if there, else generated (not written)
            try:
                eps = episodes_of(load_dataset(env_id, k, root))
                if [e["seed"] for e in eps] == seeds:
                    got[k] = (eps, 0.0)
                    continue
            except DatasetMissing:
                pass
        got[k] = collect(env_id, k, seeds, workers, progress)
    if "mixed" in kinds:
        got["mixed"] = (mixed_episodes(got["medium"][0], got["expert"][0]), 0.0)
    rows = []
    for k in kinds:
        eps, sec = got[k]
        write_dataset(env_id, k, eps, refs, root, sec or None)
        mean_r = float(np.mean([e["return"] for e in eps]))
        rows.append({"env_id": env_id, "kind": k, "episodes": len(eps),
                     "steps": int(sum(len(e["rewards"]) for e in eps)), "mean_return": mean_r,
                     "normalised_score": (mean_r - refs["ref_min_score"]) / (refs["ref_max_score"]
                                                                             - refs["ref_min_score"]),
                     "core_seconds": round(sec, 1), "ref_min_score": refs["ref_min_score"],
                     "ref_max_score": refs["ref_max_score"], "references_core_seconds": round(refs["seconds"], 1),
                     "policy": POLICIES[k]})
    return rows


def main(argv: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """``python -m training.datasets --env ID [ID ...] | all [--kinds ...] [--steps N | --episodes N] [--root DIR]
    [--workers N] [--report FILE]``."""
    from .cli import env_id_or_all, positive_int, preflight

    ap = argparse.ArgumentParser(prog="python -m training.datasets", description=__doc__.splitlines()[0])
    ap.add_argument("--env", nargs="+", required=True, type=env_id_or_all)
    ap.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS)
    ap.add_argument("--steps", type=positive_int, default=DEFAULT_STEPS, help="at least this many steps per dataset")
    ap.add_argument("--episodes", type=positive_int, default=None, help="this many episodes (overrides --steps)")
    ap.add_argument("--root", default=None, help="datasets root (default: MINARI_DATASETS_PATH or ~/.minari/datasets)")
    ap.add_argument("--workers", type=positive_int, default=1)
    ap.add_argument("--report", default=None, help="append the summary rows to this JSON-lines file")
    a = ap.parse_args(argv)
    _minari()
    from fracdamp_env.envs import ENV_IDS

    from .cli import check_writable

    root = datasets_root(a.root)
    preflight(ap, "--root", check_writable, str(root), 64 * 2**20)
    ids = list(ENV_IDS) if "all" in a.env else a.env
    rows = []
    for env_id in ids:
        t0 = time.perf_counter()
        got = generate(env_id, a.kinds, a.steps, a.root, a.workers, episodes=a.episodes)
        wall = time.perf_counter() - t0
        for r in got:
            r["wall_s_of_id"] = round(wall, 1)
            print(f"{r['env_id']} {r['kind']}: {r['episodes']} episodes, {r['steps']} steps, mean return "
                  f"{r['mean_return']:.5f}, normalised score {r['normalised_score']:.4f}, "
                  f"{r['core_seconds']} core-s", flush=True)
        rows += got
        if a.report:
            with open(a.report, "a") as fh:
                for r in got:
                    fh.write(json.dumps(r) + "\n")
    return rows


if __name__ == "__main__":
    main()
