"""The vehicle's flight modes, as its HEARTBEAT announces them, and the pilot's joystick.

Six modes (the endpoint is ``MAV_AUTOPILOT_GENERIC``: it does not pretend to be ArduSub, unless
served with ``--firmware ardusub``, whose numbers are :mod:`auvtrack.hil.ardusub_identity`'s);
AUTO, RTL, ALT_HOLD, setpoints and station keeping in HOLD need the onboard autopilot
(``serve --autopilot``):

======== ============================================================ ===================
mode     what drives the thrusters (only while armed)                 MAVSDK shows
======== ============================================================ ===================
EXTERNAL ``HIL_ACTUATOR_CONTROLS`` from the session peer (the link),   OFFBOARD
         or its ``SET_POSITION_TARGET_LOCAL_NED`` setpoints tracked
         by the autopilot (:mod:`auvtrack.hil.setpoints`): whichever
         came last
MANUAL   the pilot's ``MANUAL_CONTROL``: a body wrench, allocated      MANUAL
ALT_HOLD the pilot's surge, sway and yaw; the autopilot holding the   ALTCTL
         depth where ALT_HOLD was entered, and level
HOLD     the autopilot, keeping station where HOLD was entered;       HOLD
         without one, nothing: zero thrust
AUTO     the autopilot, flying the mission                            MISSION
RTL      the autopilot, back to the launch point, then up to the      RETURN_TO_LAUNCH
         surface
======== ============================================================ ===================

``custom_mode`` uses the PX4 layout (main mode in bits 16-23, sub mode in bits 24-31), which
MAVSDK and QGroundControl's generic plugin read for any non-ArduPilot autopilot: EXTERNAL is
main mode 6 (OFFBOARD), MANUAL main mode 1, ALT_HOLD main mode 2 (ALTCTL), HOLD main mode 4
sub mode 3 (AUTO.LOITER), AUTO main mode 4 sub mode 4 (AUTO.MISSION), RTL main mode 4 sub mode 5
(AUTO.RTL).
``base_mode`` carries ``CUSTOM_MODE_ENABLED`` and the flags of the standard modes
(``MANUAL_INPUT_ENABLED`` in MANUAL, ``MANUAL_INPUT_ENABLED`` and ``STABILIZE_ENABLED`` in
ALT_HOLD, ``GUIDED_ENABLED`` in EXTERNAL, ``AUTO_ENABLED`` in HOLD, AUTO and RTL),
``SAFETY_ARMED`` while armed.

A mode is set by ``COMMAND_LONG``/``COMMAND_INT`` ``MAV_CMD_DO_SET_MODE`` or ``SET_MODE``
with those numbers, or with ArduSub's (MANUAL 19, STABILIZE 0 as MANUAL, GUIDED 4 as EXTERNAL,
POSHOLD 16 as HOLD, ALT_HOLD 2, AUTO 3), which is what MAVProxy's ``mode`` command sends to any
submarine. Two numbers mean different modes in the two numberings (:data:`MODE_NUMBERINGS`):
main mode 3 without a sub mode is PX4's POSCTL and ArduSub's AUTO, main mode 4 without one PX4's
AUTO (no sub mode: which of its modes is not said) and ArduSub's GUIDED. The datagrams are the
same whoever sends them, so the vehicle reads them in the numbering it is served with
(``serve --mode-numbers``): ``"px4"`` (the default, the layout its HEARTBEAT advertises, which
MAVSDK and QGroundControl use) refuses both, with a STATUSTEXT that says what to send; ``"ardusub"``
(for MAVProxy) reads them as AUTO and EXTERNAL. A number is never guessed into a mode that
moves the vehicle.

MANUAL_CONTROL: ``x`` (surge), ``y`` (sway), ``z`` (heave, positive up as on a joystick's
throttle: the vehicle rises), ``r`` (yaw), and, when ``enabled_extensions`` says so, ``s``
(pitch, bit 0) and ``t`` (roll, bit 1), each in -1000..1000, are fractions of the largest
wrench along that axis that the thrusters can give through the pseudo-inverse allocation
(eq. 80) within their limits; the allocation is clipped per thruster.
"""

import numpy as np

from ..links.messages import mavlink
from ..plant.propulsion import clip_thrust

__all__ = ["FLIGHT_MODES", "AUTOPILOT_MODES", "MODE_NUMBERINGS", "heartbeat_modes", "mode_from_request",
           "ModeRequestError", "PilotMap"]

_F = mavlink
_PX4_MAIN = {"MANUAL": 1, "ALT_HOLD": 2, "EXTERNAL": 6, "HOLD": 4, "AUTO": 4, "RTL": 4}
_PX4_SUB = {"HOLD": 3, "AUTO": 4, "RTL": 5}
#: The endpoint's modes and their ``custom_mode`` numbers.
FLIGHT_MODES = {name: (_PX4_MAIN[name] << 16) | (_PX4_SUB.get(name, 0) << 24) for name in _PX4_MAIN}
_BASE_FLAGS = {"MANUAL": _F.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
               "ALT_HOLD": _F.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | _F.MAV_MODE_FLAG_STABILIZE_ENABLED,
               "EXTERNAL": _F.MAV_MODE_FLAG_GUIDED_ENABLED,
               "HOLD": _F.MAV_MODE_FLAG_AUTO_ENABLED, "AUTO": _F.MAV_MODE_FLAG_AUTO_ENABLED,
               "RTL": _F.MAV_MODE_FLAG_AUTO_ENABLED}
_ARDUSUB = {19: "MANUAL", 0: "MANUAL", 4: "EXTERNAL", 16: "HOLD", 2: "ALT_HOLD", 3: "AUTO"}
#: How a DO_SET_MODE's main mode without a sub mode is read where the two numberings differ.
MODE_NUMBERINGS = ("px4", "ardusub")
#: (main mode, sub mode 0) that PX4 and ArduSub read as different modes -> what PX4 means by it.
_AMBIGUOUS = {3: "PX4's POSCTL (main mode 3), which this vehicle does not fly",
              4: "PX4's AUTO (main mode 4) without a sub mode (3 LOITER: HOLD, 4 MISSION: AUTO, 5 RTL)"}


class ModeRequestError(ValueError):
    """A mode request the vehicle refuses (the message says why and what to send)."""
#: The modes the onboard autopilot flies (HOLD without one is zero thrust; AUTO, RTL and
#: ALT_HOLD are refused).
AUTOPILOT_MODES = ("HOLD", "AUTO", "RTL", "ALT_HOLD")


def heartbeat_modes(mode, armed):
    """``(base_mode, custom_mode)`` of a HEARTBEAT in ``mode`` (a key of :data:`FLIGHT_MODES`)."""
    base = _F.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | _BASE_FLAGS[mode]
    if armed:
        base |= _F.MAV_MODE_FLAG_SAFETY_ARMED
    return base, FLIGHT_MODES[mode]


def mode_from_request(base_mode, custom_mode, sub_mode=0, numbering="px4"):
    """The mode that a DO_SET_MODE / SET_MODE asks for, or None.

    Parameters
    ----------
    base_mode : int
        Must have ``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED``.
    custom_mode : int
        PX4 layout (the main mode alone, or with the sub mode in bits 24-31), or ArduSub's numbers.
    sub_mode : int
        DO_SET_MODE's param3 (PX4 sub mode).
    numbering : {"px4", "ardusub"}
        How a main mode that the two numberings read differently (3 and 4, sub mode 0) is read
        (:data:`MODE_NUMBERINGS`).

    Raises
    ------
    ModeRequestError
        For such a number read as PX4's: a mode this vehicle does not fly, or AUTO without a
        sub mode.
    """
    if not int(base_mode) & _F.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return None
    if numbering not in MODE_NUMBERINGS:
        raise ValueError(f"numbering must be one of {MODE_NUMBERINGS} (got {numbering!r})")
    custom, sub_mode = int(custom_mode), int(sub_mode)
    if custom >= 1 << 16:                        # SET_MODE / HEARTBEAT form: main and sub mode packed
        main, sub = (custom >> 16) & 0xFF, (custom >> 24) & 0xFF
    elif sub_mode == 0 and custom in _AMBIGUOUS and numbering == "px4":
        raise ModeRequestError(f"mode {custom} refused: read as {_AMBIGUOUS[custom]}; for ArduSub's "
                               f"{_ARDUSUB[custom]} serve the vehicle with --mode-numbers ardusub, or send "
                               "PX4's main and sub mode")
    elif sub_mode == 0 and custom in _ARDUSUB:   # MAVProxy's mode command to a submarine
        return _ARDUSUB[custom]
    else:                                        # DO_SET_MODE as PX4 clients send it: param2, param3
        main, sub = custom, sub_mode
    for name in FLIGHT_MODES:
        if main == _PX4_MAIN[name] and sub in (0, _PX4_SUB.get(name, 0)):
            return name
    return None


class PilotMap:
    """MANUAL_CONTROL to thrust: the axis scales and the allocation (eq. 80).

    Parameters
    ----------
    vehicle : Vehicle

    Attributes
    ----------
    max_wrench : ndarray, shape (6,)
        The largest force (N) or moment (N m) along each body axis that the pseudo-inverse
        allocation gives within every thruster's limits: full stick.
    """

    def __init__(self, vehicle):
        self.vehicle = vehicle
        pinv = np.asarray(vehicle.B_pinv)
        reach = np.minimum(np.abs(vehicle.u_min), np.abs(vehicle.u_max))
        with np.errstate(divide="ignore"):
            self.max_wrench = np.array([np.min(np.where(np.abs(pinv[:, i]) > 1e-12, reach / np.abs(pinv[:, i]),
                                                        np.inf)) for i in range(6)])
        self.max_wrench[~np.isfinite(self.max_wrench)] = 0.0

    def wrench(self, msg):
        """The body wrench (N, N m) of a MANUAL_CONTROL message."""
        ext = getattr(msg, "enabled_extensions", 0)
        axes = np.array([msg.x, msg.y, -msg.z, msg.t if ext & 2 else 0, msg.s if ext & 1 else 0, msg.r], float)
        return np.clip(axes / 1000.0, -1.0, 1.0) * self.max_wrench

    def thrust(self, wrench):
        """Thruster commands (N) for a body wrench: pseudo-inverse, clipped to the limits."""
        v = self.vehicle
        return clip_thrust(np.asarray(v.B_pinv) @ wrench, v.u_min, v.u_max)
