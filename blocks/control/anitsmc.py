"""ANITSMC and APISM: adaptive non-singular integral terminal sliding mode control (eqs. 34-45,
Remarks 7-8), with the boundary-layer robust term of Section 5 and the errata of docs/paper.md.

One implementation serves both: APISM is ANITSMC with ``q1 = q2`` (exponent 1). Their
descriptors (:data:`ANITSMC`, :data:`APISM`) declare the gain space ``auvtrack tune`` searches:
scales of the scenario's :class:`~auvtrack.Gains` field by field (``K1``, ``K2``, ``K3``,
``sigma``, ``chi``), every scale 1 at the start (Table 1 on the paper's runs); ``K2`` is capped
at ``K1**2 / 4`` per axis, the condition of eqs. (64)-(66), so every point is a valid
:class:`~auvtrack.Gains`.
"""

from typing import NamedTuple

import numpy as np

from ...core.angles import angle_error
from ...core.block import Block, BlockKernel
from ...core.integrators import euler_step
from ...core.jit import kernel_array, mat_vec, njit, spectral_norm, vector_norm
from ...core.signals import check_finite, signal_labels
from ...plant.dynamics import Model, _model_forces
from ...plant.kinematics import _attitude, _J_dot_times, _J_inv_times, _J_times
from .descriptor import Controller
from .gain_space import scale_parameter
from .gains import GainArrays, Gains

__all__ = ["spow", "anitsmc", "apism", "ControlLaw", "controller_state0", "control_law",
           "ControllerParams", "velocity_error_series", "add_sliding_signals", "ANITSMC_GAIN_SPACE",
           "anitsmc_gains_at", "ANITSMC", "APISM"]


@njit
def _spow_of_root(x, root, num):
    # x^(num/den) from root = |x|^(1/den): an integer power, cheaper than pow (spow)
    mag = root**num
    if num % 2 == 0:
        return mag
    return np.sign(x) * mag


@njit
def _spow(x, num, den):
    # x^(num/den) for one real x (spow)
    return _spow_of_root(x, abs(x) ** (1.0 / den), num)


@njit
def _spow_each(x, num, den, out):
    for i in range(x.size):
        out[i] = _spow(x[i], num, den)
    return out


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
    x = np.asarray(x, dtype=float)
    return _spow_each(x.ravel(), int(num), int(den), np.empty(x.size)).reshape(x.shape)


@njit
def virtual_velocity(gains, eta, nu, eta_d, eta_d_dot, eta_d_ddot, z_eta):
    """``eta~``, the virtual velocity ``nu_c = J^-1 w`` (35) and its analytic time derivative.

    ``eta~ = eta - eta_d`` (34), its attitude entries wrapped to ``(-pi, pi]``
    (:func:`~auvtrack.core.angles.angle_error`, the same float where they are there already).

    ``w = eta_d_dot - K1 eta~ - K2 int eta~`` and, along ``eta_dot = J nu``,
    ``nu_c_dot = -J^-1 Jdot J^-1 w + J^-1 (eta_d_ddot - K1 (J nu - eta_d_dot) - K2 eta~)``
    (docs/paper.md, "Errata"; not in the paper).

    Parameters
    ----------
    gains : GainArrays
    eta, nu, eta_d, eta_d_dot, eta_d_ddot, z_eta : ndarray, shape (6,)

    Returns
    -------
    eta_tilde, nu_c, nu_c_dot : ndarray, shape (6,)
    """
    return _virtual_velocity(gains, _attitude(eta[3], eta[4], eta[5]), eta, nu, eta_d, eta_d_dot, eta_d_ddot,
                             z_eta, np.empty((5, 6)))


@njit
def _virtual_velocity(gains, att, eta, nu, eta_d, eta_d_dot, eta_d_ddot, z_eta, rows):
    # virtual_velocity, with the attitude's cosines and sines (_attitude) given by the caller, in
    # the caller's rows (5, 6): the results and two work rows
    e, nu_c, nu_c_dot, w, w_dot = rows[0], rows[1], rows[2], rows[3], rows[4]
    K1, K2 = gains.K1, gains.K2
    for i in range(6):
        e[i] = eta[i] - eta_d[i] if i < 3 else angle_error(eta[i], eta_d[i])      # eta~, its attitude wrapped
        w[i] = eta_d_dot[i] - K1[i] * e[i] - K2[i] * z_eta[i]
    _J_inv_times(att, w, nu_c)                                               # (35)
    _J_times(att, nu, w_dot)                                                 # eta_dot
    for i in range(6):
        w_dot[i] = eta_d_ddot[i] - K1[i] * (w_dot[i] - eta_d_dot[i]) - K2[i] * e[i]
    _J_dot_times(att, nu, nu_c, w)                                           # Jdot nu_c, over w
    for i in range(6):
        w_dot[i] -= w[i]
    _J_inv_times(att, w_dot, nu_c_dot)
    return e, nu_c, nu_c_dot


@njit
def velocity_error_series(gains, eta, nu, eta_d, eta_d_dot, z_eta):
    """``nu~ = nu - nu_c`` (36) at every sample of a logged run, ``nu_c`` from (35).

    Parameters
    ----------
    gains : GainArrays
    eta, nu, eta_d, eta_d_dot, z_eta : ndarray, shape (N, 6)
        One sample a row (the logged signals transposed, C-contiguous).

    Returns
    -------
    nu_tilde : ndarray, shape (N, 6)
    """
    N = eta.shape[0]
    out = np.empty((N, 6))
    w, nu_c = np.empty(6), np.empty(6)
    K1, K2 = gains.K1, gains.K2
    for k in range(N):                  # (35) as _virtual_velocity computes it, without its allocations
        for i in range(6):
            e = eta[k, i] - eta_d[k, i] if i < 3 else angle_error(eta[k, i], eta_d[k, i])
            w[i] = eta_d_dot[k, i] - K1[i] * e - K2[i] * z_eta[k, i]
        _J_inv_times(_attitude(eta[k, 3], eta[k, 4], eta[k, 5]), w, nu_c)
        for i in range(6):
            out[k, i] = nu[k, i] - nu_c[i]
    return out


#: The law's work array: 14 rows of 6 (the terms, and _virtual_velocity's), A (6 x 6), xc_dot (15).
_LAW_WORK = 14 * 6 + 36 + 15


@njit(inline="loops")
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

    Notes
    -----
    The vectors returned are views of the one array the call allocates (an allocation costs
    more than this arithmetic when compiled); each call returns new ones.
    """
    q1, q2, K3 = gains.q1, gains.q2, gains.K3
    z_nu, lam = xc[6:12], xc[12:15]
    att = _attitude(eta[3], eta[4], eta[5])       # shared by every term that depends on the pose
    work = np.empty(_LAW_WORK)             # every vector and matrix of the law: one allocation
    rows, A, xc_dot = work[:84].reshape((14, 6)), work[84:120].reshape((6, 6)), work[120:]
    e, nu_c, nu_c_dot = _virtual_velocity(gains, att, eta, nu, eta_d, eta_d_dot, eta_d_ddot, xc[:6],
                                          rows[:5])                                       # (35)
    nt, s, Psi, tau0, tau1, tau2, tau_c = rows[5], rows[6], rows[7], rows[8], rows[9], rows[10], rows[11]
    nt_power, forces = rows[12], rows[13]  # nu~^(2 - q1/q2) / K3 (40), C nu + D nu + g (39)
    moving = False
    M_inv = model.M_inv
    for i in range(6):
        nt[i] = nu[i] - nu_c[i]                                              # (36)
        moving = moving or nt[i] != 0.0
        root = abs(nt[i]) ** (1.0 / q2)                                      # one pow for the three powers
        s[i] = z_nu[i] + K3[i] * _spow_of_root(nt[i], root, q1)              # (37)
        nt_power[i] = _spow_of_root(nt[i], root, 2 * q2 - q1) / K3[i]
        a_i = K3[i] * _spow_of_root(nt[i], root, q1 - q2)   # A = K3 diag(nu~^(q1/q2-1)) M^-1 (41)
        for j in range(6):
            A[i, j] = a_i * M_inv[i, j]

    mat_vec(model.M, nu_c_dot, tau0)
    _model_forces(model, att, nu, forces)
    for i in range(6):
        tau0[i] += forces[i]                                                 # (39)
    mat_vec(model.M, nt_power, tau1)
    for i in range(6):
        tau1[i] *= -(q2 / q1)                                                # (40)

    A_norm = spectral_norm(A)
    s_norm, nu_norm = vector_norm(s), vector_norm(nu)
    powers = (1.0, nu_norm, nu_norm**2)
    Omega = s_norm * A_norm * (lam[0] * powers[0] + lam[1] * powers[1] + lam[2] * powers[2])  # (42)
    for j in range(6):
        acc = 0.0
        for i in range(6):
            acc += s[i] * A[i, j]
        Psi[j] = acc                                                         # s^T A
    Psi_norm = vector_norm(Psi)
    if not moving:
        gain = 0.0                                                           # nu~ = 0: tau2 = 0
    elif Psi_norm >= gains.sigma:
        gain = Omega / Psi_norm**2                                           # (67), erratum: sign
    else:
        gain = Omega / gains.sigma**2                                        # boundary layer (Section 5)
    for i in range(6):
        tau2[i] = -Psi[i] * gain
        tau_c[i] = tau0[i] + tau1[i] + tau2[i]                               # (38)

    xc_dot[:6] = e
    xc_dot[6:12] = nt
    for m in range(3):                                                       # (43)-(45)
        lam_dot = gains.chi[m] * (q1 / q2) * s_norm * A_norm * powers[m]
        if gains.deadzone > 0.0 and s_norm < gains.deadzone:
            lam_dot = 0.0
        if gains.leakage > 0.0:
            lam_dot = lam_dot - gains.leakage * (lam[m] - gains.lam0[m])
        xc_dot[12 + m] = lam_dot
    return tau_c, xc_dot, s, nt, nu_c, Psi, tau0, tau1, tau2


@njit
def _control_rates(model, gains, xc, u):
    # the compiled loop's view: u = [eta, nu, eta_d, eta_d_dot, eta_d_ddot]; only what it needs
    out = control_law(model, gains, xc, u[0:6], u[6:12], u[12:18], u[18:24], u[24:30])
    return out[0], out[1]


CONTROL_TERMS = ("tau_c", "xc_dot", "s", "nu_tilde", "nu_c", "Psi", "tau0", "tau1", "tau2")
_TERM_SIZES = (6, 15, 6, 6, 6, 6, 6, 6, 6)
_TERM_STARTS = tuple(sum(_TERM_SIZES[:k]) for k in range(len(_TERM_SIZES) + 1))   # and the end, 63
_TERM_SLICES = {name: slice(_TERM_STARTS[k], _TERM_STARTS[k + 1]) for k, name in enumerate(CONTROL_TERMS)}
_TAU_C, _XC_DOT = _TERM_SLICES["tau_c"], _TERM_SLICES["xc_dot"]


@njit
def _control_terms(model, gains, xc, u):
    # Python's view, for the blocks and ControlLaw.evaluate: every result of control_law in one
    # vector (CONTROL_TERMS in order), so that one array crosses into Python rather than nine,
    # and the law is compiled once for every Python caller (a cold compile is about 9 s)
    terms = control_law(model, gains, xc, u[0:6], u[6:12], u[12:18], u[18:24], u[24:30])
    out = np.empty(_TERM_STARTS[-1])
    for k in range(len(_TERM_SIZES)):
        out[_TERM_STARTS[k]:_TERM_STARTS[k + 1]] = terms[k]
    return out


class ControllerParams(NamedTuple):
    """The sampled controller's kernel constants."""

    model: Model           # the controller's nominal model
    gains: GainArrays
    dt: float              # sample time (s)


@njit
def _controller_output_update(t, x, u, p):
    # the one sampled step: tau_c now, and the states over the sample by forward Euler
    tau_c, xc_dot = _control_rates(p.model, p.gains, x, u)
    return tau_c, euler_step(x, xc_dot, p.dt, xc_dot)       # over xc_dot, which is this call's own


@njit
def _controller_output(t, x, u, p):
    return _controller_output_update(t, x, u, p)[0]


@njit
def _controller_update(t, x, u, p):
    return _controller_output_update(t, x, u, p)[1]


class ControlLaw:
    """The control law of eqs. (35)-(45) for one nominal vehicle and one set of gains.

    Pure functions of the controller state ``xc = [z_eta (6), z_nu (6), lam (3)]`` and the
    inputs, all through ``control_law``; the blocks of :func:`anitsmc` call the same.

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
        return virtual_velocity(self.arrays, *(kernel_array(a) for a in (eta, z, eta_d, eta_d_dot, z,
                                                                                   z_eta)))[1]

    def virtual_velocity(self, eta, nu, eta_d, eta_d_dot, eta_d_ddot, z_eta):
        """``eta~``, ``nu_c`` (35) and ``nu_c_dot``: :func:`virtual_velocity`."""
        return virtual_velocity(self.arrays, *(kernel_array(a) for a in (eta, nu, eta_d, eta_d_dot,
                                                                                   eta_d_ddot, z_eta)))

    def evaluate(self, xc, eta, nu, eta_d, eta_d_dot, eta_d_ddot):
        """Control force, controller-state derivative and the intermediate terms.

        Returns
        -------
        tau_c : ndarray, shape (6,)
        xc_dot : ndarray, shape (15,)
        info : dict
            ``s``, ``nu_tilde``, ``nu_c``, ``Psi``, ``tau0``, ``tau1``, ``tau2``.

        Notes
        -----
        The same terms as ``control_law``, the compiled entry point the blocks call.
        """
        u = np.concatenate([np.asarray(a, dtype=float) for a in (eta, nu, eta_d, eta_d_dot, eta_d_ddot)])
        out = _control_terms(self.model, self.arrays, kernel_array(xc), u)
        terms = {name: out[index] for name, index in _TERM_SLICES.items()}
        return terms.pop("tau_c"), terms.pop("xc_dot"), terms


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


def anitsmc(vehicle_nominal, gains=None, dt=0, name="controller", zero_s=False):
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
    zero_s : bool, optional
        How :meth:`~auvtrack.core.Block.initial_state` starts the block: False (the paper),
        ``z_nu(0) = 0``; True, on the manifold, ``s(0) = 0`` (:func:`controller_state0`).

    Returns
    -------
    Block
        Inputs ``eta, nu, eta_d, eta_d_dot, eta_d_ddot`` (6 each); states ``z_eta[0..5]``
        (integral of ``eta~``), ``z_nu[0..5]`` (integral of ``nu~``), ``lam[0..2]``; output
        ``tau_c[0..5]`` (N, N m); feedthrough. Its ``parameters``: ``vehicle``, ``gains``,
        ``law`` (the :class:`ControlLaw`), ``zero_s``.
    """
    gains = Gains() if gains is None else gains
    if not isinstance(gains, Gains):
        raise ValueError(f"gains must be an auvtrack Gains (got {type(gains).__name__})")
    if dt < 0 or not np.isfinite(dt):
        raise ValueError(f"dt must be 0 (continuous) or a positive sample time (got {dt!r})")
    law = ControlLaw(vehicle_nominal, gains)
    params = ControllerParams(law.model, law.arrays, float(dt))
    last = {"key": None, "value": None}

    def evaluate(x, u):
        # a cache of the last (x, u), not memory: the output and the update of one step see the
        # same (x, u), so the law is evaluated once; its value depends on (x, u) alone
        key = (x.tobytes(), u.tobytes())
        if key != last["key"]:
            check_finite(name, "input [eta, nu, eta_d, eta_d_dot, eta_d_ddot]", u)
            # the law once, for both timebases; sampled, the next state as
            # _controller_output_update computes it
            out = _control_terms(params.model, params.gains, kernel_array(x), kernel_array(u))
            tau_c, xc_dot = out[_TAU_C], out[_XC_DOT]
            last["value"] = (tau_c, euler_step(x, xc_dot, params.dt)) if dt else (tau_c, xc_dot)
            last["key"] = key
        return last["value"]

    def output(t, x, u, _):
        return evaluate(x, u)[0]

    def update(t, x, u, _):
        return evaluate(x, u)[1]           # continuous: xc_dot; sampled: the next state

    def initial_state(vehicle_state, reference):
        if vehicle_state is None:
            return np.concatenate((np.zeros(12), gains.lam0))
        vehicle_state = np.asarray(vehicle_state, dtype=float)
        if zero_s and reference is None:
            raise ValueError(f"block '{name}': zero_s needs the reference at t = 0 (eta_d, eta_d_dot)")
        r = (None, None) if reference is None else reference
        return controller_state0(law, vehicle_state[:6], vehicle_state[6:], r[0], r[1], zero_s=zero_s)

    kernel = BlockKernel(_controller_output, _controller_update, params, _controller_output_update) if dt else None
    return Block(update, output, inputs=_INPUTS, outputs=signal_labels("tau_c", 6), states=_STATES, dt=dt,
                 name=name, direct_feedthrough=True, kernel=kernel, initial_state=initial_state,
                 parameters={"vehicle": vehicle_nominal, "gains": gains, "law": law, "zero_s": zero_s})


def apism(vehicle_nominal, gains=None, dt=0, name="controller", zero_s=False):
    """APISM (Remark 8, eqs. 77-78): :func:`anitsmc` with ``q1 = q2 = 1``.

    ``gains`` (default Table 1) keeps its other entries; its ``q1``, ``q2`` are replaced.

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The controller's model of the vehicle (the paper: the vehicle scaled by 0.8).
    gains : Gains, optional
        Table 1's gains by default; ``q1`` and ``q2`` are set to 1.
    dt : float, optional
        Sample time (s); 0 for the continuous controller.
    name : str, optional
        The block's name.
    zero_s : bool, optional
        Start on the sliding surface, ``s(0) = 0`` (not the paper's set-up).
    """
    gains = Gains() if gains is None else gains
    return anitsmc(vehicle_nominal, gains.replace(q1=1, q2=1), dt=dt, name=name, zero_s=zero_s)


def add_sliding_signals(sig, law, surface=True):
    """Add ``nu_tilde`` (36) and ``s`` (37) to a run's logged signals, from ``eta``, ``nu``,
    ``eta_d``, ``eta_d_dot``, ``z_eta`` and ``z_nu`` and the run's :class:`ControlLaw`;
    ``surface=False``: ``nu_tilde`` only (what the metrics read).

    Parameters
    ----------
    sig : dict of str -> ndarray, shape (k, N)
        The run's signals; written.
    law : ControlLaw
    surface : bool, optional
    """
    samples = [np.ascontiguousarray(np.asarray(sig[k], dtype=float).T) for k in ("eta", "nu", "eta_d", "eta_d_dot",
                                                                                 "z_eta")]
    nt = velocity_error_series(law.arrays, *samples).T
    sig["nu_tilde"] = nt
    if surface:
        sig["s"] = sig["z_nu"] + law.K3[:, None] * spow(nt, law.gains.q1, law.gains.q2)


#: The gain space ``auvtrack tune`` searches for ANITSMC and APISM: scales of the scenario's gains.
ANITSMC_GAIN_SPACE = (
    scale_parameter("K1_scale", "multiplies K1 (35)", 0.3, 10.0),
    scale_parameter("K2_scale", "multiplies K2 (35), capped at K1^2/4", 0.01, 30.0),
    scale_parameter("K3_scale", "multiplies K3 (37)", 0.02, 5.0),
    scale_parameter("sigma_scale", "multiplies the boundary layer sigma of tau2", 0.02, 10.0),
    scale_parameter("chi_scale", "multiplies the adaptation rates chi (43)-(45)", 0.005, 20.0),
)


def anitsmc_gains_at(vehicle_nominal, point, base_gains=None):
    """The gains at a point of :data:`ANITSMC_GAIN_SPACE`: ``base_gains`` scaled field by field.

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The controller's model (not used: the scales apply to published gains).
    point : dict
        A complete point of the space (``{K1_scale: ..., ...}``).
    base_gains : Gains, optional
        The gains at the start (the scenario's); default Table 1.

    Returns
    -------
    Gains
        ``K2`` capped at ``K1**2 / 4`` per axis (eqs. 64-66).
    """
    g = Gains() if base_gains is None else base_gains
    K1 = np.asarray(g.K1) * point["K1_scale"]
    K2 = np.minimum(np.asarray(g.K2) * point["K2_scale"], K1**2 / 4.0)
    return g.replace(K1=K1, K2=K2, K3=np.asarray(g.K3) * point["K3_scale"], sigma=float(g.sigma) * point["sigma_scale"],
                     chi=np.asarray(g.chi) * point["chi_scale"])


def _start_on_vehicle(block, vehicle_state, reference):
    # a scenario that starts the controller on the vehicle: z = 0, lam = lam0 (controller_state0)
    return controller_state0(block.parameters["law"], vehicle_state[:6], vehicle_state[6:], reference[0],
                             reference[1])


def _record(block, states, sig, full):
    # the states by name, nu~ (36) and s (37); the run's sliding options
    sig["z_eta"], sig["z_nu"], sig["lam"] = states[:6], states[6:12], states[12:15]
    law = block.parameters["law"]
    add_sliding_signals(sig, law, surface=full)
    return {"zero_s": block.parameters["zero_s"], "leakage": law.gains.leakage, "deadzone": law.gains.deadzone,
            "sigma": law.gains.sigma}


def _descriptor(name, factory, summary):
    return Controller(name, factory, Gains, ANITSMC_GAIN_SPACE, anitsmc_gains_at, options=("zero_s",),
                      published=True, start_state=_start_on_vehicle, record=_record, summary=summary)


#: ANITSMC's descriptor in the registry (:mod:`.registry`).
ANITSMC = _descriptor("anitsmc", anitsmc, "the seed paper's adaptive non-singular integral terminal SMC (eqs. 34-45)")
#: APISM's descriptor in the registry (:mod:`.registry`).
APISM = _descriptor("apism", apism, "the seed paper's reduced form, ANITSMC with q1 = q2 (Remark 8)")
