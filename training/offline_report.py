"""The offline baselines' tables: ``docs/offline/<id>.md`` and the offline section of each benchmark table.

:func:`training.offline.offline_benchmark` writes ``<out>/<id>.csv`` (one row per policy: the behaviour policy,
the MPC expert, then BC, TD3+BC and the distilled MPC over their training seeds), ``<out>/<id>.md`` from it
(:func:`offline_markdown`), and puts the same rows in the benchmark's own table ``docs/benchmark/<id>.md``,
between the markers :data:`SECTION_BEGIN` and :data:`SECTION_END` (:func:`write_section`), beside the online
agents and the classical controllers scored on the same 20 evaluation episodes. ``python -m training.benchmark``
keeps that section when it rewrites a table (:func:`keep_section`), and ``python -m training.offline --sections``
rewrites every section from the CSVs without training, and the summary over the ids, ``docs/offline/README.md``
(:func:`summary_markdown`).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

SECTION_BEGIN = "<!-- offline section: python -m training.offline writes it, python -m training.benchmark keeps it -->"
SECTION_END = "<!-- end of the offline section -->"
COLUMNS = ("algo", "S", "S_std", "S_per_seed", "shipped_seed", "validation_S", "us_per_decision")
"""The columns of ``docs/offline/<id>.csv``."""
BEHAVIOUR, EXPERT = "medium (behaviour)", "mpc (expert)"
"""The labels of the behaviour policy of the ``medium`` dataset and of the ``expert`` dataset's MPC."""


def dataset_of(algo: str, defaults: dict[str, dict[str, Any]]) -> str:
    """The dataset a row of the offline table was trained on (``algo`` in ``defaults``) or collected as."""
    if algo in defaults:
        return str(defaults[algo]["dataset"])
    return "medium" if algo == BEHAVIOUR else "expert"


def _rows_table(rows: list[dict[str, Any]], defaults: dict[str, dict[str, Any]]) -> list[str]:
    lines = ["| policy | dataset | S | S per seed | validation S per seed | shipped seed | µs per decision |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        us = float(r["us_per_decision"])
        us_text = f"{us:.0f}" if math.isfinite(us) else ""
        lines.append(f"| {r['algo']} | {dataset_of(r['algo'], defaults)} | {float(r['S']):.3f} ± "
                     f"{float(r['S_std']):.3f} | {r['S_per_seed']} | {r['validation_S']} | {r['shipped_seed']} | "
                     f"{us_text} |")
    return lines


def offline_markdown(env_id: str, rows: list[dict[str, Any]], hyperparams: dict[str, dict[str, Any]],
                     episodes: int, defaults: dict[str, dict[str, Any]]) -> str:
    """The offline table of ``env_id`` (markdown): ``rows`` (:data:`COLUMNS`) scored on ``episodes`` evaluation
    episodes, and the ``hyperparams`` each algorithm was trained with."""
    from .hyperparameters import VALIDATION_SEED_BASE

    lines = [f"**{env_id}**: offline and imitation baselines, {episodes} evaluation episodes "
             f"(seeds 0..{episodes - 1}); "
             "S = (J_passive - J)/(J_passive - J_optimal) per episode, averaged; algorithm rows: mean ± std over the "
             "training seeds of each seed's mean S. The shipped seed: the best mean S on the validation episodes "
             f"(seeds {VALIDATION_SEED_BASE}..{VALIDATION_SEED_BASE + episodes - 1}).", "",
             *_rows_table(rows, defaults)]
    lines += ["", "Hyperparameters (`training.offline.DEFAULTS`, fixed beforehand): "
              + "; ".join(f"{a}: " + ", ".join(f"{k} {v}" for k, v in h.items()) for a, h in hyperparams.items())
              + "."]
    return "\n".join(lines) + "\n"


def write_tables(out: str | Path, env_id: str, rows: list[dict[str, Any]], episode_rows: list[dict[str, Any]],
                 hyperparams: dict[str, dict[str, Any]], episodes: int, defaults: dict[str, dict[str, Any]]) -> None:
    """``<out>/<env_id>.csv`` (``rows``, :data:`COLUMNS`), ``.md`` (:func:`offline_markdown`) and
    ``_episodes.csv`` (the per-episode S of ``episode_rows`` in the benchmark's format,
    :func:`training.benchmark_report.write_episode_scores`), each renamed into place once all are written."""
    from .benchmark_report import write_episode_scores
    from .run_folder import staged_files

    with staged_files(out) as stage:
        with (stage / f"{env_id}.csv").open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(COLUMNS))
            w.writeheader()
            w.writerows(rows)
        (stage / f"{env_id}.md").write_text(offline_markdown(env_id, rows, hyperparams, episodes, defaults))
        write_episode_scores(stage, env_id, episode_rows)


def read_rows(path: str | Path) -> list[dict[str, Any]]:
    """The rows of an offline table's CSV (``docs/offline/<id>.csv``), numbers as floats."""
    with Path(path).open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows or set(COLUMNS) - set(rows[0]):
        raise ValueError(f"{str(path)!r} is not an offline table (columns {COLUMNS}), got "
                         f"{sorted(rows[0]) if rows else 'no rows'}")
    for r in rows:
        for k in ("S", "S_std", "us_per_decision"):
            r[k] = float(r[k]) if r[k] != "" else math.nan
    return rows


def section(env_id: str, rows: list[dict[str, Any]], defaults: dict[str, dict[str, Any]]) -> str:
    """The offline section of the benchmark table of ``env_id``: ``rows`` with the markers around them."""
    lines = [SECTION_BEGIN, "",
             f"Offline and imitation baselines (the suite's group `offline`), trained on the Minari datasets of "
             f"[docs/datasets.md](../datasets.md) and scored on the same evaluation episodes as the table above, "
             f"beside their behaviour policy (`{BEHAVIOUR}`: the PD with the `medium` dataset's action noise) and "
             f"the `expert` dataset's MPC; `distill` is the distilled MPC (`make_controller(\"mpc-distilled\", env)`). "
             f"Rows: mean ± std over the training seeds; the shipped seed is chosen on the validation episodes. "
             f"Hyperparameters and the command: [docs/offline/{env_id}.md](../offline/{env_id}.md).", "",
             *_rows_table(rows, defaults), "", SECTION_END]
    return "\n".join(lines) + "\n"


def put_section(text: str, block: str) -> str:
    """``text`` (a benchmark table) with its offline section replaced by ``block`` (appended where it has none;
    ``block`` empty removes it)."""
    head, tail = text, ""
    if SECTION_BEGIN in text:
        head, _, rest = text.partition(SECTION_BEGIN)
        if SECTION_END not in rest:
            raise ValueError(f"the offline section has no end marker {SECTION_END!r}")
        tail = rest.partition(SECTION_END)[2].lstrip("\n")
    head = head.rstrip("\n") + "\n"
    return head + ("\n" + block if block else "") + (("\n" + tail) if tail else "")


def keep_section(old: str | Path, new: str | Path) -> None:
    """Copy the offline section of the table ``old`` (if it exists and has one) into the table ``new``."""
    old, new = Path(old), Path(new)
    text = old.read_text() if old.exists() else ""
    if SECTION_BEGIN in text:
        block = SECTION_BEGIN + text.partition(SECTION_BEGIN)[2].partition(SECTION_END)[0] + SECTION_END + "\n"
        new.write_text(put_section(new.read_text(), block))


def write_section(env_id: str, offline_dir: str | Path, benchmark_dir: str | Path,
                  defaults: dict[str, dict[str, Any]]) -> Path | None:
    """Put the rows of ``<offline_dir>/<env_id>.csv`` in ``<benchmark_dir>/<env_id>.md`` (atomically); returns
    the table's path, or None where there is no benchmark table of ``env_id``."""
    from .run_folder import write_text_atomic

    table = Path(benchmark_dir) / f"{env_id}.md"
    if not table.exists():
        return None
    src = Path(offline_dir) / f"{env_id}.csv"
    if not src.exists():
        raise FileNotFoundError(f"no offline table {str(src)!r}: run python -m training.offline --env {env_id} "
                                f"--out {offline_dir} first")
    rows = read_rows(src)
    write_text_atomic(table, put_section(table.read_text(), section(env_id, rows, defaults)))
    return table
def summary_markdown(offline_dir: str | Path, env_ids: list[str]) -> str:
    """One row per id of ``env_ids`` with an offline table in ``offline_dir``: the behaviour policy's S, BC's,
    TD3+BC's and the distilled MPC's (mean ± std over the seeds), the MPC's, and the microseconds per decision
    of the MPC and of the shipped distilled MPC with their ratio (markdown, each id linked to its table
    ``<id>.md`` beside it; ids without a table are left out)."""
    lines = ["| id | behaviour (medium) | BC | TD3+BC | MPC (expert) | distilled MPC | MPC µs per decision | "
             "distilled µs per decision | ratio |", "|---|---|---|---|---|---|---|---|---|"]
    for env_id in env_ids:
        path = Path(offline_dir) / f"{env_id}.csv"
        if not path.exists():
            continue
        by = {r["algo"]: r for r in read_rows(path)}
        cells = [f"{by[a]['S']:.3f} ± {by[a]['S_std']:.3f}" if a in by else ""
                 for a in (BEHAVIOUR, "bc", "td3bc", EXPERT, "distill")]
        mpc_us = by[EXPERT]["us_per_decision"] if EXPERT in by else math.nan
        dist_us = by["distill"]["us_per_decision"] if "distill" in by else math.nan
        ratio = f"{mpc_us / dist_us:.0f}" if math.isfinite(mpc_us) and math.isfinite(dist_us) else ""
        us = [f"{u:.0f}" if math.isfinite(u) else "" for u in (mpc_us, dist_us)]
        lines.append(f"| [`{env_id}`]({env_id}.md) | " + " | ".join(cells) + f" | {us[0]} | {us[1]} | {ratio} |")
    return "\n".join(lines) + "\n"


def write_summary(offline_dir: str | Path, env_ids: list[str]) -> Path:
    """``<offline_dir>/README.md``: the summary over ``env_ids`` (:func:`summary_markdown`) under a heading that
    says what the numbers are and which command wrote them (atomically)."""
    from .hyperparameters import VALIDATION_SEED_BASE
    from .run_folder import write_text_atomic

    text = ("# Offline baselines: every task\n\n"
            "S on the 20 evaluation episodes of each id (seeds 0..19, the benchmark's stored optimal costs), mean ± "
            "std over 3 training seeds (0, 1, 2) of each seed's mean S; the behaviour policy and the MPC: mean ± std "
            "over the episodes. Each algorithm's shipped seed is the best on the validation episodes (seeds "
            f"{VALIDATION_SEED_BASE}..{VALIDATION_SEED_BASE + 19}). µs per decision: the mean of a `predict` call "
            "over the evaluation episodes, the MPC and the shipped distilled MPC timed in the same run (two ids were "
            "trained at a time on the 2 shared cores, so each timing had another such job beside it). Each id's "
            "table links from the first column; how they are trained: [docs/datasets.md](../datasets.md). Written by "
            "`python -m training.offline --env ID --update-pretrained` (one id: 14-22 min on the 2 shared cores) "
            "and `python -m training.offline --env all --sections` (this table from the CSVs).\n\n"
            + summary_markdown(offline_dir, env_ids))
    path = Path(offline_dir) / "README.md"
    write_text_atomic(path, text)
    return path
