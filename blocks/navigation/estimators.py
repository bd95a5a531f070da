"""State estimation from noisy, multi-rate measurements: filterpy's Kalman filters as blocks.

``kind="ukf"``: filterpy's ``UnscentedKalmanFilter``, whose process model is the controller's
nominal 6-DOF model driven by the commanded thrust; ``kind="ekf"``: ``ExtendedKalmanFilter``
on the same model; ``kind="kf"``: a linear ``KalmanFilter`` on kinematics only (constant
world-frame velocity, body-velocity measurements rotated into the world frame).

The filter's memory is the block's state: the estimate, the covariance, and the gate's
bookkeeping (each sensor group's run of consecutive rejections, and the counts of rejected and
missing samples), so the outputs are pure, python-control logs them, and simulating the block
twice from one initial state gives the same estimates. The filterpy object is scratch, loaded
from the state and read back in every update.
Missing (NaN or inf) channels are left out of a step's update; each sensor group is gated by
its Mahalanobis distance, so an outlier far outside the innovation covariance is dropped.
Angle residuals wrap to (-pi, pi]; the estimated angles themselves stay continuous.
"""

from typing import NamedTuple

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter, KalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter
from scipy.stats import chi2

from ...core.angles import wrap_angle, wrapped
from ...core.block import Block, BlockKernel, kernel_block
from ...core.jit import kernel_array, njit
from ...core.signals import signal_labels
from ...plant import J1, J2, J_inv, state_derivative
from ...plant.propulsion import clip_thrust
from .ekf_kernel import EkfParams, ekf_kernel_output, ekf_kernel_update, process_jacobian
from .sensors import DEFAULT_SUITE, validate_suite

__all__ = ["estimator", "measurement_hold", "ESTIMATORS", "default_process_noise", "estimator_counters"]

ESTIMATORS = ("ukf", "ekf", "kf")


def default_process_noise(dt, accel_std=(0.5, 0.5, 0.5, 3.0, 3.0, 3.0), pose_std=1e-4):
    """Process noise ``Q`` (12x12) for ``[eta, nu]``: white accelerations of ``accel_std``
    (m/s^2, rad/s^2) over one sample, and a small ``pose_std`` (m, rad) on the pose.

    It stands for what the nominal model leaves out. On ODIN under the paper's set-up: the
    unknown disturbance (about 5 N on 189 kg, 0.03 m/s^2, and 4 N m on 6 kg m^2, 0.7 rad/s^2)
    and the 20% model error (the nominal model's acceleration is off by about 0.1 m/s^2 and
    1.3 rad/s^2 while ODIN holds the line's pitch against its restoring moment). These errors
    are biases, not white noise, so ``accel_std`` is set a few times above them.
    """
    a = np.asarray(accel_std, float)
    return np.diag(np.r_[np.full(6, pose_std**2), (a * dt) ** 2])


def _check_cov(name, M, n):
    M = np.asarray(M, dtype=float)
    if M.shape != (n, n):
        raise ValueError(f"estimator: {name} must be {n}x{n} (got {M.shape})")
    if not np.all(np.isfinite(M)) or not np.allclose(M, M.T, atol=1e-12 * max(1.0, np.abs(M).max())):
        raise ValueError(f"estimator: {name} must be symmetric and finite")
    eig = np.linalg.eigvalsh(0.5 * (M + M.T))
    if eig.min() < -1e-12 * max(1.0, eig.max()):
        raise ValueError(f"estimator: {name} must be positive semi-definite (got eigenvalue {eig.min():g})")
    return 0.5 * (M + M.T)


def _residual(z, h, idx):
    y = z - h
    ang = (idx >= 3) & (idx <= 5)                # the attitude channels of [eta, nu]
    y[ang] = wrap_angle(y[ang])
    return y


def estimator(vehicle_nominal, dt=0.01, kind="ukf", suite=None, Q=None, P0=None, gate=0.9999,
              gate_reset=5, bias_std=None, name="estimator"):
    """A Kalman filter block that estimates ``eta``, ``nu`` from ``eta_m``, ``nu_m``.

    Parameters
    ----------
    vehicle_nominal : Vehicle
        The model the filter predicts with (as the controller: the nominal one), and its
        thrusters' ``B`` and limits.
    dt : float
        Sample time (s).
    kind : {"ukf", "ekf", "kf"}
    suite : sequence of SensorGroup, optional
        The sensors feeding it (their noise gives ``R``); default the default suite.
    Q : array_like (12, 12), optional
        Process noise per sample; default ``default_process_noise``. For ``kind="kf"``
        it is the noise of ``[eta, eta_dot]``.
    P0 : array_like (12, 12), optional
        Initial covariance; default ``diag(0.1^2)``.
    gate : float or None
        Probability of the chi-square gate per sensor group (None: no gating).
    bias_std : float or sequence of 6, optional
        For ``kind`` ukf and ekf: augment the state with an acceleration bias ``b`` (6, body
        frame, m/s^2 and rad/s^2), ``nu_dot = f_nominal + b``, a random walk of ``bias_std``
        per square-root second. It absorbs the unknown disturbance and the model error
        (``-M b`` estimates their sum). None: no augmentation.
    gate_reset : int
        After this many consecutive rejections of one group, its next sample is accepted
        however far it is (so that a filter that has drifted cannot lock itself out).
    name : str

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``eta_m``, ``nu_m`` (NaN = no sample) and ``u[0..n-1]`` (the commanded thrust,
        N: what the controller side knows); outputs ``eta_hat[0..5]``, ``nu_hat[0..5]``;
        states ``x_hat[0..nx-1]`` (``[eta, nu]``, then ``b`` when augmented) and
        ``P[0..nx^2-1]``, then per sensor group ``streak[g]`` (consecutive rejections) and
        ``rejected[g]``, and ``missing`` (partly present samples dropped); no feedthrough.
        Its ``initial_state(vehicle_state)`` starts the estimate at the vehicle's state
        ``[eta0, nu0]``; its ``parameters``: ``vehicle``, ``kind``, ``Q``, ``R_diag``, ``P0``,
        ``groups``, ``process_model`` (the filter's one-step prediction ``f(x, u)``, kinds
        ukf and ekf). :func:`~auvtrack.blocks.estimator_counters` reads the counts from a response.
    """
    if kind not in ESTIMATORS:
        raise ValueError(f"estimator: kind must be one of {ESTIMATORS} (got {kind!r})")
    if bias_std is not None and kind == "kf":
        raise ValueError("estimator: bias_std needs a model (kind 'ukf' or 'ekf'); 'kf' uses kinematics only")
    setup = _filter_setup(vehicle_nominal, dt, suite, Q, P0, gate, gate_reset, bias_std, name)
    return {"ukf": _ukf_block, "ekf": _ekf_block, "kf": _kf_block}[kind](setup)


class _FilterSetup(NamedTuple):
    """What every estimator builder starts from, checked: the sizes, the sensor groups, the noise."""

    vehicle: object          # the nominal Vehicle
    dt: float                # s
    name: str
    nb: int                  # 6 with the acceleration bias, else 0
    nx: int                  # 12 + nb
    groups: list             # the validated sensor suite
    R_diag: np.ndarray       # (12,) measurement variances (inf: not measured)
    Q: np.ndarray            # (nx, nx) process noise per sample
    P0: np.ndarray           # (nx, nx) initial covariance
    thresholds: list         # per group the chi-square gate, or None (not gated)
    gate: object             # the gate's probability, or None
    gate_reset: int


def _filter_setup(vehicle_nominal, dt, suite, Q, P0, gate, gate_reset, bias_std, name):
    """The shared part of :func:`estimator`: the suite's ``R``, ``Q`` and ``P0`` (augmented with the
    bias when ``bias_std`` is given) and the gates' thresholds.
    """
    nb = 0 if bias_std is None else 6
    groups = validate_suite(DEFAULT_SUITE if suite is None else suite, dt)
    R_diag = np.full(12, np.inf)
    for ch, std, _, _ in groups:
        R_diag[ch] = np.maximum(std, 1e-6) ** 2
    Q = _check_cov("Q", default_process_noise(dt) if Q is None else Q, 12)
    P0 = _check_cov("P0", np.eye(12) * 0.01 if P0 is None else P0, 12)
    if nb:
        bs = np.broadcast_to(np.asarray(bias_std, float), (6,))
        if np.any(bs <= 0) or not np.all(np.isfinite(bs)):
            raise ValueError(f"estimator: bias_std must be > 0 (got {bias_std!r})")
        Q = np.block([[Q, np.zeros((12, 6))], [np.zeros((6, 12)), np.diag(bs**2 * dt)]])
        P0 = np.block([[P0, np.zeros((12, 6))], [np.zeros((6, 12)), np.diag((2 * bs) ** 2)]])
    thresholds = [None if gate is None else chi2.ppf(gate, ch.size) for ch, *_ in groups]
    return _FilterSetup(vehicle_nominal, dt, name, nb, 12 + nb, groups, R_diag, Q, P0, thresholds, gate, gate_reset)


def _accepted(setup, z, x, P, gate_state, to_measurement):
    """Indices, values and noise of the channels to use this step, after the gate (None: none);
    updates ``gate_state = [streak (per group), rejected (per group), missing]`` in place.
    ``to_measurement(ch, zg, x)`` gives a group's ``(indices, values, R)`` in the filter's state.
    """
    n_groups = len(setup.groups)
    streak, rejected = gate_state[:n_groups], gate_state[n_groups:2 * n_groups]
    keep_idx, keep_z, keep_R = [], [], []
    for gi, ((ch, _, _, _), thr) in enumerate(zip(setup.groups, setup.thresholds, strict=True)):
        zg = z[ch]
        if not np.all(np.isfinite(zg)):
            gate_state[-1] += float(np.any(np.isfinite(zg)))    # partly present: dropped whole
            continue
        idx, zz, RR = to_measurement(ch, zg, x)
        if thr is not None and streak[gi] < setup.gate_reset:
            y = _residual(zz, x[idx], idx)
            S = P[np.ix_(idx, idx)] + RR
            if not y @ np.linalg.solve(S, y) <= thr:
                rejected[gi] += 1.0
                streak[gi] += 1.0
                continue
        streak[gi] = 0.0
        keep_idx.append(idx)
        keep_z.append(zz)
        keep_R.append(RR)
    if not keep_idx:
        return None
    idx = np.concatenate(keep_idx)
    R = np.zeros((idx.size, idx.size))
    o = 0
    for RR in keep_R:
        R[o:o + len(RR), o:o + len(RR)] = RR
        o += len(RR)
    return idx, np.concatenate(keep_z), R


def _direct(setup):
    """The measurement of a group of the state's own channels: ``(ch, zg, diag(R))``."""
    def direct(ch, zg, x):
        return ch, zg, np.diag(setup.R_diag[ch])
    return direct


def _nominal_model(setup):
    """The filter's process model on the nominal vehicle: ``(thrust_wrench(u), predicted(x, tau),
    process_model(x, u))``, one Euler step, the bias (when there is one) a random walk.
    """
    v = setup.vehicle
    B, lo, hi, nb, dt = v.B, v.u_min, v.u_max, setup.nb, setup.dt
    zero6 = np.zeros(6)

    def thrust_wrench(u):
        return B @ clip_thrust(np.asarray(u, dtype=float), lo, hi)

    def predicted(x, tau):
        xdot = state_derivative(v.model, x[:12], tau, zero6)
        if nb:
            xdot = np.concatenate((xdot[:6], xdot[6:] + x[12:], zero6))     # b: a random walk
        return x + dt * xdot                                                 # one Euler step

    def process_model(x, u):
        return predicted(x, thrust_wrench(u))

    return thrust_wrench, predicted, process_model


def _filter_block(setup, kind, filt_step, to_measurement, output, initial_state, process_model, kernel=None):
    """The estimator's Block around one filter step ``filt_step(x, P, sel, u) -> (x, P)``, ``sel``
    the gated measurements of :func:`_accepted` (read with ``to_measurement``) or None. The
    filter's memory is the block's state ``[x, P, gate_state]``; ``output(t, xs, u, params)``
    reads the estimate from it and ``initial_state(x0)`` maps the vehicle's ``[eta0, nu0]`` to the
    filter's first estimate.
    """
    nx, n_groups, name = setup.nx, len(setup.groups), setup.name
    n_u = setup.vehicle.n_thrusters
    n_filter = nx + nx * nx

    def update(t, xs, u, params):
        z = u[:12]
        gate_state = xs[n_filter:].copy()
        x, P = xs[:nx], xs[nx:n_filter].reshape(nx, nx)
        x, P = filt_step(x, P, _accepted(setup, z, x, P, gate_state, to_measurement), u[12:12 + n_u])
        P = 0.5 * (P + P.T)
        return np.concatenate((x, P.ravel(), gate_state))

    def block_initial_state(vehicle_state, reference):
        if vehicle_state is None:
            raise ValueError(f"block '{name}': initial_state needs the vehicle's initial state [eta0, nu0]")
        x0 = initial_state(np.asarray(vehicle_state, dtype=float))
        return np.concatenate((x0, np.zeros(setup.nb), setup.P0.ravel(), np.zeros(2 * n_groups + 1)))

    states = (signal_labels("x_hat", nx) + signal_labels("P", nx * nx) + signal_labels("streak", n_groups)
              + signal_labels("rejected", n_groups) + ["missing"])
    return Block(update, output,
                 inputs=signal_labels("eta_m", 6) + signal_labels("nu_m", 6) + signal_labels("u", n_u),
                 outputs=signal_labels("eta_hat", 6) + signal_labels("nu_hat", 6), states=states, dt=setup.dt,
                 name=name, direct_feedthrough=False, initial_state=block_initial_state, kernel=kernel,
                 parameters={"vehicle": setup.vehicle, "kind": kind, "Q": setup.Q, "R_diag": setup.R_diag,
                             "P0": setup.P0, "groups": tuple(setup.groups), "process_model": process_model})


def _model_output(t, xs, u, params):
    """``[eta_hat, nu_hat]`` of a model-based filter: its first 12 states."""
    return xs[:12].copy()


def _ukf_block(setup):
    """Filterpy's ``UnscentedKalmanFilter`` on the nominal model."""
    nx = setup.nx
    _, _, process_model = _nominal_model(setup)
    points = MerweScaledSigmaPoints(nx, alpha=0.5, beta=2.0, kappa=0.0)
    f = UnscentedKalmanFilter(dim_x=nx, dim_z=12, dt=setup.dt, hx=None, fx=lambda x, dt, u: process_model(x, u),
                              points=points)
    f.Q = setup.Q

    def filt_step(x, P, sel, u):
        # the state holds the prior x_{k|k-1}: update with step k's measurements on sigma
        # points of that prior, then predict to k+1 with step k's thrust
        f.x, f.P = x.copy(), P.copy()
        if sel is not None:
            idx, zz, R = sel
            f.residual_z = lambda a, b: _residual(a, b, idx)
            f.sigmas_f = points.sigma_points(f.x, f.P)
            f.update(zz, R=R, hx=lambda s, idx=idx: s[idx])
        f.predict(u=u)
        return f.x, f.P

    return _filter_block(setup, "ukf", filt_step, _direct(setup), _model_output, lambda x0: x0, process_model)


def _ekf_params(setup):
    """The EKF kernel's constants (:class:`~auvtrack.blocks.navigation.ekf_kernel.EkfParams`)."""
    v, groups = setup.vehicle, setup.groups
    channels = np.full((len(groups), 12), -1, dtype=np.int64)
    for gi, (ch, *_) in enumerate(groups):
        channels[gi, :ch.size] = ch
    return EkfParams(
        float(setup.dt), v.model, np.ascontiguousarray(v.B, float), np.asarray(v.u_min, float),
        np.asarray(v.u_max, float), setup.nx, np.ascontiguousarray(setup.Q), setup.R_diag.copy(), channels,
        np.array([ch.size for ch, *_ in groups], dtype=np.int64), setup.gate is not None,
        np.array([np.inf if thr is None else thr for thr in setup.thresholds]), int(setup.gate_reset))


def _ekf_block(setup):
    """Filterpy's ``ExtendedKalmanFilter`` on the nominal model, with the compiled kernel
    (:mod:`~auvtrack.blocks.navigation.ekf_kernel`) for the compiled loop.
    """
    nx = setup.nx
    thrust_wrench, _, process_model = _nominal_model(setup)
    params = _ekf_params(setup)
    f = ExtendedKalmanFilter(dim_x=nx, dim_z=12)
    f.Q = setup.Q

    def filt_step(x, P, sel, u):
        f.x, f.P = x.copy(), P.copy()
        if sel is not None:
            idx, zz, R = sel
            H = np.eye(nx)[idx]
            f.update(zz, HJacobian=lambda s: H, Hx=lambda s: s[idx], R=R,
                     residual=lambda a, b: _residual(a, b, idx))
        # the kernel's prediction and Jacobian, the wrench held over the step
        fx0, F = process_jacobian(kernel_array(f.x), kernel_array(thrust_wrench(u)), params)
        f.F = F
        f.predict_x = lambda u_: setattr(f, "x", fx0)
        f.predict(u=u)
        return f.x, f.P

    return _filter_block(setup, "ekf", filt_step, _direct(setup), _model_output, lambda x0: x0, process_model,
                         kernel=BlockKernel(ekf_kernel_output, ekf_kernel_update, params))


def _kf_block(setup):
    """Filterpy's linear ``KalmanFilter`` on ``[eta, eta_dot]``: constant world-frame velocity, the
    body velocities rotated into world-frame rates.
    """
    dt, R_diag = setup.dt, setup.R_diag
    _, _, process_model = _nominal_model(setup)
    f = KalmanFilter(dim_x=12, dim_z=12)
    f.F = np.block([[np.eye(6), dt * np.eye(6)], [np.zeros((6, 6)), np.eye(6)]])
    f.Q = setup.Q

    def to_world(ch, zg, x):
        # eta channels are measured directly; body velocities are rotated into world rates
        if ch[0] < 6:
            return ch, zg, np.diag(R_diag[ch])
        phi, theta, psi = x[3:6]
        full = np.full(6, np.nan)
        full[ch - 6] = zg
        if set(ch.tolist()) == {6, 7, 8}:
            T, rows = J1(phi, theta, psi), np.arange(6, 9)
            zz = T @ full[:3]
            R = T @ np.diag(R_diag[6:9]) @ T.T
        elif set(ch.tolist()) == {9, 10, 11}:
            T, rows = J2(phi, theta), np.arange(9, 12)
            zz = T @ full[3:]
            R = T @ np.diag(R_diag[9:12]) @ T.T
        else:
            raise ValueError("estimator kind 'kf': body velocities must come as whole groups "
                             "(u, v, w) and (p, q, r)")
        return rows, zz, R

    def filt_step(x, P, sel, u):
        f.x, f.P = x.copy(), P.copy()
        if sel is not None:
            idx, zz, R = sel
            f.H = np.eye(12)[idx]
            y = _residual(zz, f.H @ f.x, idx)
            # filterpy's update on a residual that wraps angles: z = H x + y
            f.update(f.H @ f.x + y, R=R, H=f.H)
        f.predict()
        return f.x, f.P

    def output(t, xs, u, params):
        x = xs[:12]
        return np.concatenate((x[:6], J_inv(x[:6]) @ x[6:]))

    def initial_state(x0):
        return np.concatenate((x0[:6], J1(*x0[3:6]) @ x0[6:9], J2(x0[3], x0[4]) @ x0[9:12]))

    return _filter_block(setup, "kf", filt_step, to_world, output, initial_state, process_model)


def estimator_counters(resp, name="estimator"):
    """The gate's counts at the end of a response, read from the estimator's states.

    Parameters
    ----------
    resp : control.TimeResponseData
        A response of a diagram (or of the estimator alone) with the states logged.
    name : str
        The estimator block's name (its states are ``name.rejected[g]`` in a diagram).

    Returns
    -------
    dict
        ``rejected`` (total), ``rejected_by_group`` (list), ``missing``.
    """
    labels = list(resp.state_labels)
    final = np.asarray(resp.states)[:, -1]

    def pick(prefix):
        keys = [i for i, lab in enumerate(labels) if lab.startswith(prefix) or lab.startswith(f"{name}.{prefix}")]
        return final[keys]

    by_group = pick("rejected[").astype(int).tolist()
    return {"rejected": int(sum(by_group)), "rejected_by_group": by_group, "missing": int(pick("missing").sum())}


class HoldParams(NamedTuple):
    """The measurement hold's kernel constants: the channels it unwraps, ``[start, stop)``."""

    angle_start: int = 3
    angle_stop: int = 6


@njit
def held_measurements(t, x, u, p):
    """Each channel's sample, or its held value when it has none (NaN); angles unwrapped
    against the held value. The hold's output and its next state.
    """
    y = np.empty(x.size)
    for i in range(x.size):
        if not np.isfinite(u[i]):
            y[i] = x[i]
        elif p.angle_start <= i < p.angle_stop:
            y[i] = x[i] + wrapped(u[i] - x[i])                      # unwrap_angle
        else:
            y[i] = u[i]
    return y


def measurement_hold(dt=0.01, name="hold"):
    """Raw measurements as feedback: each channel holds its last sample; angles are unwrapped
    against the held value, so a growing heading stays continuous.

    Parameters
    ----------
    dt : float, optional
        Sample time (s).
    name : str, optional
        The block's name.

    Returns
    -------
    Block
        Inputs ``eta_m``, ``nu_m``; outputs ``eta_hat``, ``nu_hat`` (what the controller reads,
        feedthrough); states ``held[0..11]`` (initial: the vehicle's initial state).
    """
    def initial_state(vehicle_state, reference):
        if vehicle_state is None:
            raise ValueError(f"block '{name}': initial_state needs the vehicle's initial state [eta0, nu0]")
        return np.asarray(vehicle_state, dtype=float).copy()

    return kernel_block(held_measurements, held_measurements, HoldParams(),
                        inputs=signal_labels("eta_m", 6) + signal_labels("nu_m", 6),
                        outputs=signal_labels("eta_hat", 6) + signal_labels("nu_hat", 6),
                        states=signal_labels("held", 12), dt=dt, name=name, direct_feedthrough=True,
                        initial_state=initial_state)
