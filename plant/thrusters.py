"""Thrusters as a block: saturation, optional first-order lag, and ``tau = B u`` (eq. 79)."""

import control as ct
import numpy as np

from .jit import BlockKernel, mat_vec, njit
from .signals import check_finite, signal_labels

__all__ = ["thrusters", "clip_thrust", "thrust_wrench"]


@njit
def clip_thrust(u, u_min, u_max, out=None):
    """Each thruster's command clipped to its limits: ``min(max(u, u_min), u_max)`` (N)."""
    if out is None:
        out = np.empty(u.size)
    for j in range(u.size):
        out[j] = min(max(u[j], u_min[j]), u_max[j])
    return out


@njit
def thrust_wrench(B, u, u_min, u_max, out=None):
    """``tau = B sat(u)`` (eq. 79): the generalised force of clipped thrust commands (N, N m)."""
    if out is None:
        out = np.empty(B.shape[0])
    out[:] = 0.0
    for j in range(u.size):                 # column by column: no array for sat(u)
        f = min(max(u[j], u_min[j]), u_max[j])
        for i in range(B.shape[0]):
            out[i] += B[i, j] * f
    return out


@njit
def _direct_output(t, x, u, p):
    return thrust_wrench(p[0], u, p[1], p[2])


@njit
def _lag_output(t, x, u, p):
    return mat_vec(p[0], x)                                  # tau = B f


@njit
def _lag_update(t, x, u, p):
    return x + p[3] * (clip_thrust(u, p[1], p[2]) - x)       # exact ZOH step of the lag


def thrusters(vehicle, dt=0, time_constant=None, name="thrusters"):
    """The vehicle's thrusters: thrust commands in, generalised force out.

    ``tau = B sat(u)`` (eq. 79, with each thruster clipped to ``[u_min, u_max]``); with a
    ``time_constant`` the delivered thrust ``f`` lags the command,
    ``f_dot = (sat(u) - f) / time_constant``, and ``tau = B f``.

    Parameters
    ----------
    vehicle : Vehicle
    dt : float, optional
        0 for a continuous block, else the sample time (s). The sampled lag is the exact
        discretisation of the first-order lag under zero-order hold.
    time_constant : float, optional
        Thruster time constant (s). None: no lag, no states (pure feedthrough).
    name : str, optional

    Returns
    -------
    control.NonlinearIOSystem
        Input ``u[0..n-1]`` (N); output ``tau[0..5]`` (N, N m); with a lag, states
        ``thrust[0..n-1]`` (N).
    """
    n = vehicle.n_thrusters
    B, lo, hi = vehicle.B, vehicle.u_min, vehicle.u_max
    inputs, outputs = signal_labels("u", n), signal_labels("tau", 6)

    def sat(u):
        check_finite(name, "input u", u)
        return clip_thrust(u, lo, hi)

    if time_constant is None:
        kernel = BlockKernel(_direct_output, None, (B, lo, hi))

        def output(t, x, u, params):
            check_finite(name, "input u", u)
            return _direct_output(t, x, u, kernel.params)
        sys = ct.nlsys(None, output, inputs=inputs, outputs=outputs, dt=dt, name=name)
        sys.direct_feedthrough = True
        if dt:
            sys.kernel = kernel
        return sys

    T = float(time_constant)
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"time_constant must be a positive number of seconds (got {time_constant!r})")
    # sampled: the exact discretisation of the lag under zero-order hold, f += a (sat(u) - f)
    kernel = BlockKernel(_lag_output, _lag_update, (B, lo, hi, 1.0 - np.exp(-dt / T) if dt else 0.0))
    if dt == 0:
        def update(t, x, u, params):
            return (sat(u) - x) / T
    else:
        def update(t, x, u, params):
            check_finite(name, "input u", u)
            return _lag_update(t, x, u, kernel.params)

    def output(t, x, u, params):
        return _lag_output(t, x, u, kernel.params)

    sys = ct.nlsys(update, output, inputs=inputs, outputs=outputs, states=signal_labels("thrust", n), dt=dt,
                   name=name)
    sys.direct_feedthrough = False
    if dt:
        sys.kernel = kernel
    return sys
