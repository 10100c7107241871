"""Damped frequency and decay of the variable-order oscillator (the paper's open question, section 6 (ii)).

For each damping ratio of the paper and each order law, the free response x(0) = 0,
x'(0) = 1 m/s (m = 1 kg, omega_n = 2 rad/s, 20 s) is simulated by the memory-consistent
solver (:func:`fracdamp_env.simulate`) and by the paper's frozen-order method
(:func:`fracdamp_env.paper.method.frozen_order`); omega_d and the decay rate are measured with
:func:`fracdamp_env.paper.free_response.measure_free_response` and compared with the paper's classical
omega_n sqrt(1 - eta^2), the exact q = 1 limit of the model (zeta = eta sqrt(omega_n)),
the equivalent linearisation and the complex pole (constant orders).

Run: ``python -m fracdamp_env.paper.damped_frequency [--out DIR]`` (writes ``damped_frequency.md``).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from fracdamp_env import LeftGuideError, OrderRangeError, simulate
from fracdamp_env.paper.free_response import equivalent_linearisation, measure_free_response
from fracdamp_env.paper.method import PAPER_ETAS, frozen_order
from fracdamp_env.reference.exact import complex_pole

LAWS = (0.5, 0.88, 0.99, 1.0, "viscoelastic", "viscous-viscoelastic", "viscoelastic-viscous")
ETA_LABELS = {PAPER_ETAS[0]: "0.05", PAPER_ETAS[1]: "0.5", PAPER_ETAS[2]: "1", PAPER_ETAS[3]: "√π"}


def _fmt(v: float | None, nd: int = 3) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{nd}f}"


def _measure(fn, omega_n: float) -> tuple[str, str, str]:
    try:
        tr = fn()
    except LeftGuideError as exc:
        t = str(exc).split("at t = ")[-1].split(":")[0] if "at t = " in str(exc) else "?"
        return "left guide", f"(t≈{t})", ""
    except OrderRangeError as exc:  # pragma: no cover - reported, not expected
        return "order error", str(exc)[:20], ""
    m = measure_free_response(tr.t, tr.x, omega_n=omega_n)
    return _fmt(m.omega_d), _fmt(m.decay), f"{m.regime} ({m.n_crossings})"


def table(t_final: float = 20.0, dt: float = 0.01, omega_n: float = 2.0) -> str:
    """The Markdown table of measured (omega_d, decay, regime) per eta and law, both models."""
    lines = [
        "| η | law | ω_d memory | decay memory | regime memory (crossings) | ω_d paper | decay paper "
        "| regime paper (crossings) | ω_d lin. | decay lin. | ω_d pole | decay pole |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for eta in PAPER_ETAS:
        for law in LAWS:
            mem = _measure(lambda law=law, eta=eta: simulate(law, eta=eta, omega_n=omega_n, x0=0.0, v0=1.0,
                                                             t_final=t_final, dt=dt), omega_n)
            fro = _measure(lambda law=law, eta=eta: frozen_order(law, eta=eta, omega_n=omega_n, v0=1.0,
                                                                 t_final=t_final, dt=dt), omega_n)
            lin = pole = None
            if isinstance(law, float):
                lin = equivalent_linearisation(law, eta=eta, omega_n=omega_n)
                pole = complex_pole(law, eta=eta, omega_n=omega_n)
            lin_s = (_fmt(lin[0]), _fmt(lin[1])) if lin else ("–", "–")
            pole_s = (_fmt(pole.imag), _fmt(-pole.real)) if pole else ("–", "–")
            name = f"q = {law}" if isinstance(law, float) else law
            lines.append(f"| {ETA_LABELS[eta]} | {name} | {' | '.join(mem)} | {' | '.join(fro)} | "
                         f"{' | '.join(lin_s)} | {' | '.join(pole_s)} |")
    head = [
        "Classical references (ω_n = 2 rad/s): the paper's ω_n·sqrt(1 − η²) = "
        + ", ".join(f"{_fmt(omega_n * math.sqrt(1 - e * e)) if e < 1 else '–'} (η = {ETA_LABELS[e]})"
                    for e in PAPER_ETAS)
        + "; the q = 1 limit of the model has ζ = η·sqrt(ω_n) = "
        + ", ".join(f"{e * math.sqrt(omega_n):.3f}" for e in PAPER_ETAS) + ".",
        "",
    ]
    return "\n".join(head + lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    """Command line: print the table and write it to ``<out>/damped_frequency.md``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/paper", help="output folder")
    ap.add_argument("--t-final", type=float, default=20.0, help="length of each free response (s)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    text = table(t_final=args.t_final)
    (out / "damped_frequency.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
