"""Cost of the plant's vector-Jacobian product against its forward step, in the same run.

For N in (1, 1024) flagship plants (viscoelastic, eta = 0.05, dt = 0.05 s; the trapezoid with 20 sub-steps, and
``--scheme am3`` with its default sub-steps) at a state reached by 20 random intervals, it times (medians of
``--repeats`` calls):

* ``BatchSolver.step``: the production forward step (vectorised batch loops at N = 1024);
* ``fracdamp_env.gradients.vjp.step_rows``: the forward pass the VJP uses (row by row, storing every sub-step);
* ``fracdamp_env.gradients.vjp.step_vjp``: that forward pass plus the reverse pass (state, force, parameters);

and prints the ratios step_vjp / BatchSolver.step (target <= 3) and step_vjp / step_rows. The step and the VJP are
timed in pairs, one right after the other, and the ratio printed is the median of the per-pair ratios (with the
10th-90th percentile range): on these shared cores the load drifts between two separate series of timings, which
moved the ratio of separate medians by up to 1.7x between runs of the same code.

Usage: python -m benchmarks.vjp_cost [--repeats 20] [--scheme trapezoid am3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import fracdamp_env as fe
from fracdamp_env.gradients.vjp import step_rows, step_vjp


def _median_time(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _paired(fa, fb, repeats: int) -> tuple[float, float, float, float, float]:
    """(median time of fa, of fb, median of the per-pair ratios fb/fa, its 10th and 90th percentiles), fa and fb
    timed one right after the other ``repeats`` times (after one untimed call of each)."""
    fa()
    fb()
    ta, tb = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fa()
        t1 = time.perf_counter()
        fb()
        t2 = time.perf_counter()
        ta.append(t1 - t0)
        tb.append(t2 - t1)
    ratios = np.array(tb) / np.array(ta)
    lo, hi = np.percentile(ratios, [10, 90])
    return statistics.median(ta), statistics.median(tb), float(np.median(ratios)), float(lo), float(hi)


def main(argv: list[str] | None = None) -> None:
    """Print the timings and ratios."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--scheme", nargs="+", default=["trapezoid"], choices=["trapezoid", "am3"])
    args = ap.parse_args(argv)
    if args.repeats < 1:
        raise SystemExit("--repeats must be >= 1")
    for scheme, n in ((sc, n) for sc in args.scheme for n in (1, 1024)):
        rng = np.random.default_rng(0)
        s = fe.BatchSolver("viscoelastic", n, fe.OscillatorParams(eta=0.05), dt=0.05, scheme=scheme)
        s.threads = 1  # one thread for all three, so the ratios compare the same work
        s.reset(rng.uniform(-0.4, 0.4, n), rng.uniform(-0.8, 0.8, n))
        for f in rng.uniform(-1, 1, (20, n)):
            s.step(f)
        state = s.get_state()
        force = rng.uniform(-1, 1, n)
        cot = rng.normal(size=state.shape)

        def forward(s=s, state=state, force=force):
            s.set_state(state)
            s.step(force)

        t_rows = _median_time(lambda s=s, force=force, state=state: step_rows(s, force, state), args.repeats)
        t_step, t_vjp, ratio, lo, hi = _paired(
            forward, lambda s=s, force=force, cot=cot, state=state: step_vjp(s, force, cot, state), args.repeats)
        print(f"{scheme:9} N = {n:5} ({s.substeps} sub-steps): BatchSolver.step {t_step * 1e6:9.1f} us, "
              f"step_rows {t_rows * 1e6:9.1f} us, "
              f"step_vjp {t_vjp * 1e6:9.1f} us; step_vjp / step = {ratio:.2f} [{lo:.2f}, {hi:.2f}] (target <= 3), "
              f"step_vjp / step_rows = {t_vjp / t_rows:.2f}", flush=True)


if __name__ == "__main__":
    main()
