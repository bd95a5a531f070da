"""auvtrack: AUV trajectory-tracking control as python-control block diagrams.

Every part of the paper's Fig. 2 is a factory returning a :class:`~auvtrack.core.Block` (a
``control.NonlinearIOSystem``) with named signals (``eta[i]``, ``nu[i]``, ``tau[i]``, ``u[j]``,
...), continuous with ``dt=0`` or sampled with ``dt=Ts``; diagrams are ``control.interconnect``
of blocks, wired by name, and :func:`simulate` runs any python-control system with
``control.input_output_response``'s answer, by a method of choice.

Importing this package has no side effects (pymavlink is imported only by :mod:`auvtrack.links`).
"""

import importlib

from .blocks import (CONTROLLERS, DEFAULT_SUITE, SATURATIONS, ControlLaw, Gains, SensorFault, SensorGroup,
                     allocation_matrix, allocator, anitsmc, apism, closed_loop, controller_state0, current, disturbance, estimator,
                     initial_state, no_disturbance, paper_disturbance, reference, saturate, sensors, spow)
from .core import Block, BlockKernel
from .plant import KinematicSingularityError, Vehicle, auv_plant, load_vehicle, thrusters, vehicle_names
from .sim import METHODS, AlgebraicLoopError, MethodError, simulate

__version__ = "0.1.0"


def __getattr__(name):
    # auvtrack.campaign is auvtrack.experiments.campaign, imported when first used (PEP 562):
    # `import auvtrack` does not import the upper layers (tests/test_layout.py), and the root
    # sits above every layer, so this import hides no cycle
    if name == "campaign":
        return importlib.import_module(".experiments.campaign", __name__)
    if name == "tune":              # auvtrack.tune, the controller tuner, likewise
        return importlib.import_module(".experiments.benchmark.tuning", __name__).tune
    raise AttributeError(f"module 'auvtrack' has no attribute {name!r}")

__all__ = [
    "Vehicle", "load_vehicle", "vehicle_names", "KinematicSingularityError",
    "auv_plant", "thrusters",
    "allocator", "allocation_matrix", "saturate", "SATURATIONS",
    "disturbance", "paper_disturbance", "no_disturbance", "current",
    "reference", "Gains", "anitsmc", "apism", "ControlLaw", "CONTROLLERS", "controller_state0", "spow",
    "closed_loop", "initial_state",
    "sensors", "estimator", "SensorGroup", "SensorFault", "DEFAULT_SUITE",
    "Block", "BlockKernel", "simulate", "METHODS", "MethodError", "AlgebraicLoopError",
]
