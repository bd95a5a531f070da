"""Signal names and input checks shared by every block.

python-control names vector signals ``name[i]``; the factories build those lists here so
that every block spells them the same way and ``control.interconnect`` can wire by name.
"""

import math

import numpy as np

from .jit import JIT_ENABLED, njit

__all__ = ["signal_labels", "check_finite"]


def _finite_by_loop(a):
    for v in a.flat:
        if not np.isfinite(v):
            return False
    return True


def _finite_by_sum(a):
    return math.isfinite(a.sum())       # a NaN or an inf makes the sum non-finite


# Every block checks its inputs each step: compiled, the loop costs 0.5 us; in Python one
# reduction is the cheapest (a finite sum that overflows is told apart below).
_looks_finite = njit(_finite_by_loop) if JIT_ENABLED else _finite_by_sum


def signal_labels(name, n):
    """``["name[0]", ..., "name[n-1]"]``.

    Parameters
    ----------
    name : str
        The signal's name.
    n : int
        Its size.
    """
    return [f"{name}[{i}]" for i in range(n)]


def check_finite(block, what, values):
    """Raise ``ValueError`` if ``values`` holds NaN or inf.

    Parameters
    ----------
    block : str
        Name of the block, for the message.
    what : str
        Which signal or state, for the message.
    values : ndarray
    """
    values = np.asarray(values)
    if values.dtype.kind in "fiu" and _looks_finite(values):
        return
    bad = np.flatnonzero(~np.isfinite(values)).tolist()
    if bad:                             # (an empty list: finite values whose sum overflowed)
        raise ValueError(f"block '{block}': {what} is not finite at index {bad} "
                         f"(values {np.asarray(values)[bad].tolist()}); a NaN or inf upstream "
                         "would otherwise propagate silently")
