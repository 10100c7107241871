"""Accuracy of the fast solver at the paper's settings (dt = 0.01 on [0, 6], omega_n = 2, v0 = 1).

For every damping ratio eta in {0.05, 0.5, 1, sqrt(pi)} and order in {0.5, 0.88, 0.99, 1,
viscoelastic, viscous-viscoelastic, viscoelastic-viscous} it prints

* err: max |x - x_ref| of the default solver (default memory, the scheme's default
  steps per dt: 4 for the trapezoid, 2 for am3 with ``--scheme am3``);
* order: observed convergence order log2(err(h) / err(h/2)) from the same solver with
  twice the sub-steps;

with x_ref exact for constant q (Talbot inversion of the Laplace transform, or the
matrix exponential at q = 1) and, for variable q, Richardson-extrapolated runs of the
direct method with 16 and 32 sub-steps (its own convergence is printed as ref_acc:
the difference from the extrapolation of 8 and 16 sub-steps).

Usage: python -m benchmarks.accuracy [--stride 3] [--scheme trapezoid|am3] [--substeps N]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from fracdamp_env import simulate
from fracdamp_env.model.params import SCHEMES, default_substeps
from fracdamp_env.reference.exact import exact_constant_order, half_order_closed_form

ETAS = (0.05, 0.5, 1.0, math.sqrt(math.pi))
LAWS = (0.5, 0.88, 0.99, 1.0, "viscoelastic", "viscous-viscoelastic", "viscoelastic-viscous")


def reference(law, eta: float, stride: int) -> tuple[np.ndarray, float]:
    """Reference x on every ``stride``-th grid point and its estimated accuracy."""
    t = np.arange(601) * 0.01
    ts = t[::stride]
    if isinstance(law, float):
        if law == 0.5:
            return half_order_closed_form(ts, eta=eta), 1e-15
        return exact_constant_order(ts, law, eta=eta)[0], 1e-15
    runs = {s: simulate(law, eta=eta, method="direct", substeps=s).x[::stride] for s in (8, 16, 32)}
    r1 = (4 * runs[16] - runs[8]) / 3
    r2 = (4 * runs[32] - runs[16]) / 3
    return r2, float(np.max(np.abs(r2 - r1)))


def main() -> None:
    """Print the accuracy table."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stride", type=int, default=3, help="compare on every STRIDE-th point of the dt grid")
    ap.add_argument("--scheme", choices=SCHEMES, default="trapezoid", help="time-stepping scheme of the fast solver")
    ap.add_argument("--substeps", type=int, default=None, help="steps per dt (default: the scheme's default)")
    args = ap.parse_args()
    sub = default_substeps(args.scheme) if args.substeps is None else args.substeps
    print(f"scheme {args.scheme}, {sub} steps per dt (order from {sub} and {2 * sub})")
    print(f"{'eta':>7} {'law':>22} {'err':>10} {'err(h/2)':>10} {'order':>6} {'ref_acc':>9}  ok")
    worst, min_order = 0.0, math.inf
    t0 = time.perf_counter()
    for eta in ETAS:
        for law in LAWS:
            xref, acc = reference(law, eta, args.stride)
            e1 = np.max(np.abs(simulate(law, eta=eta, scheme=args.scheme, substeps=sub).x[:: args.stride] - xref))
            e2 = np.max(np.abs(simulate(law, eta=eta, scheme=args.scheme, substeps=2 * sub).x[:: args.stride]
                               - xref))
            order = math.log2(e1 / e2)
            worst, min_order = max(worst, e1), min(min_order, order)
            ok = e1 <= 1e-5 and order >= 1.9 and acc <= 1e-8
            flag = "yes" if ok else "NO"
            print(f"{eta:7.4f} {law!s:>22} {e1:10.2e} {e2:10.2e} {order:6.2f} {acc:9.1e}  {flag}", flush=True)
    print(f"worst max|x - x_ref| = {worst:.2e} (target 1e-5); lowest order = {min_order:.2f} (target 1.9); "
          f"{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
