"""Fault injection on training runs: train and benchmark killed at random points, and second writers.

A tiny benchmark (PPO on the flagship, seed 0, ``--timesteps`` B, 2 episodes) is run once uninterrupted: its tables
are the reference. Then, each trial in a fresh folder:

* ``train-SIGINT`` / ``train-SIGKILL``: ``training.train`` of that run over a complete run of another budget B2
  (the previous model), killed after a uniformly random time in [0, T] (T: the uninterrupted train's duration);
* ``bench-SIGINT`` / ``bench-SIGKILL``: ``training.benchmark`` with budget B2 over the complete reference runs,
  killed likewise;
* ``second-writer``: ``training.train`` with budget B2 over the complete reference run, and a second
  ``training.train`` with budget B started at a random time into the same folder.

After each trial: every run folder that :func:`training.run_folder.check_complete` accepts must be complete (its
model loads, its config's budget is the manifest's), the run folder must hold the previous complete run or a new
complete one (no model lost), and ``benchmark --reuse`` with budget B must give tables identical to the reference
(the wall-clock column aside; with ``--tables-every K`` only every K-th trial runs it, the others compare the model
``--reuse`` would take with the reference's, parameter for parameter). Prints each trial and the totals (JSON with
``--json``).

Usage: python -m benchmarks.faults [--trials 20] [--writers 10] [--budget 10240] [--other 20480] [--seed 0]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ENV = "FracVarOrderOscillator-v0"
ROOT = Path(__file__).resolve().parents[1]


def _train_cmd(save: Path, budget: int) -> list[str]:
    return [sys.executable, "-m", "training.train", "--algo", "ppo", "--env", ENV, "--timesteps", str(budget),
            "--save-dir", str(save), "--log-dir", str(save.parent / "tb"), "--no-compare"]


def _bench_cmd(work: Path, budget: int, reuse: bool) -> list[str]:
    return [sys.executable, "-m", "training.benchmark", "--env", ENV, "--algos", "ppo", "--seeds", "0",
            "--timesteps", str(budget), "--episodes", "2", "--out", str(work / "out"), "--runs-dir",
            str(work / "runs"), *(["--reuse"] if reuse else [])]


def _run(cmd: list[str], kill_after: float | None = None, sig: int = signal.SIGINT) -> tuple[int, float, str]:
    """Run ``cmd`` (killed with ``sig`` after ``kill_after`` s); returns (exit code, seconds, stderr)."""
    t0 = time.monotonic()
    # SIGINT as a terminal sends it: the child starts with the default disposition even where this script runs in
    # the background (where a shell would have it ignored)
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    if kill_after is not None:
        try:
            proc.wait(timeout=kill_after)
        except subprocess.TimeoutExpired:
            proc.send_signal(sig)
    _, err = proc.communicate(timeout=900)
    return proc.returncode, time.monotonic() - t0, err


def _drop_wall_clock(text: str, suffix: str) -> str:
    """``text`` (a markdown or CSV table file) without its wall-clock column: the only column that differs between
    two uninterrupted runs."""
    import csv
    import io

    if suffix == ".csv":
        rows = list(csv.reader(io.StringIO(text)))
        if not rows:
            return text
        keep = [i for i, h in enumerate(rows[0]) if "wall" not in h]
        return "\n".join(",".join(r[i] for i in keep if i < len(r)) for r in rows)
    out, drop = [], None
    for line in text.splitlines():
        if line.startswith("|"):
            cells = line.split("|")
            if drop is None or not line.strip("|-: "):
                drop = next((i for i, c in enumerate(cells) if "wall-clock" in c), drop)
            if drop is not None and drop < len(cells):
                cells = cells[:drop] + cells[drop + 1:]
            line = "|".join(cells)
        else:
            drop = None
        out.append(line)
    return "\n".join(out)


def _tables(out: Path) -> dict[str, str]:
    """The benchmark's tables (markdown and CSV) without their wall-clock column."""
    return {f.name: _drop_wall_clock(f.read_text(), f.suffix) for f in sorted(out.glob(f"{ENV}*"))
            if f.suffix in (".md", ".csv")}


def _same_policy(a: Path, b: Path) -> bool:
    """Whether two SB3 model zips hold the same policy parameters, tensor for tensor (their bytes differ: a zip
    records when each entry was written)."""
    import zipfile

    import torch

    def params(z: Path) -> dict:
        with zipfile.ZipFile(z) as zf:
            return torch.load(io.BytesIO(zf.read("policy.pth")), map_location="cpu", weights_only=True)

    pa, pb = params(a), params(b)
    return pa.keys() == pb.keys() and all(torch.equal(pa[k], pb[k]) for k in pa)


def _complete_folders_are_true(models: Path) -> tuple[int, int]:
    """(accepted, false): run folders check_complete accepts, and those of them that are not truly complete (the
    model does not load, or the config's budget is not the manifest's)."""
    import yaml

    from agents.pretrained import load_model
    from training.run_folder import RunFolderError, check_complete

    accepted = false = 0
    for d in sorted(p for p in models.iterdir() if p.is_dir()) if models.exists() else []:
        try:
            m = check_complete(d)
        except RunFolderError:
            continue
        accepted += 1
        try:
            cfg = yaml.safe_load((d / "config.yml").read_text())
            load_model("ppo", d / "model.zip", d / "obs_norm.json", normalize=cfg.get("normalize"))
            false += int(int(cfg["timesteps"]) != int(m["timesteps"]))
        except Exception:  # noqa: BLE001  (anything that fails to load counts)
            false += 1
    return accepted, false


def main() -> None:
    """Run the trials of the module docstring and print the totals."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=20, help="kills per kind (train/bench x SIGINT/SIGKILL)")
    ap.add_argument("--writers", type=int, default=10, help="second-writer trials")
    ap.add_argument("--budget", type=int, default=10240)
    ap.add_argument("--other", type=int, default=20480)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tables-every", type=int, default=1,
                    help="run benchmark --reuse and compare its tables every K-th trial (1: every trial); in the "
                         "others compare the policy --reuse would take with the reference's, tensor for tensor")
    ap.add_argument("--kinds", nargs="+", default=["train-SIGINT", "train-SIGKILL", "bench-SIGINT", "bench-SIGKILL",
                                                   "writer"], help="which kinds of trial to run")
    ap.add_argument("--json", default=None, help="write the trials and totals to this file")
    a = ap.parse_args()
    rng = random.Random(a.seed)
    base = Path(tempfile.mkdtemp(prefix="faults-"))
    ref = base / "ref"
    rc, t_bench, err = _run(_bench_cmd(ref, a.budget, reuse=False))
    if rc != 0:
        raise SystemExit(f"the reference benchmark failed: {err}")
    reference = _tables(ref / "out")
    rc, t_again, _ = _run(_bench_cmd(ref, a.budget, reuse=True))
    same = rc == 0 and _tables(ref / "out") == reference
    rc, t_train, _ = _run(_train_cmd(base / "t" / "models", a.other))
    print(f"reference: benchmark {t_bench:.0f} s, --reuse identical to it: {same}; train of {a.other} steps "
          f"{t_train:.0f} s", flush=True)
    run_name = f"ppo_{ENV}_s0"
    ref_model = ref / "runs" / "models" / run_name / "model.zip"
    kinds = [("train", signal.SIGINT), ("train", signal.SIGKILL), ("bench", signal.SIGINT), ("bench", signal.SIGKILL)]
    plan = [(k, s) for k, s in kinds if f"{k}-{signal.Signals(s).name}" in a.kinds for _ in range(a.trials)]
    plan += [("writer", None)] * (a.writers if "writer" in a.kinds else 0)
    trials = []
    for i, (kind, sig) in enumerate(plan):
        work = base / f"trial{i}"
        shutil.copytree(ref / "runs", work / "runs")  # the previous complete run (budget B); no tables yet
        shutil.rmtree(work / "runs" / "tb", ignore_errors=True)
        models = work / "runs" / "models"
        t = rng.uniform(0.0, t_train if kind != "bench" else t_bench)
        note = ""
        if kind == "train":
            rc, _, err = _run(_train_cmd(models, a.other), kill_after=t, sig=sig)
        elif kind == "bench":
            rc, _, err = _run(_bench_cmd(work, a.other, reuse=False), kill_after=t, sig=sig)
        else:
            first = subprocess.Popen(_train_cmd(models, a.other), cwd=ROOT, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)  # (the second writer's stderr is the one kept)
            time.sleep(t)
            rc, _, err = _run(_train_cmd(models, a.budget))
            first.wait(timeout=900)
            note = "refused" if rc == 2 and "being written by process" in err else f"rc {rc}"
        accepted, false = _complete_folders_are_true(models)
        folder = models / run_name
        from training.run_folder import RunFolderError, check_complete

        kept = False  # the previous complete run, or a new complete one, in the folder (or renamed aside by a kill)
        for d in [folder, *models.glob(f".{run_name}.old-*")]:
            try:
                check_complete(d)
                kept = True
            except RunFolderError:
                pass
        shutil.rmtree(work / "out", ignore_errors=True)  # what the killed benchmark wrote is not compared
        from training.benchmark_runs import reusable

        with contextlib.redirect_stdout(io.StringIO()):
            taken = reusable(folder, "ppo", ENV, 0, a.budget, None)
        same_model = taken is None or _same_policy(folder / "model.zip", ref_model)
        if i % a.tables_every == 0:  # the full check: benchmark --reuse, tables against the reference
            rc_reuse, _, _ = _run(_bench_cmd(work, a.budget, reuse=True))
            identical = rc_reuse == 0 and bool(reference) and _tables(work / "out") == reference
            checked = "tables"
        else:  # the policy --reuse would take is the reference's (or it would train it again)
            identical = same_model
            checked = "reused model" if taken is not None else "would retrain"
        row = {"trial": i, "kind": kind, "signal": None if sig is None else signal.Signals(sig).name,
               "at_s": round(t, 2), "rc": rc, "note": note, "complete_folders": accepted, "false_complete": false,
               "previous_model_kept": kept, "reuse_identical": identical, "checked": checked,
               "traceback": "Traceback" in err, "message": err.strip().splitlines()[-1][:160] if err.strip() else ""}
        trials.append(row)
        print(json.dumps(row), flush=True)
        shutil.rmtree(work, ignore_errors=True)
    totals = {"trials": len(trials), "false_complete": sum(r["false_complete"] for r in trials),
              "previous_models_lost": sum(not r["previous_model_kept"] for r in trials),
              "reuse_not_identical": sum(not r["reuse_identical"] for r in trials),
              "sigint_not_130": sum(r["signal"] == "SIGINT" and r["rc"] not in (0, 130) for r in trials),
              "tracebacks": sum(r["traceback"] for r in trials),
              "second_writers_refused": sum(r["note"] == "refused" for r in trials),
              "tables_compared": sum(r["checked"] == "tables" for r in trials),
              "retrained_in_tables_check": sum(r["checked"] == "tables" and r["rc"] == 0 for r in trials),
              "reference_reuse_identical": same, "benchmark_s": round(t_bench, 1), "train_s": round(t_train, 1)}
    print("TOTALS " + json.dumps(totals), flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps({"totals": totals, "trials": trials}, indent=1))
    shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    main()
