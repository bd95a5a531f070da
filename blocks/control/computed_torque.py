"""Computed torque: feedback linearisation in the NED frame with PID outer loop.

Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2nd ed., 2021, ch. 16
(feedback linearisation in the NED frame, section 16.1.2); Spong, Hutchinson and Vidyasagar,
*Robot Modeling and Control*, 2006, section 8.3 (computed torque):

- ``a = eta_d_ddot - Kd e_dot - Kp e - Ki z``, ``z_dot = e``;
- ``tau_c = M J^-1 (a - Jdot nu) + C(nu) nu + D(nu) nu + g(eta)``
  (:func:`~auvtrack.blocks.control.tracking.ned_inverse_dynamics`).

On the exact model ``eta_ddot = a``, so each axis obeys ``e''' + Kd e'' + Kp e' + Ki e = 0``.
Gains are per-axis 6-vectors in acceleration units: ``Kp`` (1/s^2), ``Kd`` (1/s), ``Ki`` (1/s^3).
"""

from typing import NamedTuple

import numpy as np

from ...core.integrators import euler_step
from ...core.jit import njit
from ...core.signals import signal_labels
from ...plant.kinematics import _attitude
from .descriptor import Controller
from .gain_space import BANDWIDTH, rule_gains_at, scale_parameter
from .tracking import (
    check_gain_vectors,
    ned_inverse_dynamics,
    tracking_controller,
    tracking_errors,
)

__all__ = [
    "COMPUTED_TORQUE", "ComputedTorqueGains", "computed_torque", "computed_torque_law",
    "default_computed_torque_gains", "COMPUTED_TORQUE_GAIN_SPACE", "computed_torque_gains_at",
]


class ComputedTorqueGains(NamedTuple):
    """The computed-torque gains, each a float 6-vector (one entry per axis)."""

    Kp: np.ndarray     #: proportional (1/s^2)
    Ki: np.ndarray     #: integral (1/s^3)
    Kd: np.ndarray     #: derivative (1/s)

    @classmethod
    def of(cls, Kp, Ki, Kd):
        """Checked gains: scalars (every axis) or 6-vectors, finite and positive (``Ki`` >= 0: a PD)."""
        return cls(**check_gain_vectors("computed_torque", ("Ki",), Kp=Kp, Ki=Ki, Kd=Kd))


def default_computed_torque_gains(vehicle_nominal, bandwidth=1.0):
    """The error dynamics' triple pole at ``-bandwidth``: ``Kd = 3 w``, ``Kp = 3 w^2``, ``Ki = w^3``.

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The controller's model (unused: the gains are accelerations).
    bandwidth : float, optional
        ``w`` (rad/s).

    Returns
    -------
    ComputedTorqueGains
    """
    w = float(bandwidth)
    return ComputedTorqueGains.of(Kp=3.0 * w**2, Ki=w**3, Kd=3.0 * w)


#: The gains ``auvtrack tune`` searches: the rule's bandwidth and scales of its gain vectors.
COMPUTED_TORQUE_GAIN_SPACE = (
    BANDWIDTH,
    scale_parameter("Kd_scale", "multiplies Kd = 3 w"),
    scale_parameter("Ki_scale", "multiplies Ki = w^3", 0.05, 20.0),
)


def computed_torque_gains_at(vehicle_nominal, point, base_gains=None):
    """The gains at a point of :data:`COMPUTED_TORQUE_GAIN_SPACE`:
    ``default_computed_torque_gains`` at its ``bandwidth``, with ``Kd`` and ``Ki`` times their scales.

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
    ComputedTorqueGains

    Raises
    ------
    ValueError
        Naming the parameter, for a point outside the space.
    """
    return rule_gains_at("computed_torque", COMPUTED_TORQUE_GAIN_SPACE, default_computed_torque_gains,
                         {"Kd_scale": "Kd", "Ki_scale": "Ki"}, vehicle_nominal, point)


@njit
def computed_torque_law(model, gains, x, u):
    """``tau_c`` and ``z_dot`` of computed torque (module docstring) at ``x = z``.

    Returns
    -------
    tau_c : ndarray, shape (6,)
        (N, N m).
    z_dot : ndarray, shape (6,)
        (m, rad).
    """
    eta, nu, eta_d, eta_d_dot, eta_d_ddot = u[0:6], u[6:12], u[12:18], u[18:24], u[24:30]
    att = _attitude(eta[3], eta[4], eta[5])
    rows = np.empty((4, 6))
    e, e_dot, a, tau_c = rows[0], rows[1], rows[2], rows[3]
    tracking_errors(att, eta, nu, eta_d, eta_d_dot, e, e_dot)
    for i in range(6):
        a[i] = eta_d_ddot[i] - gains.Kd[i] * e_dot[i] - gains.Kp[i] * e[i] - gains.Ki[i] * x[i]
    ned_inverse_dynamics(model, att, nu, a, tau_c)
    return tau_c, e


@njit
def _ct_output_update(t, x, u, p):
    tau_c, z_dot = computed_torque_law(p.model, p.gains, x, u)
    return tau_c, euler_step(x, z_dot, p.dt, z_dot)           # over z_dot, which is this call's own


@njit
def _ct_output(t, x, u, p):
    return _ct_output_update(t, x, u, p)[0]


@njit
def _ct_update(t, x, u, p):
    return _ct_output_update(t, x, u, p)[1]


def computed_torque(vehicle_nominal, gains=None, dt=0, name="controller"):
    """Computed torque (module docstring) as a block.

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The controller's model.
    gains : ComputedTorqueGains, optional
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
    return tracking_controller(COMPUTED_TORQUE, vehicle_nominal, gains, dt, name,
                               law_terms=computed_torque_law,
                               kernels=(_ct_output, _ct_update, _ct_output_update),
                               states=signal_labels("z", 6))


#: The controller's descriptor in the registry (:mod:`.registry`).
COMPUTED_TORQUE = Controller("computed_torque", computed_torque, ComputedTorqueGains, COMPUTED_TORQUE_GAIN_SPACE,
                             computed_torque_gains_at,
                             summary="computed torque, a PID outer loop (Fossen 2021, ch. 16)")
