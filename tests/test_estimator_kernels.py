"""The noisy loop's kernels against their reference paths: the inertial filter's and the EKF's
compiled updates against the filterpy-based Python blocks, step by step on the same seeded
inputs (sensors and IMU on a closed-form trajectory, with faults), to 1e-9; the sensors' noise
as a pure function of (seed, stream, step); and (slow) the whole noisy loops compiled against
the same diagrams run in Python."""

import math

import numpy as np
import pytest

import auvtrack
from auvtrack.blocks.navigation.imu import imu as make_imu
from auvtrack.blocks.navigation.ins import ins_estimator
from auvtrack.blocks.navigation.sensors import SensorFault
from auvtrack.core.jit import JIT_ENABLED
from auvtrack.core.noise import check_seed, gaussian_noise

DT = 0.01
# one of each fault, the outlier inside the filters' gates' reach: both paths must refuse it
FAULTS = (SensorFault("offset", (0, 1), 5.0, 5.005, offset=(10.0, 10.0)), SensorFault("dropout", (6, 7, 8), 7.0, 9.0),
          SensorFault("stuck", (2,), 10.0, 12.0))


def _circle(t, U=0.8, r=0.1, depth=10.0):
    """A level turn at constant speed, descending slowly: ``eta``, ``nu``, ``nu_dot``."""
    psi = r * t
    eta = np.array([U / r * math.sin(psi), U / r * (1 - math.cos(psi)), depth + 0.1 * t, 0.0, 0.0, psi])
    return eta, np.array([U, 0.0, 0.1, 0.0, 0.0, r]), np.zeros(6)


def _drive(block, inputs, steps, x0):
    """Step ``block``'s Python path and its kernel from the same state: the largest difference
    of the next state (per range of states, relative to that range's largest value) and of
    the output over the steps, and the Python path's last state."""
    kern, x = block.kernel, x0
    worst_x, worst_y = 0.0, 0.0
    for k in range(steps):
        t, u = k * DT, inputs(k)
        x_py = block._rhs(t, x, u)
        x_kernel = kern.update(t, x, u, kern.params)
        worst_x = max(worst_x, np.max(np.abs(x_py - x_kernel) / np.maximum(1.0, np.abs(x_py))))
        worst_y = max(worst_y, np.max(np.abs(block._out(t, x, u) - kern.output(t, x, u, kern.params))))
        x = x_py
    return worst_x, worst_y, x


def _measured(seed, steps, with_imu=False):
    sens = auvtrack.sensors(dt=DT, seed=seed, faults=FAULTS)
    imu = make_imu(DT, seed=seed)
    xs, xi = sens.initial_state(), imu.initial_state()
    rows = []
    for k in range(steps):
        eta, nu, nu_dot = _circle(k * DT)
        row = sens.output(k * DT, xs, np.r_[eta, nu])
        if with_imu:
            row = np.r_[row, imu.output(k * DT, xi, np.r_[eta, nu, nu_dot])]
            xi = imu._rhs(k * DT, xi, np.r_[eta, nu, nu_dot])
        rows.append(row)
        xs = sens._rhs(k * DT, xs, np.r_[eta, nu])
    return np.array(rows)


# Each kernel test compiles a filter's kernel cold (the INS's 10 s of CPU, the EKF's 5 s): they
# run in .ci/run's second pass, with the other cold compiles
@pytest.mark.slow
def test_the_inertial_filter_kernel_is_the_filterpy_filter_step_by_step():
    est = ins_estimator(DT)
    steps = 1300
    z = _measured(4, steps, with_imu=True)
    eta0, nu0, _ = _circle(0.0)
    worst_x, worst_y, x = _drive(est, lambda k: z[k], steps, est.initial_state(np.r_[eta0, nu0]))
    assert worst_x < 1e-9 and worst_y < 1e-9
    refused = dict(zip(("fix", "depth", "attitude", "dvl"), x[-8:-4], strict=True))
    # the outlier and the stuck depth went through the gate
    assert refused["fix"] >= 1 and refused["depth"] >= 1


@pytest.mark.slow
def test_the_ekf_kernel_is_filterpys_extended_kalman_filter_step_by_step(odin):
    est = auvtrack.estimator(odin.scaled(0.8), dt=DT, kind="ekf", bias_std=0.5)
    steps = 1300
    z = _measured(5, steps)
    thrust = np.random.default_rng(0).normal(scale=20.0, size=(steps, odin.n_thrusters))
    eta0, nu0, _ = _circle(0.0)
    # its Jacobian is a forward difference (h = 1e-6): rounding in the state comes back 1e6 times
    # larger in P, so P agrees to about 1e-10 of its largest entry, the state to 1e-15
    worst_x, worst_y, x = _drive(est, lambda k: np.r_[z[k], thrust[k]], steps, est.initial_state(np.r_[eta0, nu0]))
    assert worst_x < 1e-9 and worst_y < 1e-9
    n_groups = len(est.parameters["groups"])
    rejected, missing = x[-1 - n_groups:-1], x[-1]
    assert rejected[0] >= 1 and missing == 0                          # the fix's outlier; dropouts are whole
    assert rejected[1] >= 5                                           # the stuck depth: the gate's reset (after 5) ran


def test_only_the_ekf_and_the_ins_have_kernels_the_ukf_and_kf_stay_python(odin):
    kinds = {kind: auvtrack.estimator(odin.scaled(0.8), dt=DT, kind=kind).kernel for kind in ("ukf", "ekf", "kf")}
    assert kinds["ekf"] is not None and kinds["ukf"] is None and kinds["kf"] is None


def test_the_sensors_noise_is_a_pure_function_of_seed_stream_and_step():
    a = gaussian_noise(11, 0, 500, 12)
    assert np.array_equal(a, gaussian_noise(11, 0, 500, 12))            # no state: drawn again, the same
    assert np.array_equal(a[:5], gaussian_noise(11, 0, 500, 5))         # the i-th sample does not depend on n
    for other in (gaussian_noise(12, 0, 500, 12), gaussian_noise(11, 1, 500, 12), gaussian_noise(11, 0, 501, 12)):
        assert not np.any(a == other)
    # standard normal, independent from step to step and stream to stream: 2e5 samples
    x = np.array([gaussian_noise(3, s, k, 20) for s in range(2) for k in range(5000)])
    flat = x.ravel()
    assert abs(flat.mean()) < 5 / math.sqrt(flat.size) and abs(flat.std() - 1) < 0.01
    assert abs(np.mean(np.abs(flat) > 1.959964) - 0.05) < 0.003          # the tails of a normal, not a uniform's
    for lagged in (np.corrcoef(x[:4999].ravel(), x[1:5000].ravel())[0, 1],     # step k against k + 1
                   np.corrcoef(x[:5000].ravel(), x[5000:].ravel())[0, 1],      # stream 0 against stream 1
                   np.corrcoef(x[:, :-1].ravel(), x[:, 1:].ravel())[0, 1]):    # sample i against i + 1
        assert abs(lagged) < 5 / math.sqrt(flat.size / 2)


def test_a_sensor_sample_is_truth_plus_the_noise_of_its_step():
    # the kernel against its model written out: at each sample, truth + std * noise(seed, 0, k)
    sens = auvtrack.sensors(dt=DT, seed=9)
    std = sens.parameters["std"]
    x = sens.initial_state()
    for k in range(0, 101):
        eta, nu, _ = _circle(k * DT)
        truth = np.r_[eta, nu]
        y = sens.output(k * DT, x, truth)
        expected = truth + (std * gaussian_noise(9, 0, k, 12) if k else 0.0)      # t = 0 is noise-free
        expected[3:6] = auvtrack.core.wrap_angle(expected[3:6])
        sampled = np.isfinite(y)
        assert sampled[3:6].all() and sampled[0:2].tolist() == [k % 100 == 0] * 2 and sampled[6] == (k % 20 == 0)
        np.testing.assert_allclose(y[sampled], expected[sampled], rtol=0, atol=1e-15)
        x = sens._rhs(k * DT, x, truth)


@pytest.mark.parametrize("seed", [-1, 2**63, 1.5, True, "1"])
def test_a_bad_seed_is_refused(seed):
    with pytest.raises(ValueError, match="seed must be an integer"):
        check_seed(seed, "sensors")
    with pytest.raises(ValueError, match="block 'sensors': seed must be an integer"):
        auvtrack.sensors(dt=DT, seed=seed)


@pytest.mark.slow
@pytest.mark.skipif(not JIT_ENABLED, reason="numba is not installed or NUMBA_DISABLE_JIT is set")
@pytest.mark.parametrize("feedback, kind, tolerance", [("kf", "ins", 1e-9), ("raw", "ukf", 0.0), ("kf", "ekf", 1e-7)])
def test_the_noisy_loop_compiled_follows_the_python_blocks(feedback, kind, tolerance):
    # the whole closed loop, sensors to thrusters: the compiled loop of the blocks' kernels
    # against the same diagram in Python (filterpy's filters). The EKF's forward-difference
    # Jacobian returns rounding a million times larger, and the loop feeds it back: 1e-7 in 2 s
    from auvtrack.experiments import run

    T = 2.0
    compiled = run("line", "anitsmc", duration=T, feedback=feedback, estimator_kind=kind, seed=1, method="compiled")
    python = run("line", "anitsmc", duration=T, feedback=feedback, estimator_kind=kind, seed=1, method="fused")
    assert compiled.method == "compiled" and python.method == "fused"
    for key in ("eta", "nu", "eta_hat", "nu_hat", "tau_c"):
        scale = max(1.0, np.abs(python.signals[key]).max())
        np.testing.assert_allclose(compiled.signals[key], python.signals[key], rtol=0, atol=tolerance * scale,
                                   err_msg=key)
