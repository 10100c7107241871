"""Analytic policy gradients (training/apg.py, agents/apg.py): the trainer's gradient is the rollout's,
training lowers the cost, the shipped policy reproduces its recorded scores, bad input is refused by name."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import yaml
from _extras import need

torch = need("torch", "train")

from agents.apg import APGAgent, apg_path, load_apg  # noqa: E402
from agents.pretrained import PRETRAINED_DIR  # noqa: E402
from training.apg import (  # noqa: E402
    episode_cost,
    make_policy,
    make_vector_env,
    resolve_apg,
    train_apg,
)
from training.hyperparameters import train_env_seed  # noqa: E402
from training.run_folder import RunLocked, check_complete  # noqa: E402

ENV = "FracVarOrderOscillator-v0"
HARMONIC = "FracVarOrderHarmonic-v0"


def _policy(clock=()):
    torch.manual_seed(3)
    hp = {"net_arch": [8], "activation": "tanh", "clock_frequencies": list(clock)}
    policy = make_policy(hp, (0.0, 0.0, 0.5), (0.3, 0.6, 0.2))
    with torch.no_grad():  # actions well inside (-1, 1): the loss is smooth in the weights
        policy.net[-1].weight.mul_(5.0)
    return policy


@pytest.mark.parametrize(("env_id", "clock"), [(ENV, ()), (HARMONIC, (3.0,))])
def test_trainer_gradient_matches_a_finite_difference(env_id, clock):
    """d(episode_cost)/d(one weight) by backpropagation through the plant against a central difference."""
    venv = make_vector_env(env_id, {}, 2)
    policy = _policy(clock)
    steps, seed = 12, train_env_seed(0)
    loss = episode_cost(venv, policy, steps, seed=seed)
    loss.backward()
    w = policy.net[0].weight
    grad = float(w.grad[1, 0])
    h = 1e-6
    with torch.no_grad():
        w[1, 0] += h
        up = float(episode_cost(venv, policy, steps, seed=seed))
        w[1, 0] -= 2 * h
        down = float(episode_cost(venv, policy, steps, seed=seed))
        w[1, 0] += h
    venv.close()
    fd = (up - down) / (2 * h)
    assert abs(grad) > 1e-6  # a weight the cost depends on
    assert grad == pytest.approx(fd, rel=1e-5)


def test_a_tiny_training_run_lowers_the_training_cost(tmp_path):
    """A 12-iteration APG run reports its iterations, timesteps and rollout steps, and the trained policy's cost on the
    first training batch is below 0.8 of progress.csv's first train_cost; model.pt loads as an agent acting as the
    policy, and config.yml records a selected iteration in 1..12 and validation seeds 10_000, 10_001. The folder is a
    complete run (its manifest lists the four files, with the budget); a re-run that fails while training (an
    injected ENOSPC) leaves it as it was, and a second writer during that training is refused."""
    hp = {"net_arch": [8], "learning_rate": 3e-2, "validation_freq": 1, "validation_episodes": 2}
    policy, run_dir, info = train_apg(ENV, seed=0, timesteps=4 * 40 * 12, batch_size=4, horizon=40,
                                      hyperparams=hp, save_dir=tmp_path)
    assert info["iterations"] == 12 and info["timesteps"] == 4 * 40 * 12 and info["rollout_steps"] == 40
    with (run_dir / "progress.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    first = float(rows[0]["train_cost"])  # the initial policy on the first batch
    venv = make_vector_env(ENV, {}, 4)
    with torch.no_grad():
        after = float(episode_cost(venv, policy, 40, seed=train_env_seed(0)))
    venv.close()
    assert after < 0.8 * first
    # the saved model is the chosen checkpoint and loads as an agent
    saved = load_apg(run_dir / "model.pt")
    obs = np.array([0.3, -0.2, 0.5])
    want = policy(torch.from_numpy(obs[None]), 0.0).detach().numpy().reshape(1)
    got, _ = saved.predict(obs)
    assert got == pytest.approx(want.astype(np.float32))
    meta = yaml.safe_load((run_dir / "config.yml").read_text())
    assert meta["selected_iteration"] in range(1, 13) and meta["validation_seeds"] == [10_000, 10_001]
    # a complete run folder (training.run_folder): its manifest records the budget and every file
    manifest = check_complete(run_dir, timesteps=4 * 40 * 12)
    assert set(manifest["files"]) == {"model.pt", "config.yml", "evaluations.npz", "progress.csv"}
    assert sorted(p.name for p in tmp_path.iterdir()) == [run_dir.name]  # no lock or staging folder left
    # a re-run that fails half-way leaves that run whole, and a second writer is refused while one trains
    import training.apg_method as am

    def broken(*args, **kwargs):
        assert (tmp_path / f".{run_dir.name}.lock").exists()  # held while training
        with pytest.raises(RunLocked, match="is being written by process"):
            train_apg(ENV, seed=0, timesteps=4 * 40 * 12, batch_size=4, horizon=40, hyperparams=hp,
                      save_dir=tmp_path)
        raise OSError(28, "No space left on device")

    before = (run_dir / "model.pt").read_bytes()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(am, "_optimise", broken)
        with pytest.raises(OSError, match="No space left"):
            train_apg(ENV, seed=0, timesteps=4 * 40 * 12, batch_size=4, horizon=40, hyperparams=hp,
                      save_dir=tmp_path)
    assert (run_dir / "model.pt").read_bytes() == before and check_complete(run_dir, timesteps=4 * 40 * 12)
    assert sorted(p.name for p in tmp_path.iterdir()) == [run_dir.name]


def test_the_clock_travels_in_the_state():
    """With clock features the agent's state counts the steps of each episode; episode_start restarts it."""
    agent = APGAgent(_policy((3.0,)), dt=0.05)
    obs = np.zeros((2, 3))
    a0, s = agent.predict(obs, episode_start=np.array([True, True]))
    assert s.tolist() == [1, 1]
    a1, s = agent.predict(obs, state=s, episode_start=np.array([False, True]))
    assert s.tolist() == [2, 1]
    assert a1[1] == a0[1] and a1[0] != a0[0]  # same observation, t = 0.05 s against t = 0


@pytest.mark.skipif(not apg_path(ENV).exists(), reason="no shipped APG policy")
def test_the_shipped_flagship_policy_reproduces_its_recorded_scores():
    """The shipped policy, loaded fresh through the factory, scores what its yml records on the first
    evaluation episodes (the standard harness, against the passive and optimal references)."""
    import gymnasium as gym

    from agents import make_controller
    from training.evaluate import evaluate
    from training.references import stored_optimal_costs

    meta = yaml.safe_load((PRETRAINED_DIR / f"apg_{ENV}.yml").read_text())
    check = meta["check"]
    agent = make_controller("apg", gym.make(ENV, **meta["env_kwargs"]))
    res = evaluate(ENV, [("apg", agent)], n_episodes=check["episodes"], seed=check["seed"], out_dir=None,
                   env_kwargs=meta["env_kwargs"], plot=False, progress=False, verbose=False,
                   optimal_costs=stored_optimal_costs(ENV, check["seed"], check["episodes"], meta["env_kwargs"]))
    row = next(r for r in res.summary if r["controller"] == "apg")
    assert row["return_mean"] == pytest.approx(check["mean_return"], rel=0.01)
    assert row["S_mean"] == pytest.approx(check["S"], rel=0.01, abs=0.005)
    assert meta["evaluation"]["episodes"] == 20 and meta["evaluation"]["S"] >= 0.95


def test_bad_input_is_refused_by_name(tmp_path):
    """``resolve_apg`` refuses a horizon of 0 or longer than the episode, a bad batch_size, timesteps, learning_rate,
    net_arch, observation or action delay, and conf files giving the seismic task (its delay, then its forcing), gamma,
    or a bad horizon or batch_size, each with a ValueError naming it."""
    with pytest.raises(ValueError, match="'horizon'"):
        resolve_apg(ENV, horizon=0)
    with pytest.raises(ValueError, match="'horizon'"):
        resolve_apg(ENV, horizon=201)  # longer than the episode
    with pytest.raises(ValueError, match="'batch_size'"):
        resolve_apg(ENV, batch_size=-3)
    with pytest.raises(ValueError, match="'timesteps'"):
        resolve_apg(ENV, timesteps=0)
    with pytest.raises(ValueError, match="'learning_rate'"):
        resolve_apg(ENV, hyperparams={"learning_rate": 0.0})
    with pytest.raises(ValueError, match="'net_arch'"):
        resolve_apg(ENV, hyperparams={"net_arch": [0]})
    with pytest.raises(ValueError, match="'env_kwargs'"):
        resolve_apg(ENV, env_kwargs={"observation": "full"})
    with pytest.raises(ValueError, match="action_delay=2: env_rollout applies each action at once"):
        resolve_apg(ENV, env_kwargs={"action_delay": 2})  # the rollout would silently act at once
    conf = tmp_path / "apg.yml"
    conf.write_text(yaml.safe_dump({"FracVarOrderSeismic-v1": {}}))
    with pytest.raises(ValueError, match="action_delay=1"):
        resolve_apg("FracVarOrderSeismic-v1", conf_file=conf)
    conf.write_text(yaml.safe_dump({"FracVarOrderSeismic-v1": {"env_kwargs": {"action_delay": 0}}}))
    with pytest.raises(ValueError, match="forcing='seismic'"):
        resolve_apg("FracVarOrderSeismic-v1", conf_file=conf)
    conf.write_text(yaml.safe_dump({ENV: {"batch_size": 4, "gamma": 0.99}}))
    with pytest.raises(ValueError, match="gamma"):
        resolve_apg(ENV, conf_file=conf)
    conf.write_text(yaml.safe_dump({ENV: {"horizon": 0}}))
    with pytest.raises(ValueError, match="'horizon'"):
        resolve_apg(ENV, conf_file=conf)
    conf.write_text(yaml.safe_dump({ENV: {"batch_size": 0}}))
    with pytest.raises(ValueError, match="'batch_size'"):
        resolve_apg(ENV, conf_file=conf)


def test_the_benchmark_runs_apg_where_it_applies_and_says_where_not():
    """``apg_unavailable`` is None for the flagship and memory tasks and says "no entry" for the seismic one;
    ``check_benchmark_args`` refuses apg on the seismic task and "apg+lqr" naming 'algos', and accepts sac and apg on
    the flagship."""
    from training.benchmark import apg_unavailable, check_benchmark_args

    assert apg_unavailable(ENV) is None and apg_unavailable("FracVarOrderMemory-v0") is None
    assert "no entry" in apg_unavailable("FracVarOrderSeismic-v1")
    with pytest.raises(ValueError, match="'algos' entry 'apg' cannot run on FracVarOrderSeismic-v1"):
        check_benchmark_args("FracVarOrderSeismic-v1", ("ppo", "apg"), (0,), None, 1)
    with pytest.raises(ValueError, match="'algos' entries"):
        check_benchmark_args(ENV, ("apg+lqr",), (0,), None, 1)
    check_benchmark_args(ENV, ("sac", "apg"), (0,), None, 1)


def test_the_command_line_refuses_bad_apg_flags_before_any_work(tmp_path, monkeypatch, capsys):
    """``train.main --algo apg`` with --residual, a conf file holding gamma, --n-envs 0 or a full observation exits with
    code 2 naming the flag (or 'env_kwargs'), and leaves no run folder."""
    from training import train as train_mod

    conf = tmp_path / "bad.yml"
    conf.write_text(yaml.safe_dump({ENV: {"batch_size": 4, "gamma": 0.99}}))
    monkeypatch.chdir(tmp_path)
    for argv, flag in ((["--residual", "lqr"], "--residual"), (["--conf-file", str(conf)], "--conf-file"),
                       (["--n-envs", "0"], "--n-envs"), (["--env-kwargs", "observation='full'"], None)):
        with pytest.raises(SystemExit) as exc:
            train_mod.main(["--algo", "apg", *argv])
        err = capsys.readouterr().err
        assert exc.value.code == 2, err
        assert (f"argument {flag}: " in err) if flag else ("'env_kwargs'" in err), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yml"]  # no run folder
