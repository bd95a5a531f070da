import numpy as np
import pytest

import auvtrack
from auvtrack import SensorGroup
from auvtrack.blocks.navigation.sensors import DEFAULT_SUITE, SensorFault
from auvtrack.core import wrap_angle
from auvtrack.sim import simulate


def _measure(seed, T=3.0, dt=0.01, x=None):
    s = auvtrack.sensors(dt=dt, seed=seed)
    t = np.arange(0, T + dt / 2, dt)
    x = np.r_[1.0, 2.0, 3.0, 0.1, -0.2, 3.1, 0.5, 0.1, 0.0, 0.01, 0.02, 0.03] if x is None else x
    U = np.tile(x[:, None], (1, t.size))
    return t, simulate(s, t, U, 0, method="stepper").outputs, x


def test_rates_and_noise_levels():
    t, y, x = _measure(1, T=20.0)
    for g in DEFAULT_SUITE:
        ch = list(g.channels)
        present = np.isfinite(y[ch[0]])
        assert present.sum() == int(round(20.0 * g.rate_hz)) + 1       # one sample per period, t = 0 included
        err = y[np.ix_(ch, present)] - x[ch, None]
        err = wrap_angle(err)
        err = err[:, 1:]                                               # t = 0 is noise-free
        for i, sd in enumerate(g.std):
            n = err.shape[1]
            assert abs(err[i].std() - sd) < 4 * sd / np.sqrt(2 * n) + 1e-12, g.name


def test_same_seed_same_noise_different_seed_different():
    _, a, _ = _measure(7)
    _, b, _ = _measure(7)
    _, c, _ = _measure(8)
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_array_equal(a[np.isfinite(a)], b[np.isfinite(b)])
    assert np.nanmax(np.abs(a - c)) > 1e-4


def test_heading_is_wrapped():
    _, y, _ = _measure(1, x=np.r_[0, 0, 0, 0, 0, 3 * np.pi + 0.2, np.zeros(6)])
    assert np.nanmax(np.abs(y[5])) <= np.pi
    assert wrap_angle(y[5, 0] - (0.2 - np.pi)) == pytest.approx(0, abs=1e-12)


def test_bias_is_added():
    suite = (SensorGroup("depth", (2,), (0.0,), 10.0, bias=(0.3,)),)
    s = auvtrack.sensors(suite, dt=0.01)
    y = s.output(0.0, np.zeros(12), np.r_[0, 0, 1.0, np.zeros(9)])
    assert y[2] == pytest.approx(1.3) and np.all(np.isnan(np.delete(y, 2)))


@pytest.mark.parametrize("group, match", [
    (SensorGroup("bad", (0,), (-0.1,), 1.0), r"sensor 'bad'.*std must be >= 0"),
    (SensorGroup("slow", (0,), (0.1,), 3.0), r"sensor 'slow'.*does not divide the sample rate"),
    (SensorGroup("far", (12,), (0.1,), 1.0), r"sensor 'far'.*channels"),
    (SensorGroup("b", (0, 1), (0.1,), 1.0, bias=(1.0,)), r"sensor 'b'.*bias"),
])
def test_bad_sensor_spec(group, match):
    with pytest.raises(ValueError, match=match):
        auvtrack.sensors((group,), dt=0.01)


def test_nan_truth_is_refused():
    s = auvtrack.sensors(dt=0.01)
    with pytest.raises(ValueError, match="not finite"):
        s.output(0.0, np.zeros(12), np.full(12, np.nan))


def _faulty(faults, T=10.0, dt=0.01, seed=3):
    t = np.arange(0, T + dt / 2, dt)
    # a vehicle descending at 0.2 m/s: a stuck depth sensor is soon wrong
    X = np.tile(np.r_[1.0, 2.0, 3.0, 0.1, -0.2, 3.1, 0.5, 0.1, 0.0, 0.01, 0.02, 0.03][:, None], (1, t.size))
    X[2] = 3.0 + 0.2 * t
    clean = simulate(auvtrack.sensors(dt=dt, seed=seed), t, X, 0, method="stepper").outputs
    faulty = simulate(auvtrack.sensors(dt=dt, seed=seed, faults=faults), t, X, 0, method="stepper").outputs
    return t, clean, faulty


def test_a_dropout_removes_exactly_its_window_s_samples():
    t, clean, faulty = _faulty([SensorFault("dropout", (6, 7, 8), 2.0, 4.0)])
    inside = (t >= 2.0 - 1e-9) & (t < 4.0 - 1e-9)
    assert np.isfinite(clean[6:9, inside]).sum() == 3 * 10                     # 5 Hz for 2 s
    assert np.isnan(faulty[6:9, inside]).all()
    np.testing.assert_array_equal(faulty[:, ~inside], clean[:, ~inside])       # nothing else changes
    np.testing.assert_array_equal(faulty[np.r_[0:6, 9:12]], clean[np.r_[0:6, 9:12]])


def test_an_outlier_moves_its_one_sample_by_the_offset():
    t, clean, faulty = _faulty([SensorFault("offset", (0, 1), 5.0, 5.5, offset=(10.0, -2.0))])
    diff = faulty - clean
    moved = np.flatnonzero(np.nan_to_num(np.abs(diff)).sum(axis=0) > 0)
    assert moved.tolist() == [500]                                             # the 1 Hz fix at t = 5 s
    np.testing.assert_allclose(diff[0:2, 500], [10.0, -2.0], rtol=0, atol=1e-12)


def test_a_stuck_sensor_repeats_its_last_sample_then_comes_back():
    t, clean, faulty = _faulty([SensorFault("stuck", (2,), 4.0, 7.0)])
    last_good = clean[2, 390]                                                  # the 10 Hz sample at 3.9 s
    inside = (t >= 4.0 - 1e-9) & (t < 7.0 - 1e-9)
    samples = inside & np.isfinite(clean[2])
    np.testing.assert_array_equal(faulty[2, samples], last_good)
    np.testing.assert_array_equal(np.isnan(faulty[2]), np.isnan(clean[2]))    # its rate is kept
    np.testing.assert_array_equal(faulty[:, ~inside], clean[:, ~inside])
    assert np.all(clean[2, samples] - last_good > 0.01)                        # truth moved on


@pytest.mark.parametrize("fault, match", [
    (SensorFault("frozen", (2,), 1.0, 2.0), "unknown kind"),
    (SensorFault("dropout", (6, 7, 8), 3.0, 2.0), "start < end"),
    (SensorFault("offset", (0, 1), 1.0, 2.0), "one finite offset per channel"),
    (SensorFault("dropout", (6,), 1.0, 2.0, offset=(1.0,)), "only an 'offset' fault"),
])
def test_bad_sensor_faults_are_refused_by_what_is_wrong(fault, match):
    with pytest.raises(ValueError, match=match):
        auvtrack.sensors(dt=0.01, faults=[fault])


def test_a_fault_on_an_unmeasured_channel_is_refused():
    suite = [g for g in DEFAULT_SUITE if 2 not in g.channels]
    with pytest.raises(ValueError, match=r"not all measured by the suite"):
        auvtrack.sensors(suite, dt=0.01, faults=[SensorFault("stuck", (2,), 1.0, 2.0)])


def test_the_compiled_wrap_of_one_angle_is_wrap_angle():
    from auvtrack.core.angles import wrap_angle, wrapped

    a = np.r_[np.linspace(-20.0, 20.0, 4001), np.pi, -np.pi, 3 * np.pi, -3 * np.pi, 0.0, 1e-17, np.nan]
    out = np.array([wrapped(v) for v in a])
    np.testing.assert_array_equal(out, wrap_angle(a))                    # NaN stays NaN, +-pi goes to pi
    assert np.all((out[:-1] > -np.pi) & (out[:-1] <= np.pi))
