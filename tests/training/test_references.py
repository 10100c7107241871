"""The stored optimal costs (training.references) are the optimal control's, and S computed against them is
the S of a full evaluation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from agents.pretrained import PRETRAINED_DIR
from training.evaluate import evaluate
from training.references import (
    OPTIMAL_COSTS_FILE,
    compute_optimal_costs,
    read_optimal_costs,
    store_optimal_costs,
    stored_optimal_costs,
)

ENV = "FracVarOrderOscillator-v0"
STORED = read_optimal_costs()
# the table (0...) and held-out (500_000...) blocks the pretrained tests read; the validation block only
# serves the benchmark's selection
CHECKED = [(e, s) for e in sorted(STORED) for s in sorted(STORED[e]) if s != 10_000]


def _shipped_blocks() -> list[tuple[str, int, int]]:
    """(env id, first seed, episodes) of every block a shipped agent's yml records."""
    out = set()
    for path in sorted(PRETRAINED_DIR.glob("*.yml")):
        if path == OPTIMAL_COSTS_FILE:
            continue
        meta = yaml.safe_load(path.read_text())
        for key in ("evaluation", "heldout", "check"):
            if key in meta and set(meta.get("env_kwargs") or {}) <= {"observation"}:
                out.add((meta["env_id"], meta[key]["seed"], meta[key]["episodes"]))
    return sorted(out)


PLAN_REL_TOL = 1e-6
"""How far two CPUs' plans of one episode may differ in J, relatively. The plan is L-BFGS-B from two starts,
stopped at a projected gradient of 1e-10 (:func:`agents.optimal.solve_episode`). It is deterministic on one machine
(``tests/agents/test_controllers.py`` plans twice), but its iterates follow the rounding of the CPU-dispatched numerical
libraries it runs on (the optimiser's, numpy's; the plant's compiled kernel gives the same bits compiled for numba's
generic CPU and for znver5), and in the flat valleys of this mildly non-convex problem two CPUs stop at points
whose J differ by more than the stopping test pins: 2.3e-7 relative on the memory task's held-out block between
the machine that stored it and an AVX-512 one (numba's CPU name znver5). A change of the plant, the reward or the
stored block moves J by orders of magnitude more, and S, reported to three digits, moves by ~1e-6 per 1e-6 of
J_optimal."""


@pytest.mark.slow
@pytest.mark.parametrize("env_id,first", CHECKED, ids=[f"{e}-{s}" for e, s in CHECKED])
def test_a_stored_block_is_what_the_optimal_control_plans(env_id, first):
    """The first episode of every stored block, planned afresh through the standard harness, costs what the
    file holds, to the tolerance two CPUs' plans agree to (:data:`PLAN_REL_TOL`)."""
    fresh = compute_optimal_costs(env_id, first, 1)[0]
    assert fresh == pytest.approx(STORED[env_id][first][0], rel=PLAN_REL_TOL, abs=0)


def test_every_block_a_shipped_agent_records_is_stored():
    """So tests/agents/test_pretrained.py never plans the optimum again (it would, silently, for a missing block)."""
    missing = [b for b in _shipped_blocks() if stored_optimal_costs(*b) is None]
    assert not missing, missing


def test_s_against_stored_costs_is_the_full_evaluations(tmp_path):
    """Two flagship episodes of the PD: with the optimal costs passed in, the same S to the last bit as the
    evaluation that plans them, the same return, and no optimal row."""
    full = evaluate(ENV, ["pd"], n_episodes=2, seed=3, out_dir=None, plot=False, progress=False, verbose=False)
    costs = [r.cost for r in full.records if r.controller == "optimal"]
    path = store_optimal_costs(ENV, 3, costs, tmp_path / "costs.yml")
    got = stored_optimal_costs(ENV, 3, 2, {"observation": "full"}, path)
    assert got == costs
    fast = evaluate(ENV, ["pd"], n_episodes=2, seed=3, out_dir=None, plot=False, progress=False, verbose=False,
                    optimal_costs=got)
    row = {r["controller"]: r for r in fast.summary}
    ref = {r["controller"]: r for r in full.summary}
    assert "optimal" not in row and set(row) == {"pd", "passive"}
    for lab in ("pd", "passive"):
        assert row[lab]["S_mean"] == ref[lab]["S_mean"] and row[lab]["return_mean"] == ref[lab]["return_mean"]
        assert row[lab]["S_of_means"] == ref[lab]["S_of_means"]  # the stored costs' mean, not a missing row's
    assert [e["S"] for e in fast.episodes if e["controller"] == "pd"] == \
        [e["S"] for e in full.episodes if e["controller"] == "pd"]


def test_stored_blocks_are_kept_apart_and_refused_for_another_plant(tmp_path):
    """``store_optimal_costs`` keeps blocks per env id and first seed, replacing only the same block;
    ``stored_optimal_costs`` gives a block's first n and None for a longer block, another seed or another plant; empty,
    NaN, zero or negative costs are refused naming 'costs' without a write."""
    path = tmp_path / "costs.yml"
    store_optimal_costs(ENV, 0, [1.0, 2.0], path)
    store_optimal_costs(ENV, 7, [3.0], path)
    store_optimal_costs("FracVarOrderImpulse-v0", 0, [4.0], path)
    store_optimal_costs(ENV, 0, [5.0, 6.0, 7.0], path)  # replaces its block only
    assert read_optimal_costs(path) == {ENV: {0: [5.0, 6.0, 7.0], 7: [3.0]}, "FracVarOrderImpulse-v0": {0: [4.0]}}
    assert stored_optimal_costs(ENV, 0, 2, None, path) == [5.0, 6.0]
    assert stored_optimal_costs(ENV, 0, 4, None, path) is None  # a longer block than stored
    assert stored_optimal_costs(ENV, 1, 1, None, path) is None  # another first seed
    assert stored_optimal_costs(ENV, 0, 1, {"eta": 0.3}, path) is None  # another plant
    for bad in ([], [1.0, math.nan], [0.0], [-1.0]):
        with pytest.raises(ValueError, match="'costs'"):
            store_optimal_costs(ENV, 0, bad, path)
    assert read_optimal_costs(path)[ENV][0] == [5.0, 6.0, 7.0]  # a refused call wrote nothing


@pytest.mark.parametrize("costs,controllers,exc,match", [
    ([1.0], ["pd"], ValueError, "2 costs"),
    ([1.0, math.nan], ["pd"], ValueError, "optimal_costs"),
    ([1.0, -1.0], ["pd"], ValueError, "costs > 0"),
    ("1.0", ["pd"], TypeError, "optimal_costs"),
    ([1.0, 1.0], ["pd", "optimal"], ValueError, "do not also list 'optimal'"),
])
def test_bad_optimal_costs_are_refused_before_any_episode(costs, controllers, exc, match):
    """``evaluate(optimal_costs=...)`` with a wrong count, a NaN, a negative cost, a string, or 'optimal' also listed
    raises the given error and message."""
    with pytest.raises(exc, match=match):
        evaluate(ENV, controllers, n_episodes=2, out_dir=None, plot=False, progress=False, verbose=False,
                 optimal_costs=costs)


def test_an_array_of_costs_is_taken():
    """``evaluate`` takes a NumPy array as ``optimal_costs``, and its summary then holds only the passive row."""
    fast = evaluate(ENV, ["passive"], n_episodes=2, out_dir=None, plot=False, progress=False, verbose=False,
                    optimal_costs=np.array([1e-3, 1e-3]))
    assert [r["controller"] for r in fast.summary] == ["passive"]
