"""Blocks of the paper's Fig. 2 that are not the vehicle: references, gains, controllers,
allocation, disturbance, sensors, estimators, and the function that wires them. Imports
:mod:`auvtrack.core` and :mod:`auvtrack.plant` only."""

from . import reference
from .allocation import SATURATIONS, allocation_matrix, allocator, saturate
from .controller import CONTROLLERS, ControlLaw, anitsmc, apism, controller_state0, spow
from .ocean_current import current
from .diagram import LOGGED_SIGNALS, closed_loop, initial_state, reading
from .disturbances import disturbance, no_disturbance, paper_disturbance
from .estimation import ESTIMATORS, estimator, estimator_counters, measurement_hold
from .gains import Gains
from .inertial import InertialFilter, ins_estimator
from .inertial_sensing import imu
from .sensing import DEFAULT_SUITE, SensorFault, SensorGroup, sensors

__all__ = [
    "allocator", "allocation_matrix", "saturate", "SATURATIONS",
    "disturbance", "paper_disturbance", "no_disturbance", "current",
    "reference", "Gains", "anitsmc", "apism", "ControlLaw", "CONTROLLERS", "controller_state0", "spow",
    "closed_loop", "initial_state", "reading", "LOGGED_SIGNALS",
    "sensors", "SensorGroup", "SensorFault", "DEFAULT_SUITE", "estimator", "estimator_counters", "measurement_hold", "ESTIMATORS",
    "imu", "ins_estimator", "InertialFilter",
]
