"""ANITSMC and APISM: adaptive non-singular integral terminal sliding mode control (eqs. 34-45,
Remarks 7-8), with the boundary-layer robust term of Section 5 and the errata of PAPER-SPEC.md.

One implementation serves both: APISM is ANITSMC with ``q1 = q2`` (exponent 1).
"""

import control as ct
import numpy as np

from ..plant import J, J_dot, J_inv, coriolis_force, damping, restoring, signal_labels, check_finite
from ..plant.jit import BlockKernel, mat_vec, njit, spectral_norm
from .gains import Gains

__all__ = ["spow", "anitsmc", "apism", "ControlLaw", "CONTROLLERS", "controller_state0", "control_law"]


@njit
def _spow(x, num, den):
    mag = np.abs(x) ** (num / den)
    if num % 2 == 0:
        return mag
    return np.sign(x) * mag


def spow(x, num, den):
    """Real fractional power ``x^(num/den)`` for odd ``den`` (Section 2.1, Remark 1).

    The real ``den``-th root raised to ``num``: ``sign(x) |x|^(num/den)`` for odd ``num``,
    ``|x|^(num/den)`` (never negative) for even ``num``. ``num = 0`` gives 1.

    Parameters
    ----------
    x : array_like
    num : int
    den : int
        Positive odd integer.

    Returns
    -------
    ndarray
    """
    if den <= 0 or den % 2 == 0:
        raise ValueError(f"spow: den must be a positive odd integer (got {den})")
    return _spow(np.asarray(x, dtype=float), int(num), int(den))


@njit
def virtual_velocity(gains, eta, nu, eta_d, eta_d_dot, eta_d_ddot, z_eta):
    """``eta~``, the virtual velocity ``nu_c = J^-1 w`` (35) and its analytic time derivative.

    ``w = eta_d_dot - K1 eta~ - K2 int eta~`` and, along ``eta_dot = J nu``,
    ``nu_c_dot = -J^-1 Jdot J^-1 w + J^-1 (eta_d_ddot - K1 (J nu - eta_d_dot) - K2 eta~)``
    (PAPER-SPEC.md; not in the paper).

    Parameters
    ----------
    gains : GainArrays
    eta, nu, eta_d, eta_d_dot, eta_d_ddot, z_eta : ndarray, shape (6,)

    Returns
    -------
    eta_tilde, nu_c, nu_c_dot : ndarray, shape (6,)
    """
    e = eta - eta_d
    Ji = J_inv(eta)
    w = eta_d_dot - gains.K1 * e - gains.K2 * z_eta
    w_dot = eta_d_ddot - gains.K1 * (mat_vec(J(eta), nu) - eta_d_dot) - gains.K2 * e
    nu_c = mat_vec(Ji, w)
    return e, nu_c, mat_vec(Ji, w_dot - mat_vec(J_dot(eta, nu), nu_c))


@njit
def control_law(model, gains, xc, eta, nu, eta_d, eta_d_dot, eta_d_ddot):
    """The control law of eqs. (35)-(45): control force and controller-state derivative.

    Parameters
    ----------
    model : Model
        The controller's nominal model ``M^, C^, D^, g^`` (``vehicle_nominal.model``).
    gains : GainArrays
        ``Gains(...).arrays``.
    xc : ndarray, shape (15,)
        ``[z_eta, z_nu, lam]``.
    eta, nu : ndarray, shape (6,)
        Measured (or estimated) pose and body velocity.
    eta_d, eta_d_dot, eta_d_ddot : ndarray, shape (6,)
        Reference and its derivatives.

    Returns
    -------
    tau_c : ndarray, shape (6,)
        ``tau0 + tau1 + tau2`` (38) (N, N m).
    xc_dot : ndarray, shape (15,)
        ``[eta~, nu~, lam_dot]`` (43-45).
    s, nu_tilde, nu_c, Psi, tau0, tau1, tau2 : ndarray, shape (6,)
        The intermediate terms, for analysis.
    """
    q1, q2 = gains.q1, gains.q2
    z_nu, lam = xc[6:12], xc[12:15]
    e, nu_c, nu_c_dot = virtual_velocity(gains, eta, nu, eta_d, eta_d_dot, eta_d_ddot, xc[:6])  # (35)
    nt = nu - nu_c                                                          # (36)
    s = z_nu + gains.K3 * _spow(nt, q1, q2)                                 # (37)

    M = model.M
    tau0 = (mat_vec(M, nu_c_dot) + coriolis_force(M, nu)                     # (39)
            + damping(nu, model.D_lin, model.D_quad) * nu
            + restoring(eta, model.weight, model.buoyancy, model.r_G, model.r_B))
    tau1 = -(q2 / q1) * mat_vec(M, _spow(nt, 2 * q2 - q1, q2) / gains.K3)  # (40)

    A = (gains.K3 * _spow(nt, q1 - q2, q2)).reshape((6, 1)) * model.M_inv  # K3 diag(nu~^(q1/q2-1)) M^-1
    A_norm = spectral_norm(A)
    s_norm = np.linalg.norm(s)
    nu_norm = np.linalg.norm(nu)
    powers = np.array((1.0, nu_norm, nu_norm**2))
    Omega = s_norm * A_norm * np.sum(lam * powers)                          # (42)
    Psi = mat_vec(A.T, s)                                                   # s^T A
    Psi_norm = np.linalg.norm(Psi)
    if not np.any(nt):
        tau2 = np.zeros(6)                                                  # nu~ = 0
    elif Psi_norm >= gains.sigma:
        tau2 = -Psi * (Omega / Psi_norm**2)                                 # (67), erratum: sign
    else:
        tau2 = -Psi * (Omega / gains.sigma**2)

    lam_dot = gains.chi * (q1 / q2) * s_norm * A_norm * powers              # (43)-(45)
    if gains.deadzone > 0.0 and s_norm < gains.deadzone:
        lam_dot = np.zeros(3)
    if gains.leakage > 0.0:
        lam_dot = lam_dot - gains.leakage * (lam - gains.lam0)
    xc_dot = np.concatenate((e, nt, lam_dot))
    return tau0 + tau1 + tau2, xc_dot, s, nt, nu_c, Psi, tau0, tau1, tau2


@njit
def _control_rates(model, gains, xc, u):
    # the block's view: u = [eta, nu, eta_d, eta_d_dot, eta_d_ddot]; only what the loop needs
    out = control_law(model, gains, xc, u[0:6], u[6:12], u[12:18], u[18:24], u[24:30])
    return out[0], out[1]


@njit
def _controller_output(t, x, u, p):
    return _control_rates(p[0], p[1], x, u)[0]


@njit
def _controller_update(t, x, u, p):
    return x + p[2] * _control_rates(p[0], p[1], x, u)[1]      # forward Euler over the sample


@njit
def _controller_output_update(t, x, u, p):
    tau_c, xc_dot = _control_rates(p[0], p[1], x, u)
    return tau_c, x + p[2] * xc_dot


class ControlLaw:
    """The control law of eqs. (35)-(45) for one nominal vehicle and one set of gains.

    Pure functions of the controller state ``xc = [z_eta (6), z_nu (6), lam (3)]`` and the
    inputs, all through :func:`control_law`; the blocks of :func:`anitsmc` call the same.

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The controller's model ``M^, C^, D^, g^`` (Section 5: the vehicle scaled by 0.8).
    gains : Gains
    """

    def __init__(self, vehicle_nominal, gains):
        self.vehicle = vehicle_nominal
        self.gains = gains
        self.model = vehicle_nominal.model
        self.arrays = gains.arrays
        self.K1, self.K2, self.K3 = gains.K1, gains.K2, gains.K3
        self.M = vehicle_nominal.M

    def nu_c(self, eta, eta_d, eta_d_dot, z_eta):
        """Virtual velocity ``nu_c = J^-1 (eta_d_dot - K1 eta~ - K2 int eta~)`` (35)."""
        z = np.zeros(6)
        return virtual_velocity(self.arrays, *(np.asarray(a, dtype=float) for a in (eta, z, eta_d, eta_d_dot, z,
                                                                                   z_eta)))[1]

    def virtual_velocity(self, eta, nu, eta_d, eta_d_dot, eta_d_ddot, z_eta):
        """``eta~``, ``nu_c`` (35) and ``nu_c_dot``: :func:`virtual_velocity`."""
        return virtual_velocity(self.arrays, *(np.asarray(a, dtype=float) for a in (eta, nu, eta_d, eta_d_dot,
                                                                                   eta_d_ddot, z_eta)))

    def evaluate(self, xc, eta, nu, eta_d, eta_d_dot, eta_d_ddot):
        """Control force, controller-state derivative and the intermediate terms.

        Returns
        -------
        tau_c : ndarray, shape (6,)
        xc_dot : ndarray, shape (15,)
        info : dict
            ``s``, ``nu_tilde``, ``nu_c``, ``Psi``, ``tau0``, ``tau1``, ``tau2``.

        See Also
        --------
        control_law
        """
        args = (np.asarray(a, dtype=float) for a in (xc, eta, nu, eta_d, eta_d_dot, eta_d_ddot))
        tau, xc_dot, *terms = control_law(self.model, self.arrays, *args)
        return tau, xc_dot, dict(zip(("s", "nu_tilde", "nu_c", "Psi", "tau0", "tau1", "tau2"), terms))


def controller_state0(law, eta0, nu0, eta_d0, eta_d_dot0, zero_s=False):
    """Initial controller state ``[z_eta, z_nu, lam]``.

    ``z_eta = 0``, ``lam = lam0``; ``z_nu = 0`` (the paper: ``s(0) = K3 nu~(0)^(q1/q2)``) or,
    with ``zero_s``, ``z_nu = -K3 nu~(0)^(q1/q2)`` so that the vehicle starts on the manifold,
    ``s(0) = 0`` (no reaching phase).

    Parameters
    ----------
    law : ControlLaw
    eta0, nu0 : array_like, shape (6,)
        Initial vehicle state.
    eta_d0, eta_d_dot0 : array_like, shape (6,)
        Reference at ``t = 0``.
    zero_s : bool

    Returns
    -------
    ndarray, shape (15,)
    """
    z_eta = np.zeros(6)
    z_nu = np.zeros(6)
    if zero_s:
        nt = np.asarray(nu0, float) - law.nu_c(np.asarray(eta0, float), np.asarray(eta_d0, float),
                                               np.asarray(eta_d_dot0, float), z_eta)
        z_nu = -law.K3 * spow(nt, law.gains.q1, law.gains.q2)
    return np.concatenate((z_eta, z_nu, law.gains.lam0))


_INPUTS = (signal_labels("eta", 6) + signal_labels("nu", 6) + signal_labels("eta_d", 6)
           + signal_labels("eta_d_dot", 6) + signal_labels("eta_d_ddot", 6))
_STATES = signal_labels("z_eta", 6) + signal_labels("z_nu", 6) + signal_labels("lam", 3)


def anitsmc(vehicle_nominal, gains=None, dt=0, name="controller"):
    """ANITSMC (eqs. 34-45) as a block.

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The controller's model (Section 5: ``vehicle.scaled(0.8)``).
    gains : Gains, optional
        None: Table 1.
    dt : float, optional
        0: continuous states. ``Ts``: a digital controller whose states are integrated once
        per sample (forward Euler) and whose output is held over the sample.
    name : str, optional

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``eta, nu, eta_d, eta_d_dot, eta_d_ddot`` (6 each); states ``z_eta[0..5]``
        (integral of ``eta~``), ``z_nu[0..5]`` (integral of ``nu~``), ``lam[0..2]``; output
        ``tau_c[0..5]`` (N, N m). The :class:`ControlLaw` is the block's ``law`` attribute.
    """
    gains = Gains() if gains is None else gains
    if not isinstance(gains, Gains):
        raise ValueError(f"gains must be an auvtrack Gains (got {type(gains).__name__})")
    if dt < 0 or not np.isfinite(dt):
        raise ValueError(f"dt must be 0 (continuous) or a positive sample time (got {dt!r})")
    law = ControlLaw(vehicle_nominal, gains)

    last = {"key": None, "value": None}
    model, arrays = law.model, law.arrays

    def evaluate(x, u):
        # The output and the update of one step see the same (x, u): evaluate the law once.
        key = (x.tobytes(), u.tobytes())
        if key != last["key"]:
            check_finite(name, "input [eta, nu, eta_d, eta_d_dot, eta_d_ddot]", u)
            last["value"] = _control_rates(model, arrays, x, u)
            last["key"] = key
        return last["value"]

    def output(t, x, u, params):
        return evaluate(x, u)[0]

    if dt == 0:
        def update(t, x, u, params):
            return evaluate(x, u)[1]
    else:
        def update(t, x, u, params):
            return x + dt * evaluate(x, u)[1]      # as _controller_update

    sys = ct.nlsys(update, output, inputs=_INPUTS, outputs=signal_labels("tau_c", 6),
                   states=_STATES, dt=dt, name=name)
    sys.law = law
    sys.direct_feedthrough = True
    if dt:
        sys.kernel = BlockKernel(_controller_output, _controller_update, (model, arrays, float(dt)),
                                 _controller_output_update)
    return sys


def apism(vehicle_nominal, gains=None, dt=0, name="controller"):
    """APISM (Remark 8, eqs. 77-78): :func:`anitsmc` with ``q1 = q2 = 1``.

    ``gains`` (default Table 1) keeps its other entries; its ``q1``, ``q2`` are replaced.
    """
    gains = Gains() if gains is None else gains
    return anitsmc(vehicle_nominal, gains.replace(q1=1, q2=1), dt=dt, name=name)


#: Controllers by name.
CONTROLLERS = {"anitsmc": anitsmc, "apism": apism}
