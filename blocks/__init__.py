"""Blocks of the paper's Fig. 2 that are not the vehicle.

They come in the field's four parts:

- :mod:`.guidance`: the references;
- :mod:`.control`: gains, the ANITSMC/APISM controllers, the first-order ANITSMC, allocation;
- :mod:`.navigation`: sensors, the IMU, the model-based estimators, the inertial filter;
- :mod:`.environment`: disturbances and the ocean current;

and :mod:`.diagram`, which wires them into Fig. 2 (:func:`closed_loop`). Their public names are
gathered here. Imports :mod:`auvtrack.core` and :mod:`auvtrack.plant` only.
"""

from .control.allocation import SATURATIONS, allocation_matrix, allocator, saturate
from .control.gains import Gains
from .control.sliding_mode import CONTROLLERS, ControlLaw, anitsmc, apism, controller_state0, spow
from .diagram import LOGGED_SIGNALS, closed_loop, initial_state, reading
from .environment.disturbances import disturbance, no_disturbance, paper_disturbance
from .environment.ocean_current import current
from .guidance import reference
from .navigation.estimators import ESTIMATORS, estimator, estimator_counters, measurement_hold
from .navigation.imu import imu
from .navigation.ins import InertialFilter, ins_estimator
from .navigation.sensors import DEFAULT_SUITE, SensorFault, SensorGroup, sensors

__all__ = [
    "allocator", "allocation_matrix", "saturate", "SATURATIONS",
    "disturbance", "paper_disturbance", "no_disturbance", "current",
    "reference", "Gains", "anitsmc", "apism", "ControlLaw", "CONTROLLERS", "controller_state0", "spow",
    "closed_loop", "initial_state", "reading", "LOGGED_SIGNALS",
    "sensors", "SensorGroup", "SensorFault", "DEFAULT_SUITE", "estimator", "estimator_counters", "measurement_hold",
    "ESTIMATORS",
    "imu", "ins_estimator", "InertialFilter",
]
