"""Thrusters as a block: saturation, optional first-order lag, and ``tau = B u`` (eq. 79)."""

from typing import NamedTuple

import numpy as np

from ..core.block import Block, BlockKernel
from ..core.jit import mat_vec, njit
from ..core.signals import check_finite, signal_labels

__all__ = ["thrusters", "clip_thrust", "thrust_wrench", "ThrusterParams"]


class ThrusterParams(NamedTuple):
    """The sampled thrusters' kernel constants."""

    B: np.ndarray          # thruster configuration matrix, 6 x n
    u_min: np.ndarray      # thrust limits (N)
    u_max: np.ndarray
    lag_step: float        # exact ZOH factor of the lag over one sample, 1 - exp(-dt / T); 0 without a lag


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
    return thrust_wrench(p.B, u, p.u_min, p.u_max)


@njit
def _lag_output(t, x, u, p):
    return mat_vec(p.B, x)                                        # tau = B f


@njit
def _lag_update(t, x, u, p):
    return x + p.lag_step * (clip_thrust(u, p.u_min, p.u_max) - x)      # exact ZOH step of the lag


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
    Block
        Input ``u[0..n-1]`` (N); output ``tau[0..5]`` (N, N m); with a lag, states
        ``thrust[0..n-1]`` (N) and no feedthrough, else no states and feedthrough. Its
        ``parameters``: ``vehicle``, ``time_constant``.
    """
    n = vehicle.n_thrusters
    inputs, outputs = signal_labels("u", n), signal_labels("tau", 6)
    parameters = {"vehicle": vehicle, "time_constant": time_constant}

    if time_constant is None:
        params = ThrusterParams(vehicle.B, vehicle.u_min, vehicle.u_max, 0.0)

        def output(t, x, u, _):
            check_finite(name, "input u", u)
            return _direct_output(t, x, u, params)
        return Block(None, output, inputs=inputs, outputs=outputs, dt=dt, name=name, direct_feedthrough=True,
                     kernel=BlockKernel(_direct_output, None, params) if dt else None, parameters=parameters)

    T = float(time_constant)
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"time_constant must be a positive number of seconds (got {time_constant!r})")
    # sampled: the exact discretisation of the lag under zero-order hold, f += a (sat(u) - f)
    params = ThrusterParams(vehicle.B, vehicle.u_min, vehicle.u_max, 1.0 - np.exp(-dt / T) if dt else 0.0)
    if dt == 0:
        def update(t, x, u, _):
            check_finite(name, "input u", u)
            return (clip_thrust(u, params.u_min, params.u_max) - x) / T
    else:
        def update(t, x, u, _):
            check_finite(name, "input u", u)
            return _lag_update(t, x, u, params)

    def output(t, x, u, _):
        return _lag_output(t, x, u, params)

    return Block(update, output, inputs=inputs, outputs=outputs, states=signal_labels("thrust", n), dt=dt,
                 name=name, direct_feedthrough=False,
                 kernel=BlockKernel(_lag_output, _lag_update, params) if dt else None, parameters=parameters)
