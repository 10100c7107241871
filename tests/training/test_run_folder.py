"""A run folder is complete or it is not (training.run_folder): written staged under a lock, marked complete last,
swapped in whole; refused on use when incomplete, changed or of another budget; no failure or interrupt loses the
previous run; no file of an earlier run is picked up."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from training.run_folder import MANIFEST, RunFolderError, RunLocked, RunTransaction, check_complete


def _write_run(run_dir, steps: int, files: dict[str, str]) -> None:
    """A complete run of ``steps`` holding ``files`` (name -> text), through the transaction."""
    with RunTransaction(run_dir) as tx:
        for name, text in files.items():
            (tx.stage / name).write_text(text)
        tx.commit(steps)


def test_a_committed_run_is_complete_and_a_changed_or_other_budget_run_is_refused(tmp_path):
    """After commit the folder holds the files and a manifest; check_complete passes for its budget and names the
    reason otherwise: another budget, a changed file, a missing file, no manifest. No lock or staging folder is
    left beside it."""
    run = tmp_path / "models" / "sac_X_s0"
    _write_run(run, 2000, {"model.zip": "m", "config.yml": "timesteps: 2000\n"})
    m = check_complete(run, timesteps=2000)
    assert m["timesteps"] == 2000 and set(m["files"]) == {"model.zip", "config.yml"}
    assert sorted(p.name for p in run.parent.iterdir()) == ["sac_X_s0"]
    with pytest.raises(RunFolderError, match="trained for 2000 steps, not the 4000"):
        check_complete(run, timesteps=4000)
    (run / "model.zip").write_text("changed")
    with pytest.raises(RunFolderError, match="model.zip changed"):
        check_complete(run)
    (run / "model.zip").unlink()
    with pytest.raises(RunFolderError, match="lacks model.zip"):
        check_complete(run)
    (run / MANIFEST).unlink()
    with pytest.raises(RunFolderError, match="not a complete run"):
        check_complete(run)


def test_a_failed_rerun_keeps_the_previous_run_and_leaves_no_partial_folder(tmp_path):
    """An OSError (a full disk, say) while the re-run writes leaves the previous complete run as it was and no
    staging folder; the error propagates."""
    run = tmp_path / "r"
    _write_run(run, 100, {"model.zip": "old"})
    with pytest.raises(OSError, match="No space left"), RunTransaction(run) as tx:
        (tx.stage / "model.zip").write_text("half")
        raise OSError(28, "No space left on device")
    assert (run / "model.zip").read_text() == "old" and check_complete(run, timesteps=100)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def test_an_interrupted_rerun_is_kept_aside_incomplete_and_the_previous_run_untouched(tmp_path):
    """A KeyboardInterrupt during a re-run keeps what it wrote in ``<name>.interrupted`` (no manifest: refused), and
    the previous complete run is untouched; a later complete run removes the interrupted folder."""
    run = tmp_path / "r"
    _write_run(run, 100, {"model.zip": "old"})
    with pytest.raises(KeyboardInterrupt), RunTransaction(run) as tx:
        (tx.stage / "model.zip").write_text("so far")
        raise KeyboardInterrupt
    assert (tmp_path / "r.interrupted" / "model.zip").read_text() == "so far"
    with pytest.raises(RunFolderError, match="not a complete run"):
        check_complete(tmp_path / "r.interrupted")
    assert (run / "model.zip").read_text() == "old" and check_complete(run, timesteps=100)
    _write_run(run, 200, {"model.zip": "new"})  # a later complete run supersedes what was interrupted
    assert not (tmp_path / "r.interrupted").exists()


def test_a_rerun_replaces_the_whole_folder_so_no_earlier_file_survives(tmp_path):
    """A re-run without ``obs_norm.json`` over a run that had one leaves none: the folder is replaced whole, never
    mixed (the stale normalisation of an earlier run cannot be picked up)."""
    run = tmp_path / "r"
    _write_run(run, 100, {"model.zip": "a", "obs_norm.json": "{}", "evaluations.npz": "6000"})
    _write_run(run, 200, {"model.zip": "b"})
    assert sorted(p.name for p in run.iterdir()) == [MANIFEST, "model.zip"]


def test_a_second_writer_is_refused_naming_the_holder_and_a_dead_writers_lock_is_taken_over(tmp_path):
    """While one transaction holds the folder, a second (here: the same live process) is refused with RunLocked
    naming the pid and the lock file; a lock left by a process that has exited is taken over."""
    run = tmp_path / "r"
    with RunTransaction(run):
        with pytest.raises(RunLocked, match=f"process {os.getpid()}"):
            RunTransaction(run).__enter__()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    import socket

    (tmp_path / ".r.lock").write_text(f"{int(dead.stdout)} {socket.gethostname()}\n")
    _write_run(run, 1, {"model.zip": "x"})
    assert check_complete(run) and not (tmp_path / ".r.lock").exists()


def test_a_writer_killed_between_its_two_renames_loses_nothing(tmp_path):
    """A writer killed after renaming the previous run aside but before renaming the new one in leaves
    ``.<name>.old-<pid>`` and no run folder: the next writer puts the previous run back first (and a staging
    folder of a dead writer is removed)."""
    run = tmp_path / "r"
    _write_run(run, 100, {"model.zip": "old"})
    os.rename(run, tmp_path / ".r.old-999999")
    (tmp_path / ".r.partial-999999").mkdir()
    with pytest.raises(RuntimeError), RunTransaction(run):
        raise RuntimeError("this writer fails too")
    assert (run / "model.zip").read_text() == "old" and check_complete(run, timesteps=100)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def test_a_manifest_that_is_not_complete_is_refused(tmp_path):
    """A manifest that does not say ``complete: true`` (or is not JSON) is refused, naming the file."""
    run = tmp_path / "r"
    run.mkdir()
    (run / MANIFEST).write_text(json.dumps({"complete": False, "files": {}}))
    with pytest.raises(RunFolderError, match="does not mark a complete run"):
        check_complete(run)
    (run / MANIFEST).write_text("{not json")
    with pytest.raises(RunFolderError, match="cannot be read"):
        check_complete(run)


def test_staged_outputs_replace_each_file_whole_and_a_failure_changes_nothing(tmp_path):
    """``staged_files``: outputs written in the staging folder are renamed into ``out`` when the body ends (replacing
    files of the same name, keeping the others); when the body raises, ``out`` is as it was and no staging folder
    is left."""
    from training.run_folder import staged_files

    out = tmp_path / "out"
    out.mkdir()
    (out / "a.md").write_text("old a")
    (out / "other.md").write_text("kept")
    with staged_files(out) as stage:
        (stage / "a.md").write_text("new a")
        (stage / "b.png").write_bytes(b"png")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == {"a.md": b"new a", "b.png": b"png", "other.md": b"kept"}
    with pytest.raises(RuntimeError), staged_files(out) as stage:
        (stage / "a.md").write_text("half")
        raise RuntimeError("a figure failed")
    assert (out / "a.md").read_text() == "new a" and sorted(p.name for p in out.iterdir()) == ["a.md", "b.png",
                                                                                             "other.md"]
