"""The inertial navigation filter: its mechanisation against closed-form trajectories, an
accelerometer bias estimated through DVL aiding, its consistency (NEES) over Monte Carlo runs,
against the chi-square interval, and its covariance against the suite's information limit."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.stats import chi2

from auvtrack.blocks.navigation.imu import TACTICAL_MEMS
from auvtrack.blocks.navigation.ins import (
    InertialFilter,
    InsState,
    mechanise,
    quaternion_multiply,
    rotation_vector_quaternion,
)
from auvtrack.blocks.navigation.sensors import DEFAULT_SUITE
from auvtrack.experiments.navigation_limit import position_information_limit
from auvtrack.plant.quaternion import euler_from_quaternion, quaternion_from_euler, quaternion_rotation

G_N = np.array([0.0, 0.0, 9.81])
DT = 0.01


def _state(p, v, q):
    return InsState(np.array(p, float), np.array(v, float), np.array(q, float), np.zeros(3), np.zeros(3))


def test_constant_acceleration_is_integrated_exactly():
    q = np.array(quaternion_from_euler(0.1, -0.2, 2.0))
    R = quaternion_rotation(q)
    a = np.array([0.3, -0.1, 0.05])                       # NED
    f_b = R.T @ (a - G_N)                                  # what the accelerometer reads
    s = _state([1.0, 2.0, 3.0], [0.5, 0.0, -0.1], q)
    for _ in range(1000):
        s = mechanise(s, f_b, np.zeros(3), DT)
    t = 1000 * DT
    np.testing.assert_allclose(s.p, np.array([1.0, 2.0, 3.0]) + np.array([0.5, 0.0, -0.1]) * t + 0.5 * a * t * t,
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(s.v, np.array([0.5, 0.0, -0.1]) + a * t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(s.q, q, rtol=0, atol=1e-12)


def test_a_constant_rate_turn_at_rest_is_exact():
    w = np.array([0.02, -0.05, 0.3])                       # rad/s, body
    q0 = np.array(quaternion_from_euler(0.05, 0.1, -1.0))
    s = _state([0.0, 0.0, 5.0], [0.0, 0.0, 0.0], q0)
    for k in range(2000):
        R = quaternion_rotation(quaternion_multiply(q0, rotation_vector_quaternion(w * k * DT)))
        s = mechanise(s, R.T @ -G_N, w, DT)                # at rest: the specific force is -g, rotating
    truth = quaternion_multiply(q0, rotation_vector_quaternion(w * 2000 * DT))
    np.testing.assert_allclose(s.q, truth, rtol=0, atol=1e-9)
    np.testing.assert_allclose(s.p, [0.0, 0.0, 5.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(s.v, 0.0, rtol=0, atol=1e-9)


def _circle(t, U=1.0, r=0.1, depth=10.0):
    """A level circle at constant speed: pose, NED velocity and acceleration, quaternion, body rate."""
    psi = r * t
    p = np.array([U / r * math.sin(psi), U / r * (1 - math.cos(psi)), depth])
    v = U * np.array([math.cos(psi), math.sin(psi), 0.0])
    a = U * r * np.array([-math.sin(psi), math.cos(psi), 0.0])
    q = np.array(quaternion_from_euler(0.0, 0.0, psi))
    return p, v, a, q, np.array([0.0, 0.0, r])


def _fly(filt, rng, steps, b_a, b_g, errors, dropout=None, std=None):
    """The filter through the circle: IMU at 100 Hz (with the true biases and white noise), AHRS at
    100 Hz, DVL at 5 Hz, depth at 10 Hz, position fix at 1 Hz. Yields (k, truth) after each step."""
    std = std or {"dvl": 0.01, "depth": 0.01, "fix": 0.05, "att": np.array([0.0035, 0.0035, 0.0087])}
    for k in range(steps):
        p, v, a, q, w = _circle(k * DT)
        R = quaternion_rotation(q)
        f_m = R.T @ (a - G_N) + b_a + rng.normal(scale=errors.accel_noise / math.sqrt(DT), size=3)
        w_m = w + b_g + rng.normal(scale=errors.gyro_noise / math.sqrt(DT), size=3)
        filt.predict(f_m, w_m, DT)
        p, v, a, q, w = _circle((k + 1) * DT)
        R = quaternion_rotation(q)
        euler = np.array(euler_from_quaternion(*q))
        filt.attitude(euler + rng.normal(scale=std["att"]), std["att"])
        if (k + 1) % 20 == 0 and not (dropout and dropout[0] <= (k + 1) * DT < dropout[1]):
            filt.dvl(R.T @ v + rng.normal(scale=std["dvl"], size=3), std["dvl"])
        if (k + 1) % 10 == 0:
            filt.depth(p[2] + rng.normal(scale=std["depth"]), std["depth"])
        if (k + 1) % 100 == 0:
            filt.position_fix(p[:2] + rng.normal(scale=std["fix"], size=2), std["fix"])
        yield k, (p, v, q)


def test_a_constant_accelerometer_bias_is_estimated_within_10_percent_in_60_s():
    consumer = dataclasses.replace(TACTICAL_MEMS, accel_bias_std=0.05, gyro_bias_std=1e-3)
    rng = np.random.default_rng(1)
    b_a = np.array([0.04, -0.03, 0.05])                    # m/s^2: a consumer MEMS's few mg
    p0, v0, _, q0, _ = _circle(0.0)
    filt = InertialFilter(np.r_[p0, euler_from_quaternion(*q0)], np.r_[quaternion_rotation(q0).T @ v0, 0, 0, 0.1],
                          errors=consumer)
    for _ in _fly(filt, rng, 6000, b_a, np.zeros(3), consumer):
        pass
    np.testing.assert_allclose(filt.state.b_a, b_a, rtol=0.10)
    # a 99.9% gate refuses about one consistent innovation in a thousand, and nothing else
    for name, nis in filt.nis.items():
        assert filt.rejected.get(name, 0) <= max(3, 0.003 * len(nis)), name


@pytest.mark.slow
def test_the_filter_is_consistent_nees_inside_its_interval():
    runs, steps = 24, 400
    nees = np.zeros((runs, steps))
    errors = TACTICAL_MEMS
    P0_std = np.r_[[0.1] * 3, [0.05] * 3, [0.01] * 3, [errors.accel_bias_std] * 3, [errors.gyro_bias_std] * 3]
    for m in range(runs):
        rng = np.random.default_rng([2026, m])
        b_a = rng.normal(scale=errors.accel_bias_std, size=3)
        b_g = rng.normal(scale=errors.gyro_bias_std, size=3)
        p0, v0, _, q0, _ = _circle(0.0)
        # the filter starts off the truth by a draw from its own P0
        e0 = rng.normal(scale=P0_std)
        q_start = quaternion_multiply(q0, rotation_vector_quaternion(-e0[6:9]))
        filt = InertialFilter(np.r_[p0 - e0[:3], euler_from_quaternion(*q_start)], np.zeros(6), P0_std=P0_std,
                              errors=errors)
        filt.state.v = v0 - e0[3:6]
        for k, (p, v, q) in _fly(filt, rng, steps, b_a, b_g, errors):
            e = filt.error_against(p, v, q, b_a, b_g)
            nees[m, k] = e @ np.linalg.solve(filt.P, e)
    mean = nees.mean(axis=0)
    lo, hi = chi2.ppf([0.025, 0.975], 15 * runs) / runs
    inside = np.mean((mean >= lo) & (mean <= hi))
    assert inside >= 0.85, f"average NEES inside [{lo:.1f}, {hi:.1f}] on {inside:.0%} of steps (mean {mean.mean():.1f})"
    assert np.all(np.linalg.eigvalsh(filt.P) > 0) and np.allclose(filt.P, filt.P.T)


def test_a_dvl_dropout_drifts_gracefully_and_recovers():
    rng = np.random.default_rng(3)
    p0, v0, _, q0, _ = _circle(0.0)
    filt = InertialFilter(np.r_[p0, euler_from_quaternion(*q0)], np.r_[quaternion_rotation(q0).T @ v0, 0, 0, 0.1])
    errs = []
    for _k, (_p, v, _q) in _fly(filt, rng, 6000, np.array([2e-3, -1e-3, 1e-3]), np.zeros(3), TACTICAL_MEMS,
                             dropout=(20.0, 40.0)):
        errs.append(np.linalg.norm(filt.state.v - v))
    errs = np.array(errs)
    before, during, after = errs[1000:2000].max(), errs[2000:4000].max(), errs[5000:].max()
    assert during > before                                 # without bottom lock the velocity drifts ...
    assert during < 0.1                                    # ... gracefully (the fixes and depth still aid)
    assert after < 2 * before                              # and it recovers once the DVL is back


def test_a_position_fix_outlier_is_gated():
    rng = np.random.default_rng(4)
    p0, v0, _, q0, _ = _circle(0.0)
    filt = InertialFilter(np.r_[p0, euler_from_quaternion(*q0)], np.r_[quaternion_rotation(q0).T @ v0, 0, 0, 0.1])
    for _ in _fly(filt, rng, 1000, np.zeros(3), np.zeros(3), TACTICAL_MEMS):
        pass
    p_before = filt.state.p.copy()
    assert filt.position_fix(p_before[:2] + [10.0, 0.0], 0.05) is False      # a 10 m jump
    np.testing.assert_array_equal(filt.state.p, p_before)                     # changes nothing
    assert filt.rejected.get("fix") == 1
    assert filt.nis["fix"][-1] > chi2.ppf(0.999, 2)


@pytest.mark.parametrize("frozen_at", [5.0])
def test_a_stuck_depth_sensor_shows_in_its_innovations(frozen_at):
    # the vehicle dives at 0.2 m/s; the depth sensor freezes: its normalised innovations grow
    # until the gate refuses them, while the DVL keeps the estimate on the truth
    rng = np.random.default_rng(5)
    q = np.array(quaternion_from_euler(0.0, 0.0, 0.0))
    filt = InertialFilter(np.zeros(6), np.r_[0.5, 0, 0.2, 0, 0, 0])
    v = np.array([0.5, 0.0, 0.2])
    stuck = None
    for k in range(2000):
        t = (k + 1) * DT
        f_m = -G_N + rng.normal(scale=TACTICAL_MEMS.accel_noise / math.sqrt(DT), size=3)
        filt.predict(f_m, rng.normal(scale=TACTICAL_MEMS.gyro_noise / math.sqrt(DT), size=3), DT)
        filt.attitude(np.zeros(3) + rng.normal(scale=0.0035, size=3), np.full(3, 0.0035))
        if (k + 1) % 20 == 0:
            filt.dvl(v + rng.normal(scale=0.01, size=3), 0.01)
        if (k + 1) % 10 == 0:
            z = v[2] * t if t < frozen_at else stuck
            stuck = z if t < frozen_at else stuck
            filt.depth(z + rng.normal(scale=0.01), 0.01)
    nis = np.array(filt.nis["depth"])
    healthy, frozen = nis[: int(frozen_at * 10) - 1], nis[int(frozen_at * 10) + 20:]
    assert healthy.mean() < 3.0                            # about 1 while the sensor works
    assert frozen.mean() > 10 * healthy.mean()             # the innovations say it is stuck
    assert filt.rejected.get("depth", 0) > 50
    assert abs(filt.state.p[2] - v[2] * 20.0) < 0.2        # the estimate follows the dive regardless
    assert q[0] == 1.0


def test_the_imu_reads_gravity_at_rest_and_the_lever_arm_in_a_turn():
    from auvtrack.blocks.navigation.imu import imu, specific_force

    eta = np.r_[0.0, 0.0, 5.0, 0.1, -0.2, 1.0]
    R = quaternion_rotation(np.array(quaternion_from_euler(*eta[3:])))
    np.testing.assert_allclose(specific_force(eta, np.zeros(6), np.zeros(6)), R.T @ -G_N, atol=1e-12)
    # spinning at r about z, an IMU 0.5 m ahead feels the centripetal acceleration r^2 * 0.5 inwards
    nu = np.r_[0.0, 0.0, 0.0, 0.0, 0.0, 0.4]
    f = specific_force(np.zeros(6), nu, np.zeros(6), lever_arm=(0.5, 0.0, 0.0))
    np.testing.assert_allclose(f, [-0.4 ** 2 * 0.5, 0.0, -9.81], atol=1e-12)
    block = imu(0.01, seed=3)
    x0 = block.initial_state(None, None)
    u = np.r_[eta, np.zeros(6), np.zeros(6)]
    a, b = block.output(0.02, x0, u), block.output(0.02, x0, u)
    np.testing.assert_array_equal(a, b)                                   # a pure function of (seed, step)
    noise = a - np.r_[R.T @ -G_N, 0, 0, 0] - x0
    assert 0 < np.abs(noise[:3]).max() < 5 * TACTICAL_MEMS.accel_noise / math.sqrt(0.01)
    assert np.all(np.isnan(imu(0.01, rate_hz=50.0).output(0.01, np.zeros(6), u)))   # no sample at 50 Hz
    with pytest.raises(ValueError, match="does not divide"):
        imu(0.01, rate_hz=30.0)


def test_the_ins_in_the_closed_loop_beats_its_sensors():
    # feedback through the inertial filter (the IMU on the plant's acceleration, the default
    # suite aiding it); 20 s of the paper's line
    from auvtrack.experiments import compute_metrics, run

    # fused: the filterpy-based filter itself (test_estimator_kernels checks the compiled loop against it)
    r = run("line", "anitsmc", duration=20.0, feedback="kf", estimator_kind="ins", seed=1, method="fused")
    m = compute_metrics(r, steady_from=10.0)
    assert m["est_rms_eta"][0] < m["meas_rms_eta"][0] / 3                 # position: under a third of the fix's
    assert m["est_rms_nu"][0] < m["meas_rms_nu"][0] / 2                   # velocity: under half the DVL's
    assert m["est_rms_eta"][1] < m["meas_rms_eta"][1] / 3                 # attitude: better than the AHRS
    again = run("line", "anitsmc", duration=2.0, feedback="kf", estimator_kind="ins", seed=1, method="fused")
    np.testing.assert_array_equal(again.signals["eta_hat"], r.signals["eta_hat"][:, :again.t.size])
    # the metrics' NEES, vectorised over the run, against the filter's own error at a few steps
    from auvtrack.blocks.navigation.ins import ins_logged_states
    from auvtrack.experiments.metrics import nees_series
    from auvtrack.plant.kinematics import J1

    nees, logged, sig = nees_series(r.signals), ins_logged_states(r.signals["ins_state"]), r.signals
    filt = InertialFilter(np.zeros(6), np.zeros(6))
    for k in (50, 1000, 1999):
        s = filt.state
        s.p, s.v, s.q, s.b_a, s.b_g = (logged[key][:, k] for key in ("p", "v", "q", "b_a", "b_g"))
        eta, nu = sig["eta"][:, k], sig["nu"][:, k]
        e = filt.error_against(eta[:3], J1(*eta[3:]) @ nu[:3], np.array(quaternion_from_euler(*eta[3:])),
                               sig["imu_bias"][:3, k], sig["imu_bias"][3:, k])
        assert nees[k] == pytest.approx(e @ np.linalg.solve(logged["P"][k], e), rel=1e-9)
    assert 5 < m["nees_mean"] < 40


def test_the_rotation_vector_between_two_attitudes_inverts_the_exponential(rng):
    from auvtrack.blocks.navigation.ins import rotation_vector_between

    q0 = np.array([np.array(quaternion_from_euler(*rng.uniform(-1.2, 1.2, 3))) for _ in range(50)])
    phi = rng.normal(scale=0.8, size=(50, 3))
    phi[0] = 0.0
    phi[1] = [1e-9, -2e-9, 3e-10]                                        # the small-angle branch
    q1 = np.array([quaternion_multiply(a, rotation_vector_quaternion(p)) for a, p in zip(q0, phi, strict=True)])
    np.testing.assert_allclose(rotation_vector_between(q0, q1), phi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rotation_vector_between(q0[3], -q1[3]), phi[3], atol=1e-12)   # -q is q


def test_sensor_faults_in_the_closed_loop_as_reproduce_measures_them():
    # the three faults of reproduce --noisy in one 30 s run of the line, each in its own window:
    # the DVL lost for 5 s, one fix 10 m off, the depth sensor stuck for 5 s while the line descends
    import dataclasses

    from auvtrack.blocks.navigation.sensors import SensorFault
    from auvtrack.experiments import get_scenario, run
    from auvtrack.experiments.metrics import sensor_fault_metrics

    faults = (SensorFault("dropout", (6, 7, 8), 5.0, 10.0),
              SensorFault("offset", (0, 1), 12.0, 12.5, offset=(10.0, 0.0)),
              SensorFault("stuck", (2,), 16.0, 21.0))
    sc = dataclasses.replace(get_scenario("line"), name="line_faults", sensor_faults=faults)
    r = run(sc, "anitsmc", duration=30.0, feedback="kf", estimator_kind="ins", seed=2, method="fused")
    dropout, outlier, stuck = (sensor_fault_metrics(r, f, settle_s=2.0, span_s=3.0) for f in faults)
    assert dropout["aiding"] == "dvl" and dropout["refused_in_window"] == 0     # no samples, nothing to refuse
    assert np.isnan(r.signals["nu_m"][0][(r.t >= 5.0) & (r.t < 10.0 - 1e-9)]).all()
    assert dropout["vel_est_rms_during"] > dropout["vel_est_rms_before"]       # the velocity drifts ...
    assert dropout["pos_est_max_during"] < 0.15                                # ... gracefully: the fixes hold it
    assert dropout["vel_est_rms_after"] < 1.5 * dropout["vel_est_rms_before"]  # and recovers
    assert outlier["aiding"] == "fix" and outlier["refused_in_window"] == 1 and outlier["refused_elsewhere"] == 0
    assert outlier["nis_max_during"] > 1000 * outlier["nis_gate"]
    assert outlier["pos_est_max_after"] < 3 * outlier["pos_est_rms_before"]
    assert stuck["aiding"] == "depth" and stuck["first_refusal_after_onset_s"] < 5.0
    assert stuck["nis_max_during"] > stuck["nis_gate"] > stuck["nis_median_before"]
    assert stuck["pos_est_max_during"] < 0.15


def test_a_refused_outlier_is_as_if_its_sample_never_came_and_a_dropout_moves_the_estimate():
    # the noise is a function of (seed, step): runs that differ only in a sensor fault differ
    # by what the filter let in, and a refused outlier lets in nothing
    import dataclasses

    from auvtrack.blocks.navigation.sensors import SensorFault
    from auvtrack.experiments import get_scenario, run
    from auvtrack.experiments.metrics import sensor_fault_metrics

    outlier = SensorFault("offset", (0, 1), 6.0, 6.5, offset=(0.0, 10.0))
    dropout = SensorFault("dropout", (6, 7, 8), 9.5, 10.5)
    lost = SensorFault("dropout", (0, 1), 6.0, 6.5)

    def flown(*faults):
        sc = dataclasses.replace(get_scenario("line"), name="line_faults", sensor_faults=faults)
        return run(sc, "anitsmc", duration=12.0, feedback="kf", estimator_kind="ins", seed=3, method="fused")

    faulty, without_the_sample, clean = flown(outlier, dropout), flown(lost), flown()
    refused = sensor_fault_metrics(faulty, outlier, settle_s=1.0, span_s=2.0, reference=without_the_sample)
    assert refused["refused_in_window"] == 1 and refused["pos_est_change_max"] == 0.0
    # against the clean run it moved: the fix it replaced is missing
    assert sensor_fault_metrics(faulty, outlier, settle_s=1.0, span_s=2.0, reference=clean)["pos_est_change_max"] > 0
    moved = sensor_fault_metrics(faulty, dropout, settle_s=0.5, span_s=1.0, reference=clean)
    assert 1e-5 < moved["pos_est_change_max"] < 0.05
    assert "pos_est_change_max" not in sensor_fault_metrics(faulty, dropout, settle_s=0.5, span_s=1.0)
    short = run("line", "anitsmc", duration=1.0, feedback="kf", estimator_kind="ins", seed=3, method="fused")
    with pytest.raises(ValueError, match="other sample times"):
        sensor_fault_metrics(faulty, outlier, reference=short)


def test_a_fault_the_filter_does_not_read_is_refused_by_the_metrics():
    import types

    from auvtrack.blocks.navigation.sensors import SensorFault
    from auvtrack.experiments.metrics import sensor_fault_metrics

    with pytest.raises(ValueError, match="hits no single aiding"):
        sensor_fault_metrics(types.SimpleNamespace(t=np.arange(3.0), signals={"ins_state": np.zeros((253, 3))}),
                             SensorFault("dropout", (9, 10, 11), 0.0, 1.0))


def test_the_ahrs_noise_in_the_body_frame_is_the_euler_angles_mapped_by_their_jacobian():
    # the attitude residual is log(q^* q_measured): its noise is J diag(std^2) J^T with J the
    # derivative of that residual with respect to the measured Euler angles, here by central
    # differences; pitched, the heading's noise reaches the body's roll axis
    from auvtrack.blocks.navigation.ins import rotation_vector_between
    from auvtrack.blocks.navigation.strapdown import euler_noise_in_body

    std = np.array([0.0035, 0.0035, 0.0087])
    for euler in ([0.0, 0.0, 0.3], [0.2, -0.96, 2.5], [-0.4, 0.7, -1.0]):
        q = np.array(quaternion_from_euler(*euler))
        J = np.empty((3, 3))
        for i in range(3):
            d = np.zeros(3)
            d[i] = 1e-6
            J[:, i] = (rotation_vector_between(q, np.array(quaternion_from_euler(*(euler + d))))
                       - rotation_vector_between(q, np.array(quaternion_from_euler(*(euler - d))))) / 2e-6
        np.testing.assert_allclose(euler_noise_in_body(euler[0], euler[1], std), J @ np.diag(std ** 2) @ J.T,
                                   rtol=1e-6, atol=1e-14)
    level = euler_noise_in_body(0.0, 0.0, std)
    np.testing.assert_allclose(level, np.diag(std ** 2), rtol=0, atol=1e-18)   # level: the Euler angles are body axes
    pitched = euler_noise_in_body(0.0, -0.96, std)
    assert pitched[0, 0] > 4 * std[0] ** 2 and pitched[0, 2] != 0.0          # the heading's noise, as roll


@pytest.mark.slow
def test_the_inertial_filter_s_covariance_settles_at_the_limit():
    # the filter's steady-state position covariance on the level circle, 60-120 s (after each
    # step's aiding), against the limit (before it): within 3%, the filter's attitude coupling
    # and the aiding's own step between them
    rng = np.random.default_rng(3)
    p0, v0, _, q0, _ = _circle(0.0)
    filt = InertialFilter(np.r_[p0, euler_from_quaternion(*q0)], np.r_[quaternion_rotation(q0).T @ v0, 0, 0, 0.1],
                          errors=TACTICAL_MEMS)
    variances = [np.diag(filt.P)[:3].copy() for k, _ in _fly(filt, rng, 12000, np.zeros(3), np.zeros(3), TACTICAL_MEMS)
                 if k >= 6000]
    np.testing.assert_allclose(np.sqrt(np.mean(variances, axis=0)), position_information_limit(0.01), rtol=0.03)


def test_the_limit_follows_the_sensors():
    base = position_information_limit(0.01)
    # a fix twice as good, a DVL twice as good: each lowers the horizontal limit, not the depth's
    better_fix = [dataclasses.replace(g, std=(0.025, 0.025)) if g.channels == (0, 1) else g for g in DEFAULT_SUITE]
    better_dvl = [dataclasses.replace(g, std=(0.005,) * 3) if g.channels == (6, 7, 8) else g for g in DEFAULT_SUITE]
    for suite in (better_fix, better_dvl):
        limit = position_information_limit(0.01, suite)
        assert np.all(limit[:2] < 0.9 * base[:2])
    assert position_information_limit(0.01, better_fix)[2] == pytest.approx(base[2], rel=1e-6)
    # a worse IMU raises it
    assert np.all(position_information_limit(0.01, errors=dataclasses.replace(TACTICAL_MEMS, accel_noise=1e-2)) > base)


def test_a_suite_the_limit_cannot_read_is_refused():
    no_dvl = [g for g in DEFAULT_SUITE if g.channels != (6, 7, 8)]
    with pytest.raises(ValueError, match=r"does not measure channel\(s\) \[6, 7, 8\]"):
        position_information_limit(0.01, no_dvl)
    uneven = [dataclasses.replace(g, std=(0.01, 0.01, 0.03)) if g.channels == (6, 7, 8) else g for g in DEFAULT_SUITE]
    with pytest.raises(ValueError, match="the same on its three"):
        position_information_limit(0.01, uneven)
    perfect_fix = [dataclasses.replace(g, std=(0.0, 0.0)) if g.channels == (0, 1) else g for g in DEFAULT_SUITE]
    with pytest.raises(ValueError, match=r"channel\(s\) \[0, 1\] have no noise"):
        position_information_limit(0.01, perfect_fix)
