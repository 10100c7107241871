"""``python -m training.train --algo apg``: :func:`training.train.train`'s arguments mapped onto the APG trainer
(:mod:`training.apg_method`), and the command line's checks before any work."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .apg_method import resolve_apg, train_apg
from .hyperparameters import count


def _apg_overrides(hyperparams: dict | None, eval_freq: int | None, eval_episodes: int | None,
                   residual: str | None) -> dict:
    """The APG hyperparameters :func:`train`'s SB3-style arguments set: ``eval_freq`` (env steps) and
    ``eval_episodes`` as ``validation_freq`` / ``validation_episodes``; ValueError naming 'residual'
    (APG trains no residual agent)."""
    if residual is not None:
        raise ValueError(f"'residual' = {residual!r}: APG trains no residual agent (leave --residual out)")
    out = dict(hyperparams or {})
    if eval_episodes is not None:
        out["validation_episodes"] = count("eval_episodes", eval_episodes)
    if eval_freq is not None:
        out["validation_freq"] = count("eval_freq", eval_freq)
    return out


def resolve_apg_run(env_id: str, *, env_kwargs: dict | None = None, seed: int = 0, timesteps: int | None = None,
                    n_envs: int | None = None, eval_freq: int | None = None, eval_episodes: int | None = None,
                    hyperparams: dict | None = None, residual: str | None = None,
                    conf_file: str | Path | None = None) -> dict[str, Any]:
    """:func:`training.apg.resolve_apg` of :func:`train`'s arguments (``n_envs``: the batch of episodes)."""
    hp = _apg_overrides(hyperparams, eval_freq, eval_episodes, residual)
    return resolve_apg(env_id, seed=seed, timesteps=timesteps, batch_size=n_envs, hyperparams=hp,
                       env_kwargs=env_kwargs, conf_file=conf_file)


def train_apg_run(env_id: str, *, env_kwargs: dict | None, seed: int, timesteps: int | None, n_envs: int | None,
                  save_dir: str | Path, eval_freq: int | None, eval_episodes: int | None, hyperparams: dict | None,
                  verbose: int, torch_threads: int | None, residual: str | None,
                  conf_file: str | Path | None) -> tuple[Any, Path, dict]:
    """:func:`train` for ``algo = "apg"`` (:func:`training.apg.train_apg`)."""
    hp = _apg_overrides(hyperparams, eval_freq, eval_episodes, residual)
    return train_apg(env_id, seed=seed, timesteps=timesteps, batch_size=n_envs, hyperparams=hp,
                     env_kwargs=env_kwargs, conf_file=conf_file, save_dir=save_dir, torch_threads=torch_threads,
                     verbose=verbose)


def main_apg(ap: argparse.ArgumentParser, args: argparse.Namespace, env_kwargs: dict[str, Any]) -> None:
    """``main`` for ``--algo apg``: the same checks before any work, the training, then the comparison."""
    from .cli import preflight
    from .runs import check_env_kwargs

    if args.residual is not None or args.residual_scale is not None or args.residual_repeat is not None:
        flag = "--residual" if args.residual is not None else (
            "--residual-scale" if args.residual_scale is not None else "--residual-repeat")
        ap.error(f"argument {flag}: APG trains no residual agent")
    plan = preflight(ap, "--conf-file" if args.conf_file else None, resolve_apg_run, args.env, env_kwargs=env_kwargs,
                     seed=args.seed, timesteps=args.timesteps, n_envs=args.n_envs, eval_freq=args.eval_freq,
                     conf_file=args.conf_file)
    preflight(ap, "--env-kwargs" if args.env_kwargs else ("--conf-file" if args.conf_file else None), check_env_kwargs,
              args.env, plan["env_kwargs"])
    _, run_dir, info = train_apg_run(args.env, env_kwargs=env_kwargs, seed=args.seed, timesteps=args.timesteps,
                                     n_envs=args.n_envs, save_dir=args.save_dir, eval_freq=args.eval_freq,
                                     eval_episodes=None, hyperparams=None, verbose=0, torch_threads=1,
                                     residual=None, conf_file=args.conf_file)
    print(f"trained apg on {args.env} for {info['timesteps']} steps ({info['iterations']} iterations) in "
          f"{info['wall_clock_s']} s -> {run_dir}")
    if not args.no_compare:
        from agents.apg import load_apg

        from .evaluate import evaluate
        from .run_folder import replaced_whole

        with replaced_whole(run_dir / "evaluation") as out:  # in place whole, or not at all
            evaluate(args.env, ["passive", "pd", "lqr", "optimal", ("apg", load_apg(run_dir / "model.pt"))],
                     n_episodes=args.eval_episodes, env_kwargs=info["env_kwargs"], out_dir=out)
