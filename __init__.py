"""auvtrack: AUV trajectory-tracking control as python-control block diagrams.

Every part of the paper's Fig. 2 is a factory returning a ``control.NonlinearIOSystem`` with
named signals (``eta[i]``, ``nu[i]``, ``tau[i]``, ``u[j]``, ...), continuous with ``dt=0`` or
sampled with ``dt=Ts``; diagrams are ``control.interconnect`` of blocks, wired by name.

Importing this package has no side effects (pymavlink is imported only by the link blocks).
"""

from .blocks import (CONTROLLERS, SATURATIONS, ControlLaw, Gains, allocation_matrix, allocator,
                     anitsmc, apism, closed_loop, controller_state0, disturbance, initial_state,
                     no_disturbance, paper_disturbance, reference, saturate, spow, sensors, estimator,
                     SensorGroup, DEFAULT_SUITE)
from .plant import (KinematicSingularityError, Vehicle, auv_plant, load_vehicle, thrusters,
                    vehicle_names)

__version__ = "0.1.0"

__all__ = [
    "Vehicle", "load_vehicle", "vehicle_names", "KinematicSingularityError",
    "auv_plant", "thrusters",
    "allocator", "allocation_matrix", "saturate", "SATURATIONS",
    "disturbance", "paper_disturbance", "no_disturbance",
    "reference", "Gains", "anitsmc", "apism", "ControlLaw", "CONTROLLERS", "controller_state0", "spow",
    "closed_loop", "initial_state",
    "sensors", "estimator", "SensorGroup", "DEFAULT_SUITE",
]
