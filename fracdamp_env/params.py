"""The oscillator's physical parameters and the choice of time-stepping scheme.

:class:`OscillatorParams` holds m, omega_n, eta and L (paper, section 6); the functions below say
how many solver steps a control interval takes at the default accuracy (:func:`default_substeps`)
and refuse am3 steps the scheme does not resolve (:func:`check_am3_step`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._validation import non_negative, positive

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
