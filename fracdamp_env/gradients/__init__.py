"""The differentiable plant: exact vector-Jacobian products of a control interval (:mod:`.vjp`), system
identification by gradient-based least squares (:mod:`.identify`) and a torch interface (:mod:`.torch_plant`,
importable only where torch is installed). See ``docs/gradients.md``."""

from .vjp import StepVJP, step_rows, step_vjp

__all__ = ["StepVJP", "step_rows", "step_vjp"]
