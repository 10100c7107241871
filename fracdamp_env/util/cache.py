"""Keep numba's on-disk caches in step with every source file the compiled code was built from.

numba caches a compiled function (``@njit(cache=True)``) next to its module and invalidates the
entry when *that* module's file changes, but not when a function it inlined from another file
changes: editing ``kernel/vmath.py`` (inlined into the kernel) kept running the old machine code until
the caches were deleted by hand. :func:`guard` closes the gap: it hashes every ``.py`` file of the
source trees the compiled code may depend on and keeps the digest in a stamp file beside numba's
cache files; when the digest differs, the cache files of the guarded modules are deleted before
anything is compiled or loaded, so numba recompiles from the current sources. Hashing the
package (about 25 files) takes about a millisecond at import.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType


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


def _cache_dirs(modules: Iterable[ModuleType]) -> dict[Path, set[str]]:
    """numba's cache directory of each module's cached functions -> the module file stems cached there."""
    from numba.core.dispatcher import Dispatcher

    out: dict[Path, set[str]] = {}
    for mod in modules:
        for obj in vars(mod).values():
            # the module's own compiled functions: one it imported (from the kernel, say) caches elsewhere
            own = isinstance(obj, Dispatcher) and getattr(obj.py_func, "__module__", None) == mod.__name__
            cache = getattr(obj, "_cache", None) if own else None
            path = getattr(cache, "_cache_path", None)
            if path is not None:
                out.setdefault(Path(path), set()).add(Path(mod.__file__).stem)  # type: ignore[arg-type]
                break
    return out


def guard(name: str, modules: Iterable[ModuleType], roots: Iterable[Path]) -> list[Path]:
    """Delete the cached machine code of ``modules`` if any source below ``roots`` changed since it was built.

    ``name`` names the stamp file (``<name>.sources.sha256`` in each cache directory). Returns
    the deleted files. Unwritable cache directories are left alone (numba does not cache there).
    """
    digest = source_digest(roots)
    removed: list[Path] = []
    for folder, stems in _cache_dirs(modules).items():
        stamp = folder / f"{name}.sources.sha256"
        try:
            if stamp.read_text() == digest:
                continue
        except OSError:
            pass
        try:
            for stem in stems:
                for pattern in (f"{stem}.*.nbi", f"{stem}.*.nbc"):
                    for f in folder.glob(pattern):
                        f.unlink(missing_ok=True)
                        removed.append(f)
            folder.mkdir(parents=True, exist_ok=True)
            stamp.write_text(digest)
        except OSError:
            continue
    return removed
