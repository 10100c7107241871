"""numba's on-disk caches of a package: kept in step with its sources and usable on any install.

The compiled functions are decorated ``@njit(cache=True)``: numba compiles each on its first call and keeps the
machine code in a cache folder, which it chooses per source file when the function is defined: ``NUMBA_CACHE_DIR``
if set, else the ``__pycache__`` beside the source if it can write there, else its folder under the user's cache
(``~/.cache/numba``); it uses a folder only if it can write to it, and with none it refuses to define the
function. :func:`prepare`, run once per process before a package defines its first compiled function (the
kernel's ``__init__`` runs it for ``fracdamp_env``, ``agents/__init__`` for ``agents``), does three things:

* **a folder that works**: where numba would find none (a read-only install with an unwritable HOME), it
  points numba at a private folder under the temp dir (``numba.config.CACHE_DIR``, which then holds for every
  cached function of the process) and warns once, naming ``NUMBA_CACHE_DIR`` and the warm-up command;
* **a pre-warmed read-only install serves other users**: numba does not read a ``__pycache__`` it cannot write
  (a system-wide install used by another account), so the caches found there are copied once into the folder
  numba does use, where they load without compiling (the index of a cache is keyed by the source's content,
  not by its place, so a copy is valid);
* **no unreadable cache**: numba stops with an unpickling error in every later process when one of its cache
  files is truncated or corrupted (a full disk, a killed copy); each index and data file is checked once per
  version (its size and modification time, recorded beside the caches) to be whole pickles, and a function whose
  files are not is dropped, with one warning naming them, so numba compiles it again;
* **no stale code**: numba invalidates a function's cache when its own source file changes, but not when a
  function it inlined from another file does; the SHA-256 of every source file of the package is kept in a
  stamp beside the caches, and when it differs the package's cache files there are deleted before anything is
  loaded. Hashing the package takes about a millisecond.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import threading
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path

_DONE: set[str] = set()
_LOCK = threading.Lock()
_SUFFIXES = (".nbi", ".nbc")


def source_digest(roots: Iterable[Path]) -> str:
    """SHA-256 over the relative paths and bytes of every ``.py`` file below ``roots``, in sorted order."""
    h = hashlib.sha256()
    for root in roots:
        root = Path(root)
        for path in sorted(root.rglob("*.py")):
            h.update(str(path.relative_to(root.parent)).encode())
            h.update(b"\0")
            h.update(path.read_bytes())
            h.update(b"\0")
    return h.hexdigest()


def _source_dirs(package_dir: Path) -> list[Path]:
    """The folders of ``package_dir`` (itself included) that hold Python modules, in sorted order."""
    package_dir = Path(package_dir)
    dirs = {p.parent for p in package_dir.rglob("*.py") if "__pycache__" not in p.parts}
    return sorted(dirs)


def _numba_cache_dir(source_dir: Path) -> Path | None:
    """The folder numba caches the compiled functions of the modules in ``source_dir`` in (creating it, as numba
    does), by numba's own locators in numba's order: ``NUMBA_CACHE_DIR``, the in-tree ``__pycache__``, the
    user-wide cache; None where none of them can be written."""
    import numba.core.caching as caching

    anchor = next(iter(sorted(Path(source_dir).glob("*.py"))), None)
    if anchor is None:
        return None
    # public names from numba 0.61 on; numba 0.60 (the lowest supported) has them with a leading underscore
    names = ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")
    for cls in (getattr(caching, n, None) or getattr(caching, "_" + n) for n in names):
        locator = cls.from_function(_anchor, str(anchor))
        if locator is not None:
            return Path(locator.get_cache_path())
    return None


def _anchor() -> None:
    """A function to ask numba's locators where they would cache (they read only its first line number)."""


def _private_temp_cache() -> Path:
    """A folder under the temp dir that only this user can write (created with mode 0700; one that exists but is
    not this user's, or that others may write, is not used: a new one is made)."""
    base = Path(tempfile.gettempdir()) / f"fracdamp_env-numba-{os.getuid() if hasattr(os, 'getuid') else 'user'}"
    try:
        base.mkdir(mode=0o700, exist_ok=True)
        st = base.stat()
        if (not hasattr(os, "getuid") or st.st_uid == os.getuid()) and not st.st_mode & 0o022:
            return base
    except OSError:
        pass
    return Path(tempfile.mkdtemp(prefix="fracdamp_env-numba-"))


def _ensure_locator(dirs: Sequence[Path]) -> None:
    """Point numba at a private temp folder if it could not cache the modules of ``dirs`` anywhere, with one
    warning that names NUMBA_CACHE_DIR and the warm-up command."""
    if all(_numba_cache_dir(d) is not None for d in dirs):
        return
    import numba

    folder = _private_temp_cache()
    numba.config.CACHE_DIR = str(folder)
    warnings.warn(
        f"fracdamp_env: numba can write neither beside the installed package nor to the user cache, so it caches "
        f"its compiled code in {folder} (for every function of this process). Set NUMBA_CACHE_DIR to a writable "
        f"folder to choose one, and run `python -m fracdamp_env.util.warm` once with it set to compile ahead.",
        RuntimeWarning, stacklevel=3)


def _module_files(folder: Path, stems: set[str]) -> list[Path]:
    """The cache files (index and data) in ``folder`` of the modules named ``stems``."""
    if not folder.is_dir():
        return []
    return [f for f in folder.iterdir() if f.suffix in _SUFFIXES and f.name.split(".", 1)[0] in stems]


def _stamp_matches(folder: Path, name: str, digest: str) -> bool:
    try:
        return (folder / f"{name}.sources.sha256").read_text() == digest
    except OSError:
        return False


def _write_stamp(folder: Path, name: str, digest: str) -> None:
    """The stamp written under a temporary name and renamed into place, so a reader never sees half of it."""
    tmp = folder / f".{name}.sources.sha256.{os.getpid()}"
    tmp.write_text(digest)
    os.replace(tmp, folder / f"{name}.sources.sha256")


def _seed(source: Path, target: Path, name: str, digest: str, stems: set[str]) -> None:
    """Copy the fresh caches of a read-only ``source`` folder (its stamp is ``digest``) into ``target`` where
    ``target`` has no fresh ones of its own; each file is copied to a temporary name and renamed into place."""
    if not _stamp_matches(source, name, digest) or _stamp_matches(target, name, digest):
        return
    files = _module_files(source, stems)
    if not files:
        return
    for f in _module_files(target, stems):
        f.unlink(missing_ok=True)
    for f in files:
        tmp = target / f".{f.name}.{os.getpid()}"
        shutil.copyfile(f, tmp)
        os.replace(tmp, target / f.name)
    _write_stamp(target, name, digest)


def _drop_stale(folder: Path, name: str, digest: str, stems: set[str]) -> list[Path]:
    """Delete the cache files of ``stems`` in ``folder`` unless its stamp is ``digest``; then stamp it."""
    if _stamp_matches(folder, name, digest):
        return []
    removed = []
    for f in _module_files(folder, stems):
        f.unlink(missing_ok=True)
        removed.append(f)
    _write_stamp(folder, name, digest)
    return removed


def _whole_pickles(data: bytes, count: int) -> bool:
    """Whether ``data`` is exactly ``count`` complete pickles, one after the other (read by opcode, nothing
    executed): what numba writes, an index being a version pickle and an (stamp, overloads) pickle."""
    import pickletools

    pos = 0
    try:
        for _ in range(count):
            end = None
            for op, _arg, at in pickletools.genops(data[pos:]):
                if op.name == "STOP":
                    end = pos + at + 1
            if end is None:
                return False
            pos = end
    except Exception:  # noqa: BLE001  (any parse failure means the file is not readable)
        return False
    return pos == len(data)


def _drop_unreadable(folder: Path, name: str, stems: set[str]) -> list[Path]:
    """Delete the cache files of every function of ``stems`` in ``folder`` that has an index or data file numba
    could not read (:func:`_whole_pickles`), checking each file once per (size, mtime) version (the record
    ``<name>.cache-checked`` in ``folder``); returns the deleted files."""
    record_path = folder / f"{name}.cache-checked"
    record: dict[str, str] = {}
    try:
        for line in record_path.read_text().splitlines():  # "<file> <size> <mtime_ns>"
            parts = line.split()
            if len(parts) == 3:
                record[parts[0]] = f"{parts[1]} {parts[2]}"
    except OSError:
        pass
    checked: dict[str, str] = {}
    bad_groups: set[str] = set()
    for f in _module_files(folder, stems):
        try:
            st = f.stat()
        except OSError:
            continue
        version = f"{st.st_size} {st.st_mtime_ns}"
        group = f.name[:-4] if f.suffix == ".nbi" else f.name.rsplit(".", 2)[0]  # X.nbi, X.<k>.nbc
        if record.get(f.name) != version:
            try:
                ok = _whole_pickles(f.read_bytes(), 2 if f.suffix == ".nbi" else 1)
            except OSError:
                ok = False
            if not ok:
                bad_groups.add(group)
                continue
        checked[f.name] = version
    removed = []
    if bad_groups:
        for f in _module_files(folder, stems):
            group = f.name[:-4] if f.suffix == ".nbi" else f.name.rsplit(".", 2)[0]
            if group in bad_groups:
                f.unlink(missing_ok=True)
                checked.pop(f.name, None)
                removed.append(f)
        warnings.warn(f"fracdamp_env: dropped unreadable numba cache files in {folder} (truncated or corrupted; "
                      f"numba compiles these functions again): {', '.join(sorted(p.name for p in removed))}",
                      RuntimeWarning, stacklevel=3)
    if checked != record:
        tmp = folder / f".{record_path.name}.{os.getpid()}"
        tmp.write_text("".join(f"{k} {v}\n" for k, v in sorted(checked.items())))
        os.replace(tmp, record_path)
    return removed


PACKAGE_DIR = Path(__file__).resolve().parents[1]
"""The folder of ``fracdamp_env``."""


def ready() -> None:
    """:func:`prepare` for ``fracdamp_env`` itself: run by every module of the package that defines a compiled
    function, before it defines one (the kernel's ``__init__`` covers the kernel)."""
    prepare("fracdamp_env", PACKAGE_DIR)


def prepare(name: str, package_dir: Path, roots: Sequence[Path] | None = None) -> list[Path]:
    """Make numba's caches of the package ``name`` (its folder ``package_dir``) usable and current, once per
    process (see the module docstring): a cache folder numba can use for every module folder of the package,
    the caches of a read-only install copied there, and every cache file deleted whose stamp is not the digest
    of the sources below ``roots`` (default: the package itself). Returns the deleted files. Folders that cannot
    be written are left alone (numba does not cache there)."""
    with _LOCK:
        if name in _DONE:
            return []
        _DONE.add(name)
    roots = [Path(package_dir)] if roots is None else [Path(r) for r in roots]
    digest = source_digest(roots)
    dirs = _source_dirs(Path(package_dir))
    _ensure_locator(dirs)
    removed: list[Path] = []
    for d in dirs:
        target = _numba_cache_dir(d)
        if target is None:
            continue
        stems = {p.stem for p in d.glob("*.py")}
        try:
            if target != d / "__pycache__":
                _seed(d / "__pycache__", target, name, digest, stems)
            removed += _drop_stale(target, name, digest, stems)
            removed += _drop_unreadable(target, name, stems)
        except OSError:
            continue
    return removed
