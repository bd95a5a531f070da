"""The environments' tasks as data: a vehicle, a reference, the water, the envelope and the draws.

Tracking tasks fly the benchmark's scenarios where they exist (``auvtrack.experiments.scenarios``:
the paper's line and helix for ODIN, the BlueROV2 Heavy's helix with the T200 model), with
their start, sample time, RK4 substeps, disturbance and thruster model; the others are stated
here. Each task's draws are campaign factors (``auvtrack.experiments.campaign.factors``), the
benchmark's by default (each model term off by up to 20%, the disturbance 0.5 to 1.5 times the
task's, the start spread), with a current of up to 0.3 m/s for station keeping.
"""

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ..experiments.benchmark.flights import Cost
from ..experiments.benchmark.suite import BENCHMARK_FACTORS
from ..experiments.scenarios import STATION_DRAWS, get_scenario
from ..plant.disturbances import paper_disturbance, tenth_paper_disturbance
from .kernels import REFERENCE_KINDS, ReferenceParams, reference_at

__all__ = ["Task", "RewardWeights", "TASKS", "VEHICLE_IDS", "STATION_FACTORS", "task_reference", "the_task"]


@dataclass(frozen=True)
class RewardWeights:
    """The reward: minus the benchmark's per-sample cost terms, with these weights.

    Over the plant samples ``t_k = k dt`` an environment step covers,
    ``r = -sum_k [w_position (t_{k+1} if time_weighted else 1) ||e_p(t_{k+1})|| dt
    + w_variation sum_j |u_j[k] - u_j[k-1]| / span_s + w_effort sum_j u_j[k]^2 dt]``, each of
    the first two terms counted from ``after_s`` on, ``span_s`` the episode's length after
    ``after_s``; a terminated episode adds ``-terminal_penalty``. With the defaults (the
    benchmark's :class:`~auvtrack.experiments.benchmark.flights.Cost`) an episode's return is
    minus its leaderboard cost, ``ITAE + 0.01 TV``.

    Attributes
    ----------
    w_position : float
        Weight of the position error (1/s; m s per step when ``time_weighted``).
    w_variation : float
        Weight of the thrust variation per second (m s^3/N), the cost's ``thrust_variation_weight``.
    w_effort : float
        Weight of the thrust squared (1/(N^2 s)); the cost has none: 0.
    time_weighted : bool
        The position term weighted by time (ITAE), as the cost's.
    after_s : float
        (s) the cost counts from here on.
    terminal_penalty : float
        Subtracted when an episode terminates (the cost's ``penalty`` of a diverged run).
    """

    w_position: float = 1.0
    w_variation: float = Cost().thrust_variation_weight
    w_effort: float = 0.0
    time_weighted: bool = True
    after_s: float = Cost().after_s
    terminal_penalty: float = Cost().penalty

    def __post_init__(self):
        for key in ("w_position", "w_variation", "w_effort", "after_s", "terminal_penalty"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"reward.{key}: a finite number >= 0 (got {v!r})")


#: Station keeping's draws: the benchmark's model error and disturbance, and the station's own
#: (``auvtrack.experiments.scenarios.STATION_DRAWS``: a start spread by 0.5 m and 15 deg of yaw, a
#: current of 0 to 0.3 m/s towards any direction).
STATION_FACTORS = {
    **{k: v for k, v in BENCHMARK_FACTORS.items() if k.startswith(("model.", "disturbance."))},
    **STATION_DRAWS,
}


@dataclass(frozen=True)
class Task:
    """One task: what the environment flies.

    Attributes
    ----------
    vehicle : str
        A shipped vehicle (``auvtrack.plant.vehicle_names()``).
    reference : str
        ``"station"``, ``"line"``, ``"helix"`` or ``"mission"``.
    trajectory : tuple
        The reference's constants: the pose held (station, 6 numbers); ``(start, velocity,
        attitude)`` (line); ``(radius, omega, climb, z0, theta)`` (helix); ``(speed, waypoints)``
        (mission: m/s, poses flown straight one after the other, starting at rest on the first).
    start : tuple of 6 floats
        The start, added to the reference's pose at ``t = 0`` (m, rad).
    duration : float
        Episode length (s): truncation.
    dt : float
        Plant sample (s), the benchmark's controller sample.
    substeps : int
        RK4 steps per sample.
    disturbance_scale : float
        The paper's disturbance times this (1 ODIN, 0.1 the BlueROV2, as the benchmark).
    thruster_dynamics : bool
        The vehicle file's ``[thruster_model]`` in the thrusters and the allocation.
    factors : dict
        The draws: campaign factors ``{name: {"dist": ..., ...}}``.
    """

    vehicle: str
    reference: str
    trajectory: tuple
    start: tuple = (0.0,) * 6
    duration: float = 30.0
    dt: float = 0.01
    substeps: int = 1
    disturbance_scale: float = 1.0
    thruster_dynamics: bool = False
    factors: dict = field(default_factory=lambda: dict(BENCHMARK_FACTORS))

    def replace(self, **changes):
        """The task with ``changes`` (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)


def _mission_times(speed, waypoints):
    # each waypoint's time at `speed` along straight legs (s); a leg of pure turn takes 2 s a radian
    w = np.asarray(waypoints, float)
    legs = np.maximum(np.linalg.norm(np.diff(w[:, :3], axis=0), axis=1) / speed,
                      2.0 * np.abs(np.diff(w[:, 5])))
    return np.concatenate(([0.0], np.cumsum(legs)))


def task_reference(kind, trajectory):
    """The reference's pose at ``t = 0`` (6,) and its :class:`~auvtrack.envs.kernels.ReferenceParams`.

    Parameters
    ----------
    kind : str
        A key of :data:`~auvtrack.envs.kernels.REFERENCE_KINDS`.
    trajectory : tuple
        As :class:`Task`'s.

    Returns
    -------
    pose0 : ndarray, shape (6,)
    params : ReferenceParams
    """
    if kind not in REFERENCE_KINDS:
        raise ValueError(f"task reference {kind!r}: choose one of {sorted(REFERENCE_KINDS)}")
    pose, line, helix = np.zeros(6), np.zeros((3, 3)), np.zeros(5)
    times, waypoints = np.zeros(1), np.zeros((1, 6))
    if kind == "station":
        pose = np.asarray(trajectory, float).reshape(6)
    elif kind == "line":
        line = np.asarray(trajectory, float).reshape(3, 3)
    elif kind == "helix":
        helix = np.asarray(trajectory, float).reshape(5)
    else:
        speed, waypoints = trajectory
        waypoints = np.asarray(waypoints, float).reshape(-1, 6)
        if not speed > 0 or waypoints.shape[0] < 2:
            raise ValueError("a mission needs a speed > 0 and at least 2 waypoints")
        times = _mission_times(speed, waypoints)
    params = ReferenceParams(REFERENCE_KINDS[kind], pose, line, helix, times, waypoints)
    for a in params[1:]:
        if not np.all(np.isfinite(a)):
            raise ValueError(f"task reference {kind!r}: its constants must be finite (got {trajectory!r})")
    return reference_at(params, 0.0, np.empty((3, 6)))[0].copy(), params


def _from_scenario(name, reference, duration=None):
    # a tracking task from the benchmark's scenario: its reference, start, sample, water, thrusters
    s = get_scenario(name)
    params = s.trajectory.kernel[1]
    trajectory = ((tuple(params.start), tuple(params.velocity), tuple(params.attitude)) if reference == "line"
                  else tuple(params))
    scale = {paper_disturbance: 1.0, tenth_paper_disturbance: 0.1}[s.disturbance]
    start = tuple(np.asarray(s.eta0, float) - task_reference(reference, trajectory)[0])
    return Task(s.vehicle, reference, trajectory, start=start, duration=duration or s.duration, dt=s.Ts,
                substeps=s.substeps, disturbance_scale=scale, thruster_dynamics=s.thruster_dynamics)


def _mission(depth, side, speed=0.2):
    # a square at `depth` flown at `speed`, heading along each leg (a lawnmower's turn)
    corners = [(0.0, 0.0), (side, 0.0), (side, side), (0.0, side), (0.0, 0.0)]
    return (speed, tuple((x, y, depth, 0.0, 0.0, 0.5 * math.pi * k) for k, (x, y) in enumerate(corners)))


#: The shipped vehicles' names in environment ids.
VEHICLE_IDS = {"odin": "ODIN", "bluerov2_heavy": "BlueROV2Heavy", "rexrov": "RexROV"}

_BLUEROV2 = {"dt": 0.01, "substeps": 2, "disturbance_scale": 0.1, "thruster_dynamics": True}
_REXROV = {"dt": 0.02, "substeps": 1, "disturbance_scale": 1.0}

#: Every registered task, by ``(vehicle, task)``; the environment id is
#: ``auvtrack/<VEHICLE_IDS[vehicle]>-<task>-v0``.
TASKS = {
    ("odin", "StationKeeping"): Task("odin", "station", (0.0, 0.0, 2.0, 0.0, 0.0, 0.0), duration=30.0,
                                     factors=STATION_FACTORS),
    ("odin", "Line"): _from_scenario("line", "line"),
    ("odin", "Helix"): _from_scenario("helix", "helix"),
    ("odin", "Mission"): Task("odin", "mission", _mission(2.0, 4.0), start=(0.3, -0.3, 0.2, 0.0, 0.0, 0.2),
                              duration=100.0),
    ("bluerov2_heavy", "StationKeeping"): Task("bluerov2_heavy", "station", (0.0, 0.0, 2.0, 0.0, 0.0, 0.0),
                                               duration=20.0, factors=STATION_FACTORS, **_BLUEROV2),
    ("bluerov2_heavy", "Line"): Task("bluerov2_heavy", "line",
                                     ((0.0, 0.0, 1.0), (0.1, 0.1, 0.02), (0.0, 0.0, math.pi / 4)),
                                     start=(0.2, 0.3, -0.2, 0.0, 0.0, 0.0), duration=60.0, **_BLUEROV2),
    ("bluerov2_heavy", "Helix"): _from_scenario("helix_bluerov2", "helix"),
    ("bluerov2_heavy", "Mission"): Task("bluerov2_heavy", "mission", _mission(1.5, 3.0), duration=70.0,
                                        start=(0.2, -0.2, 0.2, 0.0, 0.0, 0.1), **_BLUEROV2),
    ("rexrov", "StationKeeping"): Task("rexrov", "station", (0.0, 0.0, 5.0, 0.0, 0.0, 0.0), duration=30.0,
                                       factors=STATION_FACTORS, **_REXROV),
    ("rexrov", "Line"): Task("rexrov", "line", ((0.0, 0.0, 5.0), (0.2, 0.2, 0.0), (0.0, 0.0, math.pi / 4)),
                             start=(0.5, -0.5, 0.3, 0.0, 0.0, 0.1), duration=60.0, **_REXROV),
    ("rexrov", "Helix"): Task("rexrov", "helix", (2.0, 0.1, 0.05, 5.0, 0.0), start=(0.5, 0.5, 0.3, 0.0, 0.0, 0.1),
                              duration=60.0, **_REXROV),
    ("rexrov", "Mission"): Task("rexrov", "mission", _mission(5.0, 8.0, 0.3), start=(0.5, -0.5, 0.3, 0.0, 0.0, 0.1),
                                duration=120.0, **_REXROV),
}


def the_task(vehicle, task, spec_task=None, render_mode=None):
    """The :class:`Task` an environment flies: ``spec_task``, else ``TASKS[vehicle, task]``.

    Parameters
    ----------
    vehicle, task : str
        A key of :data:`TASKS`.
    spec_task : Task, optional
    render_mode : None, optional
        The environments do not render: anything else is refused.
    """
    if render_mode is not None:
        raise ValueError(f"render_mode {render_mode!r}: these environments do not render (give None)")
    if spec_task is not None:
        return spec_task
    if (vehicle, task) not in TASKS:
        raise ValueError(f"no task {task!r} for {vehicle!r}; choose among {sorted(TASKS)}")
    return TASKS[vehicle, task]
