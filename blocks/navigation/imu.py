"""An inertial measurement unit as a sampled block: accelerometer (specific force) and gyro, each
with white noise and a first-order Gauss-Markov bias, at its own rate.

The specific force at the IMU, a lever arm ``r`` from the body origin, is
``f = a + w' x r + w x (w x r) - R^T g_n`` with ``a = v' + w x v`` the body origin's
acceleration in body axes (Fossen 2021, sec. 14.1); the plant gives ``nu' ``
(``auv_plant(..., acceleration=True)``).
"""

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ...core.block import kernel_block
from ...core.jit import kernel_array, njit
from ...core.noise import check_seed, scaled_noise
from ...core.signals import signal_labels
from ...plant.kinematics import J1, cross
from .sensors import samples_per_measurement

__all__ = ["imu", "specific_force", "ImuErrors", "TACTICAL_MEMS", "GRAVITY", "ImuParams", "IMU_NOISE_STREAMS"]

#: The :func:`~auvtrack.core.noise.gaussian_noise` streams of the IMU: its white noise, its
#: biases' driving noise, its initial biases (the sensors' own is stream 0).
IMU_NOISE_STREAMS = {"white": 1, "bias drive": 2, "initial bias": 3}
_WHITE, _DRIVE, _INITIAL = IMU_NOISE_STREAMS.values()


GRAVITY = 9.81


@dataclass(frozen=True)
class ImuErrors:
    """An IMU's error model: white noise and a first-order Gauss-Markov bias per sensor.

    Attributes
    ----------
    accel_noise : float
        Velocity random walk as white-noise density (m/s^2 per sqrt(Hz)).
    gyro_noise : float
        Angle random walk as white-noise density (rad/s per sqrt(Hz)).
    accel_bias_std, gyro_bias_std : float
        Steady-state standard deviation of the biases (m/s^2, rad/s).
    bias_time_constant : float
        Correlation time of both biases (s).
    source : str
    """

    accel_noise: float = 1.0e-3
    gyro_noise: float = 1.0e-4
    accel_bias_std: float = 2.0e-3
    gyro_bias_std: float = 5.0e-5
    bias_time_constant: float = 300.0
    source: str = ""


#: A tactical-grade MEMS IMU (e.g. the class of the Xsens MTi-600 or the STIM300): velocity random
#: walk 0.06 m/s/sqrt(h) (1e-3 m/s^2/sqrt(Hz)), angle random walk 0.34 deg/sqrt(h)
#: (1e-4 rad/s/sqrt(Hz)), accelerometer bias stability about 0.2 mg, gyro bias stability about
#: 10 deg/h (5e-5 rad/s); a Gauss-Markov time of 300 s. Order-of-magnitude values of the grade,
#: not one data sheet's.
TACTICAL_MEMS = ImuErrors(source="tactical-grade MEMS class (orders of magnitude of the grade, not one data sheet)")


class ImuParams(NamedTuple):
    """The IMU's kernel constants."""

    dt: float
    every: int                 # block steps between samples
    seed: int
    white: np.ndarray          # (6,) white noise std of one sample (m/s^2, rad/s)
    phi: float                 # the biases' Gauss-Markov factor over dt
    drive: np.ndarray          # (6,) their driving noise std over dt
    lever_arm: np.ndarray      # (3,) m, body
    g: float                   # m/s^2


@njit(inline="never")
def _specific_force(eta, nu, nu_dot, r, g):
    v, w = nu[:3], nu[3:6]
    a = nu_dot[:3] + cross(w, v) + cross(nu_dot[3:6], r) + cross(w, cross(w, r))
    R = J1(eta[3], eta[4], eta[5])
    return a - g * R[2, :]                        # R^T [0, 0, g]


def specific_force(eta, nu, nu_dot, lever_arm=(0.0, 0.0, 0.0), g=GRAVITY):
    """What an ideal accelerometer at ``lever_arm`` (m, body) reads: ``f`` (m/s^2, body)."""
    return _specific_force(*(kernel_array(a) for a in (eta, nu, nu_dot, lever_arm)), float(g))


@njit
def imu_output(t, x, u, p):
    """``[f_m, w_m]`` at ``t`` (NaN between samples); inputs ``[eta, nu, nu_dot]``, states the biases."""
    k = int(round(t / p.dt))
    if k % p.every:
        return np.full(6, np.nan)
    f = _specific_force(u[:6], u[6:12], u[12:18], p.lever_arm, p.g)
    y = scaled_noise(p.white, p.seed, _WHITE, k)
    for i in range(3):
        y[i] += f[i] + x[i]
        y[3 + i] += u[9 + i] + x[3 + i]
    return y


@njit
def imu_update(t, x, u, p):
    """The biases at the next step: first-order Gauss-Markov."""
    k = int(round(t / p.dt))
    x_next = scaled_noise(p.drive, p.seed, _DRIVE, k)
    for i in range(6):
        x_next[i] += p.phi * x[i]
    return x_next


def imu(dt, seed=0, rate_hz=100.0, errors=TACTICAL_MEMS, lever_arm=(0.0, 0.0, 0.0), g=GRAVITY, name="imu"):
    """An IMU block.

    Parameters
    ----------
    dt : float
        Block sample time (s); ``1 / (rate_hz dt)`` must be a whole number.
    seed : int
        The white noise of step ``k``, the biases' driving noise and the initial biases are
        :func:`~auvtrack.core.noise.gaussian_noise` of ``seed``, their stream
        (:data:`IMU_NOISE_STREAMS`) and the step: a pure function of ``(seed, step)``, the same
        in the Python block and in its kernel.
    rate_hz : float
        Sample rate (default 100 Hz); between samples the outputs are NaN.
    errors : ImuErrors
        Default :data:`TACTICAL_MEMS`.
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
    seed, arm = check_seed(seed, f"block '{name}'"), kernel_array(lever_arm)
    if arm.shape != (3,) or not np.all(np.isfinite(arm)):
        raise ValueError(f"block '{name}': lever_arm must be 3 finite numbers (m, body; got {lever_arm!r})")
    params = ImuParams(float(dt), div, seed, white, phi, drive, arm, float(g))

    def initial_state(vehicle_state, reference):
        return scaled_noise(bias_std, seed, _INITIAL, 0)

    return kernel_block(imu_output, imu_update, params,
                        inputs=signal_labels("eta", 6) + signal_labels("nu", 6) + signal_labels("nu_dot", 6),
                        outputs=signal_labels("f_m", 3) + signal_labels("w_m", 3),
                        states=signal_labels("b_a", 3) + signal_labels("b_g", 3), dt=dt, name=name,
                        direct_feedthrough=True, finite_input="input [eta, nu, nu_dot]", initial_state=initial_state,
                        parameters={"errors": errors, "rate_hz": rate_hz, "lever_arm": tuple(arm), "seed": seed})
