"""Strapdown inertial navigation: the mechanisation and the error dynamics of the DVL-aided INS,
as compiled functions of plain arrays that the inertial filter's Python block
(:class:`~auvtrack.blocks.navigation.ins.InertialFilter`) and its kernel in the compiled loop
(:mod:`auvtrack.blocks.navigation.ins_kernel`) both call.

Conventions (:mod:`auvtrack.blocks.navigation.ins`): NED on a flat, non-rotating earth, gravity
``g_n = [0, 0, g]``; quaternions ``[w, x, y, z]``, body to NED; error state
``[dp, dv, dtheta, db_a, db_g]`` with the attitude error in the body frame,
``R_true = R(q) (I + [dtheta]x)`` (Sola 2017).
"""

import math

import numpy as np

from ...core.jit import mat_mat, mat_vec, njit
from ...plant.kinematics import skew
from ...plant.quaternion import quaternion_rotation

__all__ = ["quaternion_multiply", "rotation_vector_quaternion", "rotation_vector_between_one",
           "strapdown_step", "error_dynamics", "euler_noise_in_body"]


@njit
def quaternion_multiply(a, b):
    """The Hamilton product ``a b`` of quaternions ``[w, x, y, z]`` (arrays of 4)."""
    aw, ax, ay, az = a[0], a[1], a[2], a[3]
    bw, bx, by, bz = b[0], b[1], b[2], b[3]
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


@njit
def rotation_vector_quaternion(phi):
    """The unit quaternion of the rotation vector ``phi`` (rad): ``exp(phi / 2)``, exact."""
    angle = math.sqrt(phi[0] ** 2 + phi[1] ** 2 + phi[2] ** 2)
    if angle < 1e-12:
        return np.array([1.0, 0.5 * phi[0], 0.5 * phi[1], 0.5 * phi[2]]) / math.sqrt(1 + 0.25 * angle ** 2)
    s = math.sin(angle / 2) / angle
    return np.array([math.cos(angle / 2), s * phi[0], s * phi[1], s * phi[2]])


@njit
def rotation_vector_between_one(a, b):
    """The rotation vector (rad, in ``a``'s body frame) that turns quaternion ``a`` into ``b``:
    ``2 log(a^* b)``, the shorter way round (arrays of 4).
    """
    w = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]                  # (a^* b)_w
    v = np.empty(3)
    v[0] = a[0] * b[1] - b[0] * a[1] - (a[2] * b[3] - a[3] * b[2])
    v[1] = a[0] * b[2] - b[0] * a[2] - (a[3] * b[1] - a[1] * b[3])
    v[2] = a[0] * b[3] - b[0] * a[3] - (a[1] * b[2] - a[2] * b[1])
    if w < 0:                                                                     # the shorter way
        v = -v
        w = -w
    norm = math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    scale = 2 * math.atan2(norm, w) / norm if norm > 1e-12 else 2 / max(w, 1e-300)
    return v * scale


@njit
def euler_noise_in_body(phi, theta, std):
    """The covariance (3 x 3, rad^2) of an attitude measured as ZYX Euler angles with
    independent noise ``std`` (roll, pitch, heading; rad), as the body-frame rotation vector
    the filter's attitude residual is: ``T diag(std^2) T^T``, ``T`` the map from Euler-angle
    rates to body rates (the inverse of Fossen's ``T_Theta``, 2021, ch. 2) at roll ``phi`` and pitch
    ``theta``.

    Pitched, a heading error is a rotation about the vertical, which in body axes is partly a
    roll: a diagonal covariance would read the heading's noise as tilt.
    """
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    T = np.array([[1.0, 0.0, -st], [0.0, cf, ct * sf], [0.0, -sf, ct * cf]])
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = (T[i, 0] * T[j, 0] * std[0] ** 2 + T[i, 1] * T[j, 1] * std[1] ** 2
                         + T[i, 2] * T[j, 2] * std[2] ** 2)
    return out


@njit(inline="never")         # a step's work: compiled once, called by both filters' paths
def strapdown_step(p, v, q, b_a, b_g, f_m, w_m, dt, g):
    """One strapdown step over ``dt``: ``(p, v, q)`` after it.

    The IMU's specific force ``f_m`` (m/s^2) and rate ``w_m`` (rad/s), corrected by the
    biases ``b_a``, ``b_g``, are held over the step. Attitude by the exact exponential of the
    rate (exact for a constant rate); velocity and position with the acceleration
    ``a = R f + g_n`` of the step's start held (exact for a constant acceleration in NED).
    """
    R = quaternion_rotation(q)
    a = mat_vec(R, f_m - b_a)
    a[2] += g
    q_next = quaternion_multiply(q, rotation_vector_quaternion((w_m - b_g) * dt))
    q_next /= math.sqrt(q_next[0] ** 2 + q_next[1] ** 2 + q_next[2] ** 2 + q_next[3] ** 2)
    return p + v * dt + 0.5 * a * dt * dt, v + a * dt, q_next


@njit(inline="never")
def error_dynamics(q, b_a, b_g, f_m, w_m, dt, accel_noise, gyro_noise, accel_bias_std, gyro_bias_std, T):
    """The error state's transition ``Phi`` and process noise ``Q`` over ``dt`` (15 x 15).

    ``F`` of the continuous error dynamics (Sola 2017, eq. 236, body-frame attitude error):
    ``dp' = dv``, ``dv' = -R [f]x dtheta - R db_a``, ``dtheta' = -[w]x dtheta - db_g``,
    ``db' = -db / T``; ``Phi = I + F dt + F^2 dt^2 / 2``; ``Q`` from the white-noise densities
    (m/s^2/sqrt(Hz), rad/s/sqrt(Hz)) and the Gauss-Markov biases' driving noise
    ``2 sigma^2 / T``, held over the step.
    """
    R = quaternion_rotation(q)
    RSf = mat_mat(R, skew(f_m - b_a))
    Sw = skew(w_m - b_g)
    F = np.zeros((15, 15))
    Q = np.zeros((15, 15))
    q_diag = (accel_noise ** 2 * dt, gyro_noise ** 2 * dt, 2 * accel_bias_std ** 2 / T * dt,
              2 * gyro_bias_std ** 2 / T * dt)
    for i in range(3):
        F[i, 3 + i] = 1.0                                  # dp' = dv
        F[6 + i, 12 + i] = -1.0                            # dtheta' = ... - db_g
        F[9 + i, 9 + i] = F[12 + i, 12 + i] = -1.0 / T     # db' = -db / T
        for j in range(3):
            F[3 + i, 6 + j] = -RSf[i, j]                   # dv' = -R [f]x dtheta - R db_a
            F[3 + i, 9 + j] = -R[i, j]
            F[6 + i, 6 + j] = -Sw[i, j]                    # dtheta' = -[w]x dtheta ...
        for block in range(4):
            Q[3 + 3 * block + i, 3 + 3 * block + i] = q_diag[block]
    Phi = mat_mat(F, F) * (dt * dt / 2)
    for i in range(15):
        for j in range(15):
            Phi[i, j] += F[i, j] * dt + (1.0 if i == j else 0.0)
    return Phi, Q
