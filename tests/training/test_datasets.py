"""The offline datasets (issue 41): Minari's format, written whole or not at all, with the project's S as Minari's
normalised score; the offline baselines and the distilled MPC train on them."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from _extras import need

minari = need("minari", "offline")
need("torchrl", "offline")

import fracdamp_env  # noqa: E402,F401
from fracdamp_env.envs import ENV_IDS  # noqa: E402
from training import datasets as tds  # noqa: E402
from training.evaluate import evaluate  # noqa: E402

ENV = "FracVarOrderOscillator-v0"


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The four tiny datasets of the flagship (2 episodes each) in a fresh root, and their summary rows."""
    root = tmp_path_factory.mktemp("datasets")
    rows = tds.generate(ENV, tds.KINDS, root=root, episodes=2, progress=False)
    return root, {r["kind"]: r for r in rows}


def _load(root, kind, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return minari.load_dataset(tds.dataset_id(ENV, kind))


def test_minari_loads_the_dataset_and_recovers_the_registered_env(tiny, monkeypatch):
    """``minari.load_dataset`` reads each kind: 2 episodes of 200 steps, seeds DATASET_SEED_BASE + i, observations
    (201, 3) and actions (200, 1) in the env's spaces; ``recover_environment`` gives the registered env (its id and
    gym.make defaults), and its metadata names the policy and the reference scores."""
    root, rows = tiny
    for kind in tds.KINDS:
        ds = _load(root, kind, monkeypatch)
        assert (ds.total_episodes, ds.total_steps) == (2, 400), kind
        metas = list(ds.storage.get_episode_metadata(ds.episode_indices))
        assert [m["seed"] for m in metas] == tds.episode_seeds(2)
        ep = next(ds.iterate_episodes())
        assert ep.observations.shape == (201, 3) and ep.actions.shape == (200, 1)
        env = ds.recover_environment()
        # (Minari stores the spec as JSON: the registered pair (0.2, 0.5) comes back a list, the same config)
        assert env.spec.id == ENV and env.unwrapped.config == gym.make(ENV).unwrapped.config
        assert env.observation_space == gym.make(ENV).observation_space
        meta = ds.storage.metadata
        assert meta["algorithm_name"].startswith(kind) and meta["ref_min_score"] == rows[kind]["ref_min_score"]


def test_the_episodes_replay_on_the_env(tiny, monkeypatch):
    """Each stored episode is the env's: the dataset's actions from reset(seed) give its observations and rewards
    exactly, and the episode ends where the dataset says (a truncation at the TimeLimit)."""
    root, _ = tiny
    env = gym.make(ENV)
    for kind in ("random", "medium", "expert"):
        ds = _load(root, kind, monkeypatch)
        metas = list(ds.storage.get_episode_metadata(ds.episode_indices))
        for ep, meta in zip(ds.iterate_episodes(), metas, strict=True):
            obs, _ = env.reset(seed=meta["seed"])
            got, rews, flags = [obs], [], []
            for a in ep.actions:
                obs, r, term, trunc, _ = env.step(a)
                got.append(obs)
                rews.append(r)
                flags.append((term, trunc))
            np.testing.assert_array_equal(np.array(got), ep.observations)
            np.testing.assert_array_equal(np.array(rews), ep.rewards)
            assert flags[-1] == (False, True) and ep.truncations[-1] and not ep.terminations.any()


def test_the_normalised_score_of_the_expert_is_the_s_of_its_mean_costs(tiny, monkeypatch):
    """minari.get_normalized_score of the expert's mean return on the dataset's episodes equals, to 1e-9, the S of
    the mean costs that training.evaluate computes for the MPC on the same episodes (its optimal control planned
    afresh); the references are the passive and optimal mean returns there."""
    from agents import make_controller

    root, rows = tiny
    ds = _load(root, "expert", monkeypatch)
    mean_return = np.mean([ep.rewards.sum() for ep in ds.iterate_episodes()])
    score = float(minari.get_normalized_score(ds, np.array(mean_return)))
    env = gym.make(ENV)
    res = evaluate(ENV, [("mpc", make_controller("mpc", env))], n_episodes=2, seed=tds.DATASET_SEED_BASE,
                   out_dir=None, plot=False, progress=False, verbose=False)
    by = {r["controller"]: r for r in res.summary}
    assert score == pytest.approx(by["mpc"]["S_of_means"], abs=1e-9)
    assert 0.99 < score <= 1.0 + 1e-9
    assert ds.storage.metadata["ref_min_score"] == pytest.approx(by["passive"]["return_mean"], abs=1e-12)
    assert ds.storage.metadata["ref_max_score"] == pytest.approx(by["optimal"]["return_mean"], abs=1e-9)
    assert rows["expert"]["normalised_score"] == pytest.approx(score, abs=1e-12)


def test_mixed_is_medium_then_expert_alternately_and_random_is_worst(tiny, monkeypatch):
    """The mixed dataset's episode 0 is the medium one's and episode 1 the expert's; the normalised scores order the
    kinds random < medium < mixed < expert."""
    root, rows = tiny
    eps = {k: list(_load(root, k, monkeypatch).iterate_episodes()) for k in ("medium", "expert", "mixed")}
    np.testing.assert_array_equal(eps["mixed"][0].actions, eps["medium"][0].actions)
    np.testing.assert_array_equal(eps["mixed"][1].actions, eps["expert"][1].actions)
    s = {k: rows[k]["normalised_score"] for k in tds.KINDS}
    assert s["random"] < s["medium"] < s["mixed"] < s["expert"], s


def test_a_missing_dataset_names_the_command_and_a_failed_write_leaves_nothing(tiny, tmp_path, monkeypatch):
    """load_dataset of a dataset not generated raises DatasetMissing naming the command; a write that fails while
    Minari writes (an injected ENOSPC) leaves the previous dataset as it was and no staging folder."""
    root, _ = tiny
    with pytest.raises(tds.DatasetMissing, match=rf"python -m training.datasets --env {ENV} --kinds expert "
                                                   rf"--root {tmp_path}"):
        tds.load_dataset(ENV, "expert", tmp_path)
    before = tds.load_dataset(ENV, "random", root).total_steps
    episodes = tds.episodes_of(tds.load_dataset(ENV, "random", root))[:1]

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(minari, "create_dataset_from_buffers", full_disk)
    with pytest.raises(OSError, match="No space left"):
        tds.write_dataset(ENV, "random", episodes, {"ref_min_score": -1.0, "ref_max_score": 0.0}, root)
    monkeypatch.undo()
    assert tds.load_dataset(ENV, "random", root).total_steps == before
    assert not [p for p in root.iterdir() if p.name.startswith(".staging")]


def test_a_killed_writers_leftovers_are_cleared_or_put_back(tiny, tmp_path):
    """A staging root of a dead process is removed by the next write, and a dataset that a killed writer had
    renamed aside (between swap_in's two renames) is put back by the next load or write of it."""
    import shutil
    import subprocess
    import sys

    root, _ = tiny
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    work = tmp_path / "root"
    shutil.copytree(root, work)
    (work / f".staging-{dead}").mkdir()
    final = work / tds.dataset_id(ENV, "medium")
    final.rename(final.with_name(f".{final.name}.old-{dead}"))
    monkey = pytest.MonkeyPatch()
    monkey.setenv("MINARI_DATASETS_PATH", str(work))
    with pytest.raises(FileNotFoundError):  # Minari alone does not find it
        minari.load_dataset(tds.dataset_id(ENV, "medium"))
    monkey.undo()
    episodes = tds.episodes_of(tds.load_dataset(ENV, "random", work))
    tds.write_dataset(ENV, "random", episodes, {"ref_min_score": -1.0, "ref_max_score": 0.0}, work)
    assert not (work / f".staging-{dead}").exists()
    assert tds.load_dataset(ENV, "medium", work).total_steps == 400


def test_bad_arguments_are_refused_naming_them(tmp_path):
    """An unknown kind names 'kind' / 'kinds'; zero episodes names 'episodes'; mixing episodes of other seeds is
    refused."""
    with pytest.raises(ValueError, match="'kind' must be one of"):
        tds.dataset_id(ENV, "good")
    with pytest.raises(ValueError, match="'kinds' entries must be among"):
        tds.generate(ENV, ("random", "good"), root=tmp_path, episodes=1, progress=False)
    with pytest.raises(ValueError, match="'episodes' must be >= 1"):
        tds.generate(ENV, ("random",), root=tmp_path, episodes=0, progress=False)
    with pytest.raises(ValueError, match="same episodes"):
        tds.mixed_episodes([{"seed": 1}], [{"seed": 2}])
    assert not list(tmp_path.iterdir())


def test_the_offline_baselines_and_the_distilled_mpc_train_on_a_dataset(tiny, tmp_path, monkeypatch):
    """BC, TD3+BC (TorchRL's TD3BCLoss) and the distilled MPC (BC + one DAgger round labelled by the MPC) train on
    the tiny datasets and act in [-1, 1], each recording its dataset and a finite validation log; BC's mean squared
    error on the expert's actions is below half that of the zero action; the distilled MPC trains on the expert's
    400 samples plus one labelled episode; a saved policy loads with the same actions;
    make_controller("mpc-distilled") names the command where none is shipped."""
    from agents import make_controller
    from agents.mlp_policy import load_mlp_policy
    from training.offline import train_offline, transitions

    root, _ = tiny
    data = transitions(tds.episodes_of(tds.load_dataset(ENV, "expert", root)))
    obs = data["observation"][:50]
    for algo, hp in (("bc", {"steps": 300, "validation_every": 300, "dataset": "expert"}),
                     ("td3bc", {"steps": 40, "validation_every": 40, "batch_size": 32, "net_arch": [16]}),
                     ("distill", {"steps": 200, "validation_every": 200, "dagger_rounds": 1, "dagger_episodes": 1})):
        agent, rec = train_offline(ENV, algo, 0, root, hp)
        a = agent.predict(obs)[0]
        assert a.shape == (50, 1) and np.all(np.abs(a) <= 1.0), algo
        assert agent.meta["dataset"] == tds.dataset_id(ENV, hp.get("dataset", "expert" if algo == "distill"
                                                                   else "medium"))
        assert rec["log"] and all(math.isfinite(r["validation_return"]) for r in rec["log"])
        if algo == "bc":
            err = float(np.mean((agent.predict(data["observation"])[0] - data["action"]) ** 2))
            assert err < 0.5 * float(np.mean(data["action"] ** 2)), err
        if algo == "distill":
            assert agent.meta["training_samples"] == 400 + 200  # the expert's 400 and one labelled episode
    path = agent.save(tmp_path / "p.npz")
    np.testing.assert_array_equal(load_mlp_policy(path).predict(obs)[0], agent.predict(obs)[0])
    import agents.mlp_policy as mp

    monkeypatch.setattr(mp, "distilled_path", lambda env_id: tmp_path / "none" / f"mpc-distilled_{env_id}.npz")
    env = gym.make("FracVarOrderImpulse-v0")
    with pytest.raises(ValueError, match="python -m training.offline --env FracVarOrderImpulse-v0 --algos distill"):
        make_controller("mpc-distilled", env)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_every_task_has_its_datasets(env_id, tmp_path, monkeypatch):
    """For every registered task a one-episode dataset of each kind is written, loads with Minari, recovers the
    registered env, and the expert's normalised score is the S of its mean costs that training.evaluate gives."""
    from agents import make_controller

    rows = {r["kind"]: r for r in tds.generate(env_id, tds.KINDS, root=tmp_path, episodes=1, progress=False)}
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    for kind in tds.KINDS:
        ds = minari.load_dataset(tds.dataset_id(env_id, kind))
        assert ds.total_episodes == 1 and ds.recover_environment().spec.id == env_id
    res = evaluate(env_id, [("mpc", make_controller("mpc", gym.make(env_id)))], n_episodes=1,
                   seed=tds.DATASET_SEED_BASE, out_dir=None, plot=False, progress=False, verbose=False)
    s = next(r for r in res.summary if r["controller"] == "mpc")["S_of_means"]
    assert rows["expert"]["normalised_score"] == pytest.approx(s, abs=1e-9)


@pytest.mark.slow
def test_the_offline_table_scores_every_seed_and_ships_the_validation_choice(tiny, tmp_path, monkeypatch):
    """offline_benchmark with BC and the distilled MPC (2 seeds, tiny budgets) writes the table with the behaviour
    policy's and the MPC's rows, each algorithm's S per seed and its seed chosen by the validation S, puts the rows in
    the benchmark's table, and ships the chosen distilled MPC where make_controller("mpc-distilled") finds it, with
    its record."""
    import agents.mlp_policy as mp
    from agents import make_controller
    from training.offline import offline_benchmark

    root, _ = tiny
    monkeypatch.setattr(mp, "distilled_path", lambda env_id: tmp_path / f"mpc-distilled_{env_id}.npz")
    hp = {"bc": {"steps": 100, "validation_every": 100},
          "distill": {"steps": 100, "validation_every": 100, "dagger_rounds": 1, "dagger_episodes": 1}}
    (tmp_path / "bench").mkdir()
    (tmp_path / "bench" / f"{ENV}.md").write_text("| algo | S |\n")
    rows = offline_benchmark(ENV, ("bc", "distill"), (0, 1), root, tmp_path / "runs", tmp_path / "out", True, 2, hp,
                             benchmark_dir=tmp_path / "bench")
    by = {r["algo"]: r for r in rows}
    assert set(by) == {"medium (behaviour)", "mpc (expert)", "bc", "distill"}
    assert by["mpc (expert)"]["S"] > 0.99 and by["mpc (expert)"]["us_per_decision"] > by["distill"]["us_per_decision"]
    val = [float(v) for v in by["distill"]["validation_S"].split()]
    assert by["distill"]["shipped_seed"] == int(np.argmax(val))
    text = (tmp_path / "out" / f"{ENV}.md").read_text()
    assert "| distill | expert |" in text and "| medium (behaviour) | medium |" in text
    section = (tmp_path / "bench" / f"{ENV}.md").read_text()  # (the same rows in the benchmark's table)
    assert section.startswith("| algo | S |\n") and "| distill | expert |" in section
    shipped = make_controller("mpc-distilled", gym.make(ENV))
    assert shipped.meta["seed"] == by["distill"]["shipped_seed"]
    assert shipped.meta["validation_S"] == pytest.approx(max(val), abs=5e-4)  # (the table rounds to 3 decimals)
