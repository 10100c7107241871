"""Bit-level fingerprints of the numbers the package produces, to check that a refactor changes none.

    python -m benchmarks.fingerprint --save before.json      # on the old code
    python -m benchmarks.fingerprint --compare before.json   # on the new code: lists every difference (new keys apart)

Each entry is the SHA-256 of the float64 bytes of one result, computed through the public API only
(so the same script runs on both sides of a refactor): ``simulate`` for every order law, both
schemes, two damping ratios and the direct method; ``BatchSolver`` batches of 5 rows (the vectorised
batch loops on one block; blocks of at most 3 rows, the single envs below, take the row path) and 300 rows
(the batch loops on several threads) under random forces; single and
vector envs of every registered id over 250 random steps with autoresets (observations, rewards,
flags, info); the tuned PD gains, the LQR gain, the optimal plan of one episode; the exact solution
and the paper's successive iteration. Hashes depend on the machine's floating-point libraries, so
compare runs on one machine.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys

import gymnasium as gym
import numpy as np

import fracdamp_env as fe
from fracdamp_env.envs import REGISTERED_IDS


def _h(*arrays: object) -> str:
    h = hashlib.sha256()
    for a in arrays:
        arr = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
        h.update(str(arr.shape).encode())
        h.update(arr.tobytes())
    return h.hexdigest()[:16]


def solver_prints(out: dict[str, str]) -> None:
    """simulate over laws x schemes x eta, the direct method, and BatchSolver batches."""
    rng = np.random.default_rng(0)
    control = 0.6 * np.sin(0.7 * np.arange(300)) * np.cos(0.05 * np.arange(300))
    laws = ["viscoelastic", "viscous-viscoelastic", "viscoelastic-viscous", 0.5, 0.88, 1.0]
    for law in laws:
        for scheme in ("trapezoid", "am3"):
            for eta in (0.05, 0.5):
                x0 = 0.2 if law != "viscoelastic-viscous" else 0.1
                tr = fe.simulate(law, eta=eta, x0=x0, v0=0.8, t_final=3.0, dt=0.01, control=control,
                                 scheme=scheme)
                out[f"simulate/{law}/{scheme}/eta={eta}"] = _h(tr.x, tr.v, tr.q, tr.d)
        tr = fe.simulate(law, eta=0.5, x0=0.1, v0=0.5, t_final=0.5, dt=0.01, control=control[:50],
                         method="direct", substeps=2)
        out[f"simulate-direct/{law}"] = _h(tr.x, tr.v, tr.q, tr.d)
    tr = fe.simulate(lambda x, v: 0.6 + 0.3 * np.tanh(x * x), eta=0.5, t_final=1.0, control=control[:100])
    out["simulate/callable"] = _h(tr.x, tr.v, tr.q, tr.d)
    tr = fe.simulate("viscoelastic", eta=0.5, t_final=2.0, dt=0.05, control=control[:40])
    out["simulate/dt=0.05"] = _h(tr.x, tr.v, tr.q, tr.d)
    for n in (5, 300):
        for scheme in ("trapezoid", "am3"):
            for law in ("viscoelastic", "viscous-viscoelastic"):
                params = [fe.OscillatorParams(eta=e, omega_n=w) for e, w in zip(rng.uniform(0.05, 1.0, n),
                                                                                 rng.uniform(1.0, 3.0, n),
                                                                                 strict=True)]
                bs = fe.BatchSolver(law, n, params, scheme=scheme)
                bs.reset(rng.uniform(-0.5, 0.5, n), rng.uniform(-1, 1, n))
                status = []
                for _ in range(60):
                    status.append(bs.step(rng.uniform(-1, 1, n)).copy())
                out[f"batch/{n}/{scheme}/{law}"] = _h(bs.get_state(), bs.derivative(), np.array(status))


def env_prints(out: dict[str, str]) -> None:
    """Single and vector envs of every id: observations, rewards, flags and info over 250 steps."""
    for env_id in REGISTERED_IDS:  # the earlier versions kept too: their numbers must not move
        for obs_mode in ("default", "full"):
            rng = np.random.default_rng(1)
            env = gym.make(env_id, observation=obs_mode)
            obs, info = env.reset(seed=3)
            rows = [obs]
            for _ in range(250):
                obs, r, term, trunc, info = env.step(rng.uniform(-1.2, 1.2, 1).astype(np.float32))
                rows.append(np.concatenate([obs, [r, term, trunc, info["cost"], info["energy"], info["derivative"]]]))
                if term or trunc:
                    obs, info = env.reset()
                    rows.append(obs)
            out[f"env/{env_id}/{obs_mode}"] = _h(np.concatenate([np.ravel(x) for x in rows]))
        for n in (5, 300):
            rng = np.random.default_rng(2)
            venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", observation="full",
                                eta_range=(0.3, 0.7))
            obs, info = venv.reset(seed=11)
            parts = [obs]
            for _ in range(250):
                obs, r, term, trunc, info = venv.step(rng.uniform(-1.2, 1.2, (n, 1)).astype(np.float32))
                parts += [obs, r, term, trunc, info["cost"], info["q"], info["energy"]]
            out[f"vector/{env_id}/{n}"] = _h(np.concatenate([np.ravel(p) for p in parts]))


def controller_prints(out: dict[str, str]) -> None:
    """PD gains, LQR gain, the optimal plan of one episode."""
    from agents import make_controller

    for env_id in ("FracVarOrderOscillator-v0", "FracVarOrderPrecision-v0", "FracVarOrderHarmonic-v0"):
        env = gym.make(env_id)
        env.reset(seed=0)
        pd = make_controller("pd", env)
        lqr = make_controller("lqr", env)
        out[f"pd/{env_id}"] = _h([pd.kp, pd.kd])
        out[f"lqr/{env_id}"] = _h(lqr.K)
    env = gym.make("FracVarOrderImpulse-v0")
    obs, _ = env.reset(seed=0)
    opt = make_controller("optimal", env)
    opt.predict(obs)
    out["optimal/FracVarOrderImpulse-v0"] = _h(opt.plans[-1].actions, [opt.plans[-1].cost])


def reference_prints(out: dict[str, str]) -> None:
    """The exact constant-order solution and the paper's successive iteration."""
    from fracdamp_env.paper import method as paper

    x, v = fe.exact_constant_order(np.linspace(0.0, 2.0, 9), 0.5, eta=0.5)
    out["exact/q=0.5"] = _h(x, v)
    for case in (1, 2):
        res = paper.successive_iteration(case, eta=0.5, t_final=0.2)
        out[f"paper/case{case}"] = _h(res.t, res.x, res.v, res.q, res.d)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--save", default=None)
    ap.add_argument("--compare", default=None)
    a = ap.parse_args(argv)
    out: dict[str, str] = {}
    for part in (solver_prints, env_prints, controller_prints, reference_prints):
        part(out)
    print(f"{len(out)} fingerprints")
    if a.save:
        with open(a.save, "w") as fh:
            json.dump(out, fh, indent=1)
    if a.compare:
        with open(a.compare) as fh:
            ref = json.load(fh)
        diff = sorted(k for k in ref if ref[k] != out.get(k))  # changed, or gone (None)
        new = sorted(set(out) - set(ref))
        for k in diff:
            print(f"  differs: {k}: {ref[k]} -> {out.get(k)}")
        for k in new:
            print(f"  new: {k}: {out[k]}")
        print(f"{len(ref) - len(diff)} of {len(ref)} identical" + (f"; {len(new)} new" if new else ""))
        return 1 if diff else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
