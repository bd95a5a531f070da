"""Rigid-body and hydrodynamic terms of Fossen's 6-DOF model, the paper's eqs. (29)-(33).

    M nu_dot + C(nu) nu + D(nu) nu + g(eta) + tau_d = tau                        (29)

(PAPER-SPEC.md: eq. (29) as printed has a typo; ``tau_d`` stands on the left, so a positive
disturbance opposes a positive control.) All functions are pure: they return new arrays and
never write into their arguments.
"""

import math
from typing import NamedTuple

import numpy as np

from .jit import mat_vec, njit
from .kinematics import J1, J2, cross, skew

__all__ = [
    "Model",
    "rigid_body_mass",
    "coriolis",
    "coriolis_force",
    "damping",
    "restoring",
    "body_acceleration",
    "state_derivative",
]


class Model(NamedTuple):
    """The arrays and numbers that eq. (29) needs, as the compiled kernels take them.

    A vehicle's is :attr:`Vehicle.model`. A named tuple of arrays and floats, so that numba
    passes it to compiled code as it is (a ``Vehicle`` holds strings and dictionaries too).
    """

    M: np.ndarray        #: (6, 6) ``M_RB + M_A`` about the body origin (kg, kg m, kg m^2)
    M_inv: np.ndarray    #: (6, 6) its inverse
    D_lin: np.ndarray    #: (6,) linear damping magnitudes (N s/m, N m s/rad)
    D_quad: np.ndarray   #: (6,) quadratic damping magnitudes (N s^2/m^2, N m s^2/rad^2)
    weight: float        #: ``W = m g`` (N)
    buoyancy: float      #: ``B`` (N)
    r_G: np.ndarray      #: (3,) centre of gravity, body axes (m)
    r_B: np.ndarray      #: (3,) centre of buoyancy, body axes (m)


def rigid_body_mass(m, r_G, I_o):
    """Rigid-body mass matrix about the body origin (Fossen 2011, eq. 3.44).

    ``M_RB = [[m I, -m S(r_G)], [m S(r_G), I_o]]``

    Parameters
    ----------
    m : float
        Mass (kg).
    r_G : array_like, shape (3,)
        Centre of gravity in body axes (m).
    I_o : array_like, shape (3, 3)
        Inertia about the body origin (kg m^2).

    Returns
    -------
    M_RB : ndarray, shape (6, 6)
    """
    S = skew(r_G)
    M = np.zeros((6, 6))
    M[:3, :3] = m * np.eye(3)
    M[:3, 3:] = -m * S
    M[3:, :3] = m * S
    M[3:, 3:] = I_o
    return M


@njit
def coriolis(M, nu):
    """Coriolis-centripetal matrix ``C(nu)`` of a symmetric mass matrix (Fossen 2011, eq. 3.46).

    ``C = [[0, -S(M11 nu1 + M12 nu2)], [-S(M11 nu1 + M12 nu2), -S(M21 nu1 + M22 nu2)]]``
    is skew-symmetric, so ``nu^T C(nu) nu = 0``. It is linear in ``M``: called with
    ``M = M_RB + M_A`` it returns ``C_RB + C_A``.

    Parameters
    ----------
    M : ndarray, shape (6, 6)
        Symmetric mass matrix.
    nu : array_like, shape (6,)
        Body velocities (m/s, rad/s).

    Returns
    -------
    C : ndarray, shape (6, 6)
    """
    Mnu = mat_vec(M, nu)
    a, b = Mnu[:3], Mnu[3:]             # M11 nu1 + M12 nu2, M21 nu1 + M22 nu2
    Sa = skew(a)
    C = np.zeros((6, 6))
    C[:3, 3:] = -Sa
    C[3:, :3] = -Sa
    C[3:, 3:] = -skew(b)
    return C


@njit
def coriolis_force(M, nu):
    """``C(nu) nu`` of :func:`coriolis` without forming the matrix.

    With ``a = M11 nu1 + M12 nu2``, ``b = M21 nu1 + M22 nu2`` and ``S(a) v = a x v``,
    ``C nu = [-S(a) nu2, -S(a) nu1 - S(b) nu2] = [nu2 x a, nu1 x a + nu2 x b]``.

    Parameters
    ----------
    M : ndarray, shape (6, 6)
        Symmetric mass matrix.
    nu : ndarray, shape (6,)

    Returns
    -------
    ndarray, shape (6,)
        Coriolis-centripetal forces and moments (N, N m).
    """
    Mnu = mat_vec(M, nu)
    a, b = Mnu[:3], Mnu[3:]
    nu1, nu2 = nu[:3], nu[3:]
    out = np.empty(6)
    out[:3] = cross(nu2, a)
    out[3:] = cross(nu1, a) + cross(nu2, b)
    return out


@njit
def damping(nu, D_lin, D_quad):
    """Diagonal of the damping matrix ``D(nu) = D_lin + D_quad |nu|``.

    Parameters
    ----------
    nu : array_like, shape (6,)
        Body velocities (m/s, rad/s).
    D_lin, D_quad : ndarray, shape (6,)
        Linear and quadratic coefficients as positive magnitudes.

    Returns
    -------
    d : ndarray, shape (6,)
        ``D(nu) = diag(d)``; the damping force is ``d * nu``.
    """
    return D_lin + D_quad * np.abs(nu)


@njit
def restoring(eta, W, B, r_G, r_B):
    """Restoring forces and moments ``g(eta)`` (Fossen 2011, eq. 4.6).

    Parameters
    ----------
    eta : array_like, shape (6,)
        Position and ZYX Euler angles (m, rad); only ``phi``, ``theta`` are used.
    W, B : float
        Weight ``m g`` and buoyancy ``rho g V`` (N).
    r_G, r_B : array_like, shape (3,)
        Centres of gravity and buoyancy in body axes (m).

    Returns
    -------
    g : ndarray, shape (6,)
    """
    sf, cf = math.sin(eta[3]), math.cos(eta[3])
    st, ct = math.sin(eta[4]), math.cos(eta[4])
    xg, yg, zg = r_G[0], r_G[1], r_G[2]
    xb, yb, zb = r_B[0], r_B[1], r_B[2]
    return np.array((
        (W - B) * st,
        -(W - B) * ct * sf,
        -(W - B) * ct * cf,
        -(yg * W - yb * B) * ct * cf + (zg * W - zb * B) * ct * sf,
        (zg * W - zb * B) * st + (xg * W - xb * B) * ct * cf,
        -(xg * W - xb * B) * ct * sf - (yg * W - yb * B) * st,
    ))


@njit
def body_acceleration(model, eta, nu, tau, tau_d):
    """``nu_dot = M^-1 (tau - C(nu) nu - D(nu) nu - g(eta) - tau_d)`` (eq. 29).

    Parameters
    ----------
    model : Model
        ``vehicle.model``.
    eta, nu : ndarray, shape (6,)
    tau, tau_d : ndarray, shape (6,)
        Control and disturbance forces (N, N m).

    Returns
    -------
    nu_dot : ndarray, shape (6,)
    """
    rhs = (tau - tau_d
           - coriolis_force(model.M, nu)
           - damping(nu, model.D_lin, model.D_quad) * nu
           - restoring(eta, model.weight, model.buoyancy, model.r_G, model.r_B))
    return mat_vec(model.M_inv, rhs)


@njit
def state_derivative(model, x, tau, tau_d):
    """Right-hand side of the 12-state model ``x = [eta, nu]`` (eqs. 27 and 29).

    Parameters
    ----------
    model : Model
        ``vehicle.model``.
    x : ndarray, shape (12,)
    tau, tau_d : ndarray, shape (6,)

    Returns
    -------
    x_dot : ndarray, shape (12,)
    """
    eta, nu = x[:6], x[6:]
    out = np.empty(12)
    out[:3] = mat_vec(J1(eta[3], eta[4], eta[5]), nu[:3])          # eta_dot = J(eta) nu (27)
    out[3:6] = mat_vec(J2(eta[3], eta[4]), nu[3:])
    out[6:] = body_acceleration(model, eta, nu, tau, tau_d)
    return out
