"""Each controller's tunable gain space: a few scalar parameters, their bounds and scale, and the
map from a point of the space to the controller's gains.

A point is a ``{parameter: value}`` dict; ``best.toml`` (what ``auvtrack tune`` writes) holds one
with its controller, and :func:`load_best` turns it into the controller's gains. Every space
holds its controller's default gains at its ``default`` point, so a tuner that starts there
starts from the defaults:

- the baselines' parameters are a bandwidth ``w`` (rad/s), which their ``default_*_gains`` turn
  into 6-vectors from the controller's model, and scale factors multiplying one or two of the
  resulting vectors (``w = 1`` with every scale at 1 are the defaults);
- ANITSMC's and APISM's parameters scale the scenario's :class:`~auvtrack.Gains` field by field
  (``K1``, ``K2``, ``K3``, ``sigma``, ``chi``; every scale at 1 is the scenario's gains). ``K2``
  is capped at ``K1**2 / 4`` per axis, the condition of the paper's eqs. (64)-(66), so that
  every point of the space is a valid :class:`~auvtrack.Gains`.
"""

import math
import tomllib
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..blocks import Gains
from ..blocks.control.backstepping import BacksteppingGains, default_backstepping_gains
from ..blocks.control.boundary_layer_smc import SMCGains, default_smc_gains
from ..blocks.control.computed_torque import ComputedTorqueGains, default_computed_torque_gains
from ..blocks.control.pid import PIDGains, default_pid_gains
from ..blocks.control.super_twisting import SuperTwistingGains, default_super_twisting_gains
from ..plant import load_vehicle
from .scenarios import get_scenario

__all__ = ["GainParameter", "GAIN_SPACES", "check_point", "default_point", "gains_at", "read_best", "load_best"]


class GainParameter(NamedTuple):
    """One tunable scalar of a controller's gain space."""

    name: str
    low: float
    high: float
    log: bool          #: searched on a log scale (a scale factor or a bandwidth)
    default: float     #: the value at the controller's default gains
    unit: str
    meaning: str


def _scale(name, meaning, low=0.2, high=5.0):
    return GainParameter(name, low, high, True, 1.0, "x", meaning)


_BANDWIDTH = GainParameter("bandwidth", 0.2, 3.0, True, 1.0, "rad/s", "w of default_*_gains")
_PAPER_SPACE = (
    _scale("K1_scale", "multiplies K1 (35)", 0.3, 3.0),
    _scale("K2_scale", "multiplies K2 (35), capped at K1^2/4", 0.1, 10.0),
    _scale("K3_scale", "multiplies K3 (37)", 0.2, 5.0),
    _scale("sigma_scale", "multiplies the boundary layer sigma of tau2", 0.1, 10.0),
    _scale("chi_scale", "multiplies the adaptation rates chi (43)-(45)", 0.05, 20.0),
)

#: The gain space of every controller of :data:`~auvtrack.CONTROLLERS`.
GAIN_SPACES = {
    "anitsmc": _PAPER_SPACE,
    "apism": _PAPER_SPACE,
    "pid": (_BANDWIDTH, _scale("Kd_scale", "multiplies Kd = 3 m w"),
            _scale("Ki_scale", "multiplies Ki = m w^3", 0.05, 5.0)),
    "computed_torque": (_BANDWIDTH, _scale("Kd_scale", "multiplies Kd = 3 w"),
                        _scale("Ki_scale", "multiplies Ki = w^3", 0.05, 5.0)),
    "backstepping": (_BANDWIDTH, _scale("Kp_scale", "multiplies Kp = m w^2", 0.1, 10.0),
                     _scale("Kd_scale", "multiplies Kd = 2 m w", 0.1, 10.0)),
    "smc": (_BANDWIDTH, _scale("K_scale", "multiplies K = 1 m/s^2 (rad/s^2)", 0.1, 10.0),
            _scale("phi_scale", "multiplies phi = 0.2 m/s (rad/s)", 0.1, 10.0)),
    "super_twisting": (_BANDWIDTH, GainParameter("perturbation", 0.02, 5.0, True, 0.5, "m/s^3",
                                                 "L: k1 = 1.5 L^(1/2), k2 = 1.1 L"),
                       _scale("k1_scale", "multiplies k1", 0.2, 5.0)),
}


def _space(controller):
    if controller not in GAIN_SPACES:
        raise ValueError(f"unknown controller {controller!r}; choose one of {sorted(GAIN_SPACES)}")
    return GAIN_SPACES[controller]


def default_point(controller):
    """The point of ``controller``'s space at its default gains: ``{parameter: value}``.

    Parameters
    ----------
    controller : str
        A key of :data:`GAIN_SPACES`.
    """
    return {p.name: p.default for p in _space(controller)}


def check_point(controller, point):
    """``point`` completed with the defaults and checked against the space's bounds.

    Parameters
    ----------
    controller : str
        A key of :data:`GAIN_SPACES`.
    point : dict
        ``{parameter: value}``; parameters left out take their default.

    Returns
    -------
    dict
        Every parameter of the space, as floats.

    Raises
    ------
    ValueError
        Naming the controller and the parameter, for a parameter the space does not have, a value
        that is not a finite number, or one outside its bounds.
    """
    space = {p.name: p for p in _space(controller)}
    unknown = sorted(set(point) - set(space))
    if unknown:
        raise ValueError(f"{controller}: unknown gain parameter(s) {unknown}; its space has {list(space)}")
    out = default_point(controller)
    for name, value in point.items():
        p = space[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{controller}: gain parameter {name} must be a finite number (got {value!r})")
        if not p.low <= value <= p.high:
            raise ValueError(f"{controller}: gain parameter {name} = {value:g} is outside its bounds "
                             f"[{p.low:g}, {p.high:g}] {p.unit}")
        out[name] = float(value)
    return out


def gains_at(controller, point, vehicle_nominal, base_gains=None):
    """The controller's gains at a point of its space.

    Parameters
    ----------
    controller : str
        A key of :data:`GAIN_SPACES`.
    point : dict
        ``{parameter: value}``; parameters left out take their default.
    vehicle_nominal : Vehicle
        The controller's model (the baselines' gains in force units scale with its inertia).
    base_gains : Gains, optional
        ANITSMC's and APISM's gains at the default point (the scenario's); default Table 1.

    Returns
    -------
    Gains or the baseline's gains NamedTuple
    """
    p = check_point(controller, point)
    if controller in ("anitsmc", "apism"):
        g = Gains() if base_gains is None else base_gains
        K1 = np.asarray(g.K1) * p["K1_scale"]
        K2 = np.minimum(np.asarray(g.K2) * p["K2_scale"], K1**2 / 4.0)
        return g.replace(K1=K1, K2=K2, K3=np.asarray(g.K3) * p["K3_scale"], sigma=float(g.sigma) * p["sigma_scale"],
                         chi=np.asarray(g.chi) * p["chi_scale"])
    w = p.get("bandwidth", 1.0)
    if controller == "pid":
        g = default_pid_gains(vehicle_nominal, bandwidth=w)
        return PIDGains.of(Kp=g.Kp, Ki=g.Ki * p["Ki_scale"], Kd=g.Kd * p["Kd_scale"], z_max=g.z_max)
    if controller == "computed_torque":
        g = default_computed_torque_gains(vehicle_nominal, bandwidth=w)
        return ComputedTorqueGains.of(Kp=g.Kp, Ki=g.Ki * p["Ki_scale"], Kd=g.Kd * p["Kd_scale"])
    if controller == "backstepping":
        g = default_backstepping_gains(vehicle_nominal, bandwidth=w)
        return BacksteppingGains.of(Lambda=g.Lambda, Kp=g.Kp * p["Kp_scale"], Kd=g.Kd * p["Kd_scale"])
    if controller == "smc":
        g = default_smc_gains(vehicle_nominal, bandwidth=w)
        return SMCGains.of(Lambda=g.Lambda, K=g.K * p["K_scale"], phi=g.phi * p["phi_scale"])
    if controller == "super_twisting":
        g = default_super_twisting_gains(vehicle_nominal, bandwidth=w, perturbation=p["perturbation"])
        return SuperTwistingGains.of(Lambda=g.Lambda, k1=g.k1 * p["k1_scale"], k2=g.k2)
    raise ValueError(f"{controller}: no gain map")        # a space without a map: caught by the tests


def read_best(path):
    """``best.toml`` (or the folder holding it) as a dict, checked (``ValueError`` naming the field).

    Parameters
    ----------
    path : str or Path
        The file, or the folder holding it (``auvtrack tune --out``).
    """
    path = Path(path)
    if path.is_dir():
        path = path / "best.toml"
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"{path}: cannot read it ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    for key in ("controller", "point"):
        if key not in data:
            raise ValueError(f"{path}: field '{key}' is missing (a best.toml of auvtrack tune)")
    if not (isinstance(data["controller"], str) and data["controller"] in GAIN_SPACES):
        raise ValueError(f"{path}: field 'controller': unknown controller {data['controller']!r}; choose one of "
                         f"{sorted(GAIN_SPACES)}")
    if not isinstance(data["point"], dict):
        raise ValueError(f"{path}: field 'point' must be a table of the controller's gain parameters")
    try:
        data["point"] = check_point(data["controller"], data["point"])
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    return data


def load_best(path, scenario=None):
    """The gains of a ``best.toml`` (or its folder), for :func:`~auvtrack.experiments.run`.

    Parameters
    ----------
    path : str or Path
        The file, or the folder holding it.
    scenario : str, optional
        The gains of the best point for this scenario's nominal model (and, for ANITSMC and
        APISM, its gains); None: the scenario the file's gains were written for.

    Returns
    -------
    Gains or the baseline's gains NamedTuple
    """
    data = read_best(path)
    sc = get_scenario(scenario or data.get("gains_for", "line"))
    nominal = load_vehicle(sc.vehicle).scaled(sc.model_factor)
    return gains_at(data["controller"], data["point"], nominal, sc.gains)
