"""Blocks of the paper's Fig. 2 that are not the vehicle: allocation, disturbance, references,
controllers, and the function that wires them."""

from . import reference
from .allocator import SATURATIONS, allocation_matrix, allocator, saturate
from .controller import CONTROLLERS, ControlLaw, anitsmc, apism, controller_state0, spow
from .diagram import closed_loop, initial_state
from .disturbance import disturbance, no_disturbance, paper_disturbance
from .estimator import ESTIMATORS, estimator, measurement_hold
from .sensors import DEFAULT_SUITE, SensorGroup, sensors
from .gains import Gains

__all__ = [
    "allocator", "allocation_matrix", "saturate", "SATURATIONS",
    "disturbance", "paper_disturbance", "no_disturbance",
    "reference", "Gains", "anitsmc", "apism", "ControlLaw", "CONTROLLERS", "controller_state0", "spow",
    "closed_loop", "initial_state",
    "sensors", "SensorGroup", "DEFAULT_SUITE", "estimator", "measurement_hold", "ESTIMATORS",
]
