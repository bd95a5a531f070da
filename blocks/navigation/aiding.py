"""The inertial filter's aiding measurement models: each aiding's innovation, its Jacobian in the
error state and its noise, as compiled functions that the filter's Python block
(:class:`~auvtrack.blocks.navigation.ins.InertialFilter`) and its kernel
(:mod:`auvtrack.blocks.navigation.ins_kernel`) both call.

Each returns ``(residual, H, R)``: the innovation ``z - h(x)`` (m, rad or m/s), ``H`` of shape
(m, 15) on the error state ``[dp, dv, dtheta, db_a, db_g]`` (attitude error in the body frame,
Sola 2017), and the measurement noise covariance ``R`` (m, m).
"""

import numpy as np

from ...core.jit import njit
from ...plant.kinematics import skew
from ...plant.quaternion import quaternion_from_euler, quaternion_rotation
from .ins_layout import ERROR_ATTITUDE, ERROR_POSITION, ERROR_VELOCITY, N_ERROR
from .strapdown import euler_noise_in_body, rotation_vector_between_one

__all__ = ["position_fix_model", "depth_model", "attitude_model", "dvl_model"]


@njit
def position_fix_model(p, xy, std):
    """A horizontal position fix ``xy`` (2, m, NED) of noise ``std`` (m), against the position ``p``
    (3, m, NED).
    """
    H = np.zeros((2, N_ERROR))
    H[0, ERROR_POSITION.start] = H[1, ERROR_POSITION.start + 1] = 1.0           # dp_x, dp_y
    return xy - p[0:2], H, np.eye(2) * std ** 2


@njit
def depth_model(p, z, std):
    """A pressure depth ``z`` (m, down) of noise ``std`` (m), against the position ``p`` (3, m, NED)."""
    H = np.zeros((1, N_ERROR))
    H[0, ERROR_POSITION.start + 2] = 1.0                                         # dp_z
    return np.array([z - p[2]]), H, np.eye(1) * std ** 2


@njit
def attitude_model(q, euler, std):
    """An AHRS attitude ``euler`` (roll, pitch, heading; 3, rad) of noise ``std`` (3, rad), against
    the attitude ``q`` (4, body to NED): the residual is the body-frame rotation from ``q`` to the
    measurement, so angles need no wrapping, and its noise the Euler angles' mapped into the body
    frame (:func:`~auvtrack.blocks.navigation.strapdown.euler_noise_in_body`).
    """
    H = np.zeros((3, N_ERROR))
    H[:, ERROR_ATTITUDE] = np.eye(3)
    measured = np.array(quaternion_from_euler(euler[0], euler[1], euler[2]))
    return rotation_vector_between_one(q, measured), H, euler_noise_in_body(euler[0], euler[1], std)


@njit
def dvl_model(v, q, v_b, std):
    """A DVL body velocity ``v_b`` (3, m/s) of noise ``std`` (m/s), against the velocity ``v``
    (3, m/s, NED) and attitude ``q`` (4, body to NED).
    """
    Rq = quaternion_rotation(q)
    predicted = Rq.T @ v
    H = np.zeros((3, N_ERROR))
    H[:, ERROR_VELOCITY] = Rq.T
    H[:, ERROR_ATTITUDE] = skew(predicted)
    return v_b - predicted, H, np.eye(3) * std ** 2
