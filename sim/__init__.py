"""The drivers: :func:`simulate` and its methods, the evaluation plan, the compiled loop.
Imports :mod:`auvtrack.core` only.
"""

from .compiled import missing_kernels
from .driver import METHODS, simulate
from .plan import AlgebraicLoopError, MethodError, Plan

__all__ = ["simulate", "METHODS", "MethodError", "AlgebraicLoopError", "Plan", "missing_kernels"]
