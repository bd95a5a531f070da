"""A DVL-aided inertial navigation filter: strapdown mechanisation driven by an IMU, and the
error-state Kalman filter that corrects it (Fossen, *Handbook of Marine Craft Hydrodynamics and
Motion Control*, 2nd ed., ch. 14: the error-state filter of his MSS toolbox; Sola, "Quaternion
kinematics for the error-state Kalman filter", 2017, for the conventions below).

Navigation frame NED on a flat, non-rotating earth (an AUV's local navigation: the earth's rate,
7.3e-5 rad/s, is below a MEMS gyro's bias instability and is left out), gravity ``g_n = [0, 0, g]``.

Nominal state ``[p (3, m, NED), v (3, m/s, NED), q (4, body to NED), b_a (3, m/s^2), b_g (3, rad/s)]``;
error state ``dx = [dp, dv, dtheta, db_a, db_g]`` (15), the attitude error in the body frame,
``R_true = R(q) (I + [dtheta]x)``. The IMU measures the specific force ``f = R^T (a - g_n)`` and the
angular rate, each plus its bias and white noise; the biases are first-order Gauss-Markov.

What is filterpy's and what is written here: the covariance prediction and the measurement
update are filterpy's ``KalmanFilter`` (its update is the Joseph form, so ``P`` stays symmetric
positive definite with a gated, possibly suboptimal gain); the mechanisation, the error
dynamics' Jacobian, the measurement models and the injection of the error into the nominal
state are an error-state filter's own and have no filterpy counterpart (compiled functions in
:mod:`.strapdown` and :mod:`.aiding`, which the block's kernel, :mod:`.ins_kernel`, calls too;
the kernel takes filterpy's part from :mod:`.kalman`, and is checked against this filter).
"""

import dataclasses
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.stats import chi2

from ...core.angles import unwrap_angle
from ...core.block import Block, BlockKernel
from ...core.jit import kernel_array, njit
from ...core.signals import signal_labels
from ...plant.kinematics import skew
from ...plant.quaternion import euler_from_quaternion, quaternion_from_euler, quaternion_rotation
from .aiding import attitude_model, depth_model, dvl_model, position_fix_model
from .imu import GRAVITY, TACTICAL_MEMS
from .ins_kernel import InsParams, ins_kernel_output, ins_kernel_update
from .ins_layout import (
    ACCEL_BIAS,
    AIDINGS,
    COVARIANCE,
    ERROR_ACCEL_BIAS,
    ERROR_ATTITUDE,
    ERROR_GYRO_BIAS,
    ERROR_POSITION,
    ERROR_VELOCITY,
    GYRO_BIAS,
    HEADING,
    N_ERROR,
    N_STATES,
    NIS,
    POSITION,
    QUATERNION,
    RATE,
    REFUSED,
    VELOCITY,
)
from .sensors import DEFAULT_SUITE, validate_suite
from .strapdown import (
    error_dynamics,
    quaternion_multiply,
    rotation_vector_between_one,
    rotation_vector_quaternion,
    strapdown_step,
)

__all__ = ["InsState", "mechanise", "error_transition", "InertialFilter", "ins_estimator", "ins_logged_states",
           "AIDING_CHANNELS", "aiding_of", "gate_threshold",
           "skew", "quaternion_multiply", "rotation_vector_quaternion", "rotation_vector_between"]


def rotation_vector_between(q_from, q_to):
    """The rotation vector (rad, in ``q_from``'s body frame) that turns ``q_from`` into ``q_to``:
    ``2 log(q_from^* q_to)``, the shorter way round; the inverse of
    :func:`rotation_vector_quaternion`. Quaternions ``[w, x, y, z]`` of shape (4,), or (N, 4)
    for N pairs (then the result is (N, 3)).
    """
    a, b = np.asarray(q_from, float), np.asarray(q_to, float)
    if a.ndim == 1 and b.ndim == 1:
        return rotation_vector_between_one(kernel_array(a), kernel_array(b))
    a2, b2 = np.broadcast_arrays(np.atleast_2d(a), np.atleast_2d(b))
    return _rotation_vectors_between(kernel_array(a2), kernel_array(b2))


@njit
def _rotation_vectors_between(A, B):
    out = np.empty((A.shape[0], 3))
    for i in range(A.shape[0]):
        out[i] = rotation_vector_between_one(A[i], B[i])
    return out


@dataclass
class InsState:
    """The nominal navigation state (mutable scratch of one filter step; the block's state is
    these numbers and ``P``, flattened).
    """

    p: np.ndarray
    v: np.ndarray
    q: np.ndarray
    b_a: np.ndarray
    b_g: np.ndarray

    def copy(self):
        """A copy whose arrays are new (the filter's state is changed in place)."""
        return InsState(self.p.copy(), self.v.copy(), self.q.copy(), self.b_a.copy(), self.b_g.copy())


def mechanise(s, f_m, w_m, dt, g=GRAVITY):
    """One strapdown step over ``dt`` (:func:`~auvtrack.blocks.navigation.strapdown.strapdown_step`) with the
    IMU's specific force ``f_m`` (m/s^2) and rate ``w_m`` (rad/s). Returns the new :class:`InsState`.
    """
    p, v, q = strapdown_step(s.p, s.v, s.q, s.b_a, s.b_g, kernel_array(f_m), kernel_array(w_m), float(dt), float(g))
    return InsState(p, v, q, s.b_a.copy(), s.b_g.copy())


def error_transition(s, f_m, w_m, dt, errors):
    """The error state's transition ``Phi`` and process noise ``Q`` over ``dt`` (15 x 15):
    :func:`~auvtrack.blocks.navigation.strapdown.error_dynamics` with the IMU's ``errors``.
    """
    return error_dynamics(s.q, s.b_a, s.b_g, kernel_array(f_m), kernel_array(w_m), float(dt), errors.accel_noise,
                          errors.gyro_noise, errors.accel_bias_std, errors.gyro_bias_std, errors.bias_time_constant)


class InertialFilter:
    """The error-state Kalman filter of a DVL-aided INS: ``mechanise`` between aiding
    measurements, filterpy's ``KalmanFilter`` for the covariance and the updates.

    Parameters
    ----------
    eta0, nu0 : array_like, shape (6,)
        Initial pose (m, rad) and body velocity (m/s, rad/s) the filter starts from.
    P0_std : array_like, shape (15,), optional
        Initial error standard deviations ``[dp, dv, dtheta, db_a, db_g]``.
    errors : ImuErrors
    gate : float
        Chi-square probability of the innovation gate (0.999: an innovation outside 99.9% of
        its distribution is refused).
    g : float, optional
        Gravity (m/s^2).
    """

    def __init__(self, eta0, nu0, P0_std=None, errors=TACTICAL_MEMS, gate=0.999, g=GRAVITY):
        eta0, nu0 = np.asarray(eta0, float), np.asarray(nu0, float)
        q = np.array(quaternion_from_euler(*eta0[3:6]))
        R = quaternion_rotation(q)
        self.state = InsState(eta0[:3].copy(), R @ nu0[:3], q, np.zeros(3), np.zeros(3))
        self.errors, self.g, self.gate = errors, g, gate
        if P0_std is None:
            P0_std = np.r_[[0.1] * 3, [0.05] * 3, [0.01] * 3, [errors.accel_bias_std] * 3,
                           [errors.gyro_bias_std] * 3]
        self.kf = KalmanFilter(dim_x=N_ERROR, dim_z=3)
        self.kf.P = np.diag(np.asarray(P0_std, float) ** 2)
        self.rejected = {}
        self.nis = {}
        self._thresholds = {}

    @property
    def P(self):
        """ndarray, shape (15, 15): the error state's covariance."""
        return self.kf.P

    def _threshold(self, dof):
        if dof not in self._thresholds:
            self._thresholds[dof] = gate_threshold(self.gate, dof)
        return self._thresholds[dof]

    def predict(self, f_m, w_m, dt):
        """Propagate the nominal state and the error covariance over one IMU sample."""
        Phi, Q = error_transition(self.state, f_m, w_m, dt, self.errors)
        self.state = mechanise(self.state, f_m, w_m, dt, self.g)
        self.kf.x = np.zeros((N_ERROR, 1))
        self.kf.predict(F=Phi, Q=Q)

    def _correct(self, name, residual, H, R_noise):
        """Gate the innovation, then filterpy's (Joseph-form) update on the error state and its
        injection into the nominal state. Returns whether it was accepted.
        """
        residual = np.asarray(residual, float).reshape(-1, 1)
        S = H @ self.kf.P @ H.T + R_noise
        nis = float((residual.T @ np.linalg.solve(S, residual))[0, 0])
        self.nis.setdefault(name, []).append(nis)
        if nis > self._threshold(residual.size):
            self.rejected[name] = self.rejected.get(name, 0) + 1
            return False
        self.kf.x = np.zeros((N_ERROR, 1))
        self.kf.update(residual, R=R_noise, H=H)
        self._inject(self.kf.x.ravel())
        return True

    def _inject(self, dx):
        s = self.state
        s.p = s.p + dx[ERROR_POSITION]
        s.v = s.v + dx[ERROR_VELOCITY]
        q = quaternion_multiply(s.q, rotation_vector_quaternion(dx[ERROR_ATTITUDE]))
        s.q = q / np.linalg.norm(q)
        s.b_a = s.b_a + dx[ERROR_ACCEL_BIAS]
        s.b_g = s.b_g + dx[ERROR_GYRO_BIAS]
        self.kf.x = np.zeros((N_ERROR, 1))

    def dvl(self, v_b, std):
        """Correct with a DVL body velocity ``v_b`` (m/s), noise ``std`` (m/s)."""
        s = self.state
        return self._correct("dvl", *dvl_model(s.v, s.q, kernel_array(v_b), float(std)))

    def depth(self, z, std):
        """Correct with a pressure depth ``z`` (m, down), noise ``std`` (m)."""
        return self._correct("depth", *depth_model(self.state.p, float(z), float(std)))

    def position_fix(self, xy, std):
        """Correct with a horizontal position fix ``(x, y)`` (m, NED), noise ``std`` (m)."""
        return self._correct("fix", *position_fix_model(self.state.p, kernel_array(xy), float(std)))

    def attitude(self, euler, std):
        """Correct with an AHRS attitude (roll, pitch, heading, rad), noise ``std`` (3, rad)
        (``attitude_model`` of the aiding models).
        """
        return self._correct("attitude", *attitude_model(self.state.q, kernel_array(euler), kernel_array(std)))

    def estimate(self, w_m=None):
        """``(eta_hat, nu_hat)``: pose (m, rad) and body velocity; the angular velocity is the
        gyro's rate less its estimated bias (zeros without ``w_m``).
        """
        s = self.state
        R = quaternion_rotation(s.q)
        euler = euler_from_quaternion(*s.q)
        w = np.zeros(3) if w_m is None else np.asarray(w_m, float) - s.b_g
        return np.r_[s.p, euler], np.r_[R.T @ s.v, w]

    def error_against(self, p, v, q, b_a=None, b_g=None):
        """The true error state ``[dp, dv, dtheta, db_a, db_g]`` of a known truth (for NEES)."""
        s = self.state
        return np.r_[np.asarray(p) - s.p, np.asarray(v) - s.v, rotation_vector_between(s.q, q),
                     (np.zeros(3) if b_a is None else np.asarray(b_a) - s.b_a),
                     (np.zeros(3) if b_g is None else np.asarray(b_g) - s.b_g)]


#: The aiding measurements :func:`ins_estimator` reads, as channels of the sensors' ``[eta_m, nu_m]``.
AIDING_CHANNELS = {"fix": (0, 1), "depth": (2,), "attitude": (3, 4, 5), "dvl": (6, 7, 8)}


def aiding_of(channels):
    """The aiding of :data:`AIDING_CHANNELS` whose measurement holds ``channels`` (indices of
    ``[eta_m, nu_m]``); ``ValueError`` if none does.
    """
    aiding = next((a for a, ch in AIDING_CHANNELS.items() if set(channels) <= set(ch)), None)
    if aiding is None:
        raise ValueError(f"channels {list(channels)} are in no single aiding of the inertial filter; "
                         f"its aidings read {AIDING_CHANNELS}")
    return aiding


def gate_threshold(gate, dof):
    """The innovation gate's threshold: the NIS that a share ``gate`` of a ``dof``-dimensional
    innovation stays below (the chi-square quantile).
    """
    return float(chi2.ppf(gate, dof))


assert tuple(AIDING_CHANNELS) == AIDINGS        # the kernel's order


def ins_logged_states(X):
    """The inertial filter block's logged states by name, from its states over a run (shape
    (253, N)): ``p``, ``v`` (3, N), ``q`` (4, N), ``b_a``, ``b_g`` (3, N), ``P`` (N, 15, 15),
    and per aiding (``fix``, ``depth``, ``attitude``, ``dvl``) ``refused_<aid>`` (N), the count
    of its samples the gate refused so far, and ``nis_<aid>`` (N), the normalised innovation
    squared of its latest sample (held between samples; 0 before the first).
    """
    X = np.asarray(X)
    out = {"p": X[POSITION], "v": X[VELOCITY], "q": X[QUATERNION], "b_a": X[ACCEL_BIAS], "b_g": X[GYRO_BIAS],
           "P": X[COVARIANCE].T.reshape(-1, N_ERROR, N_ERROR)}
    for aid, refused, nis in zip(AIDINGS, X[REFUSED], X[NIS], strict=True):
        out[f"refused_{aid}"], out[f"nis_{aid}"] = refused, nis
    return out


def _unpack(filt, x):
    s = filt.state
    s.p, s.v, s.q = x[POSITION].copy(), x[VELOCITY].copy(), x[QUATERNION].copy()
    s.b_a, s.b_g = x[ACCEL_BIAS].copy(), x[GYRO_BIAS].copy()
    filt.kf.P = x[COVARIANCE].reshape(N_ERROR, N_ERROR).copy()
    filt.rejected = {k: int(n) for k, n in zip(AIDINGS, x[REFUSED], strict=True)}
    filt.nis = {}


def _pack(filt, w_hat, psi, last_nis):
    s = filt.state
    x = np.empty(N_STATES)
    x[POSITION], x[VELOCITY], x[QUATERNION], x[ACCEL_BIAS], x[GYRO_BIAS] = s.p, s.v, s.q, s.b_a, s.b_g
    x[RATE], x[HEADING], x[COVARIANCE] = w_hat, psi, filt.kf.P.ravel()
    x[REFUSED] = [filt.rejected.get(k, 0) for k in AIDINGS]
    x[NIS] = [filt.nis[k][-1] if filt.nis.get(k) else last_nis[i] for i, k in enumerate(AIDINGS)]
    return x


def ins_estimator(dt, suite=None, errors=TACTICAL_MEMS, gate=0.999, P0_std=None, noise_margin=(1.0, 1.25),
                  name="estimator"):
    """The DVL-aided INS as a sampled block: :class:`InertialFilter`, its memory in the block state.

    It needs no vehicle model (the IMU drives the prediction), so the controller's model error
    does not reach it. Each step it corrects the state of this instant with the aiding samples
    that came (NaN channels: none), then predicts to the next instant with the IMU's sample.

    Parameters
    ----------
    dt : float
        Sample time (s), the IMU's.
    suite : sequence of SensorGroup, optional
        The aiding sensors (their noise is the measurements' ``R``): position fix (``eta[0:2]``),
        depth (``eta[2]``), attitude (``eta[3:6]``), DVL (``nu[0:3]``); default the default
        suite. Its gyro channels are not read: the IMU's gyro is.
    errors : ImuErrors
    gate : float
        Chi-square probability of each aiding's innovation gate.
    P0_std : array_like, shape (15,), optional
    noise_margin : (float, float)
        The filter assumes the accelerometer's and the gyro's white noise times these. The
        default raises the gyro's by a quarter, for what the filter's model leaves out (the
        mechanisation holds the rate over a step; the AHRS's noise is mapped into the body
        frame at the measured attitude); the navigation guide gives the consistency (NEES)
        each choice measures.
    name : str

    Returns
    -------
    Block
        Inputs ``eta_m``, ``nu_m`` (the sensors'), ``f_m``, ``w_m`` (the IMU's); outputs
        ``eta_hat``, ``nu_hat``, no feedthrough (the estimate of this instant before its
        aiding); states: the nominal state, the error covariance (225), the refused counts and
        the latest NIS of each aiding (``ins_logged_states``).
        Its ``initial_state(vehicle_state)`` starts at the vehicle's state; its ``kernel`` is
        ``inertial_kernel``'s, for the compiled loop.
    """
    groups = validate_suite(DEFAULT_SUITE if suite is None else suite, dt)
    std = np.full(12, np.nan)
    for ch, s, _, _ in groups:
        std[ch] = s
    for aid, channels in AIDING_CHANNELS.items():
        if not np.all(np.isfinite(std[list(channels)])):
            raise ValueError(f"block '{name}': the suite has no complete {aid} sensor (channels {channels})")
    errors = dataclasses.replace(errors, accel_noise=errors.accel_noise * noise_margin[0],
                                 gyro_noise=errors.gyro_noise * noise_margin[1])
    filt = InertialFilter(np.zeros(6), np.zeros(6), P0_std=P0_std, errors=errors, gate=gate)
    P0 = filt.P.copy()
    kernel_params = InsParams(float(dt), float(filt.g), errors.accel_noise, errors.gyro_noise, errors.accel_bias_std,
                              errors.gyro_bias_std, errors.bias_time_constant, std.copy(),
                              np.array([filt._threshold(len(ch)) for ch in AIDING_CHANNELS.values()]))

    def output(t, x, u, params):
        R = quaternion_rotation(x[QUATERNION])
        euler = euler_from_quaternion(*x[QUATERNION])
        return np.r_[x[POSITION], euler[0], euler[1], x[HEADING], R.T @ x[VELOCITY], x[RATE]]

    def update(t, x, u, params):
        _unpack(filt, x)
        z = u[:12]
        if np.all(np.isfinite(z[0:2])):
            filt.position_fix(z[0:2], std[0])
        if np.isfinite(z[2]):
            filt.depth(z[2], std[2])
        if np.all(np.isfinite(z[3:6])):
            filt.attitude(z[3:6], std[3:6])
        if np.all(np.isfinite(z[6:9])):
            filt.dvl(z[6:9], std[6])
        f_m, w_m = u[12:15], u[15:18]
        w_hat = x[RATE]
        if np.all(np.isfinite(f_m)) and np.all(np.isfinite(w_m)):
            filt.predict(f_m, w_m, dt)
            w_hat = w_m - filt.state.b_g
        psi = euler_from_quaternion(*filt.state.q)[2]
        return _pack(filt, w_hat, float(unwrap_angle(psi, x[HEADING])), x[NIS])

    def initial_state(vehicle_state, reference):
        if vehicle_state is None:
            raise ValueError(f"block '{name}': initial_state needs the vehicle's initial state [eta0, nu0]")
        start = InertialFilter(vehicle_state[:6], vehicle_state[6:12], P0_std=P0_std, errors=errors, gate=gate)
        start.kf.P = P0.copy()
        return _pack(start, np.asarray(vehicle_state[9:12], float), float(vehicle_state[5]), np.zeros(len(AIDINGS)))

    states = (signal_labels("p", 3) + signal_labels("v", 3) + signal_labels("q", 4) + signal_labels("b_a", 3)
              + signal_labels("b_g", 3) + signal_labels("w_hat", 3) + ["psi"] + signal_labels("P", N_ERROR * N_ERROR)
              + [f"refused_{k}" for k in AIDING_CHANNELS] + [f"nis_{k}" for k in AIDING_CHANNELS])
    assert len(states) == N_STATES
    return Block(update, output,
                 inputs=signal_labels("eta_m", 6) + signal_labels("nu_m", 6) + signal_labels("f_m", 3)
                 + signal_labels("w_m", 3),
                 outputs=signal_labels("eta_hat", 6) + signal_labels("nu_hat", 6), states=states, dt=dt,
                 name=name, direct_feedthrough=False, initial_state=initial_state,
                 kernel=BlockKernel(ins_kernel_output, ins_kernel_update, kernel_params),
                 parameters={"errors": errors, "gate": gate, "std": std, "kind": "ins",
                             "noise_margin": tuple(noise_margin)})
