"""A controller's tunable gain space: its parameters, its start, and the check of a point.

A controller declares a few scalar parameters (:class:`GainParameter`: bounds, log scale where
the parameter is a scale) and a map from a point of that space, a ``{parameter: value}`` dict,
to its gains on a model (its :class:`~auvtrack.blocks.control.descriptor.Controller`'s
``point_gains``). The space's **start** is every parameter at its ``start`` value: the
controller's stated rule (a baseline's bandwidth of 1 rad/s turned into gains by the model,
ANITSMC's published gains), where ``auvtrack tune`` begins.

A controller's **default point** for a vehicle is the vehicle file's
``[controller_gains.NAME]`` table when it has one (chosen by ``auvtrack tune-defaults``, the
table's ``source`` says how), else the start
(:meth:`~auvtrack.blocks.control.descriptor.Controller.default_point`). ``gains=None`` of a
baseline's factory is its gains at the default point, designed on the model it is given.
"""

import math
from typing import NamedTuple

__all__ = ["GainParameter", "BANDWIDTH", "scale_parameter", "start_point", "check_point", "rule_gains_at"]


class GainParameter(NamedTuple):
    """One tunable scalar of a controller's gain space."""

    name: str
    low: float
    high: float
    log: bool          #: searched on a log scale (a scale factor or a bandwidth)
    start: float       #: the value at the controller's stated rule
    unit: str
    meaning: str


def scale_parameter(name, meaning, low=0.2, high=5.0):
    """A factor multiplying one of the rule's gain vectors (1 at the start, searched on a log scale)."""
    return GainParameter(name, low, high, True, 1.0, "x", meaning)


#: The bandwidth ``w`` of the baselines' rules (``default_*_gains(vehicle, bandwidth=w)``), up to
#: 8 rad/s: at the scenarios' 10 ms step ``w Ts <= 0.08``, where the sampled law's poles stay close
#: to the continuous ones; the thrusters' limits, which the cost charges, bind before it.
BANDWIDTH = GainParameter("bandwidth", 0.2, 8.0, True, 1.0, "rad/s", "w of default_*_gains")


def start_point(space):
    """``{parameter: start}``: the point of the controller's stated rule."""
    return {p.name: p.start for p in space}


def check_point(controller, space, point):
    """``point`` completed with the start and checked against the space's bounds.

    Parameters
    ----------
    controller : str
        The controller's name, for the messages.
    space : sequence of GainParameter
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
    by_name = {p.name: p for p in space}
    unknown = sorted(set(point) - set(by_name))
    if unknown:
        raise ValueError(f"{controller}: unknown gain parameter(s) {unknown}; its space has {list(by_name)}")
    out = start_point(space)
    for name, value in point.items():
        p = by_name[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{controller}: gain parameter {name} must be a finite number (got {value!r})")
        if not p.low <= value <= p.high:
            raise ValueError(f"{controller}: gain parameter {name} = {value:g} is outside its bounds "
                             f"[{p.low:g}, {p.high:g}] {p.unit}")
        out[name] = float(value)
    return out


def rule_gains_at(controller, space, rule, scales, vehicle_nominal, point):
    """A baseline's gains at a point of its space: its rule, then some gain vectors scaled.

    Parameters
    ----------
    controller : str
        The controller's name, for the messages.
    space : sequence of GainParameter
    rule : callable
        ``rule(vehicle_nominal, **arguments)``, the controller's ``default_*_gains``; the
        arguments are the point's parameters that are not scales (``bandwidth``, ...).
    scales : dict
        ``{scale parameter: gain field}``: each field is multiplied by its scale.
    vehicle_nominal : Vehicle
        The controller's model.
    point : dict
        ``{parameter: value}``; parameters left out take their start value.

    Returns
    -------
    NamedTuple
        The rule's gains type, checked by its ``of``.

    Raises
    ------
    ValueError
        Naming the parameter, for a point outside the space.
    """
    p = check_point(controller, space, point)
    gains = rule(vehicle_nominal, **{name: value for name, value in p.items() if name not in scales})
    fields = gains._asdict()
    for name, field in scales.items():
        fields[field] = fields[field] * p[name]
    return type(gains).of(**fields)
