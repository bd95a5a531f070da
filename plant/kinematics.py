"""Euler-angle kinematics of a marine craft, the paper's eq. (28) (Fossen 2011, ch. 2).

``eta = [x, y, z, phi, theta, psi]`` (NED position in m, ZYX Euler angles in rad) and
``nu = [u, v, w, p, q, r]`` (body FRD velocities in m/s and rad/s) are related by

    eta_dot = J(eta) nu,      J = blockdiag(J1, J2)                                  (27)

``J2`` contains ``tan(theta)`` and ``1/cos(theta)``: it is singular at ``theta = +-pi/2``.
Every function here that needs ``J2`` raises :class:`KinematicSingularityError` within
:data:`THETA_MARGIN` of the singularity rather than returning inf or NaN.

Each 3x3 block is written once, as the tuple of its entries row by row (``_rotation``,
``_euler_rates``, ...). The matrices (:func:`J`, :func:`J_inv`, :func:`J_dot`) are filled from
those entries, and the products that the loop needs (:func:`J_times`, :func:`J_inv_times`,
:func:`J_dot_times`) apply them without forming a matrix: compiled, a tuple of floats lives in
registers, where a small array costs a heap allocation (about 30 ns, more than the arithmetic).
Functions that return an array take an optional ``out`` to write into, as NumPy's do.
"""

import math

import numpy as np

from ..core.jit import njit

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
    "J_times",
    "J_inv_times",
    "J_dot_times",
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
def _attitude(phi, theta, psi):
    # the cosines and sines every matrix here is made of, computed once per pose
    return (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi))


@njit
def _check_pitch(att):
    # fixed messages: numba's compiled code can raise only constant arguments
    ct = att[2]
    if not math.isfinite(ct):
        raise ValueError(_NONFINITE)
    if abs(ct) < _COS_MARGIN:
        raise KinematicSingularityError(_SINGULAR)


@njit
def _cross(a, b):
    # a x b as a tuple, for arrays or tuples alike
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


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
    return np.array(_cross(a, b))


@njit
def _rotation(att):
    # J1 = Rz(psi) Ry(theta) Rx(phi), row by row (eq. 28)
    cf, sf, ct, st, cp, sp = att
    return (cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st,
            sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf,
            -st, ct * sf, ct * cf)


@njit
def _euler_rates(att):
    # J2, row by row (eq. 28)
    _check_pitch(att)
    cf, sf, ct, st = att[0], att[1], att[2], att[3]
    tt = st / ct
    return (1.0, sf * tt, cf * tt,
            0.0, cf, -sf,
            0.0, sf / ct, cf / ct)


@njit
def _euler_rates_inv(att):
    # J2^-1, row by row
    _check_pitch(att)
    cf, sf, ct, st = att[0], att[1], att[2], att[3]
    return (1.0, 0.0, -st,
            0.0, cf, ct * sf,
            0.0, -sf, ct * cf)


@njit
def _euler_rates_dot(att, phi_dot, theta_dot):
    # d/dt J2 = dJ2/dphi phi_dot + dJ2/dtheta theta_dot (J2 does not depend on psi), row by row
    _check_pitch(att)
    cf, sf, ct, st = att[0], att[1], att[2], att[3]
    tt, sec2 = st / ct, 1.0 / ct**2
    return (0.0, cf * tt * phi_dot + sf * sec2 * theta_dot, -sf * tt * phi_dot + cf * sec2 * theta_dot,
            0.0, -sf * phi_dot, -cf * phi_dot,
            0.0, cf / ct * phi_dot + sf * st * sec2 * theta_dot, -sf / ct * phi_dot + cf * st * sec2 * theta_dot)


@njit
def _apply(m, v, out):
    # out = m v for a 3x3 matrix m given row by row
    v0, v1, v2 = v[0], v[1], v[2]
    out[0] = m[0] * v0 + m[1] * v1 + m[2] * v2
    out[1] = m[3] * v0 + m[4] * v1 + m[5] * v2
    out[2] = m[6] * v0 + m[7] * v1 + m[8] * v2


@njit
def _apply_transposed(m, v, out):
    # out = m^T v for a 3x3 matrix m given row by row
    v0, v1, v2 = v[0], v[1], v[2]
    out[0] = m[0] * v0 + m[3] * v1 + m[6] * v2
    out[1] = m[1] * v0 + m[4] * v1 + m[7] * v2
    out[2] = m[2] * v0 + m[5] * v1 + m[8] * v2


@njit
def _fill(m, out, transposed=False):
    # out = m (or m^T), a 3x3 matrix given row by row
    for i in range(3):
        for j in range(3):
            out[i, j] = m[3 * j + i] if transposed else m[3 * i + j]
    return out


@njit
def J1(phi, theta, psi, out=None):
    """Rotation matrix from body FRD to NED, ``Rz(psi) Ry(theta) Rx(phi)`` (eq. 28).

    Parameters
    ----------
    phi, theta, psi : float
        Roll, pitch, yaw (rad).
    out : ndarray, shape (3, 3), optional
        Where to write the result.

    Returns
    -------
    R : ndarray, shape (3, 3)
    """
    if out is None:
        out = np.empty((3, 3))
    return _fill(_rotation(_attitude(phi, theta, psi)), out)


@njit
def J2(phi, theta, out=None):
    """Transformation from body rates ``[p, q, r]`` to Euler-angle rates (eq. 28).

    Parameters
    ----------
    phi, theta : float
        Roll and pitch (rad).
    out : ndarray, shape (3, 3), optional

    Returns
    -------
    T : ndarray, shape (3, 3)

    Raises
    ------
    KinematicSingularityError
        If ``theta`` is within :data:`THETA_MARGIN` of +-pi/2.
    """
    if out is None:
        out = np.empty((3, 3))
    return _fill(_euler_rates(_attitude(phi, theta, 0.0)), out)


@njit
def J(eta, out=None):
    """The 6x6 kinematic transformation ``J(eta) = blockdiag(J1, J2)`` (eq. 28).

    Parameters
    ----------
    eta : array_like, shape (6,)
        ``[x, y, z, phi, theta, psi]`` (m, rad).
    out : ndarray, shape (6, 6), optional

    Returns
    -------
    J : ndarray, shape (6, 6)
    """
    if out is None:
        out = np.empty((6, 6))
    out[:] = 0.0
    att = _attitude(eta[3], eta[4], eta[5])
    _fill(_euler_rates(att), out[3:, 3:])
    _fill(_rotation(att), out[:3, :3])
    return out


@njit
def J_inv(eta, out=None):
    """The inverse ``J(eta)^-1 = blockdiag(J1^T, J2^-1)``, in closed form.

    Parameters
    ----------
    eta : array_like, shape (6,)
    out : ndarray, shape (6, 6), optional

    Returns
    -------
    Jinv : ndarray, shape (6, 6)
    """
    if out is None:
        out = np.empty((6, 6))
    out[:] = 0.0
    att = _attitude(eta[3], eta[4], eta[5])
    _fill(_euler_rates_inv(att), out[3:, 3:])
    _fill(_rotation(att), out[:3, :3], True)
    return out


@njit
def _euler_angle_rates(att, nu):
    # phi_dot, theta_dot of J2 [p, q, r]: what J2 depends on
    T = _euler_rates(att)
    return (T[0] * nu[3] + T[1] * nu[4] + T[2] * nu[5],
            T[3] * nu[3] + T[4] * nu[4] + T[5] * nu[5])


@njit
def J_dot(eta, nu, out=None):
    """Time derivative of ``J(eta)`` along ``eta_dot = J(eta) nu``.

    ``d/dt J1 = J1 S(omega)`` with ``omega = [p, q, r]``; ``J2`` is differentiated through
    ``phi_dot`` and ``theta_dot`` (it does not depend on ``psi``).

    Parameters
    ----------
    eta, nu : array_like, shape (6,)
    out : ndarray, shape (6, 6), optional

    Returns
    -------
    Jdot : ndarray, shape (6, 6)
    """
    if out is None:
        out = np.empty((6, 6))
    out[:] = 0.0
    att = _attitude(eta[3], eta[4], eta[5])
    phi_dot, theta_dot = _euler_angle_rates(att, nu)
    _fill(_euler_rates_dot(att, phi_dot, theta_dot), out[3:, 3:])
    R = _rotation(att)
    omega = (nu[3], nu[4], nu[5])
    for j in range(3):                     # column j of J1 S(omega) is J1 (omega x e_j)
        e = (1.0 if j == 0 else 0.0, 1.0 if j == 1 else 0.0, 1.0 if j == 2 else 0.0)
        _apply(R, _cross(omega, e), out[:3, j])
    return out


# The products, from the attitude's cosines and sines (``_attitude``), for callers that share them.
@njit
def _J_times(att, v, out):
    _apply(_rotation(att), v[:3], out[:3])
    _apply(_euler_rates(att), v[3:], out[3:])
    return out


@njit
def _J_inv_times(att, v, out):
    _apply_transposed(_rotation(att), v[:3], out[:3])
    _apply(_euler_rates_inv(att), v[3:], out[3:])
    return out


@njit
def _J_dot_times(att, nu, v, out):
    phi_dot, theta_dot = _euler_angle_rates(att, nu)
    _apply(_rotation(att), _cross((nu[3], nu[4], nu[5]), v[:3]), out[:3])
    _apply(_euler_rates_dot(att, phi_dot, theta_dot), v[3:], out[3:])
    return out


@njit
def J_times(eta, v, out=None):
    """``J(eta) v`` (eq. 27) without forming ``J``.

    Parameters
    ----------
    eta : array_like, shape (6,)
    v : array_like, shape (6,)
        Body velocities (m/s, rad/s): with ``v = nu``, ``eta_dot``.
    out : ndarray, shape (6,), optional
        Must not be ``v``.

    Returns
    -------
    ndarray, shape (6,)
    """
    if out is None:
        out = np.empty(6)
    return _J_times(_attitude(eta[3], eta[4], eta[5]), v, out)


@njit
def J_inv_times(eta, v, out=None):
    """``J(eta)^-1 v`` without forming ``J^-1``.

    Parameters
    ----------
    eta, v : array_like, shape (6,)
    out : ndarray, shape (6,), optional
        Must not be ``v``.

    Returns
    -------
    ndarray, shape (6,)
    """
    if out is None:
        out = np.empty(6)
    return _J_inv_times(_attitude(eta[3], eta[4], eta[5]), v, out)


@njit
def J_dot_times(eta, nu, v, out=None):
    """``Jdot(eta, nu) v`` (:func:`J_dot`) without forming ``Jdot``: ``J1 (omega x v1)`` and
    ``d/dt J2 v2``.

    Parameters
    ----------
    eta, nu, v : array_like, shape (6,)
    out : ndarray, shape (6,), optional
        Must not be ``v``.

    Returns
    -------
    ndarray, shape (6,)
    """
    if out is None:
        out = np.empty(6)
    return _J_dot_times(_attitude(eta[3], eta[4], eta[5]), nu, v, out)
