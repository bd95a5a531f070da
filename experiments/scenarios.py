"""The paper's Section 5 experiments as data (PAPER-SPEC.md, "Simulation setup")."""

from dataclasses import dataclass, field


from ..blocks import Gains, paper_disturbance
from ..blocks.reference import helix_trajectory, line_trajectory

__all__ = ["Scenario", "SCENARIOS", "get_scenario"]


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
    vehicle : str
        Vehicle name or file.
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
    """

    name: str
    trajectory: object
    eta0: tuple
    nu0: tuple = (0.0,) * 6
    gains: Gains = field(default_factory=Gains)
    vehicle: str = "odin"
    model_factor: float = 0.8
    disturbance: object = paper_disturbance
    duration: float = 100.0
    Ts: float = 0.01
    substeps: int = 1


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


def get_scenario(name):
    """The scenario called ``name`` ("line" or "helix")."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; choose one of {sorted(SCENARIOS)}") from None
