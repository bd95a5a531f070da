"""MIMO nonlinear PID with acceleration feedforward and restoring-force compensation.

Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2nd ed., 2021, ch. 15
(the MIMO nonlinear PID of section 15.3 with the reference feedforward of section 15.1.3):

- ``nu_d = J(eta_d)^-1 eta_d_dot`` and ``nu_d_dot = J(eta_d)^-1 (eta_d_ddot - Jdot(eta_d, nu_d) nu_d)``,
  the desired body velocity and acceleration (from ``eta_dot = J nu``, eq. 28 of the seed paper);
- ``tau_c = M nu_d_dot + g(eta) - J^T (Kp e + Kd e_dot + Ki z)``;
- ``z_dot = e``, integrated conditionally (anti-windup): ``z_dot_i = 0`` while
  ``|z_i| >= z_max_i`` and ``e_i z_i > 0``.

Gains are per-axis 6-vectors (diagonal matrices) in force units: ``Kp`` (N/m, N m/rad),
``Kd`` (N s/m, N m s/rad), ``Ki`` (N/(m s), N m/(rad s)); ``z_max`` in m s, rad s.
"""

from typing import NamedTuple

import numpy as np

from ...core.integrators import euler_step
from ...core.jit import mat_vec, njit
from ...core.signals import signal_labels
from ...plant.dynamics import _restoring
from ...plant.kinematics import _attitude, _J_dot_times, _J_inv_times
from .descriptor import Controller
from .gain_space import BANDWIDTH, rule_gains_at, scale_parameter
from .tracking import (
    J_transpose_times,
    check_gain_vectors,
    tracking_controller,
    tracking_errors,
)

__all__ = ["PID", "PIDGains", "pid", "pid_law", "default_pid_gains", "PID_GAIN_SPACE", "pid_gains_at"]


class PIDGains(NamedTuple):
    """The PID's gains, each a float 6-vector (one entry per axis, surge to yaw)."""

    Kp: np.ndarray     #: proportional (N/m, N m/rad)
    Ki: np.ndarray     #: integral (N/(m s), N m/(rad s))
    Kd: np.ndarray     #: derivative (N s/m, N m s/rad)
    z_max: np.ndarray  #: the integral's limit (m s, rad s)

    @classmethod
    def of(cls, Kp, Ki, Kd, z_max):
        """Checked gains: scalars (every axis) or 6-vectors, finite and positive (``Ki`` >= 0: a PD)."""
        return cls(**check_gain_vectors("pid", ("Ki",), Kp=Kp, Ki=Ki, Kd=Kd, z_max=z_max))


def default_pid_gains(vehicle_nominal, bandwidth=1.0):
    """Gains that place the error poles of each axis at ``-bandwidth`` (a triple pole).

    With the model's diagonal inertia ``m_i = M[i, i]``, ``Kp = 3 m_i w^2``, ``Kd = 3 m_i w``,
    ``Ki = m_i w^3`` give ``(s + w)^3`` for a decoupled axis; ``z_max = 5`` (m s, rad s), so
    the integral can hold ``5 Ki`` (N, N m) against a constant disturbance.

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The controller's model.
    bandwidth : float, optional
        ``w`` (rad/s).

    Returns
    -------
    PIDGains
    """
    m, w = np.diag(vehicle_nominal.model.M), float(bandwidth)
    return PIDGains.of(Kp=3.0 * m * w**2, Ki=m * w**3, Kd=3.0 * m * w, z_max=5.0)


#: The gains ``auvtrack tune`` searches: the rule's bandwidth and scales of its gain vectors.
PID_GAIN_SPACE = (
    BANDWIDTH,
    scale_parameter("Kd_scale", "multiplies Kd = 3 m w"),
    scale_parameter("Ki_scale", "multiplies Ki = m w^3", 0.05, 20.0),
)


def pid_gains_at(vehicle_nominal, point, base_gains=None):
    """The gains at a point of :data:`PID_GAIN_SPACE`:
    ``default_pid_gains`` at its ``bandwidth``, with ``Kd`` and ``Ki`` times their scales.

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
    PIDGains

    Raises
    ------
    ValueError
        Naming the parameter, for a point outside the space.
    """
    return rule_gains_at("pid", PID_GAIN_SPACE, default_pid_gains, {"Kd_scale": "Kd", "Ki_scale": "Ki"},
                         vehicle_nominal, point)


@njit
def pid_law(model, gains, x, u):
    """``tau_c`` and ``z_dot`` of the PID (module docstring) at ``x = z``.

    ``u = [eta, nu, eta_d, eta_d_dot, eta_d_ddot]``, as every tracking controller's.

    Returns
    -------
    tau_c : ndarray, shape (6,)
        (N, N m).
    z_dot : ndarray, shape (6,)
        (m, rad).
    """
    eta, nu, eta_d, eta_d_dot, eta_d_ddot = u[0:6], u[6:12], u[12:18], u[18:24], u[24:30]
    att, att_d = _attitude(eta[3], eta[4], eta[5]), _attitude(eta_d[3], eta_d[4], eta_d[5])
    rows = np.empty((7, 6))
    e, e_dot, nu_d, nu_d_dot, v, tau_c, z_dot = rows[0], rows[1], rows[2], rows[3], rows[4], rows[5], rows[6]
    tracking_errors(att, eta, nu, eta_d, eta_d_dot, e, e_dot)
    _J_inv_times(att_d, eta_d_dot, nu_d)                                   # nu_d
    _J_dot_times(att_d, nu_d, nu_d, v)
    for i in range(6):
        v[i] = eta_d_ddot[i] - v[i]
    _J_inv_times(att_d, v, nu_d_dot)                                       # nu_d_dot
    for i in range(6):
        v[i] = gains.Kp[i] * e[i] + gains.Kd[i] * e_dot[i] + gains.Ki[i] * x[i]
        frozen = abs(x[i]) >= gains.z_max[i] and e[i] * x[i] > 0.0
        z_dot[i] = 0.0 if frozen else e[i]
    J_transpose_times(att, v, e_dot)                                       # J^T (...), over e_dot
    mat_vec(model.M, nu_d_dot, tau_c)
    g = _restoring(att, model.weight, model.buoyancy, model.r_G, model.r_B)
    for i in range(6):
        tau_c[i] += g[i] - e_dot[i]
    return tau_c, z_dot


@njit
def _pid_output_update(t, x, u, p):
    tau_c, z_dot = pid_law(p.model, p.gains, x, u)
    return tau_c, euler_step(x, z_dot, p.dt, z_dot)           # over z_dot, which is this call's own


@njit
def _pid_output(t, x, u, p):
    return _pid_output_update(t, x, u, p)[0]


@njit
def _pid_update(t, x, u, p):
    return _pid_output_update(t, x, u, p)[1]


def pid(vehicle_nominal, gains=None, dt=0, name="controller"):
    """The MIMO nonlinear PID (module docstring) as a block.

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The controller's model.
    gains : PIDGains, optional
        None: its default point for the vehicle (the vehicle file's
        ``[controller_gains]``, else the stated rule at ``bandwidth = 1``).
    dt : float, optional
        0: continuous; ``Ts``: sampled, the integral advanced by forward Euler once a sample.
    name : str, optional

    Returns
    -------
    Block
        Inputs ``eta, nu, eta_d, eta_d_dot, eta_d_ddot``; states ``z[0..5]`` (m s, rad s);
        output ``tau_c[0..5]`` (N, N m).
    """
    return tracking_controller(PID, vehicle_nominal, gains, dt, name,
                               law_terms=pid_law,
                               kernels=(_pid_output, _pid_update, _pid_output_update),
                               states=signal_labels("z", 6))


#: The controller's descriptor in the registry (:mod:`.registry`).
PID = Controller("pid", pid, PIDGains, PID_GAIN_SPACE, pid_gains_at,
                 summary="MIMO nonlinear PID with acceleration feedforward (Fossen 2021, ch. 15)")
