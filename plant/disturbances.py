"""External disturbances ``tau_d(t)``: the water the vehicle is in, as functions of time.

The paper's Section 5 disturbance and none. They are compiled (numba) so that both the
disturbance block (:func:`auvtrack.blocks.disturbance`) and the vehicle endpoint run them.
"""

from typing import NamedTuple

import numpy as np

from ..core.jit import njit

__all__ = ["paper_disturbance", "tenth_paper_disturbance", "no_disturbance", "DISTURBANCES",
           "Sinusoids", "paper_sinusoids", "sinusoids_output"]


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


class Sinusoids(NamedTuple):
    """``tau_d,i(t) = bias_i + amplitude_i sin(omega_i t + phase_i)``, one term per DOF.

    Attributes
    ----------
    bias, amplitude : ndarray, shape (6,)
        (N for surge, sway, heave; N m for roll, pitch, yaw.)
    omega : ndarray, shape (6,)
        Angular frequencies (rad/s).
    phase : ndarray, shape (6,)
        (rad.)
    """

    bias: np.ndarray
    amplitude: np.ndarray
    omega: np.ndarray
    phase: np.ndarray


def paper_sinusoids(scale=1.0, frequency=1.0, phase=0.0):
    """The paper's disturbance (:func:`paper_disturbance`) as :class:`Sinusoids`, varied.

    Parameters
    ----------
    scale : float
        Multiplies every bias and amplitude (1: the paper's).
    frequency : float
        Multiplies every angular frequency (1: the paper's).
    phase : float
        Added to every sine's argument (rad; 0: the paper's, whose cosines are sines a quarter
        turn ahead).

    Returns
    -------
    Sinusoids
    """
    for name, v in (("scale", scale), ("frequency", frequency), ("phase", phase)):
        if not np.isfinite(v):
            raise ValueError(f"paper_sinusoids: {name} must be finite (got {v!r})")
    quarter = np.pi / 2
    return Sinusoids(bias=float(scale) * np.array([4.0, 0.0, 2.0, 3.0, 0.0, 4.0]),
                     amplitude=float(scale) * np.array([3.0, 5.0, 4.0, 2.0, 4.0, 1.0]),
                     omega=float(frequency) * np.array([0.3, 0.2, 0.1, 0.1, 0.2, 0.3]),
                     phase=float(phase) + np.array([0.0, 0.0, 0.0, quarter, quarter, quarter]))


@njit
def sinusoids_output(t, x, u, p):
    """``tau_d(t)`` of :class:`Sinusoids` ``p`` (a kernel: ``x`` and ``u`` are empty)."""
    tau_d = np.empty(6)
    for i in range(6):
        tau_d[i] = p.bias[i] + p.amplitude[i] * np.sin(p.omega[i] * t + p.phase[i])
    return tau_d


#: Disturbances by name (the command line's choices).
DISTURBANCES = {"paper": paper_disturbance, "tenth": tenth_paper_disturbance, "none": no_disturbance}
