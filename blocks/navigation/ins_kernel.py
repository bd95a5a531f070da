"""The DVL-aided inertial filter's kernel: :func:`~auvtrack.blocks.navigation.ins.ins_estimator`'s
update and output in compiled form, for the compiled loop.

The same filter as the block's Python path, :class:`~auvtrack.blocks.navigation.ins.InertialFilter`:
the same mechanisation and error dynamics (:mod:`auvtrack.blocks.navigation.strapdown`, called by both),
the same measurement models (:mod:`auvtrack.blocks.navigation.aiding`, called by both), gates and
state layout. The Kalman algebra that the Python path takes from filterpy (``KalmanFilter.predict``
and its Joseph-form ``update``), which numba cannot compile, is
:mod:`auvtrack.blocks.navigation.kalman`'s here; the tests check the two step by step to 1e-9.
"""

import math
from typing import NamedTuple

import numpy as np

from ...core.angles import wrapped
from ...core.jit import mat_mat, njit
from ...plant.quaternion import euler_from_quaternion, quaternion_rotation
from .aiding import attitude_model, depth_model, dvl_model, position_fix_model
from .ins_layout import (
    ACCEL_BIAS,
    COVARIANCE,
    ERROR_ACCEL_BIAS,
    ERROR_ATTITUDE,
    ERROR_GYRO_BIAS,
    ERROR_POSITION,
    ERROR_VELOCITY,
    GYRO_BIAS,
    HEADING,
    N_AIDINGS,
    N_ERROR,
    NIS,
    NOMINAL,
    POSITION,
    QUATERNION,
    RATE,
    REFUSED,
    VELOCITY,
)
from .kalman import joseph_update
from .strapdown import error_dynamics, quaternion_multiply, rotation_vector_quaternion, strapdown_step

__all__ = ["InsParams", "ins_kernel_output", "ins_kernel_update"]


class InsParams(NamedTuple):
    """The inertial filter's kernel constants."""

    dt: float                   # s, the IMU's sample time
    g: float                    # m/s^2
    accel_noise: float          # the filter's white-noise densities (with their margins)
    gyro_noise: float
    accel_bias_std: float
    gyro_bias_std: float
    bias_time_constant: float   # s
    std: np.ndarray             # (12,) the aiding sensors' noise per channel of [eta_m, nu_m]
    thresholds: np.ndarray      # (4,) each aiding's gate: the chi-square quantile of its dof


# four call sites: compiled once, called (a call costs nothing beside its 15 x 15 products)
@njit(inline="never")
def _correct(residual, H, R, threshold, nominal, P):
    """Gate one aiding's innovation; if accepted (NIS at most ``threshold``), filterpy's
    ``KalmanFilter.update`` from a zero error state
    (:func:`~auvtrack.blocks.navigation.kalman.joseph_update`) and the error
    injected into the nominal state (:data:`~auvtrack.blocks.navigation.ins_layout.NOMINAL`, in
    place). Returns ``(nis, P)``.
    """
    nis, dx, P_posterior = joseph_update(P, H, R, residual, threshold)
    if nis > threshold:
        return nis, P
    nominal[POSITION] += dx[ERROR_POSITION]
    nominal[VELOCITY] += dx[ERROR_VELOCITY]
    q = quaternion_multiply(nominal[QUATERNION], rotation_vector_quaternion(dx[ERROR_ATTITUDE]))
    nominal[QUATERNION] = q / math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    nominal[ACCEL_BIAS] += dx[ERROR_ACCEL_BIAS]
    nominal[GYRO_BIAS] += dx[ERROR_GYRO_BIAS]
    return nis, P_posterior


@njit(inline="never")
def ins_kernel_update(t, x, u, p):
    """The filter's next state: this instant's aiding samples, then the prediction to the next
    instant with the IMU's sample. Inputs ``[eta_m, nu_m, f_m, w_m]`` (NaN: no sample).
    """
    nominal = x[NOMINAL].copy()
    P = x[COVARIANCE].copy().reshape(N_ERROR, N_ERROR)
    refused = x[REFUSED].copy()
    nis = x[NIS].copy()
    z, std = u[:12], p.std
    # the aidings in AIDINGS' order, each when its sample came
    for aid in range(N_AIDINGS):
        if aid == 0:
            if not (np.isfinite(z[0]) and np.isfinite(z[1])):
                continue
            residual, H, R = position_fix_model(nominal[POSITION], z[0:2], std[0])
        elif aid == 1:
            if not np.isfinite(z[2]):
                continue
            residual, H, R = depth_model(nominal[POSITION], z[2], std[2])
        elif aid == 2:
            if not (np.isfinite(z[3]) and np.isfinite(z[4]) and np.isfinite(z[5])):
                continue
            residual, H, R = attitude_model(nominal[QUATERNION], z[3:6], std[3:6])
        else:
            if not (np.isfinite(z[6]) and np.isfinite(z[7]) and np.isfinite(z[8])):
                continue
            residual, H, R = dvl_model(nominal[VELOCITY], nominal[QUATERNION], z[6:9], std[6])
        nis[aid], P = _correct(residual, H, R, p.thresholds[aid], nominal, P)
        if nis[aid] > p.thresholds[aid]:
            refused[aid] += 1.0
    f_m, w_m = u[12:15], u[15:18]
    w_hat = x[RATE].copy()
    if np.all(np.isfinite(f_m)) and np.all(np.isfinite(w_m)):
        q, b_a, b_g = nominal[QUATERNION], nominal[ACCEL_BIAS], nominal[GYRO_BIAS]
        Phi, Q = error_dynamics(q, b_a, b_g, f_m, w_m, p.dt, p.accel_noise, p.gyro_noise, p.accel_bias_std,
                                p.gyro_bias_std, p.bias_time_constant)
        pos, vel, q_next = strapdown_step(nominal[POSITION], nominal[VELOCITY], q, b_a, b_g, f_m, w_m, p.dt, p.g)
        nominal[POSITION], nominal[VELOCITY], nominal[QUATERNION] = pos, vel, q_next
        P = mat_mat(mat_mat(Phi, P), Phi.T) + Q
        w_hat = w_m - nominal[GYRO_BIAS]
    q = nominal[QUATERNION]
    psi = euler_from_quaternion(q[0], q[1], q[2], q[3])[2]
    out = np.empty(x.size)
    out[NOMINAL] = nominal
    out[RATE] = w_hat
    out[HEADING] = x[HEADING] + wrapped(psi - x[HEADING])          # the heading, continuous
    out[COVARIANCE] = P.ravel()
    out[REFUSED] = refused
    out[NIS] = nis
    return out


@njit(inline="never")
def ins_kernel_output(t, x, u, p):
    """``[eta_hat, nu_hat]`` of the filter's state: pose (m, rad) and body velocity."""
    q = x[QUATERNION]
    R = quaternion_rotation(q)
    phi, theta, _ = euler_from_quaternion(q[0], q[1], q[2], q[3])
    y = np.empty(12)
    y[0:3] = x[POSITION]
    y[3], y[4], y[5] = phi, theta, x[HEADING]
    y[6:9] = R.T @ x[VELOCITY]
    y[9:12] = x[RATE]
    return y
