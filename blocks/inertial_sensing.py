"""An inertial measurement unit as a sampled block: accelerometer (specific force) and gyro, each
with white noise and a first-order Gauss-Markov bias, at its own rate.

The specific force at the IMU, a lever arm ``r`` from the body origin, is
``f = a + w' x r + w x (w x r) - R^T g_n`` with ``a = v' + w x v`` the body origin's
acceleration in body axes (Fossen 2021, sec. 14.1); the plant gives ``nu' ``
(``auv_plant(..., acceleration=True)``).
"""

import math

import numpy as np

from ..core.block import Block
from ..core.signals import check_finite, signal_labels
from ..plant.kinematics import J1
from .inertial import GRAVITY, TACTICAL_MEMS, ImuErrors
from .sensing import samples_per_measurement

__all__ = ["imu", "specific_force"]


def specific_force(eta, nu, nu_dot, lever_arm=(0.0, 0.0, 0.0), g=GRAVITY):
    """What an ideal accelerometer at ``lever_arm`` (m, body) reads: ``f`` (m/s^2, body)."""
    v, w = np.asarray(nu[:3], float), np.asarray(nu[3:6], float)
    v_dot, w_dot = np.asarray(nu_dot[:3], float), np.asarray(nu_dot[3:6], float)
    r = np.asarray(lever_arm, float)
    a = v_dot + np.cross(w, v) + np.cross(w_dot, r) + np.cross(w, np.cross(w, r))
    return a - J1(*eta[3:6]).T @ np.array([0.0, 0.0, g])


def imu(dt, seed=0, rate_hz=100.0, errors=TACTICAL_MEMS, lever_arm=(0.0, 0.0, 0.0), g=GRAVITY, name="imu"):
    """An IMU block.

    Parameters
    ----------
    dt : float
        Block sample time (s); ``1 / (rate_hz dt)`` must be a whole number.
    seed : int
        The white noise of step ``k`` is ``default_rng([seed, k, 0])``, the bias's driving noise
        ``default_rng([seed, k, 1])`` and the initial bias ``default_rng([seed, -1])``'s draw: a
        pure function of ``(seed, step)``.
    rate_hz : float
        Sample rate (default 100 Hz); between samples the outputs are NaN.
    errors : ImuErrors
        Default :data:`~auvtrack.blocks.inertial.TACTICAL_MEMS`.
    lever_arm : array_like, shape (3,)
        IMU position in the body frame (m).
    g : float
        Gravity (m/s^2).
    name : str

    Returns
    -------
    Block
        Inputs ``eta``, ``nu``, ``nu_dot``; outputs ``f_m[0..2]`` (m/s^2), ``w_m[0..2]`` (rad/s),
        feedthrough; states ``b_a[0..2]``, ``b_g[0..2]``, the biases.
    """
    if not isinstance(errors, ImuErrors):
        raise ValueError(f"errors must be an ImuErrors (got {type(errors).__name__})")
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"block '{name}': rate_hz must be > 0 (got {rate_hz!r})")
    div = samples_per_measurement(rate_hz, dt, f"block '{name}'")
    interval = div * dt
    white = np.r_[[errors.accel_noise / math.sqrt(interval)] * 3, [errors.gyro_noise / math.sqrt(interval)] * 3]
    bias_std = np.r_[[errors.accel_bias_std] * 3, [errors.gyro_bias_std] * 3]
    phi = math.exp(-dt / errors.bias_time_constant)
    drive = bias_std * math.sqrt(1 - phi * phi)
    seed, arm = int(seed), np.asarray(lever_arm, float)

    def output(t, x, u, params):
        check_finite(name, "input [eta, nu, nu_dot]", u)
        k = int(round(t / dt))
        if k % div:
            return np.full(6, np.nan)
        n = white * np.random.default_rng([seed, k, 0]).standard_normal(6)
        f = specific_force(u[:6], u[6:12], u[12:18], arm, g)
        return np.r_[f, u[9:12]] + x + n

    def update(t, x, u, params):
        k = int(round(t / dt))
        return phi * x + drive * np.random.default_rng([seed, k, 1]).standard_normal(6)

    def initial_state(vehicle_state, reference):
        return bias_std * np.random.default_rng([seed, 2**32 - 1]).standard_normal(6)

    return Block(update, output, inputs=signal_labels("eta", 6) + signal_labels("nu", 6) + signal_labels("nu_dot", 6),
                 outputs=signal_labels("f_m", 3) + signal_labels("w_m", 3),
                 states=signal_labels("b_a", 3) + signal_labels("b_g", 3), dt=dt, name=name,
                 direct_feedthrough=True, initial_state=initial_state,
                 parameters={"errors": errors, "rate_hz": rate_hz, "lever_arm": tuple(arm), "seed": seed})
