"""Which autopilot the vehicle presents itself as: ``serve --firmware px4|ardusub``.

``"px4"`` (the default) is the endpoint as it has always been: ``MAV_AUTOPILOT_GENERIC`` with
the PX4 mode layout (:mod:`auvtrack.hil.modes`), auvtrack's own lockstep thruster command
(``HIL_ACTUATOR_CONTROLS``) and ``MANUAL_CONTROL`` as a body wrench.

``"ardusub"`` is ArduSub's face (:mod:`auvtrack.hil.ardusub_identity`: HEARTBEAT, mode numbers,
``AUTOPILOT_VERSION``), its pilot input (:mod:`auvtrack.hil.rc_input`: ``RC_CHANNELS_OVERRIDE``
mixed by the vehicle's ``[ardupilot]`` frame, ``SERVOn_FUNCTION`` passthrough) and its
parameters' names; the session starts in MANUAL (ArduSub's start-up mode), which in lockstep
steps one ``dt`` per override frame (auvtrack's extension, :mod:`auvtrack.hil.ardusub`), so
``dt`` must be a whole number of milliseconds there (``time_boot_ms`` stamps every reply).
What ArduSub does not take is refused, counted under the reason :data:`NOT_ARDUSUB`.
"""

import math

from ..links.messages import mavlink
from ..plant.ardupilot import require_ardupilot
from .ardusub_identity import ACCEPTED, ardusub_heartbeat, ardusub_mode_from_request, autopilot_version_fields
from .commander import START_MODE
from .modes import heartbeat_modes, mode_from_request
from .rc_input import RcInput
from .telemetry import DATA_STREAM_GROUPS

__all__ = ["Firmware", "FIRMWARES", "NOT_ARDUSUB"]

#: The firmwares the vehicle presents itself as.
FIRMWARES = ("px4", "ardusub")
#: The reject reason of a message ArduSub does not take.
NOT_ARDUSUB = "not_ardusub"


class Firmware:
    """The firmware's identity, its input and its rules, as the endpoint asks for them.

    Parameters
    ----------
    name : {"px4", "ardusub"}
    vehicle : Vehicle
        ``"ardusub"`` needs its ``[ardupilot]`` table.
    dt : float
        The physics step (s).
    mode : {"lockstep", "realtime"}

    Attributes
    ----------
    name : str
    rc : RcInput or None
        ArduSub's RC input (None for ``"px4"``).
    start_mode : str
        The mode every session starts in.
    hello : str or None
        What answers a peer's HEARTBEAT and an arming (``"ODOMETRY"``, the auvtrack link's
        state; ArduSub sends nothing of the kind).
    rates_hz : dict
        The default streams' rates changed from the endpoint's (Hz; 0 removes a stream).
    stream_groups : dict
        ``REQUEST_DATA_STREAM``'s groups (``MAV_DATA_STREAM_*`` -> message names); ArduSub's
        RC group carries RC_CHANNELS too, and no group ODOMETRY.
    gcs_failsafe : int or None
        The ``FS_GCS_ENABLE`` a session starts with, if not the endpoint's (ArduSub's default,
        2: disarm, ``ArduSub/Parameters.cpp``).
    gcs_hold_mode : str
        The mode ``FS_GCS_ENABLE`` 3 enters: HOLD (station), or ArduSub's ALT_HOLD (depth).
    gcs_failsafe_values : tuple of int
        The ``FS_GCS_ENABLE`` values offered: 1..3, or ArduSub's 0..3 (its 4, SURFACE, refused).

    Raises
    ------
    ValueError
        An unknown firmware, a vehicle without its ``[ardupilot]`` table for ``"ardusub"``, a
        lockstep ``dt`` that is not a whole number of milliseconds.
    """

    def __init__(self, name, vehicle, dt, mode):
        if name not in FIRMWARES:
            raise ValueError(f"firmware must be one of {FIRMWARES} (got {name!r})")
        self.name, self.rc, self.start_mode, self.hello, self.rates_hz = name, None, START_MODE, "ODOMETRY", {}
        self.gcs_failsafe, self.stream_groups = None, DATA_STREAM_GROUPS
        self.gcs_hold_mode, self.gcs_failsafe_values = "HOLD", (1, 2, 3)
        if name == "px4":
            return
        ms = dt * 1e3
        if mode == "lockstep" and not math.isclose(ms, round(ms), rel_tol=0.0, abs_tol=1e-9):
            raise ValueError(f"dt = {dt:g} s: --firmware ardusub --mode lockstep steps whole milliseconds "
                             f"(time_boot_ms stamps each reply); give a whole number of ms, "
                             f"e.g. --dt {max(round(ms), 1) / 1e3:g}")
        self.rc = RcInput(require_ardupilot(vehicle))
        self.start_mode, self.hello, self.gcs_failsafe = "MANUAL", None, 2       # FS_GCS_DISARM
        # ArduSub's FS_GCS_ENABLE: 0 off, 1 warn, 2 disarm, 3 ALT_HOLD; 4 (SURFACE) it cannot fly
        self.gcs_hold_mode, self.gcs_failsafe_values = "ALT_HOLD", (0, 1, 2, 3)
        self.rates_hz = {"RC_CHANNELS": 2.0, "ODOMETRY": 0.0}   # ArduSub's RC group; no ODOMETRY stream
        groups = {k: tuple(n for n in names if n != "ODOMETRY") for k, names in DATA_STREAM_GROUPS.items()}
        for group in (mavlink.MAV_DATA_STREAM_RC_CHANNELS, mavlink.MAV_DATA_STREAM_ALL):
            groups[group] += ("RC_CHANNELS",)
        self.stream_groups = groups

    def accepts(self, kind):
        """Whether a message of type ``kind`` is one this firmware takes."""
        return self.name == "px4" or kind in ACCEPTED

    def heartbeat(self, mode, armed):
        """``(type, autopilot, base_mode, custom_mode)`` of the HEARTBEAT in ``mode``, armed or not."""
        if self.name == "ardusub":
            return ardusub_heartbeat(mode, armed)
        return (mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_GENERIC, *heartbeat_modes(mode, armed))

    def mode_from_request(self, base_mode, custom_mode, sub_mode, numbering):
        """The mode a SET_MODE / DO_SET_MODE asks for, in this firmware's numbers (None: no mode).

        Raises
        ------
        ModeRequestError
            A mode refused by name.
        """
        if self.name == "ardusub":
            return ardusub_mode_from_request(base_mode, custom_mode)
        return mode_from_request(base_mode, custom_mode, sub_mode, numbering)

    def autopilot_version(self):
        """``(capabilities, flight_sw_version)`` for ArduSub; None for px4 (the endpoint's own)."""
        return autopilot_version_fields() if self.name == "ardusub" else None

    def parameters(self):
        """The firmware's own parameters (ArduSub's RC and output parameters; none for px4)."""
        return [] if self.rc is None else self.rc.parameters()

