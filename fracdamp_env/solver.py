"""Time stepping of the variable-order fractional oscillator (paper, eqs. 4.1.7 and 4.2.3).

The model
---------
    m x'' + c D^{q(t)} x + k x = F(t),   x(0) = x0,  x'(0) = v0,   q(t) = q(x(t), v(t)),

with k = m omega_n^2 and c = 2 eta m omega_n^(3/2) (paper, section 6). The derivative is
of Caputo type with the order taken at the current time (Coimbra 2003; Lorenzo &
Hartley 2002, "type A"):

    D^{q(t)} x(t) = 1/Gamma(1 - q(t)) Int_0^t (t - s)^(-q(t)) x'(s) ds,  0 < q < 1;  D^1 x = x'.

With x(0) = 0 (both cases of the paper) it coincides with the Riemann-Liouville form.

The scheme (second order in the step h)
---------------------------------------
Write x = x0 + v0 t + w, so that D^q x = v0 t^(1-q)/Gamma(2-q) + D^q w. The first
(weakly singular) part is known in closed form and is integrated exactly in time; the
naive scheme would converge with order 2 - q only. The regular part D^q w is the
convolution of the kernel with y = w' = v - v0, which is piecewise linear in time:

* over [0, t_n] it is the fixed-node exponential memory of :mod:`fracdamp_env.memory`
  (O(1) work and memory per step, whatever the history length), or, for
  ``method="direct"``, the exact product-integration sum (O(n) per step);
* over the last interval [t_n, t_{n+1}] it is integrated exactly against the kernel:
  h^(1-q)/Gamma(3-q) (y_{n+1} + (1-q) y_n).

The equations of motion are advanced with the trapezoidal rule, x' = v and
m v' = F - k x - c D^q x, with the force held constant over each step (zero-order
hold). The new order enters the derivative at t_{n+1}, so each step is implicit in q:
for a given q_{n+1} the step is linear in v_{n+1} and solved in closed form, and
q_{n+1} = q(x_{n+1}, v_{n+1}) is solved to |q(x_{n+1}, v_{n+1}) - q_{n+1}| <= 1e-13
(taking q from the previous step instead would make the scheme first order). The
iteration starts from the law at a Taylor-predicted state (error ~1e-7 in q), takes one
Newton step with the slope of the map q -> q(x_{n+1}(q), v_{n+1}(q)) measured on the
previous sub-step, and secant steps after that: two evaluations per sub-step, where
plain fixed-point iteration from q_n took four. A last secant correction below 1e-9 is
applied by interpolating the step linearly between the two solves instead of solving
again (the step is smooth in q, so this is exact to rounding; the law at the
interpolated state must still agree to 1e-13). The special functions of q that a step
needs (1/Gamma(3-q), h^(1-q), sin(pi q), e^{q u}) are evaluated by branch-free
polynomial and exponential routines that vectorise over a batch, accurate to a few
ulps (``_kernel.step_coefs``, :mod:`fracdamp_env._vmath`). A control
interval ``dt`` is split into ``substeps`` equal steps h = dt / substeps; the
defaults (4 sub-steps, 40-50 memory modes) keep max |x - x_exact| <= 1e-5 over the
paper's horizon (see ``python -m benchmarks.accuracy``).

The am3 scheme (third order, ``scheme="am3"``)
----------------------------------------------
Same splitting, memory and order iteration; three changes raise the order:

* time: the two-step Adams-Moulton rule, x_{n+1} = x_n + h/12 (5 v_{n+1} + 8 v_n - v_{n-1})
  and the same weights for m v' = F - k x - c R (the force integrated exactly, h F_n);
  the first step is trapezoidal;
* memory: y quadratic through three values, both in the mode update of [t_{n-1}, t_n]
  (through y_{n-2}, y_{n-1}, y_n) and on the last interval, integrated exactly against
  the kernel: with G = h^(1-q)/Gamma(4-q),
  (5-q)/2 G y_{n+1} + (1-q)(4-q) G y_n - (1-q)/2 G y_{n-1}
  (the Adams-Moulton weights at q = 0, y_{n+1} at q = 1);
* singular part: integrated exactly in time at the order q_n, plus its change with q,
  S(t, q(t)) - S(t, q_n), on the Adams-Moulton weights.

A zero-order-hold force jumps at step boundaries, so y' has a kink of (F_n - F_{n-1})/m
at t_n. The scheme removes it exactly where it would spoil a three-point formula: the
kink part J (t - t_n)_+ of y, its memory term J (t - t_n)^(2-q)/Gamma(3-q) and its
integrals. Measured on the cases of ``benchmarks/accuracy.py`` (free response):
worst error 4.4e-6 with 2 steps per dt (the default for am3; in a batch of 1024 on one
core about 0.9 us per env-step against 1.5 us for the trapezoid at 4), 2.0e-5 with one
step; the observed order is 2.1-3 (1.53 for the viscoelastic law at eta = 0.05), held
below 3 by the t^(2-q) term that v0 puts into y.
"""

from __future__ import annotations

import copy as _copy
import math
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np

from . import _kernel as kn
from ._validation import (
    as_array,
    env_int,
    finite,
    finite_array,
    index_array,
    non_negative,
    positive,
    positive_int,
    step_grid,
)
from .laws import CALLABLE, LeftGuideError, OrderLaw, OrderRangeError, make_law
from .memory import PRESETS, MemoryNodes, make_nodes

SCHEMES = ("trapezoid", "am3")
MAX_STEP = {"trapezoid": 0.0025, "am3": 0.005}
"""The longest solver step h (s) of each scheme at the default accuracy (max |x - x_exact| <= 1e-5
over 6 s in ``benchmarks/accuracy.py``): 4 trapezoidal steps or 2 am3 steps per 0.01 s."""
DEFAULT_SUBSTEPS = 4
"""Steps per control interval of the trapezoidal scheme at the default accuracy and dt = 0.01 s."""
AM3_SUBSTEPS = 2
"""Steps per control interval of the am3 scheme at dt = 0.01 s (the same accuracy or better)."""


def check_scheme(scheme: object) -> str:
    """``scheme`` if it is one of :data:`SCHEMES`, else ValueError naming 'scheme' and the value."""
    if scheme not in SCHEMES:
        raise ValueError(f"'scheme' must be one of {SCHEMES}, got {scheme!r}")
    return scheme  # type: ignore[return-value]


MAX_SUBSTEPS = 100_000
"""The most solver steps per control interval (a longer ``dt`` at the default accuracy is refused)."""
MAX_DIRECT_STEPS = 2_000_000
"""The most steps of one ``simulate(method="direct")`` call (its history sum is O(n^2))."""


def default_substeps(scheme: str, dt: float = 0.01) -> int:
    """The fewest steps per control interval ``dt`` (s) that keep the step h = dt / substeps within
    :data:`MAX_STEP` of ``scheme``, i.e. the default accuracy per unit time (4 trapezoidal or 2 am3
    steps at dt = 0.01 s, 20 or 10 at dt = 0.05 s). ValueError naming 'dt' beyond :data:`MAX_SUBSTEPS`."""
    n = dt / MAX_STEP[scheme] * (1.0 - 1e-9)
    if not n <= MAX_SUBSTEPS:
        raise ValueError(f"'dt' = {dt!r} s needs {n:.3g} solver steps of at most {MAX_STEP[scheme]} s at the default "
                         f"accuracy; at most {MAX_SUBSTEPS} are taken per interval: pass a shorter dt or 'substeps'")
    return max(1, math.ceil(n))


AM3_GROWTH_TOL = 1e-3
"""Largest growth T omega_n (omega_n h)^3 / 24 of an undamped oscillation over the horizon T that the am3
scheme accepts (:func:`check_am3_step`)."""
AM3_DAMPING_TOL = 0.5
"""Largest h c / m that the am3 scheme accepts (:func:`check_am3_step`)."""


def check_am3_step(h: float, horizon: float, omega_n: float, damping_per_mass: float, dt: float) -> None:
    """Refuse an am3 step h (s) that the scheme does not resolve, with ValueError naming 'substeps'.

    The two-step Adams-Moulton rule applied to x' = lambda x has the characteristic polynomial
    (1 - 5 mu / 12) z^2 - (1 + 2 mu / 3) z + mu / 12 with mu = lambda h. Two limits follow for the
    oscillator m x'' + c D^q x + k x (the damper is stiffest in its viscous limit q = 1):

    * on the imaginary axis, mu = i omega_n h, the principal root has |z| = 1 + (omega_n h)^4 / 24
      + O((omega_n h)^6): an undamped oscillation grows by exp(T omega_n (omega_n h)^3 / 24) over the
      horizon T, so T omega_n (omega_n h)^3 / 24 <= :data:`AM3_GROWTH_TOL`;
    * on the real axis the rule is stable for -6 < mu < 0, but its principal root follows e^mu only
      for |mu| below about 1 (at mu = -3 it is 0.18 against 0.05), so h c / m <= :data:`AM3_DAMPING_TOL`.

    (The trapezoid is A-stable: |z| = 1 on the whole imaginary axis.) Measured with the viscoelastic
    law, dt = 0.01 s, 2 steps: at omega_n = 10 rad/s (accepted) the error is 1.6e-5 m; at omega_n =
    80 (refused) the velocity was off by 0.1-0.3 m/s, and at 500 the scheme blew up.
    """
    growth = horizon * omega_n * (omega_n * h) ** 3 / 24.0
    stiff = h * damping_per_mass
    if growth <= AM3_GROWTH_TOL and stiff <= AM3_DAMPING_TOL:
        return
    h_max = min((24.0 * AM3_GROWTH_TOL / (horizon * omega_n**4)) ** (1.0 / 3.0),
                AM3_DAMPING_TOL / damping_per_mass if damping_per_mass > 0 else math.inf)
    need = math.ceil(dt / h_max)
    raise ValueError(
        f"'substeps' = {round(dt / h)} gives the am3 scheme a step h = {h:.3g} s that it does not resolve for "
        f"omega_n = {omega_n:.6g} rad/s, c/m = {damping_per_mass:.6g} 1/s over the horizon {horizon:.6g} s "
        f"(T omega_n (omega_n h)^3 / 24 = {growth:.3g}, at most {AM3_GROWTH_TOL}; h c/m = {stiff:.3g}, at most "
        f"{AM3_DAMPING_TOL}): use at least {need} steps per dt = {dt!r} s, or scheme='trapezoid'")

STATUS_MESSAGES = {
    kn.LEFT_GUIDE: "left_guide",
    kn.ORDER_RANGE: "order_out_of_range",
    kn.NON_FINITE: "non_finite_state",
    kn.NO_CONVERGENCE: "order_iteration_diverged",
}


@dataclass(frozen=True)
class OscillatorParams:
    """Physical parameters of the oscillator (paper, section 6).

    Attributes:
        mass: m in kg (> 0).
        omega_n: natural angular frequency in rad/s (> 0); k = m omega_n^2.
        eta: damping ratio (>= 0); c = 2 eta m omega_n^(3/2).
        guide_length: half-length L of the guide in m (> 0), used by position laws.
    """

    mass: float = 1.0
    omega_n: float = 2.0
    eta: float = 0.5
    guide_length: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", positive("mass", self.mass))
        object.__setattr__(self, "omega_n", positive("omega_n", self.omega_n))
        object.__setattr__(self, "eta", non_negative("eta", self.eta))
        object.__setattr__(self, "guide_length", positive("guide_length", self.guide_length))
        m, w = self.mass, self.omega_n
        if not math.isfinite(m * w * w):
            raise ValueError(f"'omega_n' = {w!r} with 'mass' = {m!r} gives a stiffness k = m omega_n^2 beyond the "
                             "floating-point range")
        if not math.isfinite(2.0 * self.eta * m * w * math.sqrt(w)):
            raise ValueError(f"'eta' = {self.eta!r} with 'mass' = {m!r}, 'omega_n' = {w!r} gives a damping "
                             "c = 2 eta m omega_n^1.5 beyond the floating-point range")

    @property
    def stiffness(self) -> float:
        """Spring constant k = m omega_n^2 in N/m."""
        return self.mass * self.omega_n**2

    @property
    def damping(self) -> float:
        """Damping coefficient c = 2 eta m omega_n^(3/2) in N s^q / m (paper, section 6)."""
        return 2.0 * self.eta * self.mass * self.omega_n**1.5


def _status_error(status: int, law: OrderLaw, x: float, v: float, t: float) -> ValueError:
    if status == kn.LEFT_GUIDE:
        return LeftGuideError(
            f"the {law.name} law left its guide |x| <= L = {law.guide_length!r} at t = {t:.6g}: "
            f"'x' would be {x!r}; the damper is not defined there"
        )
    if status == kn.ORDER_RANGE:
        return OrderRangeError(
            f"'law' ({law.name}) gave an order outside (0, 1] near t = {t:.6g}, x = {x!r}, v = {v!r}"
        )
    if status == kn.NON_FINITE:
        return OrderRangeError(f"the state became non-finite near t = {t:.6g} (x = {x!r}, v = {v!r})")
    return OrderRangeError(f"the order iteration did not converge near t = {t:.6g} (x = {x!r}, v = {v!r})")


def _default_threads() -> int:
    """FRACDAMP_THREADS if set, else the number of CPUs this process may run on, at most 8."""
    env = os.environ.get("FRACDAMP_THREADS")
    if env:
        if not env.strip().isdigit() or int(env) < 1:
            raise ValueError(f"the environment variable FRACDAMP_THREADS must be a positive integer, got {env!r}")
        return int(env)
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        n = os.cpu_count() or 1
    return max(1, min(n, 8))


_POOL: tuple[int, int, ThreadPoolExecutor] | None = None


def _threading_mode() -> str:
    """FRACDAMP_THREADING: "compiled" (default, numba's thread pool) or "pool" (a Python thread pool)."""
    mode = os.environ.get("FRACDAMP_THREADING", "compiled").strip()
    if mode not in ("compiled", "pool"):
        raise ValueError(f"the environment variable FRACDAMP_THREADING must be 'compiled' or 'pool', got {mode!r}")
    return mode


# The compiled thread pool: (pid of the process that first used it, whether it may be used).
_COMPILED = {"pid": 0, "usable": _threading_mode() == "compiled"}


def _compiled_threads_usable() -> bool:
    """Whether large batches may be stepped on numba's thread pool (:func:`_kernel.step_blocks`) here.

    Not with FRACDAMP_THREADING=pool; not in a process forked from one that used it (GNU
    OpenMP, numba's usual threading layer, cannot run in such a child: numba would end
    it); not if numba chose its "workqueue" layer, which must not be entered from two
    threads at once. The Python thread pool, with the same results, is used instead.
    """
    return _COMPILED["usable"] and _COMPILED["pid"] in (0, os.getpid())


def _compiled_threads_used() -> None:
    """Record the first use of numba's thread pool in this process (see :func:`_compiled_threads_usable`)."""
    if _COMPILED["pid"] == 0:
        _COMPILED["pid"] = os.getpid()
        if numba.threading_layer() == "workqueue":
            _COMPILED["usable"] = False


def _thread_pool(n: int) -> ThreadPoolExecutor:
    """A process-wide pool of at least n worker threads (rebuilt after a fork)."""
    global _POOL
    if _POOL is None or _POOL[0] != os.getpid() or _POOL[1] < n:
        if _POOL is not None and _POOL[0] == os.getpid():
            _POOL[2].shutdown(wait=False)
        _POOL = (os.getpid(), n, ThreadPoolExecutor(max_workers=n, thread_name_prefix="fracdamp"))
    return _POOL[2]


class BatchSolver:
    """N independent variable-order oscillators sharing one order law and one memory grid.

    This is the stepping object of the package: the single :class:`Solver`, the
    Gymnasium environment and the vector environment all step through it, so the
    physics is written once (in :mod:`fracdamp_env._kernel`).

    Args:
        law: order law (see :func:`fracdamp_env.laws.make_law`).
        num: number of oscillators N.
        params: one :class:`OscillatorParams` for all, or a sequence of N of them.
        dt: control interval in s; forces are held constant over it.
        substeps: internal steps per control interval (default: the fewest that keep
            h = dt / substeps <= 2.5 ms for ``"trapezoid"``, 5 ms for ``"am3"``, i.e. 4 and 2 at
            dt = 0.01 s; :func:`default_substeps`).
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

    threads: int = _default_threads()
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
        stride = int(kn.soa_pad(self.num))
        self._soa = np.zeros((kn.N_SCALARS + self.nodes.n_modes, stride))
        self._psoa = np.zeros((kn.N_PARAMS, stride))
        self._status = np.zeros(self.num, dtype=np.int64)
        self._all = np.arange(self.num, dtype=np.int64)
        self.set_params(plist)

    @property
    def state(self) -> np.ndarray:
        """The solver state, shape (N, N_SCALARS + J): row i is oscillator i in the layout of
        :mod:`fracdamp_env._kernel` (a writable view of the column-major storage)."""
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
        return self.state[:, kn.T]

    @property
    def x(self) -> np.ndarray:
        """Positions (m), shape (N,)."""
        return self.state[:, kn.X]

    @property
    def v(self) -> np.ndarray:
        """Velocities (m/s), shape (N,)."""
        return self.state[:, kn.V]

    @property
    def q(self) -> np.ndarray:
        """Current damper orders, shape (N,)."""
        return self.state[:, kn.Q]

    @property
    def memory(self) -> np.ndarray:
        """Memory state: zero-frequency mode and the J exponential modes (m), shape (N, J+1)."""
        return self.state[:, kn.PHI0 :]

    @property
    def last_status(self) -> np.ndarray:
        """Status per row of the last step (the array :meth:`step_unchecked` returns and reuses)."""
        return self._status

    def derivative(self) -> np.ndarray:
        """D^q x at the current time (m / s^q), shape (N,)."""
        out = np.empty(self.num)
        kn.derivative(self.state, out)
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
                    status[n] = kn.LEFT_GUIDE
                    continue
                except OrderRangeError:
                    status[n] = kn.ORDER_RANGE
                    continue
                row = self.state[i]
                row[:] = 0.0
                row[[kn.X, kn.XI]] = x0a[n]
                row[[kn.V, kn.VI]] = v0a[n]
                row[kn.Q] = q
        else:
            kn.reset_rows(self.state, self.params, self.law.code, rows, x0a, v0a, status)
        return status

    def step(self, force: object) -> np.ndarray:
        """Advance all rows by one control interval dt under constant ``force`` (N), shape (N,).

        Returns the status per row (0 = ok; see :data:`STATUS_MESSAGES`); a row that
        failed keeps its state from before the call. Non-finite forces raise ValueError
        before anything is changed.
        """
        return self.step_unchecked(as_array("force", force, (self.num,)))

    def _n_threads(self) -> int:
        return min(self.threads, self.num) if self.num >= self.parallel_min_rows else 1

    def compiled_blocks(self) -> np.ndarray | None:
        """Block edges (int64, blocks edges[b]:edges[b+1]) if :meth:`step_unchecked` steps this batch on
        numba's thread pool, else None (one block, or the Python thread pool). Callers with compiled
        per-block work of their own (the vector env's observations) can run it on the same blocks."""
        n_threads = self._n_threads()
        if self.law.code == CALLABLE or n_threads <= 1 or not _compiled_threads_usable():
            return None
        return np.array([self.num * i // n_threads for i in range(n_threads)] + [self.num], dtype=np.int64)

    def step_unchecked(self, force: np.ndarray, after: Callable[[int, int], None] | None = None) -> np.ndarray:
        """:meth:`step` without the input checks, for callers that validated ``force``.

        ``force`` must be a finite, C-contiguous float64 array of shape (N,). The returned
        status array is reused by the next call (copy it to keep it). ``after(a, b)``, if
        given, is called once for every block of rows a:b after that block was stepped
        (the vector env computes its observations there); blocks are disjoint and cover
        all rows. A batch of at least :attr:`parallel_min_rows` rows is split into
        :attr:`threads` blocks, stepped on numba's thread pool in one compiled call
        (``_kernel.step_blocks``; ``after`` then runs in the calling thread, block by
        block) or, where that pool cannot be used, on a Python thread pool (``after`` in
        the thread that stepped the block); see FRACDAMP_THREADING in the README.
        """
        if self.law.code == CALLABLE:
            self._step_python(force)
            if after is not None:
                after(0, self.num)
            return self._status
        nd = self.nodes
        n_threads = self._n_threads()
        bounds = [(self.num * i // n_threads, self.num * (i + 1) // n_threads) for i in range(n_threads)]
        if self.scheme == "am3":
            args = (self.law.code, self.substeps, self.h, nd.decay, *nd.quad, nd.qpar, self._status)

            def block(a: int, b: int) -> None:
                kn.step_soa_am3(self._soa, self._psoa, force, *args, a, b)
                if after is not None:
                    after(a, b)
        else:
            targs = (self.law.code, self.substeps, self.h, nd.decay, nd.coef_new, nd.coef_old, nd.qpar, self._status)

            def block(a: int, b: int) -> None:
                kn.step_soa(self._soa, self._psoa, force, *targs, a, b)
                if after is not None:
                    after(a, b)

        if n_threads <= 1:
            block(0, self.num)
            return self._status

        if _compiled_threads_usable():
            edges = self.compiled_blocks()
            kn.step_blocks(self._soa, self._psoa, force, self.law.code, self.substeps, self.h, nd.decay, nd.coef_new,
                           nd.coef_old, *nd.quad, nd.qpar, self._status, edges, self.scheme == "am3")
            _compiled_threads_used()
            if after is not None:
                for a, b in bounds:
                    after(a, b)
            return self._status

        # The calling thread steps the first block itself while the pool steps the others.
        pool = _thread_pool(n_threads - 1)
        jobs = [pool.submit(block, a, b) for a, b in bounds[1:]]
        try:
            block(*bounds[0])
        finally:
            for job in jobs:
                job.result()
        return self._status

    def _law_value(self, x: float, v: float) -> tuple[float, int]:
        """(q, status) of the Python order law at (x, v), as the compiled ``order`` returns them."""
        try:
            return self.law.checked(x, v), kn.OK
        except LeftGuideError:
            return math.nan, kn.LEFT_GUIDE
        except OrderRangeError:
            return math.nan, kn.ORDER_RANGE

    def _iterate_python(self, solve: Callable[[float], tuple], xp: float, vp: float, q_old: float,
                        slope: float) -> tuple[int, float, tuple, float]:
        """The order iteration of the compiled ``step_soa`` with q from Python: (status, q1, solve(q1), slope).

        ``solve(q1)`` returns the step's (x1, v1, r1, gi1) at the order q1.
        """
        q1, st = self._law_value(xp, vp)
        if st != kn.OK:
            q1 = q_old
        st = kn.NO_CONVERGENCE
        dq_old = math.inf
        q_prev = g_prev = 0.0
        res: tuple = ()
        res_prev: tuple = ()
        for it in range(kn.MAX_ITER):
            res = solve(q1)
            x1, v1 = res[0], res[1]
            if not (math.isfinite(x1) and math.isfinite(v1)):
                return kn.NON_FINITE, q1, res, slope
            qn, st = self._law_value(x1, v1)
            if st != kn.OK:
                return st, q1, res, slope
            dq = abs(qn - q1)
            slope = kn.measure_slope(it, q1, qn, q_prev, g_prev, slope)
            if kn.converged(dq, dq_old):
                return kn.OK, q1, res, slope
            q_next = kn.next_order(it, q1, qn, q_prev, g_prev, dq_old, slope)
            if it >= 1 and abs(q_next - q1) <= kn.INTERP_DQ:
                res_c = kn.secant_state(q_next, q1, q_prev, *res, *res_prev)
                qc, stc = self._law_value(res_c[0], res_c[1])
                if stc == kn.OK and abs(qc - q_next) <= kn.Q_TOL:
                    return kn.OK, q_next, res_c, slope
            res_prev = res
            dq_old = dq
            q_prev = q1
            g_prev = qn - q1
            q1 = q_next
        return kn.NO_CONVERGENCE, q1, res, slope

    def _step_python(self, force: np.ndarray) -> None:
        """The step for a Python order law: the compiled row functions of the scheme, q from Python."""
        nd = self.nodes
        h = self.h
        for i in range(self.num):
            row = self.state[i].copy()
            p = self.params[i]
            f = float(force[i])
            st = kn.OK
            slope = row[kn.QS]
            if self.scheme == "am3":
                for _ in range(self.substeps):
                    c0, xp, vp = kn.am3_setup(row, p, f, h, nd.decay, *nd.quad, nd.qpar)

                    def solve(q: float, c0: tuple = c0, row: np.ndarray = row, p: np.ndarray = p) -> tuple:
                        x1, v1, r1, _, gi1 = kn.am3_solve(row, p, h, nd.qpar, c0, q)
                        return x1, v1, r1, gi1

                    st, q1, res, slope = self._iterate_python(solve, xp, vp, row[kn.Q], slope)
                    if st != kn.OK:
                        break
                    x1, v1, r1, gi1 = res
                    kn.am3_commit(row, c0, x1, v1, r1, q1, gi1, f, h)
                    row[kn.QS] = slope
            else:
                gi0 = kn.step_coefs(nd.qpar, row[kn.Q])[3]
                for sub in range(self.substeps):
                    lt, l1p, i0, xp, vp = kn.begin_substep(row, p, f, h, nd.decay, nd.coef_new, nd.coef_old, gi0,
                                                           sub == 0)
                    st, q1, res, slope = self._iterate_python(
                        lambda q, a=(lt, l1p, i0), row=row, p=p, f=f: kn.solve_given_order(
                            row, p, f, h, nd.qpar, *a, q),
                        xp, vp, row[kn.Q], slope)
                    if st != kn.OK:
                        break
                    x1, v1, r1, gi1 = res
                    kn.commit_row(row, x1, v1, r1, q1, h)
                    row[kn.QS] = slope
                    gi0 = gi1
            if st == kn.OK:
                self.state[i] = row
            self._status[i] = st


class Solver:
    """One variable-order oscillator: the batch solver with N = 1 and errors raised.

    Args: as :class:`BatchSolver` (``params`` a single :class:`OscillatorParams`).
    """

    def __init__(self, law: object, params: OscillatorParams | None = None, **kwargs: object) -> None:
        self.batch = BatchSolver(law, 1, params or OscillatorParams(), **kwargs)  # type: ignore[arg-type]

    law = property(lambda self: self.batch.law, doc="The order law.")
    dt = property(lambda self: self.batch.dt, doc="Control interval (s).")
    t = property(lambda self: float(self.batch.state[0, kn.T]), doc="Time since reset (s).")
    x = property(lambda self: float(self.batch.state[0, kn.X]), doc="Position (m).")
    v = property(lambda self: float(self.batch.state[0, kn.V]), doc="Velocity (m/s).")
    q = property(lambda self: float(self.batch.state[0, kn.Q]), doc="Current order q.")
    memory = property(lambda self: self.batch.memory[0].copy(), doc="Memory modes (J+1,).")

    def derivative(self) -> float:
        """D^q x at the current time (m / s^q)."""
        return float(self.batch.derivative()[0])

    def reset(self, x0: float = 0.0, v0: float = 1.0) -> None:
        """Restart from position x0 (m) and velocity v0 (m/s) with no history."""
        x0 = finite("x0", x0)
        v0 = finite("v0", v0)
        st = int(self.batch.reset(x0, v0)[0])
        if st != kn.OK:
            raise self.law.start_error(x0, v0)

    def step(self, force: float = 0.0) -> None:
        """Advance one interval dt with constant force (N); raises and keeps the state on failure."""
        f = finite("force", force)
        st = int(self.batch.step(np.array([f]))[0])
        if st != kn.OK:
            raise _status_error(st, self.law, self.x, self.v, self.t)

    def get_state(self) -> np.ndarray:
        """A copy of the solver state."""
        return self.batch.get_state()

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state from :meth:`get_state`."""
        self.batch.set_state(state)

    def copy(self) -> Solver:
        """An independent deep copy."""
        return _copy.deepcopy(self)


@dataclass
class Trajectory:
    """A simulated trajectory on the grid t_n = n dt.

    Attributes (NumPy arrays of length N+1 unless noted):
        t: times (s); x: positions (m); v: velocities (m/s); q: orders;
        u: external force applied on [t_n, t_{n+1}) (N), length N+1 with u[-1] = nan;
        d: D^q x (m / s^q).
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    q: np.ndarray
    u: np.ndarray
    d: np.ndarray


def _check_common(eta, omega_n, mass, guide_length, x0, v0, t_final, dt) -> tuple:
    params = OscillatorParams(mass=mass, omega_n=omega_n, eta=eta, guide_length=guide_length)
    x0 = finite("x0", x0)
    v0 = finite("v0", v0)
    t_final, dt, n = step_grid(t_final, dt)
    return params, x0, v0, dt, t_final, n


def _control_fn(control: object, n: int) -> Callable[[float, float, float, float, int], float]:
    if control is None:
        return lambda t, x, v, q, i: 0.0
    if callable(control):
        def f(t, x, v, q, i):
            val = control(t, x, v, q)
            return finite("control", val)
        return f
    arr = finite_array("control", control)
    if arr.shape != (n,):
        raise ValueError(f"'control' must hold one force per step, shape ({n},), got shape {arr.shape}")
    return lambda t, x, v, q, i: float(arr[i])


def simulate(
    law: object,
    *,
    eta: float = 0.5,
    omega_n: float = 2.0,
    mass: float = 1.0,
    guide_length: float = 1.0,
    x0: float = 0.0,
    v0: float = 1.0,
    t_final: float = 6.0,
    dt: float = 0.01,
    control: object = None,
    method: str = "fast",
    substeps: int | None = None,
    accuracy: str = "default",
    scheme: str = "trapezoid",
) -> Trajectory:
    """Solve m x'' + c D^q x + k x = F(t), q = q(x, v), on [0, t_final] (eqs. 4.1.7, 4.2.3).

    Args:
        law: ``"viscoelastic"`` (eq. 4.1.8), ``"viscous-viscoelastic"`` or
            ``"viscoelastic-viscous"`` (eq. 4.2.1), a constant order in (0, 1], or a
            callable q(x, v).
        eta, omega_n, mass, guide_length: physical parameters (:class:`OscillatorParams`).
        x0, v0: initial position (m) and velocity (m/s).
        t_final, dt: horizon and output step (s); t_final must be a multiple of dt.
        control: None (F = 0), an array of N = t_final/dt forces (N), or a callable
            f(t, x, v, q) giving the total external force on [t, t + dt).
        method: ``"fast"`` (fixed-node memory, O(1) per step) or ``"direct"``
            (product integration over the whole history, O(n) per step).
        substeps: internal steps per dt (default 1 for "direct"; for "fast" the fewest that
            keep h = dt / substeps <= 2.5 ms with the trapezoidal scheme, 5 ms with am3: 4 and 2
            at dt = 0.01 s, :func:`default_substeps`).
        accuracy: memory preset of the fast method, ``"default"`` or ``"fine"``.
        scheme: time-stepping scheme of the fast method, ``"trapezoid"`` or ``"am3"``
            (:class:`BatchSolver`); the direct method is trapezoidal.

    Raises:
        ValueError / TypeError naming the argument for bad input;
        LeftGuideError / OrderRangeError if the order law is evaluated where q is not
        in (0, 1] (e.g. a position law beyond its guide).
    """
    params, x0, v0, dt, t_final, n = _check_common(eta, omega_n, mass, guide_length, x0, v0, t_final, dt)
    if method not in ("fast", "direct"):
        raise ValueError(f"'method' must be 'fast' or 'direct', got {method!r}")
    check_scheme(scheme)
    if accuracy not in PRESETS:
        raise ValueError(f"'accuracy' must be one of {tuple(PRESETS)}, got {accuracy!r}")
    if substeps is not None:
        substeps = positive_int("substeps", substeps)
        if substeps > MAX_SUBSTEPS:
            raise ValueError(f"'substeps' must be at most {MAX_SUBSTEPS}, got {substeps!r}")
    if method == "direct" and n * (substeps or 1) > MAX_DIRECT_STEPS:
        raise ValueError(f"'substeps' = {substeps or 1} and 't_final' = {t_final!r} ask the direct method for "
                         f"{n * (substeps or 1)} steps; its O(n^2) history sum takes at most {MAX_DIRECT_STEPS}")
    if method == "direct" and scheme != "trapezoid":
        raise ValueError(f"'scheme' = {scheme!r} is not available with method='direct', which is trapezoidal")
    law_obj = make_law(law, params.guide_length)
    force = _control_fn(control, n)
    if method == "direct":
        from .direct import simulate_direct

        return simulate_direct(law_obj, params, x0, v0, n, dt, force, 1 if substeps is None else substeps)
    solver = Solver(law_obj, params, dt=dt, substeps=substeps, horizon=t_final, accuracy=accuracy, scheme=scheme)
    solver.reset(x0, v0)
    out = {k: np.empty(n + 1) for k in ("x", "v", "q", "u", "d")}
    out["u"][-1] = np.nan
    for i in range(n + 1):
        out["x"][i], out["v"][i], out["q"][i] = solver.x, solver.v, solver.q
        out["d"][i] = solver.derivative()
        if i == n:
            break
        f = force(i * dt, solver.x, solver.v, solver.q, i)
        out["u"][i] = f
        solver.step(f)
    return Trajectory(t=dt * np.arange(n + 1), **out)
