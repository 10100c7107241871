"""simulate: one oscillator over a time grid, by the fast solver or the direct reference method."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..model.params import (
    MAX_DIRECT_STEPS,
    MAX_SUBSTEPS,
    OscillatorParams,
    check_scheme,
    resolved_substeps,
    warn_coarse_substeps,
)
from ..reference.direct import simulate_direct
from ..util.validation import finite, finite_array, positive_int, step_grid
from .laws import make_law
from .memory import PRESETS
from .single import Solver
from .trajectory import Trajectory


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
            ``"viscoelastic-viscous"`` (eq. 4.2.1), a constant order in [1e-6, 1], or a
            callable q(x, v).
        eta: damping ratio, c = 2 eta m omega_n^1.5 (:class:`OscillatorParams`).
        omega_n: natural angular frequency (rad/s).
        mass: mass (kg).
        guide_length: guide half-length L (m).
        x0: initial position (m).
        v0: initial velocity (m/s).
        t_final: horizon (s), a multiple of ``dt``.
        dt: output step (s).
        control: None (F = 0), an array of N = t_final/dt forces (N), or a callable
            f(t, x, v, q) giving the total external force on [t, t + dt).
        method: ``"fast"`` (fixed-node memory, O(1) per step) or ``"direct"``
            (product integration over the whole history, O(n) per step).
        substeps: internal steps per dt (default 1 for "direct"; for "fast" the fewest that keep the
            documented accuracy, :func:`fracdamp_env.model.params.resolved_substeps`: steps of at most 2.5 ms
            with the trapezoidal scheme, fewer at high omega_n or strong damping, 5 ms with am3; 4 and 2
            at dt = 0.01 s on the paper's plant). A coarser explicit value warns.
        accuracy: memory preset of the fast method, ``"default"`` or ``"fine"``.
        scheme: time-stepping scheme of the fast method, ``"trapezoid"`` or ``"am3"``
            (:class:`BatchSolver`); the direct method is trapezoidal.

    Raises:
        ValueError: bad input (TypeError for a wrong type), naming the argument.
        OrderRangeError: the order law is evaluated where q is not in (0, 1] (``LeftGuideError``, a subclass: a
            position law beyond its guide).

    Accuracy: with the default ``substeps``, max |x - x_exact| <= 2e-4 max |x_exact| over [0, t_final]
    (:data:`fracdamp_env.model.params.ACCURACY`) for every plant this accepts; a plant the memory preset cannot
    compute to it is refused with the remedy (``python -m benchmarks.accuracy_guard`` checks a grid of
    omega_n, eta and q against the exact solution).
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
        return simulate_direct(law_obj, params, x0, v0, n, dt, force, 1 if substeps is None else substeps)
    resolved = resolved_substeps(scheme, dt, t_final, [params], law_obj.q_range, accuracy)
    if substeps is None:
        substeps = resolved
    else:
        warn_coarse_substeps(substeps, resolved, scheme, dt)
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
