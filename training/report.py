"""The tables and figures of an evaluation (:func:`training.evaluate.evaluate`): summary, markdown, CSV, plot."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np

METRICS = ("return", "J", "ISE", "IAE", "ITAE", "t_s", "peak_x", "rms_u", "max_u", "S")
STRUCTURAL = ("peak_x_rel", "rms_x_rel", "peak_acc_rel", "peak_x", "rms_x", "peak_acc", "max_u")
"""The structural-control criteria of a seismic task (:func:`training.evaluate.structural_criteria`): peak and
RMS relative displacement and peak absolute acceleration, each relative to the passive structure in the same
episode (then averaged), their absolute values (m, m, m/s^2) and the peak control force (N)."""


def _fmt(m: float, s: float, digits: int = 4) -> str:
    """``mean ± std`` with ``digits`` significant digits; a std at rounding level prints as 0."""
    if not math.isfinite(m):
        return "n/a"
    if s <= 1e-12 * max(abs(m), 1e-300):
        s = 0.0
    return f"{m:.{digits}g} ± {s:.2g}"


def summarise(labels: list[str], records: list[Any], optimal_costs: list[float] | None = None) -> list[dict[str, Any]]:
    """One row per controller: mean and std over its episodes of every metric, settled and terminated counts,
    and the S of the mean costs (against the optimal control's records, or its stored ``optimal_costs``)."""
    rows = []
    jp = np.mean([r.cost for r in records if r.controller == "passive"])
    jo = np.mean(optimal_costs if optimal_costs else [r.cost for r in records if r.controller == "optimal"])
    for lab in labels:
        recs = [r for r in records if r.controller == lab]
        row: dict[str, Any] = {"controller": lab, "episodes": len(recs)}
        for k in METRICS + tuple(m for m in STRUCTURAL[:-1] if recs and m in recs[0].metrics and m not in METRICS):
            vals = np.array([r.metrics[k] for r in recs], dtype=float)
            ok = vals[np.isfinite(vals)]
            row[f"{k}_mean"] = float(np.mean(ok)) if ok.size else math.nan
            row[f"{k}_std"] = float(np.std(ok)) if ok.size else math.nan
        row["settled"] = int(np.sum(np.isfinite([r.metrics["t_s"] for r in recs])))
        row["terminated"] = int(sum(r.terminated for r in recs))
        row["S_of_means"] = float((jp - row["J_mean"]) / (jp - jo)) if jp != jo else math.nan
        rows.append(row)
    return rows


def _table(env_id: str, summary: list[dict[str, Any]], n: int, seeds: list[int]) -> str:
    head = ("| controller | J | return | S | ISE | IAE | ITAE | t_s (2 %) [s] | settled | peak abs x [m] "
            "| RMS u [N] | max abs u [N] |")
    lines = [f"**{env_id}**: {n} episodes, seeds {seeds[0]}..{seeds[-1]}; mean ± std over episodes; "
             "S = (J_passive − J)/(J_passive − J_optimal) per episode, then averaged.", "", head,
             "|" + "---|" * 12]
    for r in summary:
        lines.append(
            f"| {r['controller']} | {_fmt(r['J_mean'], r['J_std'], 5)} "
            f"| {_fmt(r['return_mean'], r['return_std'], 5)} | {_fmt(r['S_mean'], r['S_std'], 3)} "
            f"| {_fmt(r['ISE_mean'], r['ISE_std'])} "
            f"| {_fmt(r['IAE_mean'], r['IAE_std'])} | {_fmt(r['ITAE_mean'], r['ITAE_std'])} "
            f"| {_fmt(r['t_s_mean'], r['t_s_std'])} | {r['settled']}/{r['episodes']} "
            f"| {_fmt(r['peak_x_mean'], r['peak_x_std'])} | {_fmt(r['rms_u_mean'], r['rms_u_std'])} "
            f"| {_fmt(r['max_u_mean'], r['max_u_std'])} |")
    if summary and "peak_acc_rel_mean" in summary[0]:
        lines += ["", "Structural criteria (the seismic task): each relative to the passive structure in the same "
                  "episode, then averaged; absolute values beside.", "",
                  "| controller | peak x / passive | RMS x / passive | peak abs. acceleration / passive "
                  "| peak abs x [m] | RMS x [m] | peak abs. acceleration [m/s^2] | peak abs u [N] |", "|" + "---|" * 8]
        for r in summary:
            lines.append("| " + r["controller"] + " | " + " | ".join(_fmt(r[f"{k}_mean"], r[f"{k}_std"], 3)
                                                                  for k in STRUCTURAL) + " |")
    return "\n".join(lines)


def plot_trajectories(env_id: str, records: list[Any], labels: list[str], path: Path) -> None:
    """x(t), q(t) and u(t) of episode 0 for every controller, to ``path`` (PNG); on a seismic task the ground
    acceleration a_g of the episode above them and the absolute acceleration below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = next(r for r in records if r.episode == 0)
    seismic = getattr(first, "ground", None) is not None
    fig, axes = plt.subplots(5 if seismic else 3, 1, figsize=(8, 12 if seismic else 8), sharex=True)
    if seismic:
        axes[0].step(first.t[:-1], first.ground, where="post", color="0.3")
        axes[0].set_ylabel("a_g [m/s²]")
    main = axes[1:4] if seismic else axes
    for lab in labels:
        rec = next(r for r in records if r.controller == lab and r.episode == 0)
        main[0].plot(rec.t, rec.x, label=lab)
        main[1].plot(rec.t, rec.q, label=lab)
        main[2].step(rec.t[:-1], rec.u, where="post", label=lab)
        if seismic:
            axes[4].plot(rec.t[1:], rec.acc, label=lab, lw=0.8)
    main[0].set_ylabel("x [m]" + (" (relative to the ground)" if seismic else ""))
    main[1].set_ylabel("q")
    main[2].set_ylabel("u [N]")
    if seismic:
        axes[4].set_ylabel("x'' + a_g [m/s²]")
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(f"{env_id}, episode 0 (seed {records[0].seed})")
    main[0].legend(loc="upper right", fontsize=7)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def report_markdown(env_id: str, summary: list[dict[str, Any]], n: int, seeds: list[int],
                    gains: dict[str, dict[str, float]], opt: dict[str, float], wall: float) -> str:
    """The summary table with the S of means, the gains, the optimal control's convergence and the wall time."""
    md = _table(env_id, summary, n, seeds)
    extra = ["S of means (J_passive − mean J)/(J_passive − J_optimal): "
             + ", ".join(f"{r['controller']} {r['S_of_means']:.4g}" for r in summary)]
    if gains:
        extra.append("Gains: " + "; ".join(f"{k}: " + ", ".join(f"{g}={v:.4g}" for g, v in d.items())
                                           for k, d in gains.items()))
    if opt:
        extra.append("Optimal control: " + ", ".join(f"{k}={v:.3g}" for k, v in opt.items()))
    extra.append(f"Wall time {wall:.1f} s.")
    return md + "\n\n" + "\n".join(extra) + "\n"


def write_outputs(out_dir: str | Path | None, env_id: str, md: str, summary: list[dict[str, Any]],
                  episodes: list[dict[str, Any]], records: list, labels: list[str], plot: bool) -> dict[str, Path]:
    """``out_dir/<env_id>/``: summary.md, summary.csv, episodes.csv and (``plot``) trajectories.png."""
    paths: dict[str, Path] = {}
    if out_dir is None:
        return paths
    folder = Path(out_dir) / env_id
    folder.mkdir(parents=True, exist_ok=True)
    paths["markdown"] = folder / "summary.md"
    paths["markdown"].write_text(md)
    paths["summary_csv"] = folder / "summary.csv"
    _write_csv(paths["summary_csv"], summary)
    paths["episodes_csv"] = folder / "episodes.csv"
    _write_csv(paths["episodes_csv"], episodes)
    if plot:
        paths["png"] = folder / "trajectories.png"
        plot_trajectories(env_id, records, labels, paths["png"])
    return paths
