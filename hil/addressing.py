"""Whether a message a station sent is the vehicle's to answer: addressed to its system (or to
every system, 0) and, where the message names one, to its autopilot component (or to all, 0).
"""

from ..links.messages import VEHICLE_SYSID, mavlink

__all__ = ["for_vehicle"]

_SYSTEMS = (0, VEHICLE_SYSID)
_COMPONENTS = (0, mavlink.MAV_COMP_ID_AUTOPILOT1)


def for_vehicle(msg, component=True):
    """Whether ``msg`` is addressed to the vehicle (``component``: also check its target component)."""
    target = getattr(msg, "target_system", getattr(msg, "target", 0))
    if target not in _SYSTEMS:
        return False
    return not component or getattr(msg, "target_component", 0) in _COMPONENTS
