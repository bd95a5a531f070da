"""External disturbance ``tau_d(t)`` as a source block."""

import control as ct
import numpy as np

from ..plant.jit import BlockKernel, njit
from ..plant.signals import check_finite, signal_labels

__all__ = ["disturbance", "paper_disturbance", "no_disturbance"]


@njit
def paper_disturbance(t):
    """The time-varying disturbance of the paper's Section 5.

    ``[4 + 3 sin 0.3t, 5 sin 0.2t, 2 + 4 sin 0.1t]`` N and
    ``[3 + 2 cos 0.1t, 4 cos 0.2t, 4 + cos 0.3t]`` N m, entering the dynamics as
    ``M nu_dot + ... + tau_d = tau`` (eq. 29).

    Parameters
    ----------
    t : float
        Time (s).

    Returns
    -------
    tau_d : ndarray, shape (6,)
    """
    return np.array((
        4.0 + 3.0 * np.sin(0.3 * t),
        5.0 * np.sin(0.2 * t),
        2.0 + 4.0 * np.sin(0.1 * t),
        3.0 + 2.0 * np.cos(0.1 * t),
        4.0 * np.cos(0.2 * t),
        4.0 + np.cos(0.3 * t),
    ))


@njit
def no_disturbance(t):
    """Zero disturbance: ``tau_d = 0``."""
    return np.zeros(6)


def disturbance(func=paper_disturbance, dt=0, name="disturbance"):
    """A source block whose output ``tau_d[0..5]`` is ``func(t)``.

    Parameters
    ----------
    func : callable, optional
        ``func(t) -> array of shape (6,)`` (N, N m); defaults to :func:`paper_disturbance`.
    dt : float, optional
        0 (continuous) or the sample time (s): a sampled block holds ``func(t_k)``.
    name : str, optional

    Returns
    -------
    control.NonlinearIOSystem
        No inputs; output ``tau_d[0..5]``. Sampled, with a ``kernel`` when ``func`` is
        compiled (numba), as :func:`paper_disturbance` and :func:`no_disturbance` are.
    """
    if not callable(func):
        raise ValueError(f"func must be a callable func(t) -> 6 numbers (got {func!r})")

    def output(t, x, u, params):
        tau_d = np.asarray(func(t), dtype=float)
        if tau_d.shape != (6,):
            raise ValueError(f"block '{name}': func(t) must return 6 numbers (got shape {tau_d.shape})")
        check_finite(name, "output tau_d", tau_d)
        return tau_d

    sys = ct.nlsys(None, output, inputs=0, outputs=signal_labels("tau_d", 6), dt=dt, name=name)
    if dt and hasattr(func, "py_func"):                # a numba dispatcher: a compiled func(t)
        sys.kernel = BlockKernel(func, None, None)     # params None: the output is func(t)
    return sys
