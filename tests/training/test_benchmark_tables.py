"""The benchmark table says when a task is one deterministic episode (issue 27, item 4): its "held-out" seeds
give that same episode again, so the table must not call them unseen; and the shipped seed is chosen on the
validation episodes, never on the table's (issue 27, item 4), which the table says."""

from __future__ import annotations

import pytest

import fracdamp_env  # noqa: F401
from training.benchmark import deterministic_task, select_seed, write_table


@pytest.mark.parametrize(("env_id", "kwargs", "one"), [
    ("FracVarOrderImpulse-v0", {}, True),
    ("FracVarOrderOscillator-v0", {}, False),
    ("FracVarOrderImpulse-v0", {"obs_noise_std": 0.01}, False),  # the same start, but noisy observations
    ("FracVarOrderImpulse-v0", {"eta_range": (0.4, 0.6)}, False),  # the same start, other plants
])
def test_deterministic_task(env_id, kwargs, one):
    """``deterministic_task`` is True for the impulse task alone, False for the flagship and for the impulse task with
    observation noise or an eta range."""
    assert deterministic_task(env_id, kwargs) is one


def test_table_wording_follows_the_task(tmp_path):
    """``write_table``'s markdown says "one deterministic episode" and "no unseen episodes" for the impulse task only
    and the unseen-episodes sentence for the flagship only; both name the validation selection and seeds 10000..10019,
    and carry the sac row."""
    row = {"algo": "sac", "env_id": "", "return_mean": -0.1, "return_std": 0.0, "S_mean": 0.9, "S_std": 0.0,
           "S_per_seed": "0.900", "timesteps": 10, "wall_clock_s": 1.0, "seeds": 1, "S_IQM": "", "S_IQM_low": "",
           "S_IQM_high": ""}
    best = {"sac": {"seed": 0, "S": 0.9, "S_validation": 0.8}}
    held = {"sac": {"S": 0.9, "mean_return": -0.1}}
    for env_id, one in (("FracVarOrderImpulse-v0", True), ("FracVarOrderOscillator-v0", False)):
        write_table(tmp_path, env_id, [dict(row, env_id=env_id)], best, held, 20, {})
        text = (tmp_path / f"{env_id}.md").read_text()
        assert ("one deterministic episode" in text) is one
        assert ("no unseen episodes" in text) is one
        assert ("which no training, validation, search or selection used" in text) is not one
        assert "the best mean S on the validation episodes" in text and "seeds 10000..10019" in text
        assert "| sac | 0 | 0.800 | 0.900 | 0.900 | +0.000 |" in text


def test_the_shipped_seed_is_the_best_on_validation_not_on_the_table():
    """select_seed sees only the validation scores: a seed best on the table episodes but not on validation
    is not shipped; equals go to the first; bad input is refused by name."""
    table_s = [0.99, 0.80, 0.90]  # what the old rule (argmax on the table episodes) would have picked: seed 0
    validation_s = [0.70, 0.95, 0.95]
    assert select_seed([0, 1, 2], validation_s) == 1
    assert select_seed([0, 1, 2], validation_s) != max(range(3), key=table_s.__getitem__)
    assert select_seed([7], [0.1]) == 0
    for seeds, scores, name in (([], [], "seeds"), ([0, 1], [0.5], "validation_s"),
                                ([0, 1], [0.5, float("nan")], "validation_s")):
        with pytest.raises(ValueError, match=name):
            select_seed(seeds, scores)


def test_the_episode_scores_file_is_what_the_suite_reads(tmp_path):
    """write_episode_scores names each row's algorithm and training seed (none for a classical controller), and
    training.suite reads them back exactly, each with its group (classical or online by its name)."""
    pytest.importorskip("rliable")
    from training.benchmark import write_episode_scores
    from training.suite import read_episode_scores

    eps = [{"controller": "pd", "episode": 0, "S": 0.91}, {"controller": "sac-s2", "episode": 0, "S": 0.1 + 0.2},
           {"controller": "sac+lqr-s10", "episode": 1, "S": -0.25}]
    write_episode_scores(tmp_path, "X-v0", eps)
    rows = read_episode_scores(tmp_path)
    assert rows == [{"env_id": "X-v0", "algo": "pd", "seed": "", "episode": 0, "S": 0.91, "group": "classical"},
                    {"env_id": "X-v0", "algo": "sac", "seed": "2", "episode": 0, "S": 0.1 + 0.2, "group": "online"},
                    {"env_id": "X-v0", "algo": "sac+lqr", "seed": "10", "episode": 1, "S": -0.25,
                     "group": "online"}]


def test_the_seismic_table_carries_the_structural_criteria(tmp_path):
    """For the seismic task ``write_table`` writes the structural criteria row "| pd | 0.500 | 0.400 | 0.900 | 0.100 |
    0.050 | 2.000 | 0.700 |"."""
    row = {"algo": "pd", "env_id": "", "return_mean": -0.1, "return_std": 0.0, "S_mean": 0.9, "S_std": 0.0,
           "S_per_seed": "", "timesteps": "", "wall_clock_s": "", "seeds": "", "S_IQM": "", "S_IQM_low": "",
           "S_IQM_high": ""}
    st = [{"algo": "pd", "peak_x_rel": 0.5, "rms_x_rel": 0.4, "peak_acc_rel": 0.9, "peak_x": 0.1, "rms_x": 0.05,
           "peak_acc": 2.0, "max_u": 0.7}]
    write_table(tmp_path, "FracVarOrderSeismic-v1", [dict(row, env_id="FracVarOrderSeismic-v1")], {}, {}, 20, {},
                 st)
    text = (tmp_path / "FracVarOrderSeismic-v1.md").read_text()
    assert "| pd | 0.500 | 0.400 | 0.900 | 0.100 | 0.050 | 2.000 | 0.700 |" in text


def test_the_classical_rows_are_scored_on_the_registered_configuration(tmp_path, monkeypatch):
    """With FracVarOrderSeismic-v0's sensor noise, drawn per observed entry, a PD's cost depends on the observation
    mode (on v1, which draws x, v and q alike in every mode, it does not); an agent's env_kwargs may change what a
    PD reads, so the benchmark scores the classical controllers on the registered configuration, not in whichever
    configuration the first agent was trained in (here observation="full")."""
    import warnings

    import gymnasium as gym
    import numpy as np
    import yaml

    import training.benchmark as tb
    from agents.classical import PDController
    from training.hyperparameters import CLASSICAL

    pd = PDController(kp=0.24, kd=1.7)  # about the seismic task's tuned gains
    costs = {}
    for env_id in ("FracVarOrderSeismic-v0", "FracVarOrderSeismic-v1"):
        for obs in ("default", "full"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)  # Gymnasium's note that v0 is out of date
                env = gym.make(env_id, observation=obs, max_episode_steps=40)
            o, _ = env.reset(seed=0)
            cost, done = 0.0, False
            while not done:
                o, r, term, trunc, _ = env.step(pd.predict(o)[0].astype(np.float32))
                cost, done = cost - r, term or trunc
            costs[env_id, obs] = cost
    assert costs["FracVarOrderSeismic-v0", "default"] != costs["FracVarOrderSeismic-v0", "full"]  # the reason
    assert costs["FracVarOrderSeismic-v1", "default"] == costs["FracVarOrderSeismic-v1", "full"]  # the fix
    assert costs["FracVarOrderSeismic-v1", "default"] == costs["FracVarOrderSeismic-v0", "default"]
    import training.benchmark_runs as runs_mod
    from training.run_folder import RunTransaction
    from training.train import resolve_run

    budget = resolve_run("sac", env_id)["timesteps"]  # a complete run of the budget asked for: --reuse takes it
    with RunTransaction(tmp_path / "models" / f"sac_{env_id}_s0") as tx:
        (tx.stage / "model.zip").write_bytes(b"")
        (tx.stage / "config.yml").write_text(yaml.safe_dump({"env_kwargs": {"observation": "full"},
                                                             "timesteps": budget, "wall_clock_s": 0.0}))
        tx.commit(budget)

    def no_training(*args, **kwargs):
        raise AssertionError("the run was to be reused, not trained")

    monkeypatch.setattr(runs_mod, "train_run", no_training)
    calls = []

    class Stop(Exception):
        pass

    def first_block(env_id_, controllers, seed, episodes, env_kwargs, opt_costs):
        calls.append((list(controllers), env_kwargs))
        raise Stop

    monkeypatch.setattr(tb, "evaluate_block", first_block)
    with pytest.raises(Stop):
        tb.benchmark(env_id, algos=("sac",), seeds=(0,), episodes=2, out=tmp_path / "out", runs_dir=tmp_path,
                     reuse=True)
    assert calls == [(list(CLASSICAL), None)]
