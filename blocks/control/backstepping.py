"""MIMO integrator backstepping for tracking in the NED frame.

Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2nd ed., 2021, ch. 16
(integrator backstepping, section 16.3; the vectorial design of Fossen and Fjellstad's
MIMO backstepping):

- ``nu_r = J^-1 (eta_d_dot - Lambda e)``, the virtual (reference) velocity;
- ``nu_r_dot = J^-1 (eta_d_ddot - Lambda e_dot - Jdot nu_r)``;
- ``s = nu - nu_r``;
- ``tau_c = M nu_r_dot + C(nu) nu_r + D(nu) nu_r + g(eta) - J^T Kp e - Kd s``.

Gains are per-axis 6-vectors: ``Lambda`` (1/s), ``Kp`` (N/m, N m/rad), ``Kd`` (N s/m, N m s/rad).
The controller has no states.
"""

from typing import NamedTuple

import numpy as np

from ...core.jit import mat_vec, njit
from ...plant.dynamics import _restoring, coriolis_times, damping_times
from ...plant.kinematics import _attitude, _J_dot_times, _J_inv_times
from .descriptor import Controller
from .gain_space import BANDWIDTH, rule_gains_at, scale_parameter
from .tracking import (
    J_transpose_times,
    check_gain_vectors,
    tracking_controller,
    tracking_errors,
)

__all__ = [
    "BACKSTEPPING", "BacksteppingGains", "backstepping", "backstepping_law",
    "default_backstepping_gains", "BACKSTEPPING_GAIN_SPACE", "backstepping_gains_at",
]


class BacksteppingGains(NamedTuple):
    """The backstepping gains, each a float 6-vector (one entry per axis)."""

    Lambda: np.ndarray   #: the virtual velocity's gain (1/s)
    Kp: np.ndarray       #: the pose error's force gain (N/m, N m/rad)
    Kd: np.ndarray       #: the velocity error's force gain (N s/m, N m s/rad)

    @classmethod
    def of(cls, Lambda, Kp, Kd):
        """Checked gains: scalars (every axis) or 6-vectors, finite and positive."""
        return cls(**check_gain_vectors("backstepping", Lambda=Lambda, Kp=Kp, Kd=Kd))


def default_backstepping_gains(vehicle_nominal, bandwidth=1.0):
    """``Lambda = w``, ``Kp = m_i w^2``, ``Kd = 2 m_i w`` with ``m_i = M[i, i]`` of the model.

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The controller's model.
    bandwidth : float, optional
        ``w`` (rad/s).

    Returns
    -------
    BacksteppingGains
    """
    m, w = np.diag(vehicle_nominal.model.M), float(bandwidth)
    return BacksteppingGains.of(Lambda=w, Kp=m * w**2, Kd=2.0 * m * w)


#: The gains ``auvtrack tune`` searches: the rule's bandwidth and scales of its gain vectors.
BACKSTEPPING_GAIN_SPACE = (
    BANDWIDTH,
    scale_parameter("Kp_scale", "multiplies Kp = m w^2", 0.1, 30.0),
    scale_parameter("Kd_scale", "multiplies Kd = 2 m w", 0.1, 30.0),
)


def backstepping_gains_at(vehicle_nominal, point, base_gains=None):
    """The gains at a point of :data:`BACKSTEPPING_GAIN_SPACE`:
    ``default_backstepping_gains`` at its ``bandwidth``, with ``Kp`` and ``Kd`` times their scales.

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The controller's model.
    point : dict
        ``{parameter: value}``; parameters left out take their start value.
    base_gains : optional
        Not used: the rule designs the gains from the model (the registry's maps share one
        signature, :attr:`~auvtrack.blocks.control.descriptor.Controller.point_gains`).

    Returns
    -------
    BacksteppingGains

    Raises
    ------
    ValueError
        Naming the parameter, for a point outside the space.
    """
    return rule_gains_at("backstepping", BACKSTEPPING_GAIN_SPACE, default_backstepping_gains,
                         {"Kp_scale": "Kp", "Kd_scale": "Kd"}, vehicle_nominal, point)


@njit
def backstepping_law(model, gains, x, u):
    """``tau_c`` of backstepping (module docstring); it has no states (``x`` is empty).

    Returns
    -------
    tau_c : ndarray, shape (6,)
        (N, N m).
    x_dot : ndarray, shape (0,)
    """
    eta, nu, eta_d, eta_d_dot, eta_d_ddot = u[0:6], u[6:12], u[12:18], u[18:24], u[24:30]
    att = _attitude(eta[3], eta[4], eta[5])
    rows = np.empty((6, 6))
    e, e_dot, nu_r, nu_r_dot, w, tau_c = rows[0], rows[1], rows[2], rows[3], rows[4], rows[5]
    tracking_errors(att, eta, nu, eta_d, eta_d_dot, e, e_dot)
    for i in range(6):
        w[i] = eta_d_dot[i] - gains.Lambda[i] * e[i]
    _J_inv_times(att, w, nu_r)                                             # nu_r
    _J_dot_times(att, nu, nu_r, w)
    for i in range(6):
        w[i] = eta_d_ddot[i] - gains.Lambda[i] * e_dot[i] - w[i]
    _J_inv_times(att, w, nu_r_dot)                                         # nu_r_dot
    mat_vec(model.M, nu_r_dot, tau_c)
    coriolis_times(model.M, nu, nu_r, w)
    for i in range(6):
        tau_c[i] += w[i]
    damping_times(model, nu, nu_r, w)
    g = _restoring(att, model.weight, model.buoyancy, model.r_G, model.r_B)
    for i in range(6):
        tau_c[i] += w[i] + g[i] - gains.Kd[i] * (nu[i] - nu_r[i])         # - Kd s
        e[i] *= gains.Kp[i]
    J_transpose_times(att, e, w)
    for i in range(6):
        tau_c[i] -= w[i]                                                   # - J^T Kp e
    return tau_c, np.empty(0)


@njit
def _bs_output(t, x, u, p):
    return backstepping_law(p.model, p.gains, x, u)[0]


def backstepping(vehicle_nominal, gains=None, dt=0, name="controller"):
    """Integrator backstepping (module docstring) as a block.

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The controller's model.
    gains : BacksteppingGains, optional
        None: its default point for the vehicle (the vehicle file's
        ``[controller_gains]``, else the stated rule at ``bandwidth = 1``).
    dt : float, optional
        0: continuous; ``Ts``: sampled (the output held over the sample).
    name : str, optional

    Returns
    -------
    Block
        Inputs ``eta, nu, eta_d, eta_d_dot, eta_d_ddot``; no states; output ``tau_c[0..5]``
        (N, N m).
    """
    return tracking_controller(BACKSTEPPING, vehicle_nominal, gains, dt, name,
                               law_terms=backstepping_law,
                               kernels=(_bs_output, None, None))


#: The controller's descriptor in the registry (:mod:`.registry`).
BACKSTEPPING = Controller("backstepping", backstepping, BacksteppingGains, BACKSTEPPING_GAIN_SPACE,
                          backstepping_gains_at,
                          summary="MIMO integrator backstepping (Fossen 2021, ch. 16)")
