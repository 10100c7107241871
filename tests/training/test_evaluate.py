"""The evaluation harness (issue 6): ordering of the controllers on every id, outputs, metrics, bad input."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from agents import ControllerError, PassiveController, PDController
from fracdamp_env.envs import ENV_IDS
from training.evaluate import EpisodeRecord, evaluate
from training.metrics import episode_metrics, settling_time

N_EPISODES = {"FracVarOrderOscillator-v0": 3, "FracVarOrderPrecision-v0": 3, "FracVarOrderImpulse-v0": 1,
              "FracVarOrderHarmonic-v0": 3, "FracVarOrderMemory-v0": 1,  # (the memory task: one, to save time)
              "FracVarOrderSeismic-v1": 2}


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_ordering_on_every_registered_id(env_id):
    """On every evaluation episode: J_optimal <= J_LQR and J_PD < J_passive; every controller's S in the
    summary is the mean over the episodes of (J_passive - J) / (J_passive - J_optimal) of that episode's costs
    (not the S of the mean costs, which is ``S_of_means``), so PD and LQR score in (0, 1].

    (FracVarOrderImpulse-v0 starts every episode from the same state, so one episode covers it.)
    """
    res = evaluate(env_id, n_episodes=N_EPISODES[env_id], out_dir=None, progress=False, verbose=False)
    jp, jpd, jl, jo = (res.costs(c) for c in ("passive", "pd", "lqr", "optimal"))
    assert np.all(jo <= jl), (jo, jl)
    assert np.all(jpd < jp), (jpd, jp)
    assert np.all(jo <= jpd)
    assert np.all(jo < jp)  # a gap in every episode, so S is defined in each
    for row in res.summary:
        j = res.costs(row["controller"])
        assert j.size == N_EPISODES[env_id]
        assert row["S_mean"] == pytest.approx(np.mean((jp - j) / (jp - jo)), rel=1e-12, abs=1e-15), row
        assert row["S_of_means"] == pytest.approx((jp.mean() - j.mean()) / (jp.mean() - jo.mean()), rel=1e-12,
                                                  abs=1e-15), row
    S = {r["controller"]: r["S_mean"] for r in res.summary}
    assert 0.0 < S["pd"] <= 1.0 and 0.0 < S["lqr"] <= 1.0, S
    assert res.optimal_check["max_pg_norm"] < 1e-6
    assert res.optimal_check["plan_vs_env_cost_rel"] < 1e-9


def test_outputs_and_reward_contract(tmp_path):
    """A 2-episode evaluation writes non-empty summary.md, summary.csv, episodes.csv and trajectories.png (rows passive,
    pd, optimal; 6 episodes); each record has 201 states, 200 actions, return = -cost (rel 1e-12) and the documented
    Riemann-sum cost (rel 1e-6); the markdown shows the pd row with kp=1.2."""
    res = evaluate("FracVarOrderOscillator-v0", ["passive", ("pd", PDController(kp=1.2, kd=0.9))], n_episodes=2,
                   out_dir=tmp_path, progress=False, verbose=False)
    folder = tmp_path / "FracVarOrderOscillator-v0"
    for name in ("summary.md", "summary.csv", "episodes.csv", "trajectories.png"):
        assert (folder / name).stat().st_size > 0
    rows = list(csv.DictReader((folder / "summary.csv").open()))
    assert [r["controller"] for r in rows] == ["passive", "pd", "optimal"]  # optimal added for S
    eps = list(csv.DictReader((folder / "episodes.csv").open()))
    assert len(eps) == 6
    for rec in res.records:
        assert rec.x.size == 201 and rec.u.size == 200  # 200 steps of 0.05 s
        assert rec.ret == pytest.approx(-rec.cost, rel=1e-12)  # no termination: J = -return
        # the env's cost is the documented Riemann sum
        a = rec.u / 1.0
        J = np.sum(0.05 * (rec.x[1:] ** 2 + (rec.v[1:] / 2.0) ** 2 + 0.1 * a**2))
        assert rec.cost == pytest.approx(J, rel=1e-6)  # float32 actions in the env
    assert "| pd |" in res.markdown and "kp=1.2" in res.markdown


def test_metrics_known_answers():
    """For x = 0.5 exp(-t): the settling time within one dt after ln(0.5 / (0.02 A0)), ISE to 2 % and IAE, ITAE to 1 %
    of their integrals, peak_x 0.5, rms_u and max_u 0.2; ``settling_time`` is NaN for a sine and 0 for zeros."""
    dt = 0.01
    t = dt * np.arange(601)
    x = 0.5 * np.exp(-t)
    rec = EpisodeRecord("c", 0, 0, t, x, -x, np.full(601, 0.5), np.full(600, -0.2), 1.0, -1.0, False)
    m = episode_metrics(rec, dt, omega_n=2.0)
    # A0 = hypot(0.5, 0.5/2); x <= 0.02 A0 from t = ln(0.5 / (0.02 A0)) on
    a0 = math.hypot(0.5, 0.25)
    t_s = math.log(0.5 / (0.02 * a0))
    assert t_s <= m["t_s"] < t_s + dt
    assert m["ISE"] == pytest.approx(0.125 * (1 - math.exp(-12)), rel=2e-2)  # Riemann sum of int x^2
    assert m["IAE"] == pytest.approx(0.5 * (1 - math.exp(-6)), rel=1e-2)
    assert m["ITAE"] == pytest.approx(0.5 * (1 - 7 * math.exp(-6)), rel=1e-2)
    assert m["peak_x"] == 0.5 and m["rms_u"] == pytest.approx(0.2) and m["max_u"] == pytest.approx(0.2)
    assert math.isnan(settling_time(t, np.sin(t), 0.1))  # never settles
    assert settling_time(t, np.zeros(601), 0.1) == 0.0


class _Bad(PassiveController):
    def __init__(self, value):
        super().__init__()
        self.value = value

    def act(self, obs):
        return self.value

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.asarray(self.value, dtype=np.float32), state


@pytest.mark.parametrize(
    ("kwargs", "err", "match"),
    [
        ({"env_id": "NoSuchEnv-v0"}, ValueError, "unknown env id 'NoSuchEnv-v0'"),
        ({"env_id": 3}, TypeError, "'env_id'"),
        ({"n_episodes": 0}, ValueError, "'n_episodes' must be >= 1, got 0"),
        ({"n_episodes": -2}, ValueError, "'n_episodes'"),
        ({"n_episodes": 2.5}, TypeError, "'n_episodes' must be an integer"),
        ({"controllers": [("nan", _Bad([math.nan]))]}, ControllerError, "controller 'nan' returned a non-finite"),
        ({"controllers": [("wide", _Bad([0.1, 0.2]))]}, ControllerError, r"controller 'wide' .* shape \(2,\)"),
        ({"controllers": ["no-such-controller"]}, ValueError, "unknown controller 'no-such-controller'"),
        ({"controllers": [("x", object())]}, TypeError, "controller 'x' has no predict"),
    ],
)
def test_bad_input_fails_clearly(kwargs, err, match):
    """``evaluate`` with an unknown or non-string env id, a bad n_episodes, a controller giving NaN or (2,) actions, an
    unknown name or an object without predict raises the given error and message; ControllerError is a ValueError."""
    args = {"env_id": "FracVarOrderOscillator-v0", "controllers": ["passive"], "n_episodes": 1, "out_dir": None,
            "progress": False, "verbose": False, **kwargs}
    with pytest.raises(err, match=match):
        evaluate(**args)
    assert issubclass(ControllerError, ValueError)
