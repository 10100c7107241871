"""Statistics over the suite (training.suite): the pooled IQM, performance profiles, probability of improvement."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from scipy import stats as sps

pytest.importorskip("rliable")

from training.suite import PROFILE_TAUS, read_episode_scores, score_matrices, suite_statistics, write_suite  # noqa


def _rows(rng):
    rows = []
    for env_id, n_ep in (("A-v0", 6), ("B-v0", 4)):
        for ep in range(n_ep):
            base = rng.uniform(0.3, 0.9)
            rows.append({"env_id": env_id, "algo": "pd", "seed": "", "episode": ep, "S": base})
            for seed in range(3):
                rows.append({"env_id": env_id, "algo": "sac", "seed": str(seed), "episode": ep,
                             "S": min(1.0, base + 0.05 + 0.01 * seed)})  # above the PD on every task
                rows.append({"env_id": env_id, "algo": "td3", "seed": str(seed), "episode": ep, "S": base - 0.2})
    return rows


def test_the_suite_statistics_are_rliables_on_the_pooled_scores(tmp_path):
    """Score matrices of 3 x 10 (sac) and 1 x 10 (pd); each IQM is scipy's 25 % trimmed mean of the pooled scores (rel
    1e-12) inside its interval, profiles the fractions above each tau, P(sac > pd) = 1, P(td3 > pd) = 0, no pd-over-sac
    entry; the written markdown and png, and the same IQMs from the per-id files."""
    rows = _rows(np.random.default_rng(0))
    mats, tasks = score_matrices(rows)
    assert mats["sac"].shape == (3, 10) and mats["pd"].shape == (1, 10) and len(tasks["sac"]) == 10
    st = suite_statistics(rows, reps=100)
    for algo, m in mats.items():
        p, lo, hi = st["iqm"][algo]
        assert p == pytest.approx(sps.trim_mean(m.ravel(), 0.25), rel=1e-12)  # the IQM pools every entry
        assert lo <= p <= hi
        frac = st["profiles"][algo][0]
        np.testing.assert_allclose(frac, [(m > t).mean() for t in PROFILE_TAUS])
    assert st["improvement"][("sac", "pd")][0] == 1.0  # above on every task
    assert st["improvement"][("td3", "pd")][0] == 0.0
    assert ("pd", "sac") not in st["improvement"]  # only agents over classical controllers
    paths = write_suite(st, tmp_path)
    text = paths["markdown"].read_text()
    assert "| sac > pd | 1.000 |" in text and paths["png"].stat().st_size > 0
    # the same statistics read back from the per-id files the benchmark writes
    for env_id in ("A-v0", "B-v0"):
        with (tmp_path / f"{env_id}_episodes.csv").open("w", newline="") as f:
            w = csv.DictWriter(f, ["env_id", "algo", "seed", "episode", "S"])
            w.writeheader()
            w.writerows(r for r in rows if r["env_id"] == env_id)
    again = suite_statistics(read_episode_scores(tmp_path), reps=100)
    assert again["iqm"] == st["iqm"]


def test_an_incomplete_run_is_refused():
    """``score_matrices`` refuses rows lacking one seed's episode ("lacks the tasks") and a NaN score ("not finite")."""
    rows = _rows(np.random.default_rng(1))
    rows = [r for r in rows if not (r["algo"] == "sac" and r["seed"] == "1" and r["episode"] == 0)]
    with pytest.raises(ValueError, match="lacks the tasks"):
        score_matrices(rows)
    bad = _rows(np.random.default_rng(1))
    bad[0]["S"] = float("nan")
    with pytest.raises(ValueError, match="not finite"):
        score_matrices(bad)


def test_the_vectorised_improvement_bootstrap_is_rliables_statistic_and_resampling():
    """Each replicate is rliable's probability_of_improvement of runs drawn within each task, and the replicates
    have the distribution of rliable's StratifiedIndependentBootstrap (mean and spread, Monte-Carlo tolerance)."""
    from rliable import library as rly
    from rliable import metrics

    from training.suite import improvement_interval, improvement_samples

    rng = np.random.default_rng(3)
    x = rng.uniform(0.4, 1.0, size=(3, 12))
    y = rng.uniform(0.3, 0.9, size=(2, 12))
    y[:, 0] = x[0, 0]  # a tie counts one half
    # replicate 0 rebuilt from the same generator's draws: exactly rliable's statistic on that resample
    g = np.random.default_rng(0)
    ix, iy = g.integers(3, size=(1, 3, 12)), g.integers(2, size=(1, 2, 12))
    cols = np.arange(12)
    expect = metrics.probability_of_improvement(x[ix[0], cols], y[iy[0], cols])
    assert improvement_samples(x, y, reps=1)[0] == pytest.approx(expect, abs=1e-15)
    ours = improvement_samples(x, y, reps=20_000)
    state = np.random.get_state()
    try:
        np.random.seed(1)
        bs = rly.StratifiedIndependentBootstrap(x, y)
        theirs = bs.apply(lambda a, b: metrics.probability_of_improvement(a, b), 600).ravel()
    finally:
        np.random.set_state(state)
    se = theirs.std() / np.sqrt(theirs.size)
    assert abs(ours.mean() - theirs.mean()) < 5 * se
    assert ours.std() == pytest.approx(theirs.std(), rel=0.15)
    low, high = improvement_interval(x, y, reps=20_000)
    assert low < metrics.probability_of_improvement(x, y) < high
    with pytest.raises(ValueError, match="same tasks"):
        improvement_samples(x, y[:, :5], reps=10)


def test_the_offline_baselines_are_their_own_group(tmp_path):
    """Rows read with ``group="offline"`` (the files of training.offline) join the suite as the group ``offline``:
    the expert MPC's and the classical controllers' rows are left out (the benchmark's score the same episodes), the
    table and the CSV name each algorithm's group, ordered classical, online, offline, and the other algorithms'
    IQMs are those of the suite without them; a name in two groups is refused, and so is an unknown
    group."""
    from training.suite import read_episode_scores

    rows = _rows(np.random.default_rng(4))
    (tmp_path / "online").mkdir()
    (tmp_path / "offline").mkdir()
    with (tmp_path / "online" / "A-v0_episodes.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, ["env_id", "algo", "seed", "episode", "S"])
        w.writeheader()
        w.writerows(rows)
    with (tmp_path / "offline" / "A-v0_episodes.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, ["env_id", "algo", "seed", "episode", "S"])
        w.writeheader()
        for r in rows:
            if r["algo"] == "pd":
                w.writerow({**r, "algo": "mpc (expert)", "S": 1.0})
                w.writerow({**r, "algo": "passive", "S": 0.0})
                for seed in range(2):
                    w.writerow({**r, "algo": "bc", "seed": str(seed), "S": r["S"] - 0.1})
    offline = read_episode_scores(tmp_path / "offline", group="offline")
    assert {r["algo"] for r in offline} == {"bc"} and {r["group"] for r in offline} == {"offline"}
    online = read_episode_scores(tmp_path / "online")
    both = suite_statistics(offline + online, reps=50)
    alone = suite_statistics(online, reps=50)
    assert list(both["groups"].items()) == [("pd", "classical"), ("sac", "online"), ("td3", "online"),
                                            ("bc", "offline")]
    assert all(both["iqm"][a] == alone["iqm"][a] for a in alone["iqm"])
    assert both["improvement"][("bc", "pd")][0] == 0.0  # below the PD on every task
    paths = write_suite(both, tmp_path / "out")
    text = paths["markdown"].read_text()
    assert "| bc | offline |" in text and "| sac | online |" in text and "| pd | classical |" in text
    with paths["csv"].open() as f:
        assert [(r["algo"], r["group"]) for r in csv.DictReader(f)] == list(both["groups"].items())
    with pytest.raises(ValueError, match="'bc' is in the groups"):
        suite_statistics(offline + [{**offline[0], "group": "online"}], reps=10)
    with pytest.raises(ValueError, match="'group' must be one of"):
        read_episode_scores(tmp_path / "offline", group="imitation")
