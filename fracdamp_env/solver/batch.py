"""The stepping objects of the variable-order fractional oscillator (paper, eqs. 4.1.7 and 4.2.3).

:class:`BatchSolver` steps N oscillators in the compiled kernel (:mod:`fracdamp_env.kernel`);
:class:`fracdamp_env.solver.single.Solver` is one of them with errors raised; :func:`fracdamp_env.simulate` (in
:mod:`fracdamp_env.solver.simulation`) runs one over a time grid.

The model
---------
    m x'' + c D^{q(t)} x + k x = F(t),   x(0) = x0,  x'(0) = v0,   q(t) = q(x(t), v(t)),

with k = m omega_n^2 and c = 2 eta m omega_n^(3/2) (paper, section 6). The derivative is
of Caputo type with the order taken at the current time (Coimbra 2003; Lorenzo &
Hartley 2002, "type A"):

    D^{q(t)} x(t) = 1/Gamma(1 - q(t)) Int_0^t (t - s)^(-q(t)) x'(s) ds,  0 < q < 1;  D^1 x = x'.

With x(0) = 0 (both cases of the paper) it coincides with the Riemann-Liouville form.

The schemes
-----------
The default, ``scheme="trapezoid"`` (second order), is derived in :mod:`fracdamp_env.kernel.trapezoid`;
``scheme="am3"`` (third order) in :mod:`fracdamp_env.kernel.am3`; both solve the order of each step with
the iteration of :mod:`fracdamp_env.kernel.iteration`. A control interval ``dt`` is split into
``substeps`` equal steps h = dt / substeps; the defaults (steps of at most 2.5 ms, 40-50 memory
modes) keep max |x - x_exact| <= 1e-5 over the paper's horizon (``python -m benchmarks.accuracy``).
"""

from __future__ import annotations

import copy as _copy
import os
from collections.abc import Callable

import numpy as np

from ..kernel.block import vector_columns_am3, vector_columns_trapezoid
from ..kernel.block_work import soa_pad
from ..kernel.rows import SMALL_BATCH, derivative, reset_rows, scalar_columns_am3, scalar_columns_trapezoid
from ..kernel.threads import threaded_columns_am3, threaded_columns_trapezoid
from ..model.layout import LEFT_GUIDE, N_PARAMS, N_SCALARS, ORDER_RANGE, PHI0, VI, XI, Q, T, V, X
from ..model.params import MAX_SUBSTEPS, OscillatorParams, check_am3_step, check_scheme, default_substeps
from ..util.thread_choice import ThreadChooser, compiled_threads_usable, default_threads, run_compiled, submit_all
from ..util.validation import as_array, env_int, finite_array, index_array, positive, positive_int
from .laws import CALLABLE, LeftGuideError, OrderRangeError, make_law
from .memory import MemoryNodes, make_nodes
from .python_law import step_python_law

_KERNELS = {"trapezoid": (scalar_columns_trapezoid, vector_columns_trapezoid, threaded_columns_trapezoid),
            "am3": (scalar_columns_am3, vector_columns_am3, threaded_columns_am3)}
"""Per scheme, the compiled steppers of a block: row by row, the vectorised loops, several blocks on threads."""


class BatchSolver:
    """N independent variable-order oscillators sharing one order law and one memory grid.

    This is the stepping object of the package: the single :class:`fracdamp_env.solver.single.Solver`, the
    Gymnasium environment and the vector environment all step through it, so the
    physics is written once (in :mod:`fracdamp_env.kernel`).

    Args:
        law: order law (see :func:`fracdamp_env.solver.laws.make_law`).
        num: number of oscillators N.
        params: one :class:`OscillatorParams` for all, or a sequence of N of them.
        dt: control interval in s; forces are held constant over it.
        substeps: internal steps per control interval (default: the fewest that keep
            h = dt / substeps <= 2.5 ms for ``"trapezoid"``, 5 ms for ``"am3"``, i.e. 4 and 2 at
            dt = 0.01 s; :func:`default_substeps`). That is the documented accuracy on the paper's
            plant; :func:`fracdamp_env.simulate` and the envs take more for a stiffer plant
            (:func:`fracdamp_env.model.params.resolved_substeps`), which a direct caller passes here.
        horizon: time span in s over which the memory kernel is resolved to its
            accuracy (longer runs keep working, with the far memory lumped).
        accuracy: memory-node preset, ``"default"`` or ``"fine"``.
        scheme: ``"trapezoid"`` (second order, the default, and the model the
            controllers of ``agents/`` linearise and differentiate) or ``"am3"`` (third
            order, fewer steps for the same accuracy); see the module docstring.
    """

    parallel_min_rows: int = env_int("FRACDAMP_PARALLEL_MIN_ROWS", 256, 1)
    """Batches with at least this many rows are split over :attr:`threads` threads (the
    compiled step releases the GIL; results are bit-identical to one thread). Set the
    environment variable FRACDAMP_PARALLEL_MIN_ROWS (or this attribute) to change it."""

    threads: int = default_threads()
    """Threads for large batches: FRACDAMP_THREADS, else the CPUs this process may use (at most 8)."""

    def __init__(
        self,
        law: object,
        num: int = 1,
        params: OscillatorParams | list[OscillatorParams] | None = None,
        *,
        dt: float = 0.01,
        substeps: int | None = None,
        horizon: float = 6.0,
        accuracy: str = "default",
        scheme: str = "trapezoid",
    ) -> None:
        self.scheme = check_scheme(scheme)
        self.num = positive_int("num", num)
        self.dt = positive("dt", dt)
        self.substeps = default_substeps(scheme, self.dt) if substeps is None else positive_int("substeps", substeps)
        if self.substeps > MAX_SUBSTEPS:
            raise ValueError(f"'substeps' must be at most {MAX_SUBSTEPS}, got {self.substeps!r}")
        self.horizon = horizon = positive("horizon", horizon)
        if params is None:
            params = OscillatorParams()
        plist = [params] * self.num if isinstance(params, OscillatorParams) else list(params)
        if len(plist) != self.num:
            raise ValueError(f"'params' must hold {self.num} entries, got {len(plist)}")
        guide = plist[0].guide_length
        self.law = make_law(law, guide)
        self.h = self.dt / self.substeps
        self.nodes: MemoryNodes = make_nodes(self.h, horizon, accuracy)
        # Column-major storage (one column per oscillator), which the batch kernel steps in
        # loops over rows that vectorise; ``state`` and ``params`` are row-major views of it.
        stride = int(soa_pad(self.num))
        self._soa = np.zeros((N_SCALARS + self.nodes.n_modes, stride))
        self._psoa = np.zeros((N_PARAMS, stride))
        self._status = np.zeros(self.num, dtype=np.int64)
        self._all = np.arange(self.num, dtype=np.int64)
        self._one_block = np.array([0, self.num], dtype=np.int64)  # the block edges of a step on one thread
        self._one_block.setflags(write=False)
        self.set_params(plist)

    @property
    def state(self) -> np.ndarray:
        """The solver state, shape (N, N_SCALARS + J): row i is oscillator i in the layout of
        :mod:`fracdamp_env.model.layout` (a writable view of the column-major storage)."""
        return self._soa[:, : self.num].T

    @property
    def params(self) -> np.ndarray:
        """Parameters per oscillator, shape (N, N_PARAMS): mass, stiffness, damping, guide
        half-length, constant order (a writable view of the column-major storage)."""
        return self._psoa[:, : self.num].T

    @property
    def state_columns(self) -> np.ndarray:
        """The column-major storage behind :attr:`state`, shape (N_SCALARS + J, stride >= N):
        column i < N is oscillator i (the columns past N are padding), for compiled code
        that loops over oscillators innermost."""
        return self._soa

    @property
    def params_columns(self) -> np.ndarray:
        """The column-major storage behind :attr:`params`, shape (N_PARAMS, stride >= N)."""
        return self._psoa

    # ------------------------------------------------------------------ parameters
    def set_params(self, params: list[OscillatorParams], idx: np.ndarray | None = None) -> None:
        """Set the physical parameters of rows ``idx`` (all rows by default; distinct indices in [0, N)).

        Raises ValueError / TypeError naming the argument, with nothing changed, for a wrong
        count, a wrong type, a bad index, or (``scheme="am3"``) parameters too stiff for the
        step (:func:`check_am3_step`).
        """
        rows = self._all if idx is None else index_array("idx", idx, self.num)
        params = list(params) if isinstance(params, (list, tuple)) else params
        if not isinstance(params, list):
            raise TypeError(f"'params' must be a list of OscillatorParams, got {params!r}")
        if len(params) != rows.size:
            raise ValueError(f"'params' must hold {rows.size} entries, got {len(params)}")
        for p in params:
            if not isinstance(p, OscillatorParams):
                raise TypeError(f"'params' entries must be OscillatorParams, got {p!r}")
        if self.scheme == "am3" and params:
            w = max(p.omega_n for p in params)
            cm = max(p.damping / p.mass for p in params)
            check_am3_step(self.h, self.horizon, w, cm, self.dt)
        if params and all(p is params[0] for p in params):  # one assignment (the autoresets of a vector env)
            p = params[0]
            self.params[rows] = (p.mass, p.stiffness, p.damping, p.guide_length, self.law.value)
            return
        for i, p in zip(rows, params, strict=True):
            self.params[i] = (p.mass, p.stiffness, p.damping, p.guide_length, self.law.value)

    # ------------------------------------------------------------------ state access
    @property
    def t(self) -> np.ndarray:
        """Time since reset (s), shape (N,)."""
        return self.state[:, T]

    @property
    def x(self) -> np.ndarray:
        """Positions (m), shape (N,)."""
        return self.state[:, X]

    @property
    def v(self) -> np.ndarray:
        """Velocities (m/s), shape (N,)."""
        return self.state[:, V]

    @property
    def q(self) -> np.ndarray:
        """Current damper orders, shape (N,)."""
        return self.state[:, Q]

    @property
    def memory(self) -> np.ndarray:
        """Memory state: zero-frequency mode and the J exponential modes (m), shape (N, J+1)."""
        return self.state[:, PHI0:]

    @property
    def last_status(self) -> np.ndarray:
        """Status per row of the last step (the array :meth:`step_unchecked` returns and reuses)."""
        return self._status

    def derivative(self) -> np.ndarray:
        """D^q x at the current time (m / s^q), shape (N,)."""
        out = np.empty(self.num)
        derivative(self.state, self.nodes.qpar, out)
        return out

    def get_state(self) -> np.ndarray:
        """A copy of the full solver state, for :meth:`set_state`."""
        return self.state.copy()

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state returned by :meth:`get_state`."""
        arr = finite_array("state", state)
        if arr.shape != self.state.shape:
            raise ValueError(f"'state' must have shape {self.state.shape}, got {arr.shape}")
        self.state[:] = arr

    def copy(self) -> BatchSolver:
        """An independent deep copy (state, parameters and nodes)."""
        return _copy.deepcopy(self)

    # ------------------------------------------------------------------ reset / step
    def reset(self, x0: object, v0: object, idx: np.ndarray | None = None) -> np.ndarray:
        """Reset rows ``idx`` (all by default) to (x0, v0) with no past history.

        Returns the status per reset row (0 = ok, 1 = off the guide, 2 = order out of
        range); rows with a non-zero status are left unchanged.
        """
        rows = self._all if idx is None else index_array("idx", idx, self.num)
        x0a = as_array("x0", x0, rows.shape)
        v0a = as_array("v0", v0, rows.shape)
        status = np.zeros(rows.size, dtype=np.int64)
        if self.law.code == CALLABLE:
            for n, i in enumerate(rows):
                try:
                    q = self.law.checked(float(x0a[n]), float(v0a[n]))
                except LeftGuideError:
                    status[n] = LEFT_GUIDE
                    continue
                except OrderRangeError:
                    status[n] = ORDER_RANGE
                    continue
                row = self.state[i]
                row[:] = 0.0
                row[[X, XI]] = x0a[n]
                row[[V, VI]] = v0a[n]
                row[Q] = q
        else:
            reset_rows(self.state, self.params, self.law.code, rows, x0a, v0a, status)
        return status

    def step(self, force: object) -> np.ndarray:
        """Advance all rows by one control interval dt under constant ``force`` (N), shape (N,).

        Returns the status per row (0 = ok; see :data:`STATUS_MESSAGES`); a row that
        failed keeps its state from before the call. Non-finite forces raise ValueError
        before anything is changed.
        """
        return self.step_unchecked(as_array("force", force, (self.num,)))

    adaptive_threads: bool = not os.environ.get("FRACDAMP_THREADS", "").strip()
    """Whether a batch stepped on several threads steps on one while other processes keep the machine's cores
    busy (:class:`fracdamp_env.util.thread_choice.ThreadChooser`: beside a learner two threads measured 0.06-0.6x one).
    True unless FRACDAMP_THREADS is set; setting :attr:`threads` on a solver fixes its count."""

    def next_step_threads(self) -> int:
        """The threads of the coming step: :attr:`threads` for a large batch, or one while the machine is busy
        (:attr:`adaptive_threads`; the load is read here, at most every 50 ms)."""
        n = min(self.threads, self.num) if self.num >= self.parallel_min_rows else 1
        if n > 1 and self.adaptive_threads and "threads" not in self.__dict__:
            chooser = self.__dict__.get("_thread_chooser")
            if chooser is None:
                chooser = self._thread_chooser = ThreadChooser()
            if not chooser.update():
                return 1
        return n

    def step_plan(self) -> tuple[str, np.ndarray]:
        """How the coming step runs, decided here and nowhere else: (path, edges), the path one of

        * ``"python"``: a callable order law, stepped row by row in Python (:mod:`.python_law`);
        * ``"rows"``: at most SMALL_BATCH rows, row by row in the compiled kernel (:mod:`fracdamp_env.kernel.rows`);
        * ``"block"``: the vectorised batch loops on this thread (:mod:`fracdamp_env.kernel.block`);
        * ``"threads"``: blocks edges[b]:edges[b+1] on numba's thread pool (:mod:`fracdamp_env.kernel.threads`);
        * ``"pool"``: the same blocks on a Python thread pool, where numba's pool cannot be used here
          (:func:`fracdamp_env.util.thread_choice.compiled_threads_usable`);

        and the int64 block edges (0, ..., N): one block but for the two threaded paths, which split the rows
        into :meth:`next_step_threads` blocks. The env's step (:class:`fracdamp_env.envs.step.StepFunction`)
        follows the same plan with compiled code of its own around the kernel's."""
        n = self.num
        if self.law.code == CALLABLE:
            return "python", self._one_block
        threads = self.next_step_threads()
        if threads <= 1:
            return ("rows" if n <= SMALL_BATCH else "block"), self._one_block
        edges = np.array([n * i // threads for i in range(threads)] + [n], dtype=np.int64)
        return ("threads" if compiled_threads_usable() else "pool"), edges

    def fixed_step_plan(self) -> str | None:
        """The path of :meth:`step_plan` where it cannot change from step to step (one row: ``"rows"``, or
        ``"python"`` for a callable law), else None."""
        if self.law.code == CALLABLE:
            return "python"
        return "rows" if self.num == 1 else None

    def _step_range(self, force: np.ndarray, a: int, b: int) -> None:
        """Rows a:b through the compiled kernel: row by row for a few rows, else the vectorised loops."""
        rows_fn, block_fn, _ = _KERNELS[self.scheme]
        fn = rows_fn if b - a <= SMALL_BATCH else block_fn
        fn(self._soa, self._psoa, force, self.law.code, self.substeps, self.h, self.nodes.arrays, self._status, a, b)

    def step_unchecked(self, force: np.ndarray, after: Callable[[int, int], None] | None = None) -> np.ndarray:
        """:meth:`step` without the input checks, for callers that validated ``force``.

        ``force`` must be a finite, C-contiguous float64 array of shape (N,). The returned
        status array is reused by the next call (copy it to keep it). The rows are stepped as
        :meth:`step_plan` says. ``after(a, b)``, if given, is called once for every block of rows a:b after
        that block was stepped (blocks are disjoint and cover all rows; on the Python pool, in the thread
        that stepped the block), for callers with Python work per block.
        """
        path, edges = self.step_plan()
        if path == "python":
            step_python_law(self, force)
        elif path == "threads":
            blocks_fn = _KERNELS[self.scheme][2]
            if run_compiled(lambda: blocks_fn(self._soa, self._psoa, force, self.law.code, self.substeps, self.h,
                                              self.nodes.arrays, self._status, edges)):
                if after is not None:
                    for a, b in zip(edges[:-1], edges[1:], strict=True):
                        after(int(a), int(b))
                return self._status
            self._step_pool(force, edges, after)
            return self._status
        elif path == "pool":
            self._step_pool(force, edges, after)
            return self._status
        else:
            self._step_range(force, 0, self.num)
        if after is not None:
            after(0, self.num)
        return self._status

    def _step_pool(self, force: np.ndarray, edges: np.ndarray,
                   after: Callable[[int, int], None] | None) -> None:
        """The blocks edges[b]:edges[b+1] on a Python thread pool (the calling thread steps the first itself)."""
        bounds = [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]

        def block(a: int, b: int) -> None:
            self._step_range(force, a, b)
            if after is not None:
                after(a, b)

        jobs = submit_all(len(bounds) - 1, block, bounds[1:])
        try:
            block(*bounds[0])
        finally:
            for job in jobs:
                job.result()
