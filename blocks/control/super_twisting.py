"""The super-twisting algorithm on the NED sliding surface.

Levant, "Sliding order and sliding accuracy in sliding mode control", *Int. J. Control*
58(6), 1993 (the super-twisting algorithm); Moreno and Osorio, "Strict Lyapunov functions for
the super-twisting algorithm", *IEEE Trans. Automatic Control* 57(4), 2012 (its gains), on the
surface of :mod:`~auvtrack.blocks.control.smc`:

- ``s = e_dot + Lambda e``;
- ``a = eta_d_ddot - Lambda e_dot - k1 |s|^(1/2) sign(s) - w``, ``w_dot = k2 sign(s)``;
- ``tau_c = M J^-1 (a - Jdot nu) + C(nu) nu + D(nu) nu + g(eta)``.

Gains are per-axis 6-vectors: ``Lambda`` (1/s), ``k1`` (m^(1/2)/s^(3/2), rad^(1/2)/s^(3/2)),
``k2`` (m/s^3, rad/s^3). States ``w`` (m/s^2, rad/s^2).
"""

from typing import NamedTuple

import numpy as np

from ...core.integrators import euler_step
from ...core.jit import njit
from ...core.signals import signal_labels
from ...plant.kinematics import _attitude
from .descriptor import Controller
from .gain_space import BANDWIDTH, GainParameter, rule_gains_at, scale_parameter
from .tracking import (
    check_gain_vectors,
    ned_inverse_dynamics,
    tracking_controller,
    tracking_errors,
)

__all__ = [
    "SUPER_TWISTING", "SuperTwistingGains", "super_twisting", "super_twisting_law",
    "default_super_twisting_gains", "SUPER_TWISTING_GAIN_SPACE", "super_twisting_gains_at",
]


class SuperTwistingGains(NamedTuple):
    """The super-twisting gains, each a float 6-vector (one entry per axis)."""

    Lambda: np.ndarray   #: the surface's slope (1/s)
    k1: np.ndarray       #: the square-root term's gain
    k2: np.ndarray       #: the integral term's gain (m/s^3, rad/s^3)

    @classmethod
    def of(cls, Lambda, k1, k2):
        """Checked gains: scalars (every axis) or 6-vectors, finite and positive."""
        return cls(**check_gain_vectors("super_twisting", Lambda=Lambda, k1=k1, k2=k2))


def default_super_twisting_gains(vehicle_nominal, bandwidth=1.0, perturbation=0.5):
    """``Lambda = w``, ``k1 = 1.5 L^(1/2)``, ``k2 = 1.1 L`` (Levant 1993's rule for a perturbation bound ``L``).

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The controller's model (unused: the gains are accelerations).
    bandwidth : float, optional
        ``w`` (rad/s).
    perturbation : float, optional
        ``L``, the bound on the perturbation's rate in ``s_ddot`` (m/s^3, rad/s^3).

    Returns
    -------
    SuperTwistingGains
    """
    L = float(perturbation)
    return SuperTwistingGains.of(Lambda=float(bandwidth), k1=1.5 * np.sqrt(L), k2=1.1 * L)


#: The gains ``auvtrack tune`` searches: the rule's bandwidth and scales of its gain vectors.
SUPER_TWISTING_GAIN_SPACE = (
    BANDWIDTH,
    GainParameter("perturbation", 0.002, 5.0, True, 0.5, "m/s^3", "L: k1 = 1.5 L^(1/2), k2 = 1.1 L"),
    scale_parameter("k1_scale", "multiplies k1", 0.2, 5.0),
)


def super_twisting_gains_at(vehicle_nominal, point, base_gains=None):
    """The gains at a point of :data:`SUPER_TWISTING_GAIN_SPACE`:
    ``default_super_twisting_gains`` at its ``bandwidth`` and ``perturbation``, with ``k1`` times its scale.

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
    SuperTwistingGains

    Raises
    ------
    ValueError
        Naming the parameter, for a point outside the space.
    """
    return rule_gains_at("super_twisting", SUPER_TWISTING_GAIN_SPACE, default_super_twisting_gains, {"k1_scale": "k1"},
                         vehicle_nominal, point)


@njit
def super_twisting_law(model, gains, x, u):
    """``tau_c`` and ``w_dot`` of the super-twisting controller (module docstring) at ``x = w``.

    Returns
    -------
    tau_c : ndarray, shape (6,)
        (N, N m).
    w_dot : ndarray, shape (6,)
        (m/s^3, rad/s^3).
    """
    eta, nu, eta_d, eta_d_dot, eta_d_ddot = u[0:6], u[6:12], u[12:18], u[18:24], u[24:30]
    att = _attitude(eta[3], eta[4], eta[5])
    rows = np.empty((5, 6))
    e, e_dot, a, tau_c, w_dot = rows[0], rows[1], rows[2], rows[3], rows[4]
    tracking_errors(att, eta, nu, eta_d, eta_d_dot, e, e_dot)
    for i in range(6):
        s = e_dot[i] + gains.Lambda[i] * e[i]
        sign = np.sign(s)
        a[i] = eta_d_ddot[i] - gains.Lambda[i] * e_dot[i] - gains.k1[i] * np.sqrt(abs(s)) * sign - x[i]
        w_dot[i] = gains.k2[i] * sign
    ned_inverse_dynamics(model, att, nu, a, tau_c)
    return tau_c, w_dot


@njit
def _st_output_update(t, x, u, p):
    tau_c, w_dot = super_twisting_law(p.model, p.gains, x, u)
    return tau_c, euler_step(x, w_dot, p.dt, w_dot)           # over w_dot, which is this call's own


@njit
def _st_output(t, x, u, p):
    return _st_output_update(t, x, u, p)[0]


@njit
def _st_update(t, x, u, p):
    return _st_output_update(t, x, u, p)[1]


def super_twisting(vehicle_nominal, gains=None, dt=0, name="controller"):
    """The super-twisting controller (module docstring) as a block.

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The controller's model.
    gains : SuperTwistingGains, optional
        None: its default point for the vehicle (the vehicle file's
        ``[controller_gains]``, else the stated rule at ``bandwidth = 1``).
    dt : float, optional
        0: continuous; ``Ts``: sampled, ``w`` advanced by forward Euler once a sample.
    name : str, optional

    Returns
    -------
    Block
        Inputs ``eta, nu, eta_d, eta_d_dot, eta_d_ddot``; states ``w[0..5]`` (m/s^2, rad/s^2);
        output ``tau_c[0..5]`` (N, N m).
    """
    return tracking_controller(SUPER_TWISTING, vehicle_nominal, gains, dt, name,
                               law_terms=super_twisting_law,
                               kernels=(_st_output, _st_update, _st_output_update),
                               states=signal_labels("w", 6))


#: The controller's descriptor in the registry (:mod:`.registry`).
SUPER_TWISTING = Controller("super_twisting", super_twisting, SuperTwistingGains, SUPER_TWISTING_GAIN_SPACE,
                            super_twisting_gains_at,
                            summary="the super-twisting algorithm (Levant 1993)")
