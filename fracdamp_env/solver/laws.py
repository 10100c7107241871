"""Order laws q(x, v) of the variable-order damper (paper, section 4).

The damping force is ``c * D^q x`` with an order ``q`` that follows the state:

* ``"viscoelastic"``: q = 0.5 + 0.5 tanh|v|, eq. (4.1.8); q in [0.5, 1).
* ``"viscous-viscoelastic"``: q = (1 + (x/L)^2) / 2, eq. (4.2.1); q in [0.5, 1] on the guide.
* ``"viscoelastic-viscous"``: q = (1 - (x/L)^2) / 2, eq. (4.2.1); q in (0, 0.5] inside the guide.
* a constant order in [1e-6, 1] (:data:`MIN_ORDER`);
* any callable ``q(x, v)`` returning a float in (0, 1].

The position laws are defined only on the guide |x| <= L (the paper: "no information
about the viscoelastic force is known beyond the limit of the guide"). The
viscoelastic-viscous law reaches q = 0 at |x| = L, where the damper stops being a
fractional derivative of positive order. Behaviour chosen: the solver never uses an
order outside (0, 1]. A step that would need one is rejected and leaves the solver
state as it was; :class:`LeftGuideError` is raised when a position law leaves its
guide (|x| > L, or |x| >= L for the viscoelastic-viscous law), and
:class:`OrderRangeError` for any other order outside (0, 1] (both subclass
``ValueError``). The environment turns the former into ``terminated=True`` with
``info["termination"] == "left_guide"``.

The laws' codes and formulas are the kernel's (:mod:`fracdamp_env.kernel.orders`, the one definition, compiled);
an :class:`OrderLaw` is one of them as an object, evaluated from Python by the same compiled function.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

# The laws' codes and names, and the compiled laws themselves (the one definition).
from ..kernel.orders import CALLABLE, CONSTANT, GUIDED, NAMED, RANGES, order_at
from ..model.layout import LEFT_GUIDE
from ..util.validation import finite, positive

MIN_ORDER = 1e-6
"""The smallest constant order accepted (:func:`make_law`). The solver is checked against the exact
solution down to q = 1e-6 (``tests/solver/test_accuracy_guard.py``); the denormal orders below 2.2e-308 break the
memory weights, and between the two D^q x differs from its q -> 0 limit x - x0 by O(q) only."""

LAW_NAMES = tuple(NAMED)
"""The paper's names of the named laws (:data:`fracdamp_env.kernel.orders.NAMED`)."""


class OrderRangeError(ValueError):
    """The order law gave q outside (0, 1] (or a non-finite q) at a state the solver reached.

    Also the base of the other failed-step errors (:class:`LeftGuideError`, and
    :class:`fracdamp_env.NonFiniteStateError`, :class:`fracdamp_env.NoConvergenceError` of
    :mod:`fracdamp_env.solver.trajectory`), so ``except OrderRangeError`` catches any step the solver refused.
    """


class LeftGuideError(OrderRangeError):
    """A position-dependent order law was evaluated off its guide |x| <= L."""


@dataclass(frozen=True)
class OrderLaw:
    """An order law q(x, v) of the damper, as frozen data.

    Attributes:
        code: kernel code: a value of :data:`fracdamp_env.kernel.orders.NAMED`, ``CONSTANT``
            or ``CALLABLE``.
        name: the paper's name of the law, ``"constant"`` or ``"callable"``.
        value: the order for a constant law (unused otherwise).
        guide_length: half-length L of the guide in metres (position laws only).
        func: the user's callable for ``CALLABLE`` laws.
    """

    code: int
    name: str
    value: float = 1.0
    guide_length: float = 1.0
    func: Callable[[float, float], float] | None = field(default=None, compare=False)

    @property
    def is_callable(self) -> bool:
        """True for a law given as a Python callable (stepped through the solver's Python path)."""
        return self.code == CALLABLE

    @property
    def has_guide(self) -> bool:
        """True for the position laws of eq. (4.2.1), which are defined only for |x| <= L."""
        return self.code in GUIDED

    def on_guide(self, x: float) -> bool:
        """Whether position ``x`` (m) is where this law is defined: the compiled law's own verdict
        (:func:`fracdamp_env.kernel.orders.order_at` does not report ``LEFT_GUIDE``); NaN is off the guide."""
        if self.code not in GUIDED:
            return True
        x = float(x)
        return x == x and order_at(self.code, self.guide_length, self.value, x, 0.0)[1] != LEFT_GUIDE

    def __call__(self, x: float, v: float) -> float:
        """The order q at position ``x`` (m) and velocity ``v`` (m/s), unchecked.

        A named or constant law is evaluated by the compiled law the solver steps with
        (:func:`fracdamp_env.kernel.orders.order_at`), so the two never disagree.
        """
        if self.code != CALLABLE:
            return order_at(self.code, self.guide_length, self.value, float(x), float(v))[0]
        val = self.func(x, v)  # type: ignore[misc]
        try:
            return float(val)
        except (TypeError, ValueError):
            raise OrderRangeError(f"'law' (the callable {getattr(self.func, '__name__', self.func)!r}) returned "
                                  f"{val!r} at x = {x!r}, v = {v!r}; the order must be a number in (0, 1]") from None

    def checked(self, x: float, v: float) -> float:
        """The order at (x, v), raising LeftGuideError / OrderRangeError outside (0, 1]."""
        if not self.on_guide(x):
            raise LeftGuideError(
                f"'x' = {x!r} is off the guide |x| <= L = {self.guide_length!r} "
                f"of the {self.name} law, where the damper is not defined"
            )
        q = self(x, v)
        if not (0.0 < q <= 1.0):
            raise OrderRangeError(
                f"'law' ({self.name}) gave q = {q!r} at x = {x!r}, v = {v!r}; "
                "the order must lie in (0, 1]"
            )
        return q

    @property
    def q_range(self) -> tuple[float, float]:
        """The orders (low, high) this law can take: the constant itself, a named law's range on its guide
        (:data:`fracdamp_env.kernel.orders.RANGES`), or (:data:`MIN_ORDER`, 1) for a callable."""
        if self.code == CONSTANT:
            return (self.value, self.value)
        return RANGES.get(self.code, (MIN_ORDER, 1.0))

    def start_error(self, x0: float, v0: float) -> OrderRangeError:
        """The error that explains why a start (x0, v0) was refused: the law's own, naming it and the q it gave."""
        try:
            self.checked(x0, v0)
        except OrderRangeError as exc:
            return exc
        return OrderRangeError(f"'x0', 'v0' = ({x0!r}, {v0!r}) give no valid order of the {self.name} law")


def make_law(law: object, guide_length: float = 1.0) -> OrderLaw:
    """Build an :class:`OrderLaw` from a name, a constant order or a callable q(x, v).

    Raises ValueError/TypeError naming ``law`` for anything else.
    """
    guide_length = positive("guide_length", guide_length)
    if isinstance(law, OrderLaw):
        return law
    if isinstance(law, str):
        if law not in NAMED:
            raise ValueError(f"'law' must be one of {LAW_NAMES}, a number or a callable, got {law!r}")
        return OrderLaw(NAMED[law], law, guide_length=guide_length)
    if callable(law):
        return OrderLaw(CALLABLE, "callable", guide_length=guide_length, func=law)
    if isinstance(law, bool):
        raise TypeError(f"'law' must be a name, a number or a callable, got {law!r}")
    try:
        q = finite("law", law)
    except TypeError as exc:
        raise TypeError(f"'law' must be a name, a number or a callable, got {law!r}") from exc
    if not (MIN_ORDER <= q <= 1.0):
        raise ValueError(f"'law' as a constant order must lie in [{MIN_ORDER!r}, 1], got {q!r}: below {MIN_ORDER!r} "
                         "the memory's weights sin(pi q) e^(q u) / expm1(q du) lose their digits (at q = 5e-324 "
                         "they are 0/0), and D^q x is x - x0 to within q anyway: pass a constant order of at least "
                         f"{MIN_ORDER!r}")
    return OrderLaw(CONSTANT, "constant", value=q, guide_length=guide_length)
