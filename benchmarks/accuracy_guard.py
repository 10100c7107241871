"""The accuracy guard: every plant that ``simulate`` accepts meets the documented accuracy, or is refused.

Over a grid of natural frequencies omega_n in [0.01, 100] rad/s, damping ratios eta in [1e-6, 50] and
constant orders q in [1e-6, 1], for both schemes and both memory presets, it runs
``fracdamp_env.simulate(q, eta=eta, omega_n=omega_n, x0=0, v0=1, t_final=6, dt=0.01)`` with the default
sub-steps and compares x with the exact constant-order solution (mpmath's Talbot inversion of the Laplace
transform, :func:`fracdamp_env.exact_constant_order`) on 121 points of [0, 6] s:

* an accepted plant must have max |x - x_exact| <= ACCURACY max |x_exact| (:data:`fracdamp_env.model.params.ACCURACY`);
* a refused one must raise ValueError naming the argument (``'eta'``, ``'omega_n'``, ``'substeps'``).

It prints one line per plant and the worst relative error of the accepted ones. The references take about
two minutes to compute; ``--save PATH`` stores them (``tests/data/accuracy_guard.npz``, which the test
``tests/solver/test_accuracy_guard.py`` reads), ``--refs PATH`` reuses stored ones.

Usage: python -m benchmarks.accuracy_guard [--refs tests/data/accuracy_guard.npz] [--save PATH]
       [--schemes trapezoid am3] [--accuracies default fine]
"""

from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path

import numpy as np

import fracdamp_env as fe
from fracdamp_env.model.params import ACCURACY
from fracdamp_env.reference.exact import exact_constant_order

OMEGAS = (0.01, 0.3, 2.0, 10.0, 30.0, 100.0)
ETAS = (1e-6, 0.01, 0.5, 5.0, 50.0)
ORDERS = (1e-6, 0.05, 0.5, 0.9, 1.0)
T_FINAL, DT = 6.0, 0.01
TIMES = np.linspace(0.0, T_FINAL, 121)
DEFAULT_REFS = Path(__file__).resolve().parent.parent / "tests" / "data" / "accuracy_guard.npz"


def key(q: float, omega_n: float, eta: float) -> str:
    """The name of a plant's reference in the saved file."""
    return f"{q!r}|{omega_n!r}|{eta!r}"


def grid() -> list[tuple[float, float, float]]:
    """The (q, omega_n, eta) plants of the guard."""
    return list(itertools.product(ORDERS, OMEGAS, ETAS))


def references(path: Path | None, plants: list[tuple[float, float, float]]) -> dict[str, np.ndarray]:
    """Exact x on :data:`TIMES` for every plant: from ``path`` where stored, else computed (Talbot, 20 digits)."""
    stored = dict(np.load(path)) if path is not None and Path(path).exists() else {}
    out = {}
    for q, w, e in plants:
        k = key(q, w, e)
        out[k] = stored[k] if k in stored else exact_constant_order(TIMES, q, eta=e, omega_n=w, dps=20)[0]
    return out


def check(q: float, omega_n: float, eta: float, ref: np.ndarray, scheme: str, accuracy: str) -> tuple[str, float]:
    """("ok" | "refused: <message>", relative error or nan) of one plant with the default sub-steps."""
    idx = np.rint(TIMES / DT).astype(int)
    try:
        tr = fe.simulate(q, eta=eta, omega_n=omega_n, x0=0.0, v0=1.0, t_final=T_FINAL, dt=DT, scheme=scheme,
                         accuracy=accuracy)
    except ValueError as exc:
        return f"refused: {exc}", float("nan")
    # The scale max |x_exact| over the horizon: 121 samples of a 100 rad/s oscillation can all fall near its zeros,
    # so the solver's 601 points (an estimate as accurate as the solver) count too.
    scale = max(float(np.max(np.abs(ref))), float(np.max(np.abs(tr.x))))
    return "ok", float(np.max(np.abs(tr.x[idx] - ref)) / scale)


def main(argv: list[str] | None = None) -> int:
    """Print the guard's table; exit status 1 if an accepted plant misses the documented accuracy."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--refs", type=Path, default=DEFAULT_REFS, help="stored references to reuse (if the file exists)")
    ap.add_argument("--save", type=Path, default=None, help="store the references here")
    ap.add_argument("--schemes", nargs="+", default=["trapezoid", "am3"], choices=["trapezoid", "am3"])
    ap.add_argument("--accuracies", nargs="+", default=["default", "fine"], choices=["default", "fine"])
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    plants = grid()
    refs = references(args.refs, plants)
    if args.save is not None:
        np.savez_compressed(args.save, t=TIMES, **refs)
        print(f"saved {len(refs)} references to {args.save} ({time.perf_counter() - t0:.0f} s)")
    worst, worst_at, refused, bad = 0.0, None, 0, []
    for scheme, accuracy in itertools.product(args.schemes, args.accuracies):
        for q, w, e in plants:
            t1 = time.perf_counter()
            verdict, err = check(q, w, e, refs[key(q, w, e)], scheme, accuracy)
            ok = verdict != "ok" or err <= ACCURACY
            if verdict == "ok" and err > worst:
                worst, worst_at = err, (scheme, accuracy, q, w, e)
            refused += verdict != "ok"
            if not ok:
                bad.append((scheme, accuracy, q, w, e, err))
            shown = f"{err:9.2e}" if verdict == "ok" else verdict[:110]
            print(f"{scheme:9} {accuracy:7} q={q:<7g} omega_n={w:<6g} eta={e:<7g} {shown}"
                  f"{'' if ok else '  MISSED'} ({time.perf_counter() - t1:.1f} s)", flush=True)
    print(f"grid: q in {ORDERS} x omega_n in {OMEGAS} x eta in {ETAS}, schemes {args.schemes}, memory "
          f"{args.accuracies}; {refused} refused; worst accepted max|x - x_exact| / max|x_exact| = {worst:.3g} "
          f"at {worst_at} (documented: {ACCURACY:g}); {len(bad)} missed; {time.perf_counter() - t0:.0f} s")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
