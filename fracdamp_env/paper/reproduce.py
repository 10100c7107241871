"""Reproduce the seed paper's Figures 4-7 and compare its frozen-order method with the memory-consistent model.

Run: ``python -m fracdamp_env.paper.reproduce --out results/paper`` (or ``--out docs/figures``).
Writes fig4.png (order laws), fig5.png / fig6.png (case 1 displacement / velocity),
fig7.png (case 2 displacement), each overlaying the paper's method
(:func:`fracdamp_env.paper.method.successive_iteration`) and :func:`fracdamp_env.simulate`
with q(t) in a second row; ``summary.md`` with the printed numbers and
max |x_paper - x_memory| per eta; and ``damped_frequency.md``
(:mod:`fracdamp_env.paper.damped_frequency`, skipped with ``--no-frequency``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from fracdamp_env.util.extras import require_extra

require_extra("plots", "python -m fracdamp_env.paper.reproduce")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fracdamp_env import simulate  # noqa: E402
from fracdamp_env.paper.method import PAPER_ETAS, constant_order_series, successive_iteration  # noqa: E402

ETA_LABELS = ("0.05", "0.5", "1", "√π")
DPI = 90


def run_cases() -> dict:
    """Both models for both cases and the four eta: {(case, eta): (paper, memory)}."""
    out = {}
    for case in (1, 2):
        for eta in PAPER_ETAS:
            paper = successive_iteration(case, eta=eta)
            law = "viscoelastic" if case == 1 else "viscous-viscoelastic"
            memory = simulate(law, eta=eta, x0=0.0, v0=1.0, t_final=6.0, dt=0.01)
            out[case, eta] = (paper, memory)
    return out


def fig4(path: Path) -> None:
    """Fig. 4 (q against v, eq. 4.1.8) and Fig. 3's two position laws (eq. 4.2.1)."""
    fig, ax = plt.subplots(1, 2, figsize=(8, 3))
    v = np.linspace(-3, 3, 301)
    ax[0].plot(v, 0.5 + 0.5 * np.tanh(np.abs(v)))
    ax[0].set(xlabel="velocity v (m/s)", ylabel="q", title="viscoelastic: 0.5 + 0.5 tanh|v|")
    r = np.linspace(-1, 1, 201)
    ax[1].plot(r, 0.5 * (1 + r**2), label="viscous-viscoelastic")
    ax[1].plot(r, 0.5 * (1 - r**2), label="viscoelastic-viscous")
    ax[1].set(xlabel="x / L", ylabel="q", title="position laws (eq. 4.2.1)")
    ax[1].legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def fig_response(path: Path, runs: dict, case: int, field: str, title: str) -> None:
    """One figure: ``field`` (x or v) and q(t) for the four eta, both models."""
    fig, ax = plt.subplots(2, 4, figsize=(12, 4.6), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    for k, eta in enumerate(PAPER_ETAS):
        paper, memory = runs[case, eta]
        ax[0, k].plot(paper.t, getattr(paper, field), label="paper (frozen order)")
        ax[0, k].plot(memory.t, getattr(memory, field), "--", label="memory-consistent")
        ax[1, k].plot(paper.t, paper.q)
        ax[1, k].plot(memory.t, memory.q, "--")
        ax[0, k].set_title(f"η = {ETA_LABELS[k]}")
        ax[1, k].set_xlabel("t (s)")
        for a in ax[:, k]:
            a.grid(alpha=0.3)
    ax[0, 0].set_ylabel("x (m)" if field == "x" else "v (m/s)")
    ax[1, 0].set_ylabel("q")
    ax[0, 0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def summary(runs: dict) -> str:
    """Markdown: printed numbers (paper vs ours) and max |x_paper - x_memory| per eta."""
    c1 = runs[1, 0.5][0]
    c2 = runs[2, 0.5][0]
    flip, _ = constant_order_series(0.01, 0.5, eta=0.5, n_iterates=4, damping_sign=-1.0)
    rows = [
        "| quantity | paper prints | ours |",
        "|---|---|---|",
        f"| case 1, q(0) (5.1.6) | 0.8807 | {c1.q[0]:.7f} |",
        f"| case 1, x(0.01) | 0.0099267 | {c1.x[1]:.7f} |",
        f"| case 1, v(0.01) | 0.984444 | {c1.v[1]:.6f} |",
        f"| case 1, q(0.01) | 0.877492 | {c1.q[1]:.6f} |",
        f"| case 2, x(0.01) (5.2.8) | 0.0100078 | {c2.x[1]:.7f} (with c → −c: {flip:.7f}) |",
        f"| case 2, q(0.01) | 0.50005 | {c2.q[1]:.5f} |",
        "",
        "| case | η | max \\|x_paper − x_memory\\| (m) | at t (s) | max \\|x\\| (m) | max \\|q_paper − q_memory\\| |",
        "|---|---|---|---|---|---|",
    ]
    for case in (1, 2):
        for k, eta in enumerate(PAPER_ETAS):
            p, m = runs[case, eta]
            d = np.abs(p.x - m.x)
            i = int(np.argmax(d))
            rows.append(f"| {case} | {ETA_LABELS[k]} | {d[i]:.4f} | {p.t[i]:.2f} | {np.max(np.abs(m.x)):.4f} | "
                        f"{np.max(np.abs(p.q - m.q)):.4f} |")
    return "\n".join(rows) + "\n"


def main(argv: list[str] | None = None) -> None:
    """Command line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/paper", help="output folder for the PNGs and tables")
    ap.add_argument("--no-frequency", action="store_true", help="skip the damped-frequency table")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    runs = run_cases()
    fig4(out / "fig4.png")
    fig_response(out / "fig5.png", runs, 1, "x", "Fig. 5: case 1 displacement (free, viscoelastic, x'(0) = 1)")
    fig_response(out / "fig6.png", runs, 1, "v", "Fig. 6: case 1 velocity")
    fig_response(out / "fig7.png", runs, 2, "x", "Fig. 7: case 2 displacement (impulse, viscous-viscoelastic)")
    text = summary(runs)
    (out / "summary.md").write_text(text)
    print(text)
    if not args.no_frequency:
        from .damped_frequency import main as freq_main

        freq_main(["--out", str(out)])
    print(f"wrote {out}/ in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
