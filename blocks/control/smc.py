"""Sliding mode control with a boundary layer, on the NED tracking error.

Slotine and Li, *Applied Nonlinear Control*, 1991, ch. 7 (the sliding surface of
section 7.1, eq. 7.3 with ``n = 2``; the boundary layer of section 7.2, eq. 7.15), applied
through the NED-frame inverse dynamics (Fossen 2021, ch. 16):

- ``s = e_dot + Lambda e``;
- ``a = eta_d_ddot - Lambda e_dot - K sat(s / phi)``, elementwise, ``sat`` clipping to [-1, 1];
- ``tau_c = M J^-1 (a - Jdot nu) + C(nu) nu + D(nu) nu + g(eta)``.

Gains are per-axis 6-vectors: ``Lambda`` (1/s), ``K`` (m/s^2, rad/s^2), ``phi`` (m/s, rad/s).
The controller has no states.
"""

from typing import NamedTuple

import numpy as np

from ...core.jit import njit
from ...plant.kinematics import _attitude
from .descriptor import Controller
from .gain_space import BANDWIDTH, rule_gains_at, scale_parameter
from .tracking import (
    check_gain_vectors,
    ned_inverse_dynamics,
    tracking_controller,
    tracking_errors,
)

__all__ = ["SMC", "SMCGains", "smc", "smc_law", "default_smc_gains", "SMC_GAIN_SPACE", "smc_gains_at"]


class SMCGains(NamedTuple):
    """The sliding-mode gains, each a float 6-vector (one entry per axis)."""

    Lambda: np.ndarray   #: the surface's slope (1/s)
    K: np.ndarray        #: the switching gain (m/s^2, rad/s^2)
    phi: np.ndarray      #: the boundary layer's half-width (m/s, rad/s)

    @classmethod
    def of(cls, Lambda, K, phi):
        """Checked gains: scalars (every axis) or 6-vectors, finite and positive."""
        return cls(**check_gain_vectors("smc", Lambda=Lambda, K=K, phi=phi))


def default_smc_gains(vehicle_nominal, bandwidth=1.0):
    """``Lambda = w``, ``K = 1`` (m/s^2, rad/s^2), ``phi = 0.2`` (m/s, rad/s).

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The controller's model (unused: the gains are accelerations).
    bandwidth : float, optional
        ``w`` (rad/s).

    Returns
    -------
    SMCGains
    """
    return SMCGains.of(Lambda=float(bandwidth), K=1.0, phi=0.2)


#: The gains ``auvtrack tune`` searches: the rule's bandwidth and scales of its gain vectors.
SMC_GAIN_SPACE = (
    BANDWIDTH,
    scale_parameter("K_scale", "multiplies K = 1 m/s^2 (rad/s^2)", 0.1, 30.0),
    scale_parameter("phi_scale", "multiplies phi = 0.2 m/s (rad/s)", 0.02, 10.0),
)


def smc_gains_at(vehicle_nominal, point, base_gains=None):
    """The gains at a point of :data:`SMC_GAIN_SPACE`:
    ``default_smc_gains`` at its ``bandwidth``, with ``K`` and ``phi`` times their scales.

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
    SMCGains

    Raises
    ------
    ValueError
        Naming the parameter, for a point outside the space.
    """
    return rule_gains_at("smc", SMC_GAIN_SPACE, default_smc_gains, {"K_scale": "K", "phi_scale": "phi"},
                         vehicle_nominal, point)


@njit
def smc_law(model, gains, x, u):
    """``tau_c`` of the boundary-layer SMC (module docstring); it has no states.

    Returns
    -------
    tau_c : ndarray, shape (6,)
        (N, N m).
    x_dot : ndarray, shape (0,)
    """
    eta, nu, eta_d, eta_d_dot, eta_d_ddot = u[0:6], u[6:12], u[12:18], u[18:24], u[24:30]
    att = _attitude(eta[3], eta[4], eta[5])
    rows = np.empty((4, 6))
    e, e_dot, a, tau_c = rows[0], rows[1], rows[2], rows[3]
    tracking_errors(att, eta, nu, eta_d, eta_d_dot, e, e_dot)
    for i in range(6):
        s = e_dot[i] + gains.Lambda[i] * e[i]
        a[i] = eta_d_ddot[i] - gains.Lambda[i] * e_dot[i] - gains.K[i] * min(1.0, max(-1.0, s / gains.phi[i]))
    ned_inverse_dynamics(model, att, nu, a, tau_c)
    return tau_c, np.empty(0)


@njit
def _smc_output(t, x, u, p):
    return smc_law(p.model, p.gains, x, u)[0]


def smc(vehicle_nominal, gains=None, dt=0, name="controller"):
    """The boundary-layer sliding mode controller (module docstring) as a block.

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The controller's model.
    gains : SMCGains, optional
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
    return tracking_controller(SMC, vehicle_nominal, gains, dt, name,
                               law_terms=smc_law,
                               kernels=(_smc_output, None, None))


#: The controller's descriptor in the registry (:mod:`.registry`).
SMC = Controller("smc", smc, SMCGains, SMC_GAIN_SPACE, smc_gains_at,
                 summary="sliding mode control with a boundary layer (Slotine and Li 1991, ch. 7)")
