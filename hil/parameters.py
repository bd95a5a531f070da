"""The vehicle's parameters, as the MAVLink parameter protocol serves them.

``PARAM_REQUEST_LIST`` is answered with one ``PARAM_VALUE`` per parameter (with the count and
its index), ``PARAM_REQUEST_READ`` (by name or index) with one, ``PARAM_SET`` of a writable
parameter with the new value; a set of a read-only parameter, of an unknown name or of a value
out of range (or not one of the values it takes, ``valid``) draws ``PARAM_ERROR`` and changes
nothing. Who may set which parameter when is the
endpoint's to say (:mod:`auvtrack.hil.ground`); a parameter marked ``session_only`` (one that
changes the physics) is set by the session's peer alone. Every value travels as a float
(``MAV_PARAM_TYPE_REAL32``; the vehicle announces ``MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT``).
"""

import math
from collections.abc import Callable
from dataclasses import dataclass

from ..links.messages import mavlink

__all__ = ["Parameter", "ParameterTable"]


@dataclass(frozen=True)
class Parameter:
    """One parameter: its name (at most 16 characters), how to read it and, if writable, how
    to set it, within what range (and, with ``valid``, which values in it it takes; with
    ``why``, the text that tells the sender why a value is refused), and whether only the
    session's peer may.
    """

    name: str
    get: Callable[[], float]
    set: Callable[[float], None] | None = None
    low: float = -math.inf
    high: float = math.inf
    doc: str = ""
    session_only: bool = False
    valid: Callable[[float], bool] | None = None
    why: Callable[[float], str | None] | None = None     # why a refused value is refused, for the sender


class ParameterTable:
    """The parameters in a fixed order (their indices).

    Parameters
    ----------
    parameters : sequence of Parameter
    """

    def __init__(self, parameters):
        self.parameters = list(parameters)
        self.index = {p.name: i for i, p in enumerate(self.parameters)}
        for p in self.parameters:
            if len(p.name) > 16:
                raise ValueError(f"parameter name {p.name!r} is longer than MAVLink's 16 characters")

    def __len__(self):
        return len(self.parameters)

    def value_message(self, mav, i):
        """PARAM_VALUE of parameter ``i``."""
        p = self.parameters[i]
        return mav.param_value_encode(p.name.encode(), float(p.get()), mavlink.MAV_PARAM_TYPE_REAL32,
                                      len(self.parameters), i)

    def writable(self):
        """The writable parameters."""
        return [p for p in self.parameters if p.set is not None]

    def lookup(self, param_id, param_index=-1):
        """The index of a parameter by name (bytes or str) or, when ``param_index >= 0``, by
        index; None if there is none.
        """
        if param_index is not None and param_index >= 0:
            return param_index if param_index < len(self.parameters) else None
        name = param_id.decode(errors="replace") if isinstance(param_id, bytes) else str(param_id)
        return self.index.get(name.rstrip("\x00"))

    def set(self, param_id, value):
        """Set a parameter; returns ``(index, None)`` or ``(index or -1, MAV_PARAM_ERROR_*)``."""
        i = self.lookup(param_id)
        if i is None:
            return -1, mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST
        p = self.parameters[i]
        if p.set is None:
            return i, mavlink.MAV_PARAM_ERROR_READ_ONLY
        if not (math.isfinite(value) and p.low <= value <= p.high) or p.valid is not None and not p.valid(value):
            return i, mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
        p.set(float(value))
        return i, None
