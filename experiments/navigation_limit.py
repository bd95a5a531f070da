"""The position accuracy a sensor suite allows: the information limit of DVL-aided inertial
dead reckoning between position fixes.

Per world axis a linear Kalman filter with the state ``[p, v, b_a]`` (position, velocity, the
accelerometer's bias along the axis) and the truth's own model: the IMU's white noise and
first-order Gauss-Markov bias drive the velocity, the DVL measures it, the position fix (the
depth sensor for the down axis) measures the position, each at its rate. It knows the attitude
exactly, so the tilt errors that reach a real inertial filter's velocity through gravity are not
in it: no filter of the same sensors does better on average. Its covariance does not depend on
the noise's draw, so it says what a target set against the sensors can expect of any one seed.
"""

import math

import numpy as np

from ..blocks.navigation.imu import TACTICAL_MEMS
from ..blocks.navigation.sensors import DEFAULT_SUITE, validate_suite

__all__ = ["position_information_limit", "position_aiding_std"]

#: The suite's channels (of ``[eta, nu]``) of the position aiding of each world axis, and the DVL's.
_POSITION_CHANNEL = (0, 1, 2)
_DVL_CHANNELS = (6, 7, 8)


def position_information_limit(dt, suite=None, errors=TACTICAL_MEMS, tol=1e-12, max_periods=100_000):
    """The steady-state position standard deviation of the best filter of a sensor suite.

    Parameters
    ----------
    dt : float
        The IMU's sample time (s); each sensor's rate must divide ``1 / dt``.
    suite : sequence of SensorGroup, optional
        The aiding sensors; default :data:`~auvtrack.blocks.navigation.sensors.DEFAULT_SUITE`. It must
        measure ``eta[0]``, ``eta[1]``, ``eta[2]`` and the three DVL channels ``nu[0:3]``, those
        with one standard deviation (a DVL whose noise is the same along its three beams'
        axes is the same in every world axis, whatever the attitude).
    errors : ImuErrors
        The IMU's true figures (not a filter's tuning of them).
    tol : float
        Convergence of the periodic steady state: the largest relative change of the covariance
        over one period of the aidings.
    max_periods : int

    Returns
    -------
    ndarray, shape (3,)
        Per world axis (north, east, down), the RMS over one period of the position's standard
        deviation (m) at each IMU instant before that instant's aiding, which is what the
        inertial filter block outputs.

    Raises
    ------
    ValueError
        The suite lacks a channel, its DVL's noise differs between axes, or the covariance did
        not settle in ``max_periods`` periods.

    Examples
    --------
    The default suite (a 5 cm fix at 1 Hz, 1 cm/s DVL at 5 Hz) on a tactical-grade IMU at 100 Hz:

    >>> from auvtrack.experiments.navigation_limit import position_information_limit
    >>> position_information_limit(0.01).round(4)
    array([0.0149, 0.0149, 0.0029])
    """
    std, every = _channels(dt, suite)
    dvl = std[list(_DVL_CHANNELS)]
    if np.ptp(dvl) > 0 or np.ptp(every[list(_DVL_CHANNELS)]) > 0:
        raise ValueError(f"position_information_limit: the DVL's noise and rate must be the same on its three "
                         f"axes (got std {dvl.tolist()} m/s); the limit of an anisotropic DVL depends on the attitude")
    return np.array([_axis_limit(dt, errors, std[c], int(every[c]), dvl[0], int(every[6]), tol, max_periods)
                     for c in _POSITION_CHANNEL])


def position_aiding_std(dt, suite=None):
    """The standard deviation (m) of the position aiding of each world axis: the fix's north and
    east, the depth sensor's down; the error a position target is set against. Its arguments
    and what it raises: as :func:`position_information_limit`.
    """
    return _channels(dt, suite)[0][list(_POSITION_CHANNEL)]


def _channels(dt, suite):
    """Per channel of ``[eta, nu]``: the suite's std and samples between measurements (NaN, 0 where it
    has none), checked to have the channels the limit reads.
    """
    std, every = np.full(12, np.nan), np.zeros(12, dtype=int)
    for ch, s, _, n in validate_suite(DEFAULT_SUITE if suite is None else suite, dt):
        std[ch], every[ch] = s, n
    missing = [c for c in _POSITION_CHANNEL + _DVL_CHANNELS if not math.isfinite(std[c])]
    if missing:
        raise ValueError(f"position_information_limit: the suite does not measure channel(s) {missing} of "
                         "[eta, nu]; it needs the position fix (0, 1), the depth (2) and the DVL (6, 7, 8)")
    noiseless = [c for c in _POSITION_CHANNEL + _DVL_CHANNELS if std[c] == 0]
    if noiseless:
        raise ValueError(f"position_information_limit: channel(s) {noiseless} have no noise (std 0), so the "
                         "limit is 0 there; give each sensor its standard deviation")
    return std, every


def _axis_limit(dt, errors, fix_std, fix_every, dvl_std, dvl_every, tol, max_periods):
    """One axis: iterate the covariance period by period to its periodic steady state."""
    decay = math.exp(-dt / errors.bias_time_constant)
    F = np.array([[1.0, dt, 0.0], [0.0, 1.0, -dt], [0.0, 0.0, decay]])
    Q = np.diag([0.0, errors.accel_noise**2 * dt, errors.accel_bias_std**2 * (1.0 - decay**2)])
    period = math.lcm(fix_every, dvl_every)
    aidings = ((0, fix_std**2, fix_every), (1, dvl_std**2, dvl_every))
    P = np.diag([fix_std**2, dvl_std**2, errors.accel_bias_std**2])
    for _ in range(max_periods):
        start, variances = P, np.empty(period)
        for k in range(period):
            variances[k] = P[0, 0]
            for i, r, n in aidings:
                if k % n == 0:
                    K = P[:, i] / (P[i, i] + r)
                    P = P - np.outer(K, P[i])
            P = F @ P @ F.T + Q
        if np.max(np.abs(P - start)) <= tol * np.max(np.abs(start)):
            return math.sqrt(variances.mean())
    raise ValueError(f"position_information_limit: the covariance did not settle in {max_periods} periods")
