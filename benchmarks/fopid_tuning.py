"""The FOPID's tuning per id: its five parameters and S of FOPID and PD on the tuning episodes.

    python -m benchmarks.fopid_tuning [--env all]

Tunes :class:`agents.FOPIDController` and :class:`agents.PDController` as ``make_controller`` does
(16 training episodes, seeds 1,000,000...), then runs both, with their tuned parameters frozen, on
those same training episodes through :func:`training.evaluate.evaluate` (with the passive and
optimal references there, so S is defined on them) and prints one markdown row per id. The
evaluation-episode S (seeds 0..19) is in docs/benchmark/<id>.md. The wall-clock is the FOPID's whole tuning
(its PD start included), in this process, on whatever else the machine runs.
"""

from __future__ import annotations

import argparse

import gymnasium as gym

from agents import FOPIDController, PDController
from agents.classical import TRAIN_SEED_BASE
from training.evaluate import evaluate


def tuning_scores(env_id: str, n_train: int = 16) -> dict[str, float]:
    """Tuned FOPID parameters, and S_PD, S_FOPID (mean over the ``n_train`` tuning episodes)."""
    env = gym.make(env_id)
    pd = PDController(env, n_train=n_train)
    fo = FOPIDController(env, n_train=n_train)
    frozen = [("pd", PDController(env, kp=pd.kp, kd=pd.kd)), ("fopid", FOPIDController(env, gains=fo.g))]
    res = evaluate(env_id, frozen, n_episodes=n_train, seed=TRAIN_SEED_BASE, out_dir=None, plot=False,
                   progress=False, verbose=False)
    s = {r["controller"]: r["S_mean"] for r in res.summary}
    return {**fo.gains(), "S_pd": s["pd"], "S_fopid": s["fopid"], "J_pd": fo.tuning["pd_train_cost"],
            "J_fopid": fo.tuning["train_cost"], "n_iter": fo.tuning["n_iter"], "seconds": fo.tuning["seconds"]}


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point (see the module docstring)."""
    from fracdamp_env.envs import ENV_IDS

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", nargs="+", default=["all"])
    a = ap.parse_args(argv)
    print("| id | k_p [N/m] | k_i [N/(m s^λ)] | k_d [N s^μ/m] | λ | μ | training J, PD → FOPID | "
          "S on the tuning episodes, PD → FOPID | Nelder–Mead iterations | tuning wall-clock [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for env_id in (list(ENV_IDS) if a.env == ["all"] else a.env):
        r = tuning_scores(env_id)
        print(f"| {env_id} | {r['kp']:.4g} | {r['ki']:.4g} | {r['kd']:.4g} | {r['lam']:.4g} | {r['mu']:.4g} | "
              f"{r['J_pd']:.5g} → {r['J_fopid']:.5g} | {r['S_pd']:.5f} → {r['S_fopid']:.5f} | {r['n_iter']} | "
              f"{r['seconds']:.1f} |",
              flush=True)


if __name__ == "__main__":
    main()
