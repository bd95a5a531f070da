"""External disturbances ``tau_d(t)``: the water the vehicle is in, as functions of time.

The paper's Section 5 disturbance and none. They are compiled (numba) so that both the
disturbance block (:func:`auvtrack.blocks.disturbance`) and the vehicle endpoint run them.
"""

import numpy as np

from ..core.jit import njit

__all__ = ["paper_disturbance", "tenth_paper_disturbance", "no_disturbance", "DISTURBANCES"]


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


@njit
def tenth_paper_disturbance(t):
    """A tenth of :func:`paper_disturbance`: for a vehicle a tenth of ODIN's size (the BlueROV2)."""
    return 0.1 * paper_disturbance(t)


#: Disturbances by name (the command line's choices).
DISTURBANCES = {"paper": paper_disturbance, "tenth": tenth_paper_disturbance, "none": no_disturbance}
