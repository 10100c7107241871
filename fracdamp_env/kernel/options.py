"""numba options shared by the kernel's functions that are compiled on their own and called from loops.

:data:`NO_REFCOUNT` compiles a function without numba's reference counting. It is given to the
block's compiled stages (:mod:`.block`): they allocate nothing (a function that did would not
compile), and their arguments are views of arrays that the caller owns for the whole call, so
counting gains nothing there; but it cost an atomic increment
and decrement of each of the ~80 arrays in a stage's bundles (B, W, I, nodes) per call, about
0.25 us a stage, or 7 us of a 4-row step of 4 sub-steps (docs/performance.md). ``_nrt`` is the one
numba option used here without a public name (a decorator option, not a call into numba's internals).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from numba import njit

NO_REFCOUNT: dict[str, object] = dict(cache=True, nogil=True, error_model="numpy", no_cpython_wrapper=True,
                                     no_cfunc_wrapper=True)
"""``@njit(**NO_REFCOUNT)``: cached, without the GIL, numpy's error model, no reference counting, and no Python or C
entry: these functions are called from compiled code only, and the entry of a stage (which unboxes ~80 arrays
from its bundles) was a large share of its compile time."""
NO_REFCOUNT["_nrt"] = False  # numba's option (every numba this package supports has it) for no reference counting


def scheme_njit(am3: bool, **options: Any) -> Callable[[Callable], Any]:
    """``@njit(**options)`` for a function made once per scheme inside a factory (the block's stages, the env's
    steps), under a name of its own per scheme: numba names a cache file after the function's qualified name and
    line, which the two schemes' closures of one ``def`` share, and two processes compiling them at once (the
    warm-up's, one per scheme) would each rewrite that file's index without the other's entry."""

    def decorate(fn: Callable) -> Any:
        suffix = "am3" if am3 else "trapezoid"
        fn.__name__ = f"{fn.__name__}_{suffix}"
        fn.__qualname__ = f"{fn.__qualname__}_{suffix}"
        return njit(**options)(fn)

    return decorate
