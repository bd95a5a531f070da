"""Experiments: the paper's scenarios as data, one run of a scenario and its metrics, and the
output folders every command writes (:class:`OutputFolder`). Imports
:mod:`auvtrack.core`, ``plant``, ``blocks``, ``sim`` and ``links``.
"""

from .folders import OutputFolder
from .metrics import compute_metrics, settle_time
from .runs import ALLOCATIONS, FEEDBACKS, Loop, Run, build_loop, run
from .scenarios import EXTENSIONS, SCENARIOS, Scenario, get_scenario, scenario_for

__all__ = ["Run", "Loop", "build_loop", "run", "FEEDBACKS", "compute_metrics", "settle_time", "Scenario",
           "SCENARIOS", "EXTENSIONS", "get_scenario", "scenario_for", "ALLOCATIONS", "OutputFolder"]
