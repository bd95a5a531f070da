"""
A low-pass filter block (the custom-block tutorial's module)
============================================================

The block ``custom_block`` flies: a first-order low-pass filter on a six-channel command,
``x[k+1] = x[k] + a (u[k] - x[k])``, ``y[k] = x[k]``, ``a = 1 - exp(-Ts / T)`` (the exact
zero-order-hold discretisation of ``T x' = u - x``). Its kernels and their constants live in
a module of their own, as the rules of ``auvtrack.core.block`` ask: the compiled loop is
cached on disk and imports them by name.
"""

from typing import NamedTuple

import numpy as np

from auvtrack.core import kernel_block, signal_labels
from auvtrack.core.jit import njit


class LowPassParams(NamedTuple):
    """The filter's constant: the fraction of the gap to the input closed in one sample."""

    a: float


@njit
def low_pass_output(t, x, u, p):
    """``y = x``: the filtered command (N, N m); it reads the state only."""
    return x.copy()


@njit
def low_pass_update(t, x, u, p):
    """``x + a (u - x)``: the filtered command at the next sample."""
    return x + p.a * (u - x)


def low_pass(time_constant, dt, name="command_filter"):
    """The filter as a sampled block.

    Parameters
    ----------
    time_constant : float
        ``T`` (s), > 0.
    dt : float
        Sample time (s), > 0.
    name : str, optional

    Returns
    -------
    auvtrack.core.Block
        Input ``tau_cmd[0..5]``, output ``tau_c[0..5]``, states ``tau_f[0..5]`` (N, N m); no
        direct feedthrough.
    """
    if not (np.isfinite(time_constant) and time_constant > 0):
        raise ValueError(f"time_constant must be a positive number of seconds (got {time_constant!r})")
    return kernel_block(low_pass_output, low_pass_update, LowPassParams(1.0 - np.exp(-dt / time_constant)),
                        inputs=signal_labels("tau_cmd", 6), outputs=signal_labels("tau_c", 6),
                        states=signal_labels("tau_f", 6), dt=dt, name=name, direct_feedthrough=False)
