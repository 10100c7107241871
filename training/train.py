"""Train a Stable-Baselines3 agent on a fracdamp_env task, then rank it against the classical controllers.

    python -m training.train --algo sac --env FracVarOrderOscillator-v0 \
        [--env-kwargs key=value ...] [--seed N] [--timesteps N] [--n-envs N] [--conf-file FILE]

Hyperparameters come from ``training/hyperparams/<algo>.yml`` (RL-Zoo format; ``--conf-file``
another such file, e.g. the best entry of ``python -m training.tune``). The same files train
with RL Zoo itself: ``python -m rl_zoo3.train --algo ppo --env FracVarOrderOscillator-v0
--gym-packages fracdamp_env --conf-file training/hyperparams/ppo.yml`` (and ``rl_zoo3.enjoy``).
What this command adds on top of RL Zoo: the comparison with the passive, PD, LQR and
optimal controllers on the evaluation episodes, residual agents (``--residual``), the
validation on fixed episodes with ``select_best`` (``training/hyperparams/project.yml``), the
native vector env for on-policy algorithms and training envs seeded apart from the
evaluation episodes. Off-policy
algorithms train on SB3's DummyVecEnv; on-policy ones (PPO, A2C, RecurrentPPO) on the native vector env
through the SB3 adapter. Policies with memory: ``--algo recurrentppo`` (sb3-contrib's RecurrentPPO, an
LSTM policy, ``training/hyperparams/recurrentppo.yml``) and the RL-Zoo key ``frame_stack: k`` in an entry
(the last k normalised observations, SB3's ``VecFrameStack``; the run's ``config.yml`` records it, and
:func:`agents.pretrained.load_model` replays the stacking on the plain env).
Periodic evaluation (EvalCallback), TensorBoard logs under ``--log-dir``, a progress bar, and
the model saved with its resolved ``config.yml``
(and ``vecnormalize.pkl`` + ``obs_norm.json`` when used) under
``--save-dir/<algo>_<env_id>_s<seed>/``; then the agent is evaluated with
``training.evaluate`` against the passive, PD, LQR and optimal controllers on the same
seeded episodes, and the table is printed and saved under ``<run dir>/evaluation/``.
With no arguments it runs the README's main job: SAC on the default env with its
default budget (a few minutes on 2 CPU cores), then the comparison table.

``--algo apg`` trains a torch policy by analytic policy gradients through the plant instead
(:mod:`training.apg`, hyperparameters ``training/hyperparams/apg.yml``): ``--n-envs`` is then the
batch of training episodes per gradient step, ``--timesteps`` the env steps of the training
rollouts, ``--eval-freq`` (env steps) the validation period; the run folder
``<save-dir>/apg_<env_id>_s<seed>/`` holds ``model.pt`` (the checkpoint best on the validation
episodes), ``config.yml``, ``evaluations.npz`` and ``progress.csv`` (no TensorBoard log), and the same
comparison follows.
"""

from __future__ import annotations

import argparse
import ast
import json
import shutil
import signal
import time
from pathlib import Path
from typing import Any

import yaml

from agents.pretrained import ALGOS, algo_class
from fracdamp_env.util.validation import positive

from .hyperparameters import (
    ON_POLICY,
    VALIDATION_SEED_BASE,
    count,
    load_hyperparams,
    seed_arg,
    split_hyperparams,
    train_env_seed,
    validation_seeds,
)
from .resume import ResumeError, check_interrupted, resume_model, save_interrupted
from .run_folder import RunFolderError, RunInterrupted, RunTransaction, interrupted_exit, replaced_whole
from .runs import check_env_kwargs, removed_on_failure, run_info, save_run, tensorboard_dir  # noqa: F401  (check_env_kwargs: public here too)
from .validation import validation_callback_class

DEFAULT_ENV = "FracVarOrderOscillator-v0"


def parse_env_kwargs(items: list[str] | None) -> dict[str, Any]:
    """Parse ``key=value`` strings; values are Python literals (numbers, tuples, strings)."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"'--env-kwargs' entries must be key=value, got {item!r}")
        key, raw = item.split("=", 1)
        try:
            out[key] = ast.literal_eval(raw)
        except (ValueError, SyntaxError):
            out[key] = raw
    return out


def make_vec_env(algo: str, env_id: str, env_kwargs: dict, n_envs: int, seed: int, normalize: bool,
                 gamma: float, training: bool = True, residual: dict | None = None, frame_stack: int | None = None):
    """The training (or evaluation) VecEnv: native vector env for on-policy algorithms.

    With ``residual = {"base": name, "scale": s}`` every env is wrapped in
    :class:`agents.residual.ResidualActionWrapper` (single envs, DummyVecEnv). With ``frame_stack = k`` > 1
    the (normalised) observations are stacked by SB3's ``VecFrameStack`` on top, as RL Zoo stacks them: the
    policy sees the last k, zeros before an episode's first (:class:`agents.pretrained.PretrainedAgent`
    replays the same stacking on a single env).
    """
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import VecFrameStack, VecMonitor, VecNormalize

    import fracdamp_env  # noqa: F401  (registers the ids)

    if residual is not None:
        from agents.residual import ResidualActionWrapper

        venv = sb3_make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs,
                                wrapper_class=ResidualActionWrapper, wrapper_kwargs=residual)
    elif algo in ON_POLICY:
        from fracdamp_env.envs.sb3 import make_sb3_vec_env

        venv = VecMonitor(make_sb3_vec_env(env_id, num_envs=n_envs, seed=seed, **env_kwargs))
    else:
        venv = sb3_make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs)
    if normalize:
        venv = VecNormalize(venv, gamma=gamma, training=training, norm_reward=training)
    if frame_stack is not None and frame_stack > 1:
        venv = VecFrameStack(venv, int(frame_stack))
    return venv


def train(
    algo: str = "sac",
    env_id: str = DEFAULT_ENV,
    *,
    env_kwargs: dict | None = None,
    seed: int = 0,
    timesteps: int | None = None,
    n_envs: int | None = None,
    save_dir: str | Path = "runs/models",
    log_dir: str | Path | None = "runs/tb",
    eval_freq: int | None = None,
    eval_episodes: int | None = None,
    progress_bar: bool = True,
    hyperparams: dict | None = None,
    verbose: int = 0,
    torch_threads: int | None = 1,
    residual: str | None = None,
    residual_scale: float | None = None,
    residual_repeat: int | None = None,
    conf_file: str | Path | None = None,
    callbacks: list | None = None,
    resume: bool = False,
) -> tuple[Any, Path, dict]:
    """Train ``algo`` on ``env_id`` and save it; returns (model, run directory, run info).

    ``timesteps`` overrides the yml budget (``n_timesteps``); ``hyperparams`` overrides
    individual yml entries. ``torch_threads`` caps torch's intra-op threads (1 is fastest
    for these small networks on a 2-core machine; None keeps torch's default).
    ``residual`` names a classical controller to learn a correction of at most
    ``residual_scale`` (fraction of max_force) on top of, held for ``residual_repeat``
    control steps (:mod:`agents.residual`; defaults from ``<algo>_<residual>.yml``).
    ``eval_freq`` / ``eval_episodes`` (defaults from the yml keys of the same names, else
    5000 and 5) set the periodic validation: every ``eval_freq`` steps the policy plays the
    validation episodes ``reset(seed=10_000 + i)``, i < eval_episodes
    (:func:`training.hyperparameters.validation_seeds`), the same for every checkpoint and every run.
    The training envs are seeded from ``100_000 + 1000 seed``
    (:func:`training.hyperparameters.train_env_seed`), so training, validation and the harness's
    evaluation seeds 0..19 are disjoint (:mod:`training.hyperparameters`). With the yml key
    ``select_best: true`` the saved model is the checkpoint with the best validation return
    (with its observation normalisation) instead of the last one; the chosen step is recorded
    as ``selected_timestep`` in ``config.yml``. The run directory holds ``model.zip``,
    ``config.yml`` (everything needed to reproduce the run), ``vecnormalize.pkl`` if used,
    and ``evaluations.npz`` with the validation returns. ``conf_file`` reads the RL-Zoo entry
    from that file instead of ``<algo>.yml`` (:func:`training.hyperparameters.load_hyperparams`);
    ``callbacks`` are further SB3 callbacks run after the validation one (e.g. the reports of
    :mod:`training.tune`). ``resume`` continues the interrupted run of the same arguments from
    ``<run folder>.interrupted/`` (:mod:`training.resume`).

    ``algo = "apg"`` trains by analytic policy gradients instead (:func:`training.apg.train_apg`: ``n_envs``
    the batch of training episodes, ``eval_freq`` in env steps, no residual, no ``callbacks``); the model
    returned is the torch policy, the run directory holds ``model.pt``.
    """
    if algo == "apg":
        if callbacks:
            raise ValueError(f"'callbacks' = {callbacks!r}: APG runs no SB3 callbacks")
        from .apg_runs import train_apg_run

        return train_apg_run(env_id, env_kwargs=env_kwargs, seed=seed, timesteps=timesteps, n_envs=n_envs,
                             save_dir=save_dir, eval_freq=eval_freq, eval_episodes=eval_episodes,
                             hyperparams=hyperparams, verbose=verbose, torch_threads=torch_threads,
                             residual=residual, conf_file=conf_file)
    plan = resolve_run(algo, env_id, env_kwargs=env_kwargs, seed=seed, timesteps=timesteps, n_envs=n_envs,
                       eval_freq=eval_freq, eval_episodes=eval_episodes, hyperparams=hyperparams, residual=residual,
                       residual_scale=residual_scale, residual_repeat=residual_repeat, conf_file=conf_file)
    kwargs, env_kwargs, res = plan["kwargs"], plan["env_kwargs"], plan["residual"]
    seed, n, normalize = plan["seed"], plan["n_envs"], plan["normalize"]
    gamma = float(kwargs.get("gamma", 0.99))
    label = algo if res is None else f"{algo}+{residual}"
    run_dir = Path(save_dir) / f"{label}_{env_id}_s{seed}"

    stack = plan["frame_stack"]
    venv = make_vec_env(algo, env_id, env_kwargs, n, train_env_seed(seed), normalize, gamma, residual=res,
                        frame_stack=stack)
    eval_env = None
    try:
        eval_env = make_vec_env(algo, env_id, env_kwargs, 1, VALIDATION_SEED_BASE, normalize, gamma, training=False,
                                residual=res, frame_stack=stack)
        tb = tensorboard_dir(log_dir)
        # the folders are made once the envs are (a bad env kwarg leaves none), and removed if the run fails; the
        # run is written in a staging folder under the run folder's lock and put in place whole (run_folder)
        with removed_on_failure(run_dir, None if tb is None else Path(tb), f"{label}_{env_id}_s{seed}_"), \
                RunTransaction(run_dir) as tx:
            model, info = _learn(algo, env_id, plan, venv, eval_env, tx.stage, tb, label, kwargs, torch_threads,
                                 verbose, progress_bar, callbacks, interrupted=tx.interrupted, resume=resume)
            tx.commit(info["timesteps"], {"algo": algo, "env_id": env_id, "seed": seed})
            if resume:
                shutil.rmtree(tx.interrupted, ignore_errors=True)
    finally:
        venv.close()
        if eval_env is not None:
            eval_env.close()
    return model, run_dir, info


def _learn(algo: str, env_id: str, plan: dict[str, Any], venv: Any, eval_env: Any, run_dir: Path, tb: str | None,
           label: str, kwargs: dict[str, Any], torch_threads: int | None, verbose: int, progress_bar: bool,
           callbacks: list | None, interrupted: Path | None = None, resume: bool = False) -> tuple[Any, dict]:
    """The model of :func:`train` built, trained with the validation callback and saved into ``run_dir`` with its
    ``config.yml``; returns (model, run info). On KeyboardInterrupt the model so far is saved there with a
    ``config.yml`` that says ``complete: false``, and :class:`RunInterrupted` raised (``interrupted``: where the
    run folder's transaction keeps it)."""
    seed, total, n, normalize = plan["seed"], plan["timesteps"], plan["n_envs"], plan["normalize"]
    callback = validation_callback_class()(
        eval_env, validation_seeds(plan["eval_episodes"]), eval_freq=max(plan["eval_freq"] // n, 1),
        log_path=run_dir, best_dir=run_dir / "best" if plan["select_best"] else None)
    if torch_threads is not None:
        import torch

        torch.set_num_threads(int(torch_threads))
    cls = algo_class(algo)
    policy = kwargs.pop("policy", "MlpLstmPolicy" if algo == "recurrentppo" else "MlpPolicy")
    resumed = None
    if resume:  # the interrupted run of these arguments, loaded with its statistics, buffer and curve
        resumed = check_interrupted(interrupted, run_info(algo, env_id, plan, 0.0, None))["interrupted_at_timestep"]
        model = resume_model(cls, interrupted, venv, callback, run_dir, tb)
    else:
        model = cls(policy, venv, seed=seed, verbose=verbose, tensorboard_log=tb, device="cpu", **kwargs)
    # SB3 seeds the env with the model's seed (set_random_seed), which would make the first training
    # episode evaluation episode `seed`; the training envs start from their own seeds instead.
    venv.seed(train_env_seed(seed))
    t0 = time.perf_counter()
    try:
        model.learn(total_timesteps=total - (model.num_timesteps if resume else 0),
                    callback=[callback, *callbacks] if callbacks else callback, progress_bar=progress_bar,
                    tb_log_name=f"{label}_{env_id}_s{seed}", reset_num_timesteps=not resume)
    except KeyboardInterrupt:  # keep what a resume needs, marked incomplete (no manifest), and say so
        save_interrupted(model, venv, run_dir, {**run_info(algo, env_id, plan, time.perf_counter() - t0, None),
                                                "complete": False, "interrupted_at_timestep": int(model.num_timesteps)})
        raise RunInterrupted(int(model.num_timesteps), total, interrupted) from None
    wall = time.perf_counter() - t0
    selected = save_run(model, venv, callback, run_dir, normalize)
    info = {**run_info(algo, env_id, plan, wall, selected), **({"resumed_at_timestep": resumed} if resume else {})}
    info = json.loads(json.dumps(info, default=str))  # plain data (torch's version is a str subclass)
    (run_dir / "config.yml").write_text(yaml.safe_dump(info, sort_keys=False))
    return model, info


def resolve_run(
    algo: str,
    env_id: str,
    *,
    env_kwargs: dict | None = None,
    seed: int = 0,
    timesteps: int | None = None,
    n_envs: int | None = None,
    eval_freq: int | None = None,
    eval_episodes: int | None = None,
    hyperparams: dict | None = None,
    residual: str | None = None,
    residual_scale: float | None = None,
    residual_repeat: int | None = None,
    conf_file: str | Path | None = None,
) -> dict[str, Any]:
    """The checked settings of a :func:`train` run, before any work: the hyperparameters (``raw``, the SB3
    ``kwargs``), ``env_kwargs``, ``seed``, ``timesteps``, ``n_envs``, ``eval_freq``, ``eval_episodes``,
    ``select_best``, ``normalize``, ``residual`` and ``frame_stack`` (None: one observation).

    Arguments override the yml entry. TypeError / ValueError naming the argument (or the yml key) for
    an unknown algorithm, a seed outside [0, 2**32 - 1], a count < 1 (a negative ``eval_freq``
    validated at every step), a bad ``residual_scale``, or a bad entry (:func:`training.hyperparameters.check_meta`).
    """
    if algo not in ALGOS:
        raise ValueError(f"'algo' must be one of {ALGOS}, got {algo!r}")
    seed = seed_arg("seed", seed)
    given = {"timesteps": timesteps, "n_envs": n_envs, "eval_freq": eval_freq, "eval_episodes": eval_episodes,
             "residual_repeat": residual_repeat}
    given = {k: count(k, v) for k, v in given.items() if v is not None}  # checked before the files are read
    if residual_scale is not None:
        residual_scale = positive("residual_scale", residual_scale)
    if env_kwargs is not None and not isinstance(env_kwargs, dict):
        raise TypeError(f"'env_kwargs' must be a dict, got {env_kwargs!r}")
    raw = load_hyperparams(algo, env_id, residual, conf_file=conf_file)
    raw.update(hyperparams or {})
    meta, kwargs = split_hyperparams(raw)
    res = None
    if residual is not None:
        scale = residual_scale if residual_scale is not None else meta.get("residual_scale", 0.3)
        repeat = given.get("residual_repeat", meta.get("residual_repeat", 1))
        res = {"base": str(residual), "scale": float(scale), "repeat": int(repeat)}
    return {
        "raw": raw, "kwargs": kwargs, "env_kwargs": {**meta.get("env_kwargs", {}), **(env_kwargs or {})},
        "seed": seed, "timesteps": given.get("timesteps", meta.get("n_timesteps", 20000)),
        "n_envs": given.get("n_envs", meta.get("n_envs", 1)), "normalize": bool(meta.get("normalize", False)),
        "eval_freq": given.get("eval_freq", meta.get("eval_freq", 5000)),
        "eval_episodes": given.get("eval_episodes", meta.get("eval_episodes", 5)),
        "select_best": bool(meta.get("select_best", False)), "residual": res,
        "frame_stack": meta["frame_stack"] if meta.get("frame_stack", 1) > 1 else None,
    }


def _parser() -> argparse.ArgumentParser:
    """The command line of ``python -m training.train`` (see the module docstring)."""
    from .cli import (
        conf_file,
        controller_name,
        env_id,
        existing_dir_or_new,
        key_value,
        positive_float,
        positive_int,
        seed_int,
    )

    ap = argparse.ArgumentParser(prog="python -m training.train", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--algo", default="sac", choices=(*ALGOS, "apg"))
    ap.add_argument("--env", default=DEFAULT_ENV, type=env_id)
    ap.add_argument("--env-kwargs", nargs="*", default=None, metavar="KEY=VALUE", type=key_value)
    ap.add_argument("--seed", type=seed_int, default=0)
    ap.add_argument("--timesteps", type=positive_int, default=None, help="override the yml budget n_timesteps")
    ap.add_argument("--n-envs", type=positive_int, default=None)
    ap.add_argument("--save-dir", default="runs/models", type=existing_dir_or_new)
    ap.add_argument("--log-dir", default="runs/tb", type=existing_dir_or_new)
    ap.add_argument("--eval-freq", type=positive_int, default=None,
                    help="EvalCallback period (yml eval_freq, else 5000)")
    ap.add_argument("--eval-episodes", type=positive_int, default=20, help="episodes of the final comparison table")
    ap.add_argument("--no-compare", action="store_true", help="skip the comparison with classical controllers")
    ap.add_argument("--resume", action="store_true", help="continue the interrupted run of these arguments")
    ap.add_argument("--residual", default=None, type=controller_name,
                    help="learn a correction on top of this controller (e.g. lqr)")
    ap.add_argument("--residual-scale", type=positive_float, default=None)
    ap.add_argument("--residual-repeat", type=positive_int, default=None)
    ap.add_argument("--conf-file", default=None, type=conf_file,
                    help="RL-Zoo hyperparameter file instead of training/hyperparams/<algo>.yml (e.g. the "
                    "best_<algo>_<env>.yml of training.tune)")
    return ap


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point (see module docstring)."""
    from .cli import check_writable, preflight

    ap = _parser()
    args = ap.parse_args(argv)
    env_kwargs = preflight(ap, "--env-kwargs", parse_env_kwargs, args.env_kwargs)
    if args.algo == "apg":  # its run folder is a RunTransaction too; an interrupted APG run keeps nothing
        from .apg_runs import main_apg

        preflight(ap, "--save-dir", check_writable, args.save_dir, 20 * 2**20)
        try:
            main_apg(ap, args, env_kwargs)
        except KeyboardInterrupt as e:
            interrupted_exit(e, "training.train", argv)
        except RunFolderError as e:  # another process writes the folder
            ap.exit(2, f"{ap.prog}: error: {e}\n")
        return
    # the flags together, before anything is made: the entry of --env in the file, and the env it configures
    plan = preflight(ap, "--conf-file" if args.conf_file else None, resolve_run, args.algo, args.env,
                     env_kwargs=env_kwargs, seed=args.seed, timesteps=args.timesteps, n_envs=args.n_envs,
                     eval_freq=args.eval_freq, residual=args.residual, residual_scale=args.residual_scale,
                     residual_repeat=args.residual_repeat, conf_file=args.conf_file)
    preflight(ap, "--env-kwargs" if args.env_kwargs else ("--conf-file" if args.conf_file else None), check_env_kwargs,
              args.env, plan["env_kwargs"])
    preflight(ap, "--save-dir", check_writable, args.save_dir, 20 * 2**20)  # about 20 MiB: the model, its logs
    try:
        model, run_dir, info = train(args.algo, args.env, env_kwargs=env_kwargs, seed=args.seed,
                                     timesteps=args.timesteps, n_envs=args.n_envs, save_dir=args.save_dir,
                                     log_dir=args.log_dir, eval_freq=args.eval_freq, residual=args.residual,
                                     residual_scale=args.residual_scale, residual_repeat=args.residual_repeat,
                                     conf_file=args.conf_file, resume=args.resume)
    except KeyboardInterrupt as e:
        interrupted_exit(e, "training.train", argv)
    except (RunFolderError, ResumeError) as e:  # another process writes the folder; nothing (or another) to resume
        ap.exit(2, f"{ap.prog}: error: {e}\n")
    print(f"trained {args.algo} on {args.env} for {info['timesteps']} steps in {info['wall_clock_s']} s -> {run_dir}")
    if not args.no_compare:
        from agents.pretrained import load_model

        from .evaluate import evaluate

        agent = load_model(args.algo, run_dir / "model.zip", run_dir / "obs_norm.json", residual=info["residual"],
                           frame_stack=info.get("frame_stack"), normalize=info.get("normalize"))
        label = args.algo if args.residual is None else f"{args.algo}+{args.residual}"
        try:
            with replaced_whole(run_dir / "evaluation") as out:  # in place whole, or not at all
                evaluate(args.env, ["passive", "pd", "lqr", "optimal", (label, agent)], n_episodes=args.eval_episodes,
                         env_kwargs=info["env_kwargs"], out_dir=out)
        except KeyboardInterrupt as e:
            interrupted_exit(e, "training.train", argv)


if __name__ == "__main__":
    try:
        main()
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # done: a late SIGINT must not kill the interpreter's exit
    except KeyboardInterrupt as exc:  # before or after the runs (their own interrupts are handled in main)
        interrupted_exit(exc, "training.train", None)
