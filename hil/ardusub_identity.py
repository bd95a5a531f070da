"""What the vehicle says it is under ``serve --firmware ardusub``: ArduSub's numbers, as a table.

- HEARTBEAT: ``MAV_TYPE_SUBMARINE`` (``GCS_Sub::frame_type``), ``MAV_AUTOPILOT_ARDUPILOTMEGA``,
  ``base_mode`` as ``GCS_MAVLINK_Sub::base_mode`` (``ArduSub/GCS_Mavlink.cpp``) builds it:
  ``STABILIZE_ENABLED | MANUAL_INPUT_ENABLED | CUSTOM_MODE_ENABLED`` always, ``GUIDED_ENABLED``
  in AUTO, GUIDED and POSHOLD, ``SAFETY_ARMED`` while armed; ``custom_mode`` ArduSub's mode
  number (``Mode::Number``, ``ArduSub/mode.h``).
- The modes (:data:`ARDUSUB_MODES`): the endpoint's modes that have an ArduSub number. MANUAL
  (19) is the pilot's RC input mixed as ArduSub mixes it (:mod:`auvtrack.plant.ardusub_pilot`);
  GUIDED (4) is the endpoint's EXTERNAL (setpoints from the session peer, with the onboard
  autopilot), POSHOLD (16) its HOLD, ALT_HOLD (2) and AUTO (3) its own. ArduSub's other modes
  (STABILIZE 0, ACRO 1, CIRCLE 7, SURFACE 9, MOTOR_DETECT 20, SURFTRAK 21) are refused by
  name: the endpoint does not fly them, and never shows another mode under their number. The
  endpoint's RTL has no ArduSub number and cannot be entered.
- ``AUTOPILOT_VERSION`` (:func:`autopilot_version_fields`): ArduPilot's capability bits for what
  the endpoint does (MAVLink 2, float parameters, ``MISSION_INT``, ``COMMAND_INT``,
  ``SET_POSITION_TARGET_LOCAL_NED``; not FTP, which it NAKs), and ``flight_sw_version``
  :data:`FLIGHT_SW_VERSION` (ArduSub 4.1.2, official): the release whose parameter names
  (``SYSID_MYGCS``) and modes the endpoint follows. It is auvtrack, not that build; MANUAL's
  throttle follows ArduPilot master's ``mode_manual.cpp`` instead (``set_throttle((norm + 1) /
  2)``; 4.1's ``control_manual.cpp`` and 4.5's ``ModeManual::run`` pass ``norm_input``), as the
  MAVLink guide says.
- :data:`ACCEPTED`: the messages ArduSub takes from a ground station that the endpoint serves;
  anything else (``HIL_ACTUATOR_CONTROLS``, auvtrack's lockstep thruster command, first) is
  refused with the reason ``not_ardusub``.
"""

from ..links.messages import ARDUSUB_MODE_NAMES, mavlink
from .modes import ModeRequestError

__all__ = ["ARDUSUB_MODES", "ARDUSUB_MODE_NAMES", "ACCEPTED", "FLIGHT_SW_VERSION", "ardusub_heartbeat",
           "ardusub_mode_from_request", "autopilot_version_fields"]

#: The endpoint's mode -> ArduSub's number for it.
ARDUSUB_MODES = {"MANUAL": 19, "ALT_HOLD": 2, "AUTO": 3, "EXTERNAL": 4, "HOLD": 16}
_BY_NUMBER = {n: mode for mode, n in ARDUSUB_MODES.items()}
_GUIDED = {"AUTO", "EXTERNAL", "HOLD"}          # ArduSub's AUTO, GUIDED, POSHOLD (CIRCLE not served)
#: ArduSub 4.1.2, ``FIRMWARE_VERSION_TYPE_OFFICIAL``: major << 24 | minor << 16 | patch << 8 | type.
FLIGHT_SW_VERSION = (4 << 24) | (1 << 16) | (2 << 8) | mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL
_CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                 | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                 | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED)
#: What the endpoint takes from a peer under ``--firmware ardusub``: ArduSub's messages only.
ACCEPTED = frozenset({
    "HEARTBEAT", "COMMAND_LONG", "COMMAND_INT", "SET_MODE", "RC_CHANNELS_OVERRIDE", "MANUAL_CONTROL",
    "SET_POSITION_TARGET_LOCAL_NED", "REQUEST_DATA_STREAM", "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ",
    "PARAM_SET", "PING", "TIMESYNC", "FILE_TRANSFER_PROTOCOL", "MISSION_COUNT", "MISSION_ITEM_INT",
    "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_CLEAR_ALL",
    "MISSION_SET_CURRENT", "MISSION_ITEM"})


def ardusub_heartbeat(mode, armed):
    """``(type, autopilot, base_mode, custom_mode)`` of ArduSub's HEARTBEAT in the endpoint's ``mode``.

    Parameters
    ----------
    mode : str
        A key of :data:`ARDUSUB_MODES`.
    armed : bool

    Returns
    -------
    tuple of int
    """
    base = (mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
            | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    if mode in _GUIDED:
        base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    if armed:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, ARDUSUB_MODES[mode]


def ardusub_mode_from_request(base_mode, custom_mode):
    """The endpoint's mode for an ArduSub mode number (``SET_MODE``, ``MAV_CMD_DO_SET_MODE``), or None.

    Parameters
    ----------
    base_mode : int
        Must have ``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED`` (else None, as for any vehicle).
    custom_mode : int
        ArduSub's mode number.

    Returns
    -------
    str or None
        None for a number that is no ArduSub mode.

    Raises
    ------
    ModeRequestError
        For an ArduSub mode the endpoint does not fly, naming it.
    """
    if not int(base_mode) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return None
    number = int(custom_mode)
    if number in _BY_NUMBER:
        return _BY_NUMBER[number]
    if number in ARDUSUB_MODE_NAMES:
        flown = ", ".join(f"{ARDUSUB_MODE_NAMES[n]} {n}" for n in sorted(_BY_NUMBER))
        raise ModeRequestError(f"mode {number} ({ARDUSUB_MODE_NAMES[number]}) refused: this vehicle does not fly it; "
                               f"it flies {flown}")
    return None


def autopilot_version_fields():
    """``(capabilities, flight_sw_version)`` of ArduSub's ``AUTOPILOT_VERSION`` for this endpoint.

    Returns
    -------
    tuple of int
    """
    return _CAPABILITIES, FLIGHT_SW_VERSION
