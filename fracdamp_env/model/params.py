"""The oscillator's physical parameters and the choice of time-stepping scheme.

:class:`OscillatorParams` holds m, omega_n, eta and L (paper, section 6); the functions below say
how many solver steps a control interval takes at the default accuracy (:func:`default_substeps`)
and refuse am3 steps the scheme does not resolve (:func:`check_am3_step`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

from ..util.validation import non_negative, positive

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


ACCURACY = 2e-4
"""The documented accuracy of the default steps, both schemes and both memory presets: max |x - x_exact| <=
ACCURACY * max |x_exact| over the horizon, for every configuration that :func:`fracdamp_env.simulate` and
``gym.make`` accept (``tests/solver/test_accuracy_guard.py``, ``python -m benchmarks.accuracy_guard``); at the paper's
settings the error is far below it (<= 1e-5 m absolute, ``python -m benchmarks.accuracy``)."""
PHASE_TOL = 1.5e-4
"""The phase error over the horizon that the default steps allow, below :data:`ACCURACY`: the trapezoid's
T omega^3 h^2 / 12 (:func:`resolved_substeps`), the am3 scheme's T omega (omega h)^3 / 24 (:func:`check_am3_step`)."""
STIFF_TOL = 2.0
"""The largest h lambda the trapezoid's default step takes for the damper's fast real mode, lambda = (c/m)^(1/(2-q))
(the root of m s^2 + c s^q = 0): the trapezoid is A-stable but rings at (1 - h lambda/2) / (1 + h lambda/2) -> -1."""
MEMORY_LIMIT = {"default": 1e3, "fine": 2e4}
"""The strongest fractional damping c/m (1/s^(2-q)) each memory preset computes to :data:`ACCURACY`: the relative
kernel error of the preset (about 1e-6 and 5e-8) is amplified by the damping (measured over the guard's grid, e.g.
q = 0.5, omega_n = 100, eta = 5: 2.1e-4 with "default", 6.6e-6 with "fine"). A stronger fractional damper is
refused, naming the remedy (``accuracy="fine"``); at q = 1 the damper has no memory and no limit."""

AM3_GROWTH_TOL = PHASE_TOL
"""Largest growth T omega_n (omega_n h)^3 / 24 of an undamped oscillation over the horizon T that the am3
scheme accepts (:func:`check_am3_step`); it was 1e-3 before the accuracy guard, which let errors of ~1e-3 through."""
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


def effective_rates(omega_n: float, damping_per_mass: float, q_range: tuple[float, float]) -> tuple[float, float]:
    """(omega_eff, lambda_fast) in 1/s: the stiffest oscillation and decay rates of m x'' + c D^q x + k x over the
    orders q in ``q_range``.

    * omega_eff^2 = omega_n^2 + (c/m) omega_eff^q cos(pi q / 2): the frequency of the oscillation with the
      elastic part of the damper, c (i omega)^q = c omega^q (cos(pi q/2) + i sin(pi q/2)), as extra stiffness (at
      small q the damper is nearly a spring of stiffness c); a fixed point, iterated from omega_n;
    * lambda_fast = (c/m)^(1/(2-q)): the fast real root of m s^2 + c s^q = 0, the damper's own time scale.
    """
    lo, hi = q_range
    qs = [lo + (hi - lo) * i / 20.0 for i in range(21)]
    w_eff = lam = 0.0
    for q in qs:
        q = min(max(q, 0.0), 1.0)
        w = omega_n
        for _ in range(200):
            w_new = math.sqrt(omega_n * omega_n + damping_per_mass * w**q * math.cos(0.5 * math.pi * q))
            if abs(w_new - w) <= 1e-12 * w_new:
                break
            w = w_new
        w_eff = max(w_eff, w)
        lam = max(lam, damping_per_mass ** (1.0 / (2.0 - q)))
    return w_eff, lam


def resolved_step(horizon: float, omega_n: float, damping_per_mass: float, q_range: tuple[float, float]) -> float:
    """The longest trapezoidal step h (s) that keeps the default accuracy (:data:`ACCURACY`) over ``horizon`` (s).

    h = min(:data:`MAX_STEP`, sqrt(12 PHASE_TOL / (T omega_eff^3)), STIFF_TOL / lambda_fast) with the rates of
    :func:`effective_rates`: the trapezoid's phase error over T is T omega^3 h^2 / 12 for an oscillation of
    frequency omega. At the paper's plant (omega_n = 2 rad/s, eta <= 0.7, T <= 10 s) this is the 2.5 ms of
    :data:`MAX_STEP`, so the registered tasks keep their steps.
    """
    w_eff, lam = effective_rates(omega_n, damping_per_mass, q_range)
    h = MAX_STEP["trapezoid"]
    if w_eff > 0.0:
        h = min(h, math.sqrt(12.0 * PHASE_TOL / (horizon * w_eff**3)))
    if lam > 0.0:
        h = min(h, STIFF_TOL / lam)
    return h


def resolved_substeps(scheme: str, dt: float, horizon: float, corners: list[OscillatorParams],
                      q_range: tuple[float, float], accuracy: str = "default",
                      names: tuple[str, str] = ("eta", "omega_n")) -> int:
    """The default steps per control interval ``dt`` (s) that compute every plant of ``corners`` (the extreme
    parameters of a configuration) to :data:`ACCURACY` over ``horizon`` (s), for orders in ``q_range``.

    The trapezoid takes the fewest steps of at most :func:`resolved_step` (4 per 0.01 s, i.e. 2.5 ms, on the
    paper's plant); am3 keeps its :func:`default_substeps` and is checked by :func:`check_am3_step`. A fractional
    damper stronger than :data:`MEMORY_LIMIT` for the memory preset, or a plant that needs more than
    :data:`MAX_SUBSTEPS` steps per interval, is refused with ValueError naming the argument and the remedy
    (``names``: the arguments that set eta and omega_n, e.g. ``("eta_range", "omega_n")`` for an env).
    """
    eta_name, omega_name = names
    fractional = q_range[0] < 1.0
    worst = max(corners, key=lambda p: p.damping / p.mass)
    cm = worst.damping / worst.mass
    if scheme != "trapezoid":  # am3 keeps its steps; the ones it does not resolve are refused first, naming them
        n = default_substeps(scheme, dt)
        check_am3_step(dt / n, horizon, max(p.omega_n for p in corners), cm, dt)
    if fractional and cm > MEMORY_LIMIT[accuracy]:
        better = [a for a, lim in MEMORY_LIMIT.items() if lim >= cm]
        remedy = f"accuracy={better[0]!r}" if better else f"a smaller '{eta_name}' or '{omega_name}'"
        raise ValueError(f"'{eta_name}' (eta = {worst.eta!r}) with '{omega_name}' (omega_n = {worst.omega_n!r} "
                         f"rad/s) gives a fractional damping c/m = 2 eta omega_n^1.5 = {cm:.4g}, beyond the "
                         f"{MEMORY_LIMIT[accuracy]:g} that the "
                         f"{accuracy!r} memory computes to the documented accuracy {ACCURACY:g}: use {remedy}")
    if scheme != "trapezoid":
        return n
    h = min(resolved_step(horizon, p.omega_n, p.damping / p.mass, q_range) for p in corners)
    n = dt / h * (1.0 - 1e-9)
    if not n <= MAX_SUBSTEPS and h >= MAX_STEP["trapezoid"]:  # not the plant: the interval itself is too long
        raise ValueError(f"'dt' = {dt!r} s needs {n:.3g} solver steps of at most {h} s at the documented accuracy; "
                         f"at most {MAX_SUBSTEPS} are taken per interval: pass a shorter dt or 'substeps'")
    if not n <= MAX_SUBSTEPS:
        w = max(corners, key=lambda p: p.omega_n)
        raise ValueError(f"'{omega_name}' (omega_n = {w.omega_n!r} rad/s) with '{eta_name}' (eta = {worst.eta!r}) "
                         f"over the horizon {horizon!r} s needs "
                         f"steps of {h:.3g} s for the documented accuracy {ACCURACY:g}: {n:.3g} per dt = {dt!r} s, "
                         f"beyond {MAX_SUBSTEPS}: pass a shorter 'dt' or 'horizon'")
    return max(1, math.ceil(n))


def warn_coarse_substeps(substeps: int, resolved: int, scheme: str, dt: float) -> None:
    """Warn (UserWarning) that an explicit ``substeps`` is coarser than the :func:`resolved_substeps` that keep the
    documented accuracy: the caller chose it (a convergence study, a quick run), so it is not refused."""
    if scheme == "trapezoid" and substeps < resolved:
        warnings.warn(f"'substeps' = {substeps} is coarser than the {resolved} steps per dt = {dt!r} s that keep the "
                      f"documented accuracy {ACCURACY:g} for this plant; leave 'substeps' at None for them",
                      UserWarning, stacklevel=3)
