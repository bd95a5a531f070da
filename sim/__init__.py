"""The drivers: :func:`simulate` and its methods, the evaluation plan, the compiled loop.
Imports :mod:`auvtrack.core` only."""

from .compiled import missing_kernels
from .plan import AlgebraicLoopError, Plan
from .driver import METHODS, MethodError, simulate

__all__ = ["simulate", "METHODS", "MethodError", "AlgebraicLoopError", "Plan", "missing_kernels"]
