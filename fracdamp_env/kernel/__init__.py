"""The compiled (numba) time steppers of the variable-order oscillator, split by concern.

Read in this order:

* :mod:`fracdamp_env.model.layout` (outside this package, public): what each column of a state row
  and of a parameter row means, and the status codes;
* :mod:`.vmath`: branch-free exp, log, sin(pi q), 1/Gamma(3 - q) that vectorise;
* :mod:`.options`: the numba options of the functions compiled on their own and called from loops;
* :mod:`.orders`: the order laws q(x, v) and their gradients;
* :mod:`.special`: the functions of q and t a step needs (memory weights, the singular part);
* :mod:`.trapezoid`: the trapezoidal step (the default scheme), with its derivatives;
* :mod:`.am3`: the third-order scheme;
* :mod:`.iteration`: the order iteration, its primitives and the scalar driver ``solve_order``;
* :mod:`.rows`: one row at a time (the single env, the controllers), resets, D^q x;
* :mod:`.block_work`: a block's work arrays and the batched solve at a trial order;
* :mod:`.block`: the vectorised batch loops (the vector env), stage by stage;
* :mod:`.threads`: several blocks on numba's thread pool.

The entry points are named by how they step and what they take: ``scalar_*`` one row at a time in
scalars, ``vector_*`` the vectorised loops, ``threaded_*`` several blocks on threads; ``*_row`` one
state row, ``*_rows`` a row-major batch (the controllers), ``*_columns`` columns lo:hi of the
column-major storage of :class:`fracdamp_env.BatchSolver`; then the scheme. They take the law code,
the sub-step count and size, and ``nodes``, the memory nodes' bundle: one (7, J) array whose rows are
named by :data:`fracdamp_env.model.layout.NODE_DECAY` ... ``NODE_QPAR``
(:attr:`fracdamp_env.solver.memory.MemoryNodes.arrays`). Each is compiled on its
first call, so the single env never compiles the batch loops nor the other scheme.
"""

from .caching import ready as _ready

_ready()  # numba's caches usable and current before the first compiled function is defined (.caching)
