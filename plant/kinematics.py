"""Euler-angle kinematics of a marine craft, the paper's eq. (28) (Fossen 2011, ch. 2).

``eta = [x, y, z, phi, theta, psi]`` (NED position in m, ZYX Euler angles in rad) and
``nu = [u, v, w, p, q, r]`` (body FRD velocities in m/s and rad/s) are related by

    eta_dot = J(eta) nu,      J = blockdiag(J1, J2)                                  (27)

``J2`` contains ``tan(theta)`` and ``1/cos(theta)``: it is singular at ``theta = +-pi/2``.
Every function here that needs ``J2`` raises :class:`KinematicSingularityError` within
:data:`THETA_MARGIN` of the singularity rather than returning inf or NaN.
"""

import math

import numpy as np

from .jit import mat_mat, mat_vec, njit

__all__ = [
    "THETA_MARGIN",
    "KinematicSingularityError",
    "skew",
    "cross",
    "J1",
    "J2",
    "J",
    "J_inv",
    "J_dot",
]

#: Closest approach to ``theta = +-pi/2`` (rad) that the Euler kinematics accept.
THETA_MARGIN = 1e-3


class KinematicSingularityError(ValueError):
    """Pitch too close to +-90 deg for the ZYX Euler-angle kinematics."""


_COS_MARGIN = math.sin(THETA_MARGIN)
_NONFINITE = "pitch theta must be finite (got NaN or inf): check the state fed to the kinematics"
_SINGULAR = (f"pitch theta is within {THETA_MARGIN} rad of +-90 deg, where the Euler-angle kinematics J2 "
             f"(eq. 28) are singular; keep |theta| below {math.degrees(math.pi / 2 - THETA_MARGIN):.3f} deg "
             "or use a quaternion model")


@njit
def _check_pitch(theta):
    # fixed messages: numba's compiled code can raise only constant arguments
    if not math.isfinite(theta):
        raise ValueError(_NONFINITE)
    if abs(math.cos(theta)) < _COS_MARGIN:
        raise KinematicSingularityError(_SINGULAR)


@njit
def skew(a):
    """Skew-symmetric matrix ``S(a)`` with ``S(a) b = a x b``.

    Parameters
    ----------
    a : array_like, shape (3,)

    Returns
    -------
    S : ndarray, shape (3, 3)
    """
    return np.array(((0.0, -a[2], a[1]),
                     (a[2], 0.0, -a[0]),
                     (-a[1], a[0], 0.0)))


@njit
def cross(a, b):
    """``a x b`` for 3-vectors (``numpy.cross`` is general and slow on these in compiled code)."""
    return np.array((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]))


@njit
def J1(phi, theta, psi):
    """Rotation matrix from body FRD to NED, ``Rz(psi) Ry(theta) Rx(phi)`` (eq. 28).

    Parameters
    ----------
    phi, theta, psi : float
        Roll, pitch, yaw (rad).

    Returns
    -------
    R : ndarray, shape (3, 3)
    """
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array((
        (cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st),
        (sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf),
        (-st, ct * sf, ct * cf),
    ))


@njit
def J2(phi, theta):
    """Transformation from body rates ``[p, q, r]`` to Euler-angle rates (eq. 28).

    Parameters
    ----------
    phi, theta : float
        Roll and pitch (rad).

    Returns
    -------
    T : ndarray, shape (3, 3)

    Raises
    ------
    KinematicSingularityError
        If ``theta`` is within :data:`THETA_MARGIN` of +-pi/2.
    """
    _check_pitch(theta)
    cf, sf = math.cos(phi), math.sin(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    return np.array((
        (1.0, sf * tt, cf * tt),
        (0.0, cf, -sf),
        (0.0, sf / ct, cf / ct),
    ))


@njit
def _J2_inv(phi, theta):
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    return np.array((
        (1.0, 0.0, -st),
        (0.0, cf, ct * sf),
        (0.0, -sf, ct * cf),
    ))


@njit
def J(eta):
    """The 6x6 kinematic transformation ``J(eta) = blockdiag(J1, J2)`` (eq. 28).

    Parameters
    ----------
    eta : array_like, shape (6,)
        ``[x, y, z, phi, theta, psi]`` (m, rad).

    Returns
    -------
    J : ndarray, shape (6, 6)
    """
    out = np.zeros((6, 6))
    out[3:, 3:] = J2(eta[3], eta[4])
    out[:3, :3] = J1(eta[3], eta[4], eta[5])
    return out


@njit
def J_inv(eta):
    """The inverse ``J(eta)^-1 = blockdiag(J1^T, J2^-1)``, in closed form.

    Parameters
    ----------
    eta : array_like, shape (6,)

    Returns
    -------
    Jinv : ndarray, shape (6, 6)
    """
    _check_pitch(eta[4])
    out = np.zeros((6, 6))
    out[:3, :3] = J1(eta[3], eta[4], eta[5]).T
    out[3:, 3:] = _J2_inv(eta[3], eta[4])
    return out


@njit
def J_dot(eta, nu):
    """Time derivative of ``J(eta)`` along ``eta_dot = J(eta) nu``.

    ``d/dt J1 = J1 S(omega)`` with ``omega = [p, q, r]``; ``J2`` is differentiated through
    ``phi_dot`` and ``theta_dot`` (it does not depend on ``psi``).

    Parameters
    ----------
    eta, nu : array_like, shape (6,)

    Returns
    -------
    Jdot : ndarray, shape (6, 6)
    """
    phi, theta = eta[3], eta[4]
    omega = nu[3:6]
    euler_rates = mat_vec(J2(phi, theta), omega)
    phi_dot, theta_dot = euler_rates[0], euler_rates[1]
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st, tt = math.cos(theta), math.sin(theta), math.tan(theta)
    sec2 = 1.0 / ct**2
    dT_dphi = np.array((
        (0.0, cf * tt, -sf * tt),
        (0.0, -sf, -cf),
        (0.0, cf / ct, -sf / ct),
    ))
    dT_dtheta = np.array((
        (0.0, sf * sec2, cf * sec2),
        (0.0, 0.0, 0.0),
        (0.0, sf * st * sec2, cf * st * sec2),
    ))
    out = np.zeros((6, 6))
    out[:3, :3] = mat_mat(J1(phi, theta, eta[5]), skew(omega))
    out[3:, 3:] = dT_dphi * phi_dot + dT_dtheta * theta_dot
    return out
