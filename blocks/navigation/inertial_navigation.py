"""The inertial navigation a vehicle carries, as blocks: its aiding sensors, its IMU on the
vehicle's acceleration, and the DVL-aided inertial filter on both (:mod:`.ins`).

One builder for every place that flies on this navigation (an in-process closed loop, the
onboard autopilot of :mod:`auvtrack.hil`), so that they build the same blocks from the same seed.
"""

from .imu import imu
from .ins import ins_estimator
from .sensors import sensors

__all__ = ["inertial_navigation"]


def inertial_navigation(dt, seed=0, faults=(), imu_rate_hz=100.0):
    """The sensors, the IMU and the inertial filter of one vehicle.

    Parameters
    ----------
    dt : float
        Sample time (s): the IMU's, and the filter's (it predicts once an IMU sample).
    seed : int, optional
        The sensors' and the IMU's noise (each a pure function of the seed and the step).
    faults : sequence, optional
        Sensor faults (:func:`~auvtrack.sensors`).
    imu_rate_hz : float, optional
        The IMU's sample rate (Hz); ``1 / (imu_rate_hz dt)`` must be a whole number.

    Returns
    -------
    (Block, Block, Block)
        :func:`~auvtrack.sensors` (inputs ``eta``, ``nu``; outputs ``eta_m``, ``nu_m``),
        :func:`~auvtrack.blocks.imu` (inputs ``eta``, ``nu``, ``nu_dot``, the last from a plant
        with ``acceleration=True``; outputs ``f_m``, ``w_m``) and
        :func:`~auvtrack.blocks.ins_estimator` (outputs ``eta_hat``, ``nu_hat``).
    """
    return (sensors(dt=dt, seed=seed, faults=faults), imu(dt, seed=seed, rate_hz=imu_rate_hz), ins_estimator(dt))
