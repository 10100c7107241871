"""Each piece of physics has one definition: a reward weight or a new order law is an edit of one file.

Both tests edit a copy of the package (one file each) and run the edited copy in a subprocess,
where every consumer must follow the edit: the env's reward, the controllers' plant model and
cost, the law evaluation from Python, the solver, the compiled batch loop and the law's gradient.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import fracdamp_env
from fracdamp_env.kernel.iteration import Q_TOL

ROOT = Path(__file__).resolve().parents[2]


def _copy_package(tmp_path: Path) -> Path:
    pkg = tmp_path / "fracdamp_env"
    shutil.copytree(Path(fracdamp_env.__file__).parent, pkg,
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc", "*.sha256"))
    return pkg


def _edit(path: Path, old: str, new: str) -> None:
    src = path.read_text()
    assert src.count(old) == 1, f"{path.name}: anchor not found once: {old!r}"
    path.write_text(src.replace(old, new))


def _run(tmp_path: Path, code: str) -> dict:
    """Run ``code`` with the edited copy first on the path (agents and training from the repository)."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT")}
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), str(ROOT)])
    prelude = ("import json, fracdamp_env; from pathlib import Path; "
               f"assert Path(fracdamp_env.__file__).parent == Path({str(tmp_path / 'fracdamp_env')!r})\n")
    out = subprocess.run([sys.executable, "-c", prelude + code], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


REWARD_PROBE = """
import gymnasium as gym, numpy as np
from agents.base import plant_from_env, plant_from_solver
from fracdamp_env.envs.task_config import make_config
env = gym.make("FracVarOrderOscillator-v0")
env.reset(seed=3)
u = env.unwrapped
plant = plant_from_env(env)
rows = []
for a in (0.7, -0.4, 0.2):
    a = float(np.float32(a))  # the action the env receives
    _, r, _, _, info = env.step(np.array([a], np.float32))
    rows.append([float(u.solver.x[0]), float(u.solver.v[0]), a, r, info["cost"],
                 float(plant.stage_cost(np.array([u.solver.x[0]]), np.array([u.solver.v[0]]), np.array([a]))[0])])
cfg = make_config()
w = cfg.reward
print(json.dumps({"rows": rows, "config": [w.position_weight, w.velocity_weight, w.action_cost],
                  "plant": [plant.position_weight, plant.velocity_weight, plant.action_cost],
                  "solver_plant": plant_from_solver(u.solver, horizon=1).position_weight,
                  "dt": u.config.stepping.dt, "omega": u.config.plant.omega_n, "controllers": controllers()}))
"""

CONTROLLERS_PROBE = """
def controllers(**kwargs):
    \"\"\"What the model-based controllers make of an env built with ``kwargs``: the LQR gain, the PD's tuned
    gains and tuning cost, the optimal plan's cost and actions (the episode of seed 3).\"\"\"
    import gymnasium as gym
    from agents.classical import PDController
    from agents.lqr import LQRController
    from agents.optimal import OptimalControl
    env = gym.make("FracVarOrderOscillator-v0", **kwargs)
    env.reset(seed=3)
    lqr = LQRController(env)
    pd = PDController(env)  # (its tuning resets the env to its training seeds)
    env.reset(seed=3)
    plan = OptimalControl(env).plan()
    return {"lqr_K": lqr.K.ravel().tolist(), "pd": [pd.kp, pd.kd, pd.tuning["train_cost"]],
            "plan_cost": plan.cost, "plan_actions": plan.actions.tolist()}
"""


@pytest.mark.slow
def test_changing_a_reward_weight_is_one_edit(tmp_path):
    """The default w_x lives in envs/reward.py alone: changing it there changes the env's reward, the
    config, the plant every model-based controller designs on, and the controllers: the LQR gain, the PD's
    tuned gains and tuning cost and the optimal plan are those of an env made with the new weight."""
    pkg = _copy_package(tmp_path)
    _edit(pkg / "envs" / "reward.py", "POSITION_WEIGHT = 1.0\n", "POSITION_WEIGHT = 3.0\n")
    got = _run(tmp_path, CONTROLLERS_PROBE + REWARD_PROBE)
    assert got["config"] == [3.0, 1.0, 0.1]
    assert got["plant"] == [3.0, 1.0, 0.1] and got["solver_plant"] == 3.0
    dt, om = got["dt"], got["omega"]
    for x, v, a, r, cost, plant_cost in got["rows"]:
        expected = (3.0 * x * x + (v / om) ** 2 + 0.1 * a * a) * dt
        assert r == pytest.approx(-expected, rel=1e-12) and cost == pytest.approx(expected, rel=1e-12)
        assert plant_cost == pytest.approx(expected, rel=1e-12)
    # and in this (unedited) process the same weight passed as a kwarg gives the same rewards
    env = gym.make("FracVarOrderOscillator-v0", position_weight=3.0)
    env.reset(seed=3)
    for (_, _, a, r, _, _) in got["rows"]:
        assert env.step(np.array([a], np.float32))[1] == r
    # the controllers themselves: the edited default gives the LQR gain, the PD's tuning and the optimal plan
    # of w_x = 3 passed explicitly (the same computation, so the same numbers bit for bit), which differ
    # from those of the unedited default w_x = 1
    scope: dict = {}
    exec(CONTROLLERS_PROBE, scope)  # noqa: S102 - the probe's own function, run in this process
    explicit, default = scope["controllers"](position_weight=3.0), scope["controllers"]()
    assert got["controllers"] == explicit
    for key in ("lqr_K", "pd", "plan_cost"):
        assert not np.allclose(explicit[key], default[key], rtol=1e-3), key


LAW = "0.6 + 0.3 * (v * v) / (1.0 + v * v)"  # a velocity law with q in [0.6, 0.9)

LAW_PROBE = """
import math, numpy as np, gymnasium as gym
import fracdamp_env.kernel.orders as ko
from fracdamp_env import LAW_NAMES, make_law, simulate
law = make_law("test-law")
env = gym.make("FracVarOrderOscillator-v0", order_law="test-law")
obs, _ = env.reset(seed=0)
u = env.unwrapped
steps = []
for a in (0.9, -0.5, 0.3, 0.0, -0.8):
    obs, r, term, trunc, info = env.step(np.array([a], np.float32))
    steps.append([float(u.solver.x[0]), float(u.solver.v[0]), info["q"], float(obs[2]), r])
tr = simulate("test-law", x0=0.1, v0=0.5, t_final=1.0, dt=0.01)
n = 8
x = np.linspace(-0.5, 0.5, n); v = np.linspace(-2.0, 2.0, n)
q = np.empty(n); st = np.zeros(n, np.int64)
ko.law_rows(ko.TEST_LAW, np.ones(n), np.ones(n), x, v, q, st, n)
p = np.array([1.0, 4.0, 1.0, 1.0, 1.0])
grad = [list(ko.order_grad(ko.TEST_LAW, p, 0.1, vi)) for vi in (-1.3, 0.4)]
lane = [list(ko.order_grad_lane(ko.TEST_LAW, 1.0, 0.1, vi)) for vi in (-1.3, 0.4)]

# The batch layout: 8 rows (above SMALL_BATCH, so the compiled block loops and the batch-layout VJP; below
# parallel_min_rows, so one thread) against 8 one-row solvers (the row path), from the same starts.
from fracdamp_env import BatchSolver
from fracdamp_env.gradients import step_vjp
from fracdamp_env.kernel.rows import SMALL_BATCH
n = 8
x0 = np.linspace(-0.4, 0.4, n); v0 = np.linspace(-1.5, 1.5, n); f = np.linspace(-0.8, 0.8, n)
big = BatchSolver("test-law", n)
rows = [BatchSolver("test-law", 1) for _ in range(n)]
big.reset(x0, v0)
for i, r in enumerate(rows):
    r.reset(x0[i], v0[i])
forward_equal = []
for k in range(5):
    big.step(f * (k + 1) / 5)
    for i, r in enumerate(rows):
        r.step(f[i:i + 1] * (k + 1) / 5)
    forward_equal.append(bool(np.array_equal(big.get_state(), np.vstack([r.get_state() for r in rows]))))
cot = np.random.default_rng(0).normal(size=big.state.shape)
g_big = step_vjp(big, f, cot)
g_rows = [step_vjp(r, f[i:i + 1], cot[i:i + 1]) for i, r in enumerate(rows)]
rel = {}
for name in ("state", "force", "params"):
    got = getattr(g_big, name)
    ref = np.concatenate([getattr(g, name) for g in g_rows])
    fin = np.isfinite(ref)
    scale = 1e-12 * np.max(np.abs(ref[fin]))
    rel[name] = [bool(np.array_equal(fin, np.isfinite(got))),
                 float(np.max(np.abs(got[fin] - ref[fin]) / (np.abs(ref[fin]) + scale)))]
batch = {"n": n, "small": SMALL_BATCH, "parallel_min": BatchSolver.parallel_min_rows, "forward_equal": forward_equal,
         "q": big.q.tolist(), "v": big.v.tolist(), "status": g_big.status.tolist(), "vjp_rel": rel}
print(json.dumps({"names": list(LAW_NAMES), "call": law(0.1, 0.7), "guided": law.has_guide, "steps": steps,
                  "traj_q": tr.q.tolist(), "traj_v": tr.v.tolist(), "rows_q": q.tolist(), "rows_st": st.tolist(),
                  "grad": grad, "lane": lane, "batch": batch}))
"""


def _law(v: float) -> float:
    return 0.6 + 0.3 * (v * v) / (1.0 + v * v)


@pytest.mark.slow
def test_adding_an_order_law_is_one_edit(tmp_path):
    """A new named law written into kernel/orders.py alone (a code, its name, a branch in order_at,
    order_grad, order_grad_lane and law_rows) is known by name to make_law and gym.make, steps the env and
    the solver, runs in the compiled batch loop, and differentiates for the adjoint.

    The batch loop and the batch-layout adjoint are checked on an 8-row solver (more than SMALL_BATCH rows,
    fewer than parallel_min_rows: the compiled block loops in one thread) against eight 1-row solvers (the
    row path) from the same starts under the same forces: the forward steps bit for bit, step_vjp's
    cotangents to 1e-10 relative (test_gradients' bound: the batch layout's vectorised special functions
    differ from the row path's by a few ulp). The trapezoid, the envs' default scheme; am3 takes the law
    through the same functions."""
    pkg = _copy_package(tmp_path)
    orders = pkg / "kernel" / "orders.py"
    _edit(orders, "\nNAMED = {\n", "\nTEST_LAW = 5\n\nNAMED = {\n")
    _edit(orders, '    "viscoelastic-viscous": VISCOELASTIC_VISCOUS,\n}',
          '    "viscoelastic-viscous": VISCOELASTIC_VISCOUS,\n    "test-law": TEST_LAW,\n}')
    _edit(orders, "    else:\n        q = math.nan\n        st = ORDER_RANGE\n    if st == OK",
          f"    elif law == TEST_LAW:\n        q = {LAW}\n"
          "    else:\n        q = math.nan\n        st = ORDER_RANGE\n    if st == OK")
    _edit(orders, "    return 0.0, 0.0\n",
          "    if law == TEST_LAW:\n        return 0.0, 0.6 * v / ((1.0 + v * v) ** 2)\n    return 0.0, 0.0\n")
    _edit(orders, "    return 0.0, 0.0, 0.0\n",
          "    if law == TEST_LAW:\n        return 0.0, 0.6 * v / ((1.0 + v * v) ** 2), 0.0\n"
          "    return 0.0, 0.0, 0.0\n")
    _edit(orders, "    else:\n        for i in range(n):\n            q_[i] = math.nan",
          "    elif law == TEST_LAW:\n        for i in range(n):\n"
          "            q_[i], st_[i] = order_at(TEST_LAW, gl_[i], qc_[i], x_[i], v_[i])\n"
          "    else:\n        for i in range(n):\n            q_[i] = math.nan")
    got = _run(tmp_path, LAW_PROBE)
    assert got["names"][-1] == "test-law" and not got["guided"]
    assert got["call"] == pytest.approx(_law(0.7), abs=1e-15)
    for _x, v, q_info, q_obs, r in got["steps"]:
        assert q_info == pytest.approx(_law(v), abs=2 * Q_TOL)  # the order iteration's tolerance
        assert q_obs == pytest.approx(_law(v), abs=1e-6)  # float32 observation
        assert math.isfinite(r)
    assert got["traj_q"] == pytest.approx([_law(v) for v in got["traj_v"]], abs=2 * Q_TOL)
    assert got["rows_st"] == [0] * 8
    assert got["rows_q"] == pytest.approx([_law(v) for v in np.linspace(-2.0, 2.0, 8)], abs=1e-15)
    for vi, (gx, gv), (lx, lv, lg) in zip((-1.3, 0.4), got["grad"], got["lane"], strict=True):
        fd = (_law(vi + 1e-6) - _law(vi - 1e-6)) / 2e-6
        assert gx == 0.0 and gv == pytest.approx(fd, rel=1e-7)
        assert lx == 0.0 and lg == 0.0 and lv == pytest.approx(gv, rel=1e-15)
    b = got["batch"]
    assert b["small"] < b["n"] < b["parallel_min"]  # the block loops, one thread
    assert all(b["forward_equal"]), b["forward_equal"]  # bit for bit after each of the 5 steps
    assert b["q"] == pytest.approx([_law(v) for v in b["v"]], abs=2 * Q_TOL)  # it stepped the new law
    assert b["status"] == [0] * b["n"]
    for name, (same_finite, rel) in b["vjp_rel"].items():
        assert same_finite and rel <= 1e-10, (name, rel)
    # the unedited package's trajectory under the viscoelastic law differs: the edit was what ran
    ref = fracdamp_env.simulate("viscoelastic", x0=0.1, v0=0.5, t_final=1.0, dt=0.01)
    assert np.max(np.abs(np.asarray(got["traj_q"]) - ref.q)) > 0.05
