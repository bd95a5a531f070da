"""Each controller's tunable gain space: a few scalar parameters, their bounds and scale, and the
map from a point of the space to the controller's gains.

A point is a ``{parameter: value}`` dict; ``best.toml`` (what ``auvtrack tune`` writes) holds one
with its controller, and :func:`load_best` turns it into the controller's gains. Every space has
a **start**, where ``auvtrack tune`` begins, and each controller a **default point** per vehicle,
what its ``gains=None`` flies:

- the baselines declare their spaces beside their laws
  (:data:`~auvtrack.blocks.control.controllers.BASELINE_GAIN_SPACES`): a bandwidth ``w``
  (rad/s), which their ``default_*_gains`` turn into 6-vectors from the controller's model, and
  scale factors multiplying one or two of the resulting vectors; the start is ``w = 1`` with
  every scale at 1, and the default point is the vehicle file's ``[controller_gains]`` (chosen
  by ``auvtrack tune-defaults``), or the start for a vehicle without one;
- ANITSMC's and APISM's parameters scale the scenario's :class:`~auvtrack.Gains` field by field
  (``K1``, ``K2``, ``K3``, ``sigma``, ``chi``); start and default are every scale at 1, the
  scenario's gains (the paper's Table 1 on its runs). ``K2`` is capped at ``K1**2 / 4`` per
  axis, the condition of the paper's eqs. (64)-(66), so that every point of the space is a valid
  :class:`~auvtrack.Gains`. A vehicle file's ``[controller_gains.anitsmc]`` is the tuner's point
  (:func:`tuned_point`), which the benchmark flies beside the published gains.
"""

import tomllib
from pathlib import Path

import numpy as np

from ..blocks import Gains
from ..blocks.control import gain_space as _spaces
from ..blocks.control.controllers import BASELINE_GAIN_SPACES, BASELINE_GAINS_AT
from ..blocks.control.gain_space import GainParameter, scale_parameter
from ..plant import load_vehicle
from .scenarios import get_scenario

__all__ = ["GainParameter", "GAIN_SPACES", "check_point", "start_point", "default_point", "tuned_point", "gains_at",
           "read_best", "load_best"]

_PAPER_SPACE = (
    scale_parameter("K1_scale", "multiplies K1 (35)", 0.3, 3.0),
    scale_parameter("K2_scale", "multiplies K2 (35), capped at K1^2/4", 0.1, 10.0),
    scale_parameter("K3_scale", "multiplies K3 (37)", 0.2, 5.0),
    scale_parameter("sigma_scale", "multiplies the boundary layer sigma of tau2", 0.1, 10.0),
    scale_parameter("chi_scale", "multiplies the adaptation rates chi (43)-(45)", 0.05, 20.0),
)

#: The gain space of every controller of :data:`~auvtrack.CONTROLLERS`.
GAIN_SPACES = {"anitsmc": _PAPER_SPACE, "apism": _PAPER_SPACE, **BASELINE_GAIN_SPACES}


def _space(controller):
    if controller not in GAIN_SPACES:
        raise ValueError(f"unknown controller {controller!r}; choose one of {sorted(GAIN_SPACES)}")
    return GAIN_SPACES[controller]


def start_point(controller):
    """The point of ``controller``'s space where ``auvtrack tune`` starts: ``{parameter: value}``.

    Parameters
    ----------
    controller : str
        A key of :data:`GAIN_SPACES`.
    """
    return _spaces.start_point(_space(controller))


def default_point(controller, vehicle_nominal):
    """The point ``controller``'s ``gains=None`` flies on ``vehicle_nominal``.

    Parameters
    ----------
    controller : str
        A key of :data:`GAIN_SPACES`.
    vehicle_nominal : Vehicle
        The controller's model; a baseline's default point is its vehicle file's
        ``[controller_gains]``, or the start.
    """
    if controller in BASELINE_GAIN_SPACES:
        return _spaces.default_point(controller, BASELINE_GAIN_SPACES[controller], vehicle_nominal)
    return start_point(controller)


def tuned_point(controller, vehicle):
    """The point the tuner chose for ``controller`` on ``vehicle`` (its file's
    ``[controller_gains]``), or None when the file has none.

    Parameters
    ----------
    controller : str
        A key of :data:`GAIN_SPACES`.
    vehicle : Vehicle

    Raises
    ------
    ValueError
        Naming the vehicle file and the field, for a point outside the space.
    """
    if controller not in vehicle.controller_gains:
        return None
    return _spaces.default_point(controller, _space(controller), vehicle)


def check_point(controller, point):
    """``point`` completed with the start and checked against the space's bounds.

    Parameters
    ----------
    controller : str
        A key of :data:`GAIN_SPACES`.
    point : dict
        ``{parameter: value}``; parameters left out take their start value.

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
    return _spaces.check_point(controller, _space(controller), point)


def gains_at(controller, point, vehicle_nominal, base_gains=None):
    """The controller's gains at a point of its space.

    Parameters
    ----------
    controller : str
        A key of :data:`GAIN_SPACES`.
    point : dict or None
        ``{parameter: value}``, parameters left out taking their start value; None: the
        controller's default point for ``vehicle_nominal`` (:func:`default_point`).
    vehicle_nominal : Vehicle
        The controller's model (the baselines' gains in force units scale with its inertia).
    base_gains : Gains, optional
        ANITSMC's and APISM's gains at the start (the scenario's); default Table 1.

    Returns
    -------
    Gains or the baseline's gains NamedTuple
    """
    if point is None:
        point = default_point(controller, vehicle_nominal)
    p = check_point(controller, point)
    if controller in BASELINE_GAINS_AT:
        return BASELINE_GAINS_AT[controller](vehicle_nominal, p)
    g = Gains() if base_gains is None else base_gains
    K1 = np.asarray(g.K1) * p["K1_scale"]
    K2 = np.minimum(np.asarray(g.K2) * p["K2_scale"], K1**2 / 4.0)
    return g.replace(K1=K1, K2=K2, K3=np.asarray(g.K3) * p["K3_scale"], sigma=float(g.sigma) * p["sigma_scale"],
                     chi=np.asarray(g.chi) * p["chi_scale"])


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
