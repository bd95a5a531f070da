"""The inertial filter's state layout: where each quantity lies in the block's state vector and in
the error state, as named slices that its Python path, its kernel and its readers index with.

The block's state (:data:`N_STATES` numbers) is the nominal state :data:`NOMINAL`
``[p (m, NED), v (m/s, NED), q (body to NED), b_a (m/s^2), b_g (rad/s)]``, the gyro's rate less
its bias :data:`RATE` (rad/s), the continuous heading :data:`HEADING` (rad), the error state's
covariance :data:`COVARIANCE` (15 x 15, row-major), then per aiding (in :data:`AIDINGS`' order)
the gate's refused count :data:`REFUSED` and the latest normalised innovation squared :data:`NIS`.
The error state ``[dp, dv, dtheta, db_a, db_g]`` (:data:`N_ERROR`) is indexed by the ``ERROR_``
slices.
"""

__all__ = ["POSITION", "VELOCITY", "QUATERNION", "ACCEL_BIAS", "GYRO_BIAS", "NOMINAL", "RATE", "HEADING",
           "N_NOMINAL", "COVARIANCE", "AIDINGS", "N_AIDINGS", "REFUSED", "NIS", "N_STATES", "N_ERROR",
           "ERROR_POSITION", "ERROR_VELOCITY", "ERROR_ATTITUDE", "ERROR_ACCEL_BIAS", "ERROR_GYRO_BIAS"]


def _after(previous, size):
    start = previous if isinstance(previous, int) else previous.stop
    return slice(start, start + size)


#: The error state's parts: position, velocity, attitude (body frame), accelerometer and gyro bias.
ERROR_POSITION = slice(0, 3)
ERROR_VELOCITY = _after(ERROR_POSITION, 3)
ERROR_ATTITUDE = _after(ERROR_VELOCITY, 3)
ERROR_ACCEL_BIAS = _after(ERROR_ATTITUDE, 3)
ERROR_GYRO_BIAS = _after(ERROR_ACCEL_BIAS, 3)
#: The error state's size.
N_ERROR = ERROR_GYRO_BIAS.stop

#: The nominal state's parts.
POSITION = slice(0, 3)
VELOCITY = _after(POSITION, 3)
QUATERNION = _after(VELOCITY, 4)
ACCEL_BIAS = _after(QUATERNION, 3)
GYRO_BIAS = _after(ACCEL_BIAS, 3)
#: ``[p, v, q, b_a, b_g]``: what a correction of the error state changes.
NOMINAL = slice(POSITION.start, GYRO_BIAS.stop)
#: The angular velocity estimate: the gyro's rate less its estimated bias.
RATE = _after(NOMINAL, 3)
#: The heading, kept continuous (not wrapped).
HEADING = RATE.stop
#: The states before the covariance.
N_NOMINAL = HEADING + 1
#: The error state's covariance, row-major.
COVARIANCE = _after(N_NOMINAL, N_ERROR * N_ERROR)
#: The aidings, in the order the filter applies them.
AIDINGS = ("fix", "depth", "attitude", "dvl")
N_AIDINGS = len(AIDINGS)
#: Each aiding's count of samples the gate refused.
REFUSED = _after(COVARIANCE, N_AIDINGS)
#: Each aiding's latest normalised innovation squared.
NIS = _after(REFUSED, N_AIDINGS)
#: The block's number of states.
N_STATES = NIS.stop
