import numpy as np
import pytest

import auvtrack
from auvtrack import SensorGroup
from auvtrack.blocks.sensing import DEFAULT_SUITE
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
