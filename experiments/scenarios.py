"""The paper's Section 5 experiments as data (docs/paper.md, "Section 5's set-up")."""

from dataclasses import dataclass, field, replace

from ..blocks import Gains, paper_disturbance
from ..blocks.guidance.reference import helix_trajectory, line_trajectory
from ..blocks.navigation.sensors import SensorFault
from ..plant.disturbances import tenth_paper_disturbance

__all__ = ["Scenario", "SCENARIOS", "EXTENSIONS", "STATION_DRAWS", "VEHICLE_SCENARIOS", "get_scenario", "scenario_for"]


@dataclass(frozen=True, eq=False)
class Scenario:
    """One tracking experiment.

    Attributes
    ----------
    name : str
    trajectory : callable
        ``t -> (3, 6)`` reference and derivatives.
    eta0, nu0 : tuple of 6 floats
        Initial pose (m, rad) and body velocity (m/s, rad/s).
    gains : Gains
    vehicle : str or Vehicle
        Vehicle name or file, or the vehicle itself.
    model_factor : float
        The controller's model is the vehicle scaled by this ("20% smaller": 0.8).
    disturbance : callable
        ``tau_d(t)``.
    duration : float
        Run length (s); not stated in the paper: 100 s.
    Ts : float
        Controller sample time (s); not stated: 100 Hz with zero-order hold.
    substeps : int
        RK4 steps of the plant per sample.
    current : tuple, optional
        ``(speed m/s, direction deg from north)`` of a constant ocean current.
    faults : tuple of dict
        Thruster faults (``parse_faults``).
    sensor_faults : tuple of SensorFault
        Sensors misbehaving over time windows (:class:`~auvtrack.blocks.navigation.sensors.SensorFault`);
        they matter to a run whose feedback goes through the sensors.
    thruster_dynamics : bool
        The vehicle file's ``[thruster_model]`` in the thrusters and the allocator.
    controller_start : bool
        Start the controller's state from the vehicle's (its integral sliding surface at zero,
        :func:`~auvtrack.controller_state0`), as the BlueROV2 example does; False: the paper's.
    """

    name: str
    trajectory: object
    eta0: tuple
    nu0: tuple = (0.0,) * 6
    gains: Gains = field(default_factory=Gains)
    vehicle: object = "odin"
    model_factor: float = 0.8
    disturbance: object = paper_disturbance
    duration: float = 100.0
    Ts: float = 0.01
    substeps: int = 1
    current: tuple = None
    faults: tuple = ()
    sensor_faults: tuple = ()
    thruster_dynamics: bool = False
    controller_start: bool = False


#: The two experiments of Section 5: the straight line (81) and the helix (82).
SCENARIOS = {
    "line": Scenario(
        name="line",
        trajectory=line_trajectory(),
        eta0=(0.5, 1.1, 1.0, 0.2, 0.0, 0.5),
    ),
    "helix": Scenario(
        name="helix",
        trajectory=helix_trajectory(),
        eta0=(0.4, 1.3, 0.6, 0.1, 0.0, 0.2),
        gains=Gains(K2=(0.1, 0.1, 0.01, 0.5, 0.5, 0.5)),
    ),
}


#: Beyond the paper's water, each run with both controllers: the line across a
#: 0.3 m/s current (perpendicular to the line's 45 deg heading), the line with thruster 3
#: failing at 30 s, and the BlueROV2 Heavy on its example's helix with the T200's measured
#: limits, dead band and rate limit.
EXTENSIONS = {
    "line_current": Scenario(
        name="line_current", trajectory=line_trajectory(), eta0=(0.5, 1.1, 1.0, 0.2, 0.0, 0.5),
        current=(0.3, 135.0)),
    "line_fault": Scenario(
        name="line_fault", trajectory=line_trajectory(), eta0=(0.5, 1.1, 1.0, 0.2, 0.0, 0.5),
        faults=({"thruster": 3, "at": 30.0, "kind": "failed"},)),
    "helix_bluerov2": Scenario(
        name="helix_bluerov2", vehicle="bluerov2_heavy",
        trajectory=helix_trajectory(radius=0.5, omega=0.2, climb=0.05, z0=1.0, theta=0.0),
        eta0=(0.2, 0.3, 0.8, 0.0, 0.0, 0.0), duration=60.0, substeps=2, disturbance=tenth_paper_disturbance,
        gains=Gains(K1=(1.0, 1.0, 1.0, 2.0, 2.0, 2.0), K2=(0.1, 0.1, 0.1, 0.5, 0.5, 0.5), K3=(0.5,) * 6,
                    sigma=0.5, chi=(1.0, 1.0, 1.0)),
        thruster_dynamics=True, controller_start=True),
    # What a navigation filter meets, on the line (it descends at 0.2 m/s, so a frozen
    # depth reading is soon wrong): the DVL losing bottom lock for 20 s, one acoustic fix 10 m
    # off, the pressure sensor stuck for 20 s.
    "line_dvl_dropout": Scenario(
        name="line_dvl_dropout", trajectory=line_trajectory(), eta0=(0.5, 1.1, 1.0, 0.2, 0.0, 0.5),
        sensor_faults=(SensorFault("dropout", (6, 7, 8), 40.0, 60.0),)),
    "line_fix_outlier": Scenario(
        name="line_fix_outlier", trajectory=line_trajectory(), eta0=(0.5, 1.1, 1.0, 0.2, 0.0, 0.5),
        sensor_faults=(SensorFault("offset", (0, 1), 40.0, 40.5, offset=(10.0, 0.0)),)),
    "line_depth_stuck": Scenario(
        name="line_depth_stuck", trajectory=line_trajectory(), eta0=(0.5, 1.1, 1.0, 0.2, 0.0, 0.5),
        sensor_faults=(SensorFault("stuck", (2,), 40.0, 60.0),)),
    # The BlueROV2 Heavy holding a pose 2 m deep in a current: the learning environments' task
    # (auvtrack/BlueROV2Heavy-StationKeeping-v0: its 20 s, T200 model, two RK4 substeps, a tenth of
    # the paper's disturbance), so that a policy learned there flies it as one more controller. Its
    # current is a default: drawn with STATION_DRAWS, it is the task's, 0 to 0.3 m/s towards anywhere.
    "station_bluerov2_current": Scenario(
        name="station_bluerov2_current", vehicle="bluerov2_heavy",
        trajectory=line_trajectory(start=(0.0, 0.0, 2.0), velocity=(0.0, 0.0, 0.0), attitude=(0.0, 0.0, 0.0)),
        eta0=(0.0, 0.0, 2.0, 0.0, 0.0, 0.0), duration=20.0, substeps=2, disturbance=tenth_paper_disturbance,
        current=(0.2, 90.0),
        gains=Gains(K1=(1.0, 1.0, 1.0, 2.0, 2.0, 2.0), K2=(0.1, 0.1, 0.1, 0.5, 0.5, 0.5), K3=(0.5,) * 6,
                    sigma=0.5, chi=(1.0, 1.0, 1.0)),
        thruster_dynamics=True, controller_start=True),
}

#: Station keeping's own draws (campaign factors), beside the benchmark's model error and
#: disturbance: the start spread by 0.5 m (0.3 m in depth) and 15 deg of yaw, and a current of 0
#: to 0.3 m/s towards any direction. The learning environments' station-keeping tasks draw them
#: (``auvtrack.envs.STATION_FACTORS``); ``station_bluerov2_current`` flown with them meets the
#: water and starts the learned policy was trained on.
STATION_DRAWS = {
    "initial.x": {"dist": "normal", "mean": 0.0, "std": 0.5},
    "initial.y": {"dist": "normal", "mean": 0.0, "std": 0.5},
    "initial.z": {"dist": "normal", "mean": 0.0, "std": 0.3},
    "initial.yaw": {"dist": "truncnormal", "mean": 0.0, "std": 15.0, "low": -45.0, "high": 45.0},
    "current.speed": {"dist": "uniform", "low": 0.0, "high": 0.3},
    "current.direction_deg": {"dist": "uniform", "low": 0.0, "high": 360.0},
}


def get_scenario(name):
    """The scenario called ``name`` (:data:`SCENARIOS`, or an extension of :data:`EXTENSIONS`).

    Parameters
    ----------
    name : str
        The scenario's name.
    """
    try:
        return SCENARIOS[name] if name in SCENARIOS else EXTENSIONS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; choose one of {sorted(SCENARIOS) + sorted(EXTENSIONS)}") from None


#: A vehicle's own version of a paper scenario, sized for it: the BlueROV2 Heavy's helix is the
#: benchmark's (``helix_bluerov2``), not ODIN's metres-wide one.
VEHICLE_SCENARIOS = {("helix", "bluerov2_heavy"): "helix_bluerov2"}


def scenario_for(name, vehicle=None):
    """The scenario ``name`` flown by ``vehicle``: its own version (``VEHICLE_SCENARIOS``) if it
    has one, else the scenario with its vehicle replaced.

    Parameters
    ----------
    name : str
        A scenario's name (:func:`get_scenario`).
    vehicle : str, optional
        A vehicle's name or file; None: the scenario's own.
    """
    sc = get_scenario(name)
    if vehicle is None or vehicle == sc.vehicle:
        return sc
    own = VEHICLE_SCENARIOS.get((name, vehicle))
    return get_scenario(own) if own is not None else replace(sc, vehicle=vehicle)
