"""Thrusters as a block: saturation, optional first-order lag, and ``tau = B u`` (eq. 79)."""

import control as ct
import numpy as np

from .signals import check_finite, signal_labels

__all__ = ["thrusters"]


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
        return np.minimum(np.maximum(u, lo), hi)

    if time_constant is None:
        sys = ct.nlsys(None, lambda t, x, u, params: B @ sat(u),
                       inputs=inputs, outputs=outputs, dt=dt, name=name)
        sys.direct_feedthrough = True
        return sys

    T = float(time_constant)
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"time_constant must be a positive number of seconds (got {time_constant!r})")
    if dt == 0:
        def update(t, x, u, params):
            return (sat(u) - x) / T
    else:
        a = 1.0 - np.exp(-dt / T)

        def update(t, x, u, params):
            return x + a * (sat(u) - x)

    sys = ct.nlsys(update, lambda t, x, u, params: B @ x, inputs=inputs, outputs=outputs,
                   states=signal_labels("thrust", n), dt=dt, name=name)
    sys.direct_feedthrough = False
    return sys
