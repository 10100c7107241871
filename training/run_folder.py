"""A run folder that is complete or not there: one writer at a time, written in a staging folder beside it, marked
complete last by a manifest, and put in place whole.

* **One writer**: ``.<name>.lock`` beside the folder holds the writer's pid and host; a second writer is refused
  with :class:`RunLocked` naming the holder, and a lock whose process is gone is taken over.
* **Staged**: every artifact is written into ``.<name>.partial-<pid>``; :meth:`RunTransaction.commit` writes
  ``manifest.json`` last (the budget, each file's SHA-256) and swaps the staging folder in: the previous complete
  run is renamed aside first and removed only once the new one is in place, so no failure or interrupt loses it
  (a leftover ``.<name>.old-<pid>`` is put back by the next writer if the run folder is missing).
* **Interrupted**: on KeyboardInterrupt the staging folder becomes ``<name>.interrupted`` (no manifest, so nothing
  takes it as complete; a later complete run of the folder removes it); on any other failure it is removed.
  After SIGKILL only a staging folder is left, which the next writer removes.
* **Checked on use**: :func:`check_complete` refuses a folder without a manifest, with a missing or changed file,
  or trained for another budget, naming what is wrong.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

MANIFEST = "manifest.json"


class RunFolderError(ValueError):
    """A run folder that cannot be used as a complete run (the message names the folder and what is wrong)."""


class RunLocked(RunFolderError):
    """Another live process is writing the run folder."""


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by SIGINT after ``timestep`` of ``total`` steps; what it saved is in ``folder`` (no manifest,
    so nothing takes it as complete)."""

    def __init__(self, timestep: int, total: int, folder: Path | None) -> None:
        super().__init__(f"interrupted at step {timestep} of {total}")
        self.timestep, self.total, self.folder = timestep, total, folder


def sha256(path: Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` exists on this machine."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _holder(lock: Path) -> tuple[int, str] | None:
    """(pid, host) written in a lock file, or None if it cannot be read."""
    try:
        pid, host = lock.read_text().split()[:2]
        return int(pid), host
    except (OSError, ValueError):
        return None


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` under a temporary name in the same folder and rename it into place."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def copy_atomic(src: Path, dst: Path) -> None:
    """Copy ``src`` to ``dst`` under a temporary name in ``dst``'s folder and rename it into place."""
    tmp = dst.with_name(f".{dst.name}.{os.getpid()}.tmp")
    try:
        shutil.copyfile(src, tmp)
        os.replace(tmp, dst)
    finally:
        tmp.unlink(missing_ok=True)


def swap_in(new: Path, final: Path) -> None:
    """Put the folder ``new`` at ``final``: an existing ``final`` is renamed aside, ``new`` renamed in, and the old
    one removed last (at every instant ``final`` or its aside copy is whole)."""
    old = final.with_name(f".{final.name}.old-{os.getpid()}")
    if final.exists():
        shutil.rmtree(old, ignore_errors=True)
        os.rename(final, old)
    os.rename(new, final)
    shutil.rmtree(old, ignore_errors=True)


class RunTransaction:
    """The writing of one run folder (see the module docstring): ``with RunTransaction(run_dir) as tx:`` write into
    ``tx.stage``, then ``tx.commit(timesteps)``."""

    def __init__(self, run_dir: str | Path) -> None:
        self.run_dir = Path(run_dir)
        parent, name = self.run_dir.parent, self.run_dir.name
        self.lock = parent / f".{name}.lock"
        self.stage = parent / f".{name}.partial-{os.getpid()}"
        self.interrupted = parent / f"{name}.interrupted"
        self.committed = False

    def __enter__(self) -> RunTransaction:
        self.run_dir.parent.mkdir(parents=True, exist_ok=True)
        self._acquire()
        try:
            self._recover()
            shutil.rmtree(self.stage, ignore_errors=True)
            self.stage.mkdir()
        except BaseException:
            self._release()
            raise
        return self

    def _acquire(self) -> None:
        for _ in range(3):
            try:
                fd = os.open(self.lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = _holder(self.lock)
                if holder is not None and holder[1] == socket.gethostname() and process_alive(holder[0]):
                    raise RunLocked(f"the run folder {self.run_dir} is being written by process {holder[0]} "
                                    f"(lock file {self.lock}): wait for it to finish, or write elsewhere "
                                    "(another --save-dir / --runs-dir)") from None
                if holder is not None and holder[1] != socket.gethostname():
                    raise RunLocked(f"the run folder {self.run_dir} is locked by process {holder[0]} on host "
                                    f"{holder[1]} (lock file {self.lock}): remove the lock file if that run is "
                                    "gone") from None
                self.lock.unlink(missing_ok=True)  # stale: its process is gone (or the file was never written)
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(f"{os.getpid()} {socket.gethostname()}\n")
            return
        raise RunLocked(f"could not take the lock {self.lock} of {self.run_dir}: another process keeps taking it")

    def _release(self) -> None:
        holder = _holder(self.lock)
        if holder is not None and holder[0] == os.getpid():
            self.lock.unlink(missing_ok=True)

    def _recover(self) -> None:
        """Under the lock: remove the staging folders of dead writers, and put back a previous complete run that
        a killed writer had renamed aside."""
        parent, name = self.run_dir.parent, self.run_dir.name
        for p in parent.glob(f".{name}.partial-*"):
            shutil.rmtree(p, ignore_errors=True)
        olds = sorted(parent.glob(f".{name}.old-*"))
        if olds and not self.run_dir.exists() and (olds[-1] / MANIFEST).exists():
            os.rename(olds[-1], self.run_dir)
            olds = olds[:-1]
        for p in olds:
            shutil.rmtree(p, ignore_errors=True)

    def commit(self, timesteps: int, extra: dict[str, Any] | None = None) -> Path:
        """Mark the staged run complete (``manifest.json``: the budget, each file's SHA-256, ``extra``) and put it
        in place of :attr:`run_dir`; returns the run folder."""
        files = {str(p.relative_to(self.stage)): sha256(p) for p in sorted(self.stage.rglob("*")) if p.is_file()}
        manifest = {"complete": True, "timesteps": int(timesteps), "files": files, **(extra or {})}
        path = self.stage / MANIFEST
        with open(path, "w") as fh:
            fh.write(json.dumps(manifest, indent=1, sort_keys=True))
            fh.flush()
            os.fsync(fh.fileno())
        swap_in(self.stage, self.run_dir)
        self.committed = True
        shutil.rmtree(self.interrupted, ignore_errors=True)  # superseded: a later --resume must not go back to it
        return self.run_dir

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if not self.committed:
                keep = exc_type is not None and issubclass(exc_type, KeyboardInterrupt) and self.stage.exists() \
                    and any(self.stage.iterdir())
                if keep:  # what the interrupted run saved, never taken as complete (no manifest)
                    shutil.rmtree(self.interrupted, ignore_errors=True)
                    os.rename(self.stage, self.interrupted)
                else:
                    shutil.rmtree(self.stage, ignore_errors=True)
        finally:
            self._release()


def check_complete(run_dir: str | Path, timesteps: int | None = None, verify: bool = True) -> dict[str, Any]:
    """The manifest of the complete run in ``run_dir``; :class:`RunFolderError` naming the folder and the reason if
    it has none (interrupted, or written before run folders had manifests), if a file it lists is missing or
    changed (``verify``), or if it was trained for another budget than ``timesteps``."""
    run_dir = Path(run_dir)
    try:
        manifest = json.loads((run_dir / MANIFEST).read_text())
    except FileNotFoundError:
        raise RunFolderError(f"{run_dir} is not a complete run (no {MANIFEST}: interrupted, or written by an "
                             "older version): train it again") from None
    except (OSError, ValueError) as e:
        raise RunFolderError(f"{run_dir / MANIFEST} cannot be read ({e}): train the run again") from None
    if not isinstance(manifest, dict) or manifest.get("complete") is not True or "files" not in manifest:
        raise RunFolderError(f"{run_dir / MANIFEST} does not mark a complete run: train it again")
    if verify:
        for rel, digest in manifest["files"].items():
            f = run_dir / rel
            if not f.is_file():
                raise RunFolderError(f"{run_dir} lacks {rel}, which its {MANIFEST} lists: train the run again")
            if sha256(f) != digest:
                raise RunFolderError(f"{f} changed after the run was written (SHA-256 differs from {MANIFEST}): "
                                     "train the run again")
    if timesteps is not None and int(manifest.get("timesteps", -1)) != int(timesteps):
        raise RunFolderError(f"{run_dir} was trained for {manifest.get('timesteps')} steps, not the {timesteps} "
                             "asked for")
    return manifest


@contextlib.contextmanager
def replaced_whole(final: str | Path) -> Iterator[Path]:
    """A fresh folder to write into, put in place of ``final`` whole when the body ends without an exception
    (removed otherwise): for outputs such as a run's ``evaluation/``."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.with_name(f".{final.name}.partial-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    swap_in(tmp, final)


@contextlib.contextmanager
def staged_files(out: str | Path) -> Iterator[Path]:
    """A fresh folder beside ``out``'s files to write outputs into; when the body ends without an exception each
    file written is renamed into ``out`` (replacing the one of the same name: every file is whole, old or new),
    and the folder removed (also on failure, leaving ``out`` as it was)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stage = out / f".partial-{os.getpid()}"
    shutil.rmtree(stage, ignore_errors=True)
    stage.mkdir()
    try:
        yield stage
        for f in sorted(p for p in stage.rglob("*") if p.is_file()):
            target = out / f.relative_to(stage)
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(f, target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def interrupted_exit(e: KeyboardInterrupt, module: str, argv: list[str] | None, hint: str = "") -> None:
    """What a SIGINT to ``python -m module`` left, said in one message, then exit 130 with no traceback: the model
    so far of an interrupted run (:class:`RunInterrupted`), kept incomplete, or nothing; ``hint`` is added."""
    import shlex
    import sys

    again = shlex.join(["python", "-m", module, *(sys.argv[1:] if argv is None else argv)])
    again += f" ({hint})" if hint else ""
    if isinstance(e, RunInterrupted):
        print(f"interrupted at step {e.timestep} of {e.total}: the model so far is in {e.folder} (incomplete: "
              "benchmark --reuse and enjoy refuse it); a previous complete run of the same folder is untouched. "
              f"Resume with: {again} --resume", file=sys.stderr, flush=True)
    else:
        print(f"interrupted: no complete run was written (a previous one is untouched). Run again with: {again}",
              file=sys.stderr, flush=True)
    raise SystemExit(130)
