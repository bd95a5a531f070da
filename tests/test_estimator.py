import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from scipy.stats import chi2

import auvtrack
from auvtrack import SensorGroup
from auvtrack.blocks.navigation.estimators import default_process_noise
from auvtrack.blocks.navigation.sensors import DEFAULT_SUITE
from auvtrack.core import signal_labels, wrap_angle
from auvtrack.experiments import compute_metrics, run
from auvtrack.sim import simulate

DT = 0.01


def _step(est, x, t, z, u):
    """One sample of the estimator block: its output (the prior), then its update."""
    inp = np.r_[z, u]
    return est.output(t, x, inp), est.dynamics(t, x, inp)


def test_kf_variant_reproduces_filterpys_kalman_filter(odin, rng):
    # Zero attitude throughout: J = I exactly, and the kinematic KF is the linear
    # constant-velocity filter with H = rows of I; compare with filterpy's own, step by step.
    est = auvtrack.estimator(odin, dt=DT, kind="kf", gate=None)
    ref = KalmanFilter(dim_x=12, dim_z=12)
    ref.F = np.block([[np.eye(6), DT * np.eye(6)], [np.zeros((6, 6)), np.eye(6)]])
    ref.Q, ref.P = est.parameters["Q"].copy(), est.parameters["P0"].copy()
    ref.x = np.zeros(12)
    xs = est.initial_state(np.zeros(12))
    sens = auvtrack.sensors(dt=DT)
    groups = sens.parameters["groups"]
    for k in range(300):
        t = k * DT
        truth = np.r_[0.1 * t, -0.05 * t, 0.2 * t, 0, 0, 0, 0.1, -0.05, 0.2, 0, 0, 0]
        z = np.full(12, np.nan)
        for ch, std, _, div in groups:
            if k % div == 0:
                noisy = ch[0] < 3 or 6 <= ch[0] < 9          # attitude and rates exact: J stays I
                z[ch] = truth[ch] + (std * rng.standard_normal(ch.size) if noisy else 0.0)
        if k == 150:
            z[6:9] = np.nan                                   # a dropout
        y, xs = _step(est, xs, t, z, np.zeros(8))
        np.testing.assert_allclose(y[:6], ref.x[:6], atol=1e-12)
        idx = np.flatnonzero(np.isfinite(z))
        if idx.size:
            ref.update(z[idx], R=np.diag(est.parameters["R_diag"][idx]), H=np.eye(12)[idx])
        ref.predict()
    assert np.abs(xs[:12] - ref.x).max() < 1e-12


def _open_loop(vehicle, T=20.0, seed=3, kind="ukf"):
    """The plant under a smooth known thrust, default sensors, an estimator with the exact model."""
    Ts = DT

    def u_of_t(t):
        return np.array([20 * np.sin(0.3 * t), 10, -10, 5 * np.cos(0.2 * t), 30, -20, 30, -20])

    import control as ct
    thrust = ct.nlsys(None, lambda t, x, u, p: u_of_t(t), inputs=0, outputs=signal_labels("u", 8), dt=Ts, name="thrust")
    est = auvtrack.estimator(vehicle, dt=Ts, kind=kind, Q=default_process_noise(Ts, accel_std=(0.02,) * 6))
    blocks = [thrust, auvtrack.thrusters(vehicle, dt=Ts), auvtrack.auv_plant(vehicle, dt=Ts),
              auvtrack.disturbance(auvtrack.no_disturbance, dt=Ts), auvtrack.sensors(dt=Ts, seed=seed), est]
    loop = ct.interconnect(blocks, inplist=[], outlist=["eta", "nu", "eta_m", "nu_m", "eta_hat", "nu_hat"])
    x0 = np.r_[0, 0, 1.0, 0, 0, 0.3, np.zeros(6)]
    X0 = np.r_[x0, np.zeros(12), est.initial_state(x0)]   # states in block order: plant, sensors, estimator
    t = np.arange(0, T + Ts / 2, Ts)
    res = simulate(loop, t, 0, X0, method="stepper")
    y = res.outputs
    return t, y[0:6], y[6:12], y[12:18], y[18:24], y[24:30], y[30:36]


def _rms_present(e):
    return np.sqrt(np.nanmean(e**2, axis=1))


@pytest.mark.parametrize("kind", [pytest.param("ukf", marks=pytest.mark.slow), "ekf"])
def test_estimate_beats_the_measurements(odin, kind):
    t, eta, nu, eta_m, nu_m, eta_h, nu_h = _open_loop(odin, kind=kind)
    after = t >= 2.0
    e_nu_m = _rms_present((nu_m - nu)[:, after])
    e_nu_h = _rms_present((nu_h - nu)[:, after])
    assert np.all(e_nu_h * 3 < e_nu_m), (e_nu_h, e_nu_m)
    e_pos_m = _rms_present((eta_m - eta)[:2, after])
    e_pos_h = _rms_present((eta_h - eta)[:2, after])
    assert np.all(e_pos_h < e_pos_m)


def test_nees_is_consistent(odin):
    # The filter's own model as the truth, with process noise drawn from Q and measurement
    # noise from R: the average NEES of the prior lies in its 95% chi-square interval.
    rng = np.random.default_rng(11)
    Q = default_process_noise(DT, accel_std=(0.05,) * 6, pose_std=1e-3)
    suite = tuple(SensorGroup(g.name, g.channels, g.std, 100.0) for g in DEFAULT_SUITE)  # every channel, every step
    est = auvtrack.estimator(odin, dt=DT, kind="ukf", suite=suite, Q=Q, P0=np.eye(12) * 1e-4, gate=None)
    L, Lq = np.linalg.cholesky(np.eye(12) * 1e-4), np.linalg.cholesky(Q)
    x_true = np.r_[0, 0, 1, 0.1, 0, 0.2, 0.1, 0, 0, 0, 0, 0.05] + L @ rng.standard_normal(12)
    xs = est.initial_state(np.r_[0, 0, 1, 0.1, 0, 0.2, 0.1, 0, 0, 0, 0, 0.05])
    u = np.array([10, 10, -10, -10, 20, 0, 20, 0.0])
    R = np.sqrt(est.parameters["R_diag"])
    nees = []
    N = 400
    for k in range(N):
        z = x_true + R * rng.standard_normal(12)
        z[3:6] = wrap_angle(z[3:6])
        e = x_true - xs[:12]
        P = xs[12:156].reshape(12, 12)
        nees.append(e @ np.linalg.solve(P, e))
        _, xs = _step(est, xs, k * DT, z, u)
        x_true = est.parameters["process_model"](x_true, u) + Lq @ rng.standard_normal(12)
    lo, hi = chi2.ppf([0.025, 0.975], 12 * N) / N
    assert lo < np.mean(nees) < hi, (np.mean(nees), lo, hi)


def test_heading_across_pi_and_growing_psi(odin):
    est = auvtrack.estimator(odin, dt=DT, kind="ukf")
    sens = auvtrack.sensors(dt=DT, seed=5)
    x0 = np.r_[0, 0, 1, 0, 0, 2.8, np.zeros(5), 0.5]        # yawing at 0.5 rad/s from 2.8 rad
    xs, xsens = est.initial_state(x0), np.zeros(12)
    truth = x0.copy()
    psi_hat = []
    for k in range(1000):                                     # 10 s: psi grows past 7.8 rad
        t = k * DT
        truth[5] = 2.8 + 0.5 * t
        z = sens.output(t, xsens, truth)
        xsens = sens.dynamics(t, xsens, truth)
        y, xs = _step(est, xs, t, z, np.zeros(8))
        psi_hat.append(y[5])
    psi_hat = np.array(psi_hat)
    true = 2.8 + 0.5 * np.arange(1000) * DT
    assert np.max(np.abs(np.diff(psi_hat))) < 0.05           # no 2 pi jump
    assert np.max(np.abs(psi_hat[100:] - true[100:])) < 0.05  # continuous and right
    assert true[-1] > 2 * np.pi                               # crossed +pi and went on


@pytest.mark.parametrize("kind", ["ukf", "ekf", "kf"])
def test_dropout_and_outlier_leave_the_prediction(odin, kind):
    est = auvtrack.estimator(odin, dt=DT, kind=kind)
    x0 = np.r_[0, 0, 1, 0, 0, 0, np.zeros(6)]
    xs = est.initial_state(x0)
    z = x0.copy()
    for k in range(50):                                       # settle on clean measurements
        _, xs = _step(est, xs, k * DT, z, np.zeros(8))
    missing = z.copy()
    missing[0:2] = np.nan                                      # no position fix this step
    outlier = z.copy()
    outlier[0:2] = [1e3, -1e3]                                # an absurd fix
    inf = z.copy()
    inf[0] = np.inf
    _, a = _step(est, xs.copy(), 0.5, missing, np.zeros(8))
    _, b = _step(est, xs.copy(), 0.5, outlier, np.zeros(8))
    _, c = _step(est, xs.copy(), 0.5, inf, np.zeros(8))
    assert np.all(np.isfinite(b)) and np.all(np.isfinite(c))
    filt = [i for i, lab in enumerate(est.state_labels) if lab.startswith(("x_hat", "P["))]
    rejected = [i for i, lab in enumerate(est.state_labels) if lab.startswith("rejected")]
    np.testing.assert_allclose(b[filt], a[filt], atol=1e-12)  # the outlier is gated: as if missing
    np.testing.assert_allclose(c[filt], a[filt], atol=1e-12)
    assert b[rejected].sum() == a[rejected].sum() + 1         # counted, in the block's state
    assert b[rejected][0] == a[rejected][0] + 1               # against the position fix's group


@pytest.mark.parametrize("bad, match", [
    (dict(kind="particle"), "kind"),
    (dict(Q=np.ones((12, 12)) - 2 * np.eye(12)), "Q must be positive semi-definite"),
    (dict(P0=np.triu(np.ones((12, 12)))), "P0 must be symmetric"),
    (dict(Q=np.eye(3)), "Q must be 12x12"),
    (dict(kind="kf", bias_std=0.5), "bias_std"),
])
def test_bad_estimator_input(odin, bad, match):
    with pytest.raises(ValueError, match=match):
        auvtrack.estimator(odin, dt=DT, **bad)


def test_kf_feedback_beats_raw_feedback_in_closed_loop():
    # the line scenario, ANITSMC, 30 s: steady-state error and chattering from 15 s on
    # fused: filterpy's filter itself (test_estimator_kernels checks the compiled loop against it)
    raw = compute_metrics(run("line", "anitsmc", duration=30.0, feedback="raw", method="fused"), steady_from=15.0,
                          sat_after=15.0)
    kf = compute_metrics(run("line", "anitsmc", duration=30.0, feedback="kf", estimator_kind="ekf", method="fused"),
                         steady_from=15.0, sat_after=15.0)
    assert kf["pos_rms_ss_m"] < 0.5 * raw["pos_rms_ss_m"]
    assert kf["thrust_tv_per_s_after_10s"] < raw["thrust_tv_per_s_after_10s"]
    assert kf["est_rms_eta"][0] < kf["meas_rms_eta"][0]
