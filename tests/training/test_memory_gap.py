"""benchmarks/memory_gap.py at smoke size: the linear law in (x, v, q) is the PD at k_q = 0, its tuning never
ends worse than its PD start, and the command line's bad flags exit 2 naming the flag."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from agents.base import plant_from_env
from agents.classical import TRAIN_SEED_BASE, PDController, pd_episode_costs, training_set
from benchmarks import memory_gap as mg

ENV = "FracVarOrderOscillator-v0"
KW = {"eta": 0.5, "max_episode_steps": 40}  # the viscoelastic law, q varies with v; 2 s episodes


def test_linear_law_is_the_pd_at_zero_kq() -> None:
    """Along a PD closed loop (and on a batch of observations) the linear law with k_q = 0 acts as the PD,
    float for float, whatever q_ref."""
    env = gym.make(ENV, **KW)
    pd = PDController(env, kp=1.7, kd=0.9)
    lin = mg.LinearLawController(env, (1.7, 0.9, 0.0, 0.73))
    n_compared = 0
    for seed in (30_000, 30_001):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            a_pd, _ = pd.predict(obs)
            a_lin, _ = lin.predict(obs)
            assert np.array_equal(a_pd, a_lin), (obs, a_pd, a_lin)
            n_compared += 1
            obs, _, term, trunc, _ = env.step(a_pd)
            done = term or trunc
    assert n_compared == 80
    batch = np.random.default_rng(0).uniform(-2.0, 2.0, (64, 3)).astype(np.float32)
    a_pd, _ = pd.predict(batch)
    a_lin, _ = lin.predict(batch)
    assert np.array_equal(a_pd, a_lin)
    assert np.any(np.abs(a_pd) == 1.0)  # the batch reaches the saturation too
    env.close()


def test_vector_costs_are_the_pd_tuning_costs() -> None:
    """The vector env's closed loop of the linear law at k_q = 0 gives the PD tuning's own episode costs
    (the kernel's rollout) on the training episodes, to the float32 rounding of the observation."""
    env = gym.make(ENV, **KW)
    states, params, _ = training_set(env, 4)
    want = pd_episode_costs(plant_from_env(env), states, params, 1.7, 0.9)
    venv = mg.make_vector_env(ENV, KW, 4)
    got = mg.vector_costs(venv, (1.7, 0.9, 0.0, 0.5), TRAIN_SEED_BASE)
    venv.close()
    env.close()
    np.testing.assert_allclose(got, want, rtol=1e-5)


def test_tuned_linear_law_never_worse_than_its_pd_start() -> None:
    """Nelder-Mead's result costs at most its PD start on the tuning episodes, recomputed independently."""
    env = gym.make(ENV, **KW)
    pd = PDController(env, n_train=4)
    out = mg.tune_linear_law(ENV, KW, pd, n_train=4, max_evals=40)
    assert out["q_rest"] == 0.5  # the viscoelastic law at rest
    venv = mg.make_vector_env(ENV, KW, 4)
    start = float(np.mean(mg.vector_costs(venv, (pd.kp, pd.kd, 0.0, 0.5), TRAIN_SEED_BASE)))
    tuned = float(np.mean(mg.vector_costs(venv, out["gains"], TRAIN_SEED_BASE)))
    venv.close()
    env.close()
    assert out["start_cost"] == start
    assert tuned == out["cost"]
    assert tuned <= start


@pytest.mark.parametrize(("argv", "flag"), [
    (["--episodes", "0"], "--episodes"),
    (["--episodes", "two"], "--episodes"),
    (["--configs", "no-such-config"], "--configs"),
    (["--mpc-horizon", "-1"], "--mpc-horizon"),
    (["--mpc-horizon", "nan"], "--mpc-horizon"),
    (["--mpc-iter", "0"], "--mpc-iter"),
    (["--seed", "-1"], "--seed"),
    (["--seed", "1000000"], "--seed"),
])
def test_bad_flags_exit_2_naming_the_flag(argv: list[str], flag: str, capsys: pytest.CaptureFixture) -> None:
    """argparse refuses the flag before any tuning: exit status 2, the flag named on stderr."""
    with pytest.raises(SystemExit) as exc:
        mg.main(argv)
    assert exc.value.code == 2
    assert f"argument {flag}" in capsys.readouterr().err


@pytest.mark.parametrize(("gains", "match"), [((1.0, 1.0, 0.0), "gains"), ((1.0, np.nan, 0.0, 0.5), "gains")])
def test_linear_law_refuses_bad_gains(gains: tuple, match: str) -> None:
    """Three gains, or a NaN among four, is a ValueError naming 'gains'."""
    env = gym.make(ENV, **KW)
    with pytest.raises(ValueError, match=match):
        mg.LinearLawController(env, gains)
    env.close()
