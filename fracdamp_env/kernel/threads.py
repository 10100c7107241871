"""Several blocks of a batch stepped on numba's thread pool in one compiled call.

Rows are independent, so stepping the blocks bounds[b]:bounds[b+1] in parallel gives the same
result bit for bit as stepping them one after another. :class:`fracdamp_env.BatchSolver` calls
these for batches of at least ``parallel_min_rows`` rows: one compiled call, without the hand-offs
of a Python thread pool (about 75 us per step on the 2-core machines).
"""

from __future__ import annotations

from numba import njit, prange

from .block import vector_columns_am3, vector_columns_trapezoid


@njit(cache=True, parallel=True, nogil=True)
def threaded_columns_trapezoid(S, P, force, law, nsub, h, nodes, status, bounds):
    """:func:`.block.vector_columns_trapezoid` on every block bounds[b]:bounds[b+1], in parallel."""
    for b in prange(bounds.shape[0] - 1):
        vector_columns_trapezoid(S, P, force, law, nsub, h, nodes, status, bounds[b], bounds[b + 1])


@njit(cache=True, parallel=True, nogil=True)
def threaded_columns_am3(S, P, force, law, nsub, h, nodes, status, bounds):
    """:func:`.block.vector_columns_am3` on every block bounds[b]:bounds[b+1], in parallel."""
    for b in prange(bounds.shape[0] - 1):
        vector_columns_am3(S, P, force, law, nsub, h, nodes, status, bounds[b], bounds[b + 1])
