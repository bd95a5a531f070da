"""The bottom layer: the compilation switch and small-matrix helpers, signal labels and input
checks, angle wrapping, the one Runge-Kutta step, and the block protocol. Imports nothing
else of auvtrack (docs/architecture.md: imports point one way).
"""

from .angles import unwrap_angle, wrap_angle
from .block import Block, BlockKernel, KernelRuleError, feedthrough_of, initial_state_of, kernel_block
from .integrators import euler_step, rk4, rk4_step
from .jit import JIT_ENABLED, njit
from .signals import check_finite, signal_labels

__all__ = ["Block", "BlockKernel", "kernel_block", "KernelRuleError", "feedthrough_of", "initial_state_of",
           "wrap_angle", "unwrap_angle", "rk4", "rk4_step", "euler_step", "JIT_ENABLED", "njit", "signal_labels",
           "check_finite"]
