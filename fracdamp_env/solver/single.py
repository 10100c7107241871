"""One variable-order oscillator with errors raised: :class:`Solver`, the batch solver with N = 1."""

from __future__ import annotations

import copy as _copy

import numpy as np

from ..model.layout import OK, Q, T, V, X
from ..model.params import OscillatorParams
from ..util.validation import finite
from .batch import BatchSolver
from .trajectory import status_error


class Solver:
    """One variable-order oscillator: the batch solver with N = 1 and errors raised.

    Args: as :class:`BatchSolver` (``params`` a single :class:`OscillatorParams`).
    """

    def __init__(self, law: object, params: OscillatorParams | None = None, **kwargs: object) -> None:
        self.batch = BatchSolver(law, 1, params or OscillatorParams(), **kwargs)  # type: ignore[arg-type]

    law = property(lambda self: self.batch.law, doc="The order law.")
    dt = property(lambda self: self.batch.dt, doc="Control interval (s).")
    t = property(lambda self: float(self.batch.state[0, T]), doc="Time since reset (s).")
    x = property(lambda self: float(self.batch.state[0, X]), doc="Position (m).")
    v = property(lambda self: float(self.batch.state[0, V]), doc="Velocity (m/s).")
    q = property(lambda self: float(self.batch.state[0, Q]), doc="Current order q.")
    memory = property(lambda self: self.batch.memory[0].copy(), doc="Memory modes (J+1,).")

    def derivative(self) -> float:
        """D^q x at the current time (m / s^q)."""
        return float(self.batch.derivative()[0])

    def reset(self, x0: float = 0.0, v0: float = 1.0) -> None:
        """Restart from position x0 (m) and velocity v0 (m/s) with no history."""
        x0 = finite("x0", x0)
        v0 = finite("v0", v0)
        st = int(self.batch.reset(x0, v0)[0])
        if st != OK:
            raise self.law.start_error(x0, v0)

    def step(self, force: float = 0.0) -> None:
        """Advance one interval dt with constant force (N); raises and keeps the state on failure."""
        f = finite("force", force)
        st = int(self.batch.step(np.array([f]))[0])
        if st != OK:
            raise status_error(st, self.law, self.x, self.v, self.t)

    def get_state(self) -> np.ndarray:
        """A copy of the solver state."""
        return self.batch.get_state()

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state from :meth:`get_state`."""
        self.batch.set_state(state)

    def copy(self) -> Solver:
        """An independent deep copy."""
        return _copy.deepcopy(self)
