"""Which scheme and sub-step count keep each registered task's episode error at today's default, at the least step time.

For every registered id, the episodes of seeds 0..``--episodes``-1 (the env's own starts and parameters) are
solved under a fixed random force sequence (a new uniform value in [-max_force, max_force] each decision,
seeded) by ``BatchSolver`` with

* the default: the trapezoid with the id's sub-steps (today's registered configuration);
* candidates: am3 with 1, 2, 3, 4, 6, 8, 10 sub-steps per decision, and the trapezoid with fewer sub-steps;
* the reference: the trapezoid with 16 times the default sub-steps and the "fine" memory (converged: its
  difference from am3 with 8 times the default sub-steps is printed as ``ref``).

The error is max |x - x_ref| over every decision of every episode. The step time is the median time of
``BatchSolver.step`` on one row (the single env's solver) over one episode, measured in the same run for all.
The proposal is the cheapest configuration whose error is at most the default's. Nothing is switched here: the
registered ids keep their scheme and sub-steps (a later decision).

Usage: python -m benchmarks.scheme_proposal [--episodes 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import fracdamp_env as fe
from fracdamp_env.envs import ENV_IDS


def _episodes(env_id: str, n: int) -> list[tuple]:
    out = []
    for seed in range(n):
        env = gym.make(env_id)
        env.reset(seed=seed)
        u = env.unwrapped
        s = u.solver
        out.append((u.config, u.params, float(s.x[0]), float(s.state[0, fe.layout.VI]), seed))
    return out


def _run(cfg, params, x0, v0, seed, scheme, substeps, accuracy="default"):
    """x at every decision and the median step time of one episode."""
    steps = int(round(cfg.horizon / cfg.stepping.dt))
    s = fe.BatchSolver(cfg.order_law, 1, params, dt=cfg.stepping.dt, substeps=substeps, horizon=cfg.horizon,
                       accuracy=accuracy, scheme=scheme)
    s.reset(x0, v0)
    rng = np.random.default_rng(1000 + seed)
    forces = rng.uniform(-cfg.actuator.max_force, cfg.actuator.max_force, steps)
    xs = np.empty(steps)
    times = []
    f = np.empty(1)
    for n in range(steps):
        f[0] = forces[n]
        t0 = time.perf_counter()
        st = s.step(f)
        times.append(time.perf_counter() - t0)
        if st[0]:
            return None, None
        xs[n] = s.x[0]
    return xs, statistics.median(times)


def main(argv: list[str] | None = None) -> None:
    """Print, per id, the default's and every candidate's error and step time, and the proposal."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=3)
    args = ap.parse_args(argv)
    if args.episodes < 1:
        raise SystemExit("--episodes must be >= 1")
    for env_id in ENV_IDS:
        eps = _episodes(env_id, args.episodes)
        sub0 = eps[0][0].substeps
        refs = [_run(c, p, x0, v0, sd, "trapezoid", 16 * sub0, "fine")[0] for c, p, x0, v0, sd in eps]
        checks = [_run(c, p, x0, v0, sd, "am3", 8 * sub0, "fine")[0] for c, p, x0, v0, sd in eps]
        ref_acc = max(float(np.max(np.abs(a - b))) for a, b in zip(refs, checks, strict=True))
        configs = [("trapezoid", sub0)] + [("am3", k) for k in (1, 2, 3, 4, 6, 8, 10)] + [
            ("trapezoid", k) for k in sorted({max(1, sub0 // 4), max(1, sub0 // 2), max(1, 3 * sub0 // 4)})
            if k < sub0]
        rows = []
        for scheme, k in configs:
            errs, times = [], []
            for (c, p, x0, v0, sd), ref in zip(eps, refs, strict=True):
                try:
                    xs, t = _run(c, p, x0, v0, sd, scheme, k)
                except ValueError as exc:  # am3 refuses steps it does not resolve
                    xs, t = None, str(exc)[:60]
                if xs is None:
                    errs = None
                    break
                errs.append(float(np.max(np.abs(xs - ref))))
                times.append(t)
            rows.append((scheme, k, None if errs is None else max(errs),
                         None if errs is None else statistics.median(times)))
        default_err, default_t = rows[0][2], rows[0][3]
        print(f"{env_id}: reference = trapezoid x{16 * sub0} fine (its distance to am3 x{8 * sub0}: {ref_acc:.1e})")
        for scheme, k, err, t in rows:
            if err is None:
                print(f"  {scheme:9} {k:3} sub-steps: refused or failed")
                continue
            print(f"  {scheme:9} {k:3} sub-steps: error {err:.2e}, step {t * 1e6:6.1f} us ({t / default_t:.2f}x)")
        ok = [r for r in rows if r[2] is not None and r[2] <= default_err]
        best = min(ok, key=lambda r: r[3])
        print(f"  proposal: {best[0]} with {best[1]} sub-steps: error {best[2]:.2e} <= {default_err:.2e}, "
              f"step time {best[3] / default_t:.2f}x the default's", flush=True)


if __name__ == "__main__":
    main()
