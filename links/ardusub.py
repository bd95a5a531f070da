"""The link's ArduSub profile: a block that flies an ArduSub vehicle with ArduSub's own messages.

A BlueROV2 on ArduSub, ArduSub SITL, or ``auvtrack serve --firmware ardusub``: nothing
auvtrack-specific goes on the wire. The link

- asks for the state ArduSub publishes with ``MAV_CMD_SET_MESSAGE_INTERVAL`` (``ATTITUDE``,
  ``LOCAL_POSITION_NED``, ``SCALED_PRESSURE2``, one every ``dt``) and reads it: ``ODOMETRY``
  where the vehicle sends it, else ``ATTITUDE`` with ``LOCAL_POSITION_NED`` of the same
  ``time_boot_ms``, else (a vehicle with no position) ``ATTITUDE`` with the depth of
  ``SCALED_PRESSURE2``; :attr:`ArduSubLink.source` says which;
- commands with ``RC_CHANNELS_OVERRIDE``, as ArduSub's joystick does: ``command="wrench"``
  sends the controller's body wrench as the six pilot axes whose mix gives it
  (:class:`~auvtrack.links.WrenchAxes`: ArduSub's MANUAL mixer inverted, saturated as
  ArduSub saturates) on channels 1..6; ``command="thrusters"`` sends each thruster's thrust as
  the PWM its curve needs on the RC channel that the thruster's servo output passes through
  (``SERVOn_FUNCTION`` = 51..66, ``RCIN1..16``, read with ``PARAM_REQUEST_READ``); whole
  microseconds, as the wire carries them;
- sets MANUAL (``MAV_CMD_DO_SET_MODE``, custom mode 19), then arms
  (``MAV_CMD_COMPONENT_ARM_DISARM``; in that order, so that a vehicle left in ALT_HOLD is never
  armed under depth control), releases the channels and disarms on
  :meth:`~auvtrack.links.MavlinkLink.close` (the block's run closes it also when it raises), and
  raises :class:`~auvtrack.links.LinkError` when the vehicle leaves MANUAL, disarms, or stops
  answering; it reads the autopilot alone (component 1: the other components of system 1 that
  a router forwards, a camera's HEARTBEAT, are not it).

Modes: ``"realtime"`` paces the controller on the vehicle's clock (ArduSub's own way: it holds an
override until the next one, or ``RC_OVERRIDE_TIME``); ``"lockstep"`` is an auvtrack extension
that only ``auvtrack serve --firmware ardusub --mode lockstep`` has: each override frame
advances the vehicle one ``dt`` (a whole number of ms) and is answered with the state at the new
``time_boot_ms``; a lost answer is asked for again with the identical frame (the same header
``seq``), which the vehicle answers without stepping.
"""

import collections
import socket
import time

import numpy as np

from ..core.angles import unwrap_angle
from ..core.signals import signal_labels
from ..plant.ardupilot import PWM_MAX, PWM_MIN, require_ardupilot
from ..plant.ardusub_pilot import RCIN_FUNCTIONS
from ..plant.kinematics import J1
from .ardusub_axes import WrenchAxes
from .link import _ARM_DISARM, _COMMAND_RETRY_S, _SAFETY_ARMED, LinkError, MavlinkLink, link_block
from .messages import ARDUSUB_MODE_NAMES, VEHICLE_SYSID, mavlink, odometry_state

__all__ = ["ardusub_link", "ArduSubLink", "ARDUSUB_ACCEPTS", "MANUAL_MODE", "COMPONENT", "ardusub_mode_name"]

MANUAL_MODE = 19
#: The link's MAVLink component id: ``MAV_COMP_ID_ONBOARD_COMPUTER`` (191), its own, not
#: QGroundControl's (190, ``MAV_COMP_ID_MISSIONPLANNER``). ArduSub checks only the system id of a
#: pilot's input against ``SYSID_MYGCS`` (``GCS_MAVLINK_Sub::handle_message``:
#: ``sysid_is_gcs(msg.sysid)``), never the component.
COMPONENT = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER
#: The messages ArduSub takes from a ground station: its own ``GCS_MAVLINK_Sub::handle_message``
#: (``ArduSub/GCS_MAVLink_Sub.cpp``: MANUAL_CONTROL, RC_CHANNELS_OVERRIDE, SET_ATTITUDE_TARGET,
#: SET_POSITION_TARGET_LOCAL_NED, SET_POSITION_TARGET_GLOBAL_INT, SYS_STATUS, TERRAIN_DATA,
#: TERRAIN_CHECK) and the common ones it hands on to ``GCS_MAVLINK::handle_message``
#: (``libraries/GCS_MAVLink/GCS_Common.cpp``: HEARTBEAT, COMMAND_LONG, COMMAND_INT, SET_MODE,
#: the parameter protocol, REQUEST_DATA_STREAM, TIMESYNC, SETUP_SIGNING, the mission protocol).
#: The link sends only these.
ARDUSUB_ACCEPTS = frozenset({
    "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE", "SET_ATTITUDE_TARGET", "SET_POSITION_TARGET_LOCAL_NED",
    "SET_POSITION_TARGET_GLOBAL_INT", "SYS_STATUS", "TERRAIN_DATA", "TERRAIN_CHECK",
    "HEARTBEAT", "COMMAND_LONG", "COMMAND_INT", "COMMAND_ACK", "SET_MODE", "PARAM_REQUEST_READ",
    "PARAM_REQUEST_LIST", "PARAM_SET", "REQUEST_DATA_STREAM", "TIMESYNC", "SETUP_SIGNING", "MISSION_COUNT",
    "MISSION_ITEM_INT", "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_ACK", "MISSION_CLEAR_ALL",
    "MISSION_SET_CURRENT"})
COMMANDS = ("wrench", "thrusters")
STATES = ("auto", "odometry", "local_position", "depth")
_SET_MESSAGE_INTERVAL = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
_STREAMS = {"ATTITUDE": mavlink.MAVLINK_MSG_ID_ATTITUDE,
            "LOCAL_POSITION_NED": mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
            "SCALED_PRESSURE2": mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE2}
#: RC_CHANNELS_OVERRIDE's "leave this channel alone": UINT16_MAX on channels 1..8, 0 on 9..18
#: (common.xml); and "release it to the radio": 0 on 1..8, UINT16_MAX - 1 on 9..18.
_IGNORE = (0xFFFF,) * 8 + (0,) * 10
_RELEASE = (0,) * 8 + (0xFFFE,) * 10
_NEUTRAL_STICKS = (1500,) * 6 + _IGNORE[6:]      # channels 1-6 centred, as Sub::set_neutral_controls
_PASSTHROUGH_FIRST_CHANNEL = 9      # set_passthrough: thruster j on RC channel 9 + j (RCIN9..)
_GCS_HEARTBEAT_S = 1.0              # a ground station's HEARTBEAT period (s)


def ardusub_mode_name(custom_mode):
    """ArduSub's name of a HEARTBEAT ``custom_mode`` (``"MANUAL"``), or ``"custom_mode N"``.

    Parameters
    ----------
    custom_mode : int
        A HEARTBEAT's ``custom_mode``: ArduSub's mode number (``ArduSub/mode.h``, MANUAL 19).

    Returns
    -------
    str
    """
    return ARDUSUB_MODE_NAMES.get(int(custom_mode), f"custom_mode {int(custom_mode)}")


class _Sample:
    """A state the vehicle reported: ``time_usec`` (its time, us) and ``x`` (``[eta, nu]``)."""

    __slots__ = ("time_usec", "x")

    def __init__(self, time_usec, x):
        self.time_usec, self.x = int(time_usec), x


class ArduSubLink(MavlinkLink):
    """One UDP socket to an ArduSub vehicle, flown in MANUAL with ``RC_CHANNELS_OVERRIDE``.

    Parameters
    ----------
    vehicle : Vehicle
        With an ``[ardupilot]`` table (frame, motor map, thrust curve).
    address : str or tuple
        ``udpout:HOST:PORT`` of the vehicle (ArduSub SITL, a MAVLink router's UDP server, or
        ``auvtrack serve --firmware ardusub``), or ``udpin:HOST:PORT``, a port to listen on that
        the vehicle sends to (BlueOS's MAVLink router sends to ``udpin:0.0.0.0:14550``, QGroundControl's
        port): the link answers whoever sends system 1's frames there first.
    dt : float
        Sample time (s); in lockstep a whole number of ms, the vehicle's.
    mode : {"lockstep", "realtime"}
    command : {"wrench", "thrusters"}
        The block's input: the body wrench ``tau_c`` (N, N m) as pilot axes, or the thrust per
        thruster ``u`` (N) as passthrough PWM.
    sysid : int
        The link's system id: ArduSub obeys only ``SYSID_MYGCS`` (default 255).
    state : {"auto", "odometry", "local_position", "depth"}
        Which state messages to read; "auto": ODOMETRY if the vehicle sends it, else ATTITUDE
        with LOCAL_POSITION_NED, else (none within ``give_up_s``) ATTITUDE with SCALED_PRESSURE2's
        depth (x, y and the linear velocity then read 0).
    set_passthrough : bool
        ``command="thrusters"``: set each thruster's ``SERVOn_FUNCTION`` to RCIN9, RCIN10, ...
        (``PARAM_SET``) and set it back at :meth:`close`; False: read them and refuse to fly a
        thruster whose output does not pass an RC channel through.
    surface_pressure : float
        The absolute pressure at the surface (Pa), for the depth of ``SCALED_PRESSURE2``.
    **options
        ``retry_s``, ``give_up_s``, ``signing_key``, ``keepalive_s``, ``hold_s`` of
        :class:`~auvtrack.links.MavlinkLink`.

    Attributes
    ----------
    source : str or None
        The state it reads: "odometry", "local_position" or "depth" (None before :meth:`connect`).
    sent : collections.Counter
        Frames sent, by message type (also ``stats["sent"]``, beside :class:`~auvtrack.links.MavlinkLink`'s
        counts, and ``stats["source"]``).
    channels : ndarray of int, shape (18,)
        The last override's channels (us; 65535 and 0: left alone).
    thruster_channels : ndarray of int or None
        ``command="thrusters"``: the RC channel (1-based) of each thruster.
    """

    STATE_MESSAGES = ("ATTITUDE", "LOCAL_POSITION_NED", "SCALED_PRESSURE2", "ODOMETRY")
    STATE_NAME = "state (ATTITUDE with LOCAL_POSITION_NED or SCALED_PRESSURE2, or ODOMETRY)"

    def __init__(self, vehicle, address, dt, mode="lockstep", command="wrench", sysid=255, state="auto",
                 set_passthrough=False, surface_pressure=101325.0, **options):
        if command not in COMMANDS:
            raise ValueError(f"command must be one of {COMMANDS} (got {command!r})")
        if state not in STATES:
            raise ValueError(f"state must be one of {STATES} (got {state!r})")
        if mode == "lockstep" and abs(dt * 1000.0 - round(dt * 1000.0)) > 1e-9:
            raise ValueError(f"lockstep over ArduSub's messages needs a whole number of ms for dt (time_boot_ms); "
                             f"got dt = {dt!r} s")
        self.frame = require_ardupilot(vehicle)
        self.axes = WrenchAxes(vehicle) if command == "wrench" else None
        listen = isinstance(address, str) and address.startswith("udpin:")
        super().__init__(vehicle, "udpout:" + address[len("udpin:"):] if listen else address, dt, mode=mode,
                         sysid=sysid, component=COMPONENT, **options)
        if listen:                  # a port the vehicle (BlueOS's MAVLink router) sends to: bind it, answer its sender
            here = self.address
            self.sock.close()
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                self.sock.bind(here)
            except OSError as exc:
                self.sock.close()
                raise ValueError(f"address {address!r}: cannot listen there ({exc})") from None
            self.sock.setblocking(False)
            self.address, self.where = None, address
        self.command, self.state, self.set_passthrough = command, state, bool(set_passthrough)
        self.surface_pressure = float(surface_pressure)
        self.source = None
        self.sent = collections.Counter()
        self.stats.update(sent=self.sent, source=None)
        self.channels = np.array(_IGNORE, np.int64)
        self.thruster_channels = None
        self.params = {}
        self._restore = {}          # parameters set here, and their values before
        self._parts = {}            # time_boot_ms -> {message type: message}
        self._seq = 0               # the header seq of the last frame sent
        self._next_beat = 0.0       # time.monotonic() of the next GCS HEARTBEAT while stepping

    # -- the wire -------------------------------------------------------------------------------

    def _send(self, msg):
        self._seq = self.mav.seq
        self.sent[msg.get_type()] += 1
        super()._send(msg)

    def _resend(self, msg):
        """The identical frame again, with the same header ``seq``: the vehicle takes it for a
        repeat of the last applied frame and answers without stepping.
        """
        self.mav.seq = self._seq
        self._send(msg)

    def _hello(self):
        return self.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                         mavlink.MAV_STATE_ACTIVE)

    def _long(self, command, *params):
        p = list(params) + [0.0] * (7 - len(params))
        return self.mav.command_long_encode(VEHICLE_SYSID, mavlink.MAV_COMP_ID_AUTOPILOT1, command, 0, *p)

    def _override(self, channels):
        return self.mav.rc_channels_override_encode(VEHICLE_SYSID, mavlink.MAV_COMP_ID_AUTOPILOT1,
                                                    *(int(c) for c in channels))

    # -- what the vehicle says ------------------------------------------------------------------

    def _take(self, msg):
        if msg.get_srcComponent() != mavlink.MAV_COMP_ID_AUTOPILOT1:
            # another component of the vehicle's system (BlueOS's camera manager, a gimbal, a DVL
            # driver, forwarded by the same router): its HEARTBEAT is not the autopilot's
            self.stats["ignored"] += 1
            return None
        if msg.get_type() == "PARAM_VALUE":
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="replace")
            self.params[name.rstrip("\x00")] = float(msg.param_value)
        return super()._take(msg)

    def _sample(self, msg):
        kind = msg.get_type()
        if kind == "ODOMETRY":
            if self.state in ("auto", "odometry") and self.source in (None, "odometry"):
                self.source = "odometry"
                return _Sample(msg.time_usec, odometry_state(msg))
            return None
        ms = int(msg.time_boot_ms)
        parts = self._parts.setdefault(ms, {})
        parts[kind] = msg
        for old in [k for k in self._parts if k < ms - 2000]:
            del self._parts[old]
        if "ATTITUDE" not in parts:
            return None
        if ("LOCAL_POSITION_NED" in parts and kind != "SCALED_PRESSURE2"
                and self.state in ("auto", "local_position") and self.source in (None, "local_position")):
            self.source = "local_position"
            return _Sample(ms * 1000, self._from_position(parts["ATTITUDE"], parts["LOCAL_POSITION_NED"]))
        if "SCALED_PRESSURE2" in parts and self.source == "depth":
            return _Sample(ms * 1000, self._from_depth(parts["ATTITUDE"], parts["SCALED_PRESSURE2"]))
        return None

    @staticmethod
    def _from_position(att, pos):
        R = J1(att.roll, att.pitch, att.yaw)
        nu = R.T @ np.array([pos.vx, pos.vy, pos.vz])               # NED velocity -> body
        return np.array([pos.x, pos.y, pos.z, att.roll, att.pitch, att.yaw, *nu,
                         att.rollspeed, att.pitchspeed, att.yawspeed], dtype=float)

    def _from_depth(self, att, pressure):
        depth = (pressure.press_abs * 100.0 - self.surface_pressure) / (self.vehicle.rho * self.vehicle.g)
        return np.array([0.0, 0.0, depth, att.roll, att.pitch, att.yaw, 0.0, 0.0, 0.0,
                         att.rollspeed, att.pitchspeed, att.yawspeed], dtype=float)

    def _state(self, sample, previous_psi=None):
        x = sample.x.copy()
        if previous_psi is not None:
            x[5] = float(unwrap_angle(x[5], previous_psi))
        return x

    def _check_mode(self, heartbeat):
        """Raise unless a HEARTBEAT says armed, in MANUAL."""
        if not heartbeat.base_mode & _SAFETY_ARMED:
            raise self._error("the vehicle disarmed (a failsafe, its pilot or a ground station): the link stops"
                              + self._last_said())
        if heartbeat.custom_mode != MANUAL_MODE:
            raise self._error(f"the vehicle left MANUAL for {ardusub_mode_name(heartbeat.custom_mode)}: the link "
                              "stops (it flies only the mode it set, in which its overrides are the thrust)"
                              + self._last_said())

    # -- the session ----------------------------------------------------------------------------

    def _parameter(self, name, value=None):
        """Read a parameter (``PARAM_REQUEST_READ``) or set it (``PARAM_SET``) and return the
        value the vehicle answers with (``PARAM_VALUE``), asking again every 0.25 s.

        Raises
        ------
        LinkError
            If no answer comes within ``give_up_s``.
        """
        key = name.encode()
        if value is None:
            msg = self.mav.param_request_read_encode(VEHICLE_SYSID, mavlink.MAV_COMP_ID_AUTOPILOT1, key, -1)
        else:
            msg = self.mav.param_set_encode(VEHICLE_SYSID, mavlink.MAV_COMP_ID_AUTOPILOT1, key, float(value),
                                            mavlink.MAV_PARAM_TYPE_INT16)
        self.params.pop(name, None)
        start = time.monotonic()
        while name not in self.params:
            if time.monotonic() - start >= self.give_up_s:
                raise self._error(f"no PARAM_VALUE of {name} from the vehicle for {self.give_up_s:g} s"
                                  + self._last_said())
            self._send(msg)
            deadline = time.monotonic() + _COMMAND_RETRY_S
            while name not in self.params and (got := self._next(deadline)) is not None:
                if (sample := self._take(got)) is not None:
                    self._latest = sample
        return self.params[name]

    def _passthrough(self):
        """The RC channel of each thruster: its servo output's ``SERVOn_FUNCTION`` (``RCINk`` is
        51 + k - 1), set first when ``set_passthrough``.
        """
        channels = []
        for j, motor in enumerate(self.frame.motors):
            name = f"SERVO{int(motor)}_FUNCTION"
            function = int(self._parameter(name))
            if self.set_passthrough:
                wanted = RCIN_FUNCTIONS[0] + _PASSTHROUGH_FIRST_CHANNEL - 1 + j
                if wanted > RCIN_FUNCTIONS[-1]:
                    raise ValueError(f"set_passthrough: RCIN{_PASSTHROUGH_FIRST_CHANNEL}.. carry at most "
                                     f"{RCIN_FUNCTIONS[-1] - RCIN_FUNCTIONS[0] + 2 - _PASSTHROUGH_FIRST_CHANNEL} "
                                     "thrusters; set SERVOn_FUNCTION on the vehicle yourself")
                if function != wanted:
                    got = int(self._parameter(name, wanted))
                    if got != wanted:
                        raise self._error(f"the vehicle refused {name} = {wanted} (RCIN{wanted - 50}); it kept {got}"
                                          + self._last_said())
                    self._restore.setdefault(name, function)
                    function = wanted
            if function not in RCIN_FUNCTIONS:
                raise self._error(f"thruster {j + 1} is on servo output {int(motor)}, whose {name} is {function}, "
                                  f"not an RC passthrough (RCIN1..16 = {RCIN_FUNCTIONS[0]}..{RCIN_FUNCTIONS[-1]}): "
                                  "set it on the vehicle, or pass set_passthrough=True, or fly command='wrench'")
            channels.append(function - RCIN_FUNCTIONS[0] + 1)
        if len(set(channels)) != len(channels):
            raise self._error(f"two thrusters pass the same RC channel through (channels {channels})")
        return np.array(channels, np.int64)

    def connect(self):
        """Ask for the state streams, read (or set) the passthrough, set MANUAL, arm and return the
        vehicle's state now.

        Returns
        -------
        ndarray, shape (12,)

        Raises
        ------
        LinkError
            If the vehicle does not answer, refuses a command or a parameter, or sends no state.
        """
        if self.address is None:
            self._hear_first()
        self._send(self._hello())
        for name, msg_id in _STREAMS.items():
            self._command(self._long(_SET_MESSAGE_INTERVAL, msg_id, self.dt * 1e6), _SET_MESSAGE_INTERVAL,
                          f"{name} every {self.dt * 1e3:g} ms (SET_MESSAGE_INTERVAL)")
        if self.command == "thrusters":
            self.thruster_channels = self._passthrough()
        # MANUAL first: a vehicle left in ALT_HOLD would otherwise arm under depth control for a moment
        self._command(self._long(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MANUAL_MODE),
                      mavlink.MAV_CMD_DO_SET_MODE, "mode MANUAL (custom mode 19)")
        self._command(self._arm_command(True), _ARM_DISARM, "to arm")
        self.armed = True
        self._latest = None
        for name in ("ATTITUDE", "LOCAL_POSITION_NED", "SCALED_PRESSURE2"):
            self._request(name)
        start = time.monotonic()
        while self._latest is None:
            if time.monotonic() - start >= self.give_up_s:
                self._latest = self._depth_only()
                break
            if (got := self._receive(None, start + self.give_up_s)) is not None:
                self._latest = got
        self._clock0 = self._latest.time_usec * 1e-6
        self.stats["source"] = self.source
        self._start_keeping()
        return self._state(self._latest)

    def _hear_first(self):
        """Listening (``udpin:``): wait for the vehicle's first frame (its 1 Hz HEARTBEAT), whose
        sender the link then talks to.

        Raises
        ------
        LinkError
            If nothing comes from system 1 within five HEARTBEAT periods.
        """
        quiet_s = max(self.give_up_s, 5.0)
        got = self._next(time.monotonic() + quiet_s)
        if got is None:
            raise self._error(f"nothing from the vehicle (system {VEHICLE_SYSID}) on {self.where} for {quiet_s:g} s: "
                              "check that it (or its MAVLink router, e.g. BlueOS's) sends to this port")
        self._take(got)

    def _request(self, name):
        """Ask for one message now (``MAV_CMD_REQUEST_MESSAGE``): a lockstep vehicle's time stands
        still until the first step, and so may its streams. A vehicle without the message (no
        position) may refuse: then the link reads what it has.
        """
        self.refusal = None
        try:
            self._command(self._long(mavlink.MAV_CMD_REQUEST_MESSAGE, _STREAMS[name]), mavlink.MAV_CMD_REQUEST_MESSAGE,
                          f"{name} now (MAV_CMD_REQUEST_MESSAGE)")
        except LinkError:
            if self.refusal is None:
                raise

    def _depth_only(self):
        """The newest ATTITUDE with SCALED_PRESSURE2 of its time, when no position came; or raise."""
        complete = [ms for ms, parts in self._parts.items() if {"ATTITUDE", "SCALED_PRESSURE2"} <= set(parts)]
        if self.state not in ("auto", "depth") or not complete:
            heard = sorted({kind for parts in self._parts.values() for kind in parts}) or ["none of them"]
            raise self._error(f"no {self.STATE_NAME} within {self.give_up_s:g} s of asking (heard: {', '.join(heard)})"
                              + self._last_said())
        self.source = "depth"
        parts = self._parts[max(complete)]
        return _Sample(max(complete) * 1000, self._from_depth(parts["ATTITUDE"], parts["SCALED_PRESSURE2"]))

    def _actuators(self, t, u):
        channels = np.array(_IGNORE, np.int64)
        if self.command == "wrench":
            channels[:6] = self.axes.channels(u)
        else:
            pwm = self.frame.curve.pwm_for(self.frame.directions * np.asarray(u, float))
            channels[self.thruster_channels - 1] = np.clip(np.rint(pwm), PWM_MIN, PWM_MAX)
        self.channels = channels
        return self._override(channels)

    def step(self, t, u, previous_psi=None):
        """Send the override of time ``t`` and return the state at ``t + dt``; a GCS HEARTBEAT
        once a second of wall time as well (ArduSub's ground-station failsafe, ``FS_GCS_ENABLE``,
        counts HEARTBEATs from ``SYSID_MYGCS``).

        Parameters
        ----------
        t : float
            Controller time (s).
        u : ndarray, shape (6,) or (n,)
            The wrench ``tau_c`` (N, N m) or the thrust per thruster (N), as ``command`` says.
        previous_psi : float, optional
            The heading of the last state (rad), to unwrap the new one against.

        Returns
        -------
        ndarray, shape (12,)
        """
        now = time.monotonic()
        if now >= self._next_beat:
            self._send(self._hello())
            self._next_beat = now + _GCS_HEARTBEAT_S
        return super().step(t, u, previous_psi)

    def close(self):
        """Stop the passthrough thrusters and release the RC channels (real time), set back the
        parameters it set, disarm and close the socket (best-effort datagrams: a vehicle that is
        gone is not waited for).

        ArduPilot passes an ``RCINn`` output through whether armed or not
        (``SRV_Channel::output_ch``), and a released channel keeps its last pulse on a vehicle that
        has no RC receiver (``RC_Channel::update``): neither the disarm nor ArduSub's failsafes
        stop a passthrough thruster, so ``command="thrusters"`` first sends each thruster's
        zero-thrust pulse, and ``command="wrench"`` centres channels 1-6 (1500 us), lest the next
        arming in MANUAL mix the last wrench.
        """
        self._stop_keeping()
        if self.sock.fileno() >= 0:
            try:
                if self.mode == "realtime" and self.sent["RC_CHANNELS_OVERRIDE"]:
                    if self.thruster_channels is not None:
                        self._send(self._actuators(None, np.zeros(self.vehicle.n_thrusters)))
                    else:
                        self._send(self._override(_NEUTRAL_STICKS))
                if self.armed and self.mode == "realtime":     # (in lockstep a frame is a step: the disarming ends it)
                    self._send(self._override(_RELEASE))
                for name, value in self._restore.items():
                    self._send(self.mav.param_set_encode(VEHICLE_SYSID, mavlink.MAV_COMP_ID_AUTOPILOT1,
                                                         name.encode(), float(value), mavlink.MAV_PARAM_TYPE_INT16))
            except OSError:
                pass
        self._restore = {}
        super().close()


def ardusub_link(vehicle, address, dt, mode="lockstep", command="wrench", name="plant", **options):
    """The ArduSub profile of the link as a block: flies an ArduSub vehicle in MANUAL.

    Parameters
    ----------
    vehicle : Vehicle
        With an ``[ardupilot]`` table.
    address : str
        ``udpout:HOST:PORT`` of the vehicle, or ``udpin:HOST:PORT`` to listen for it
        (:class:`ArduSubLink`).
    dt : float
        Sample time (s).
    mode : {"lockstep", "realtime"}
        Lockstep is an auvtrack extension (``auvtrack serve --firmware ardusub --mode lockstep``);
        a real ArduSub vehicle or ArduSub SITL flies in real time.
    command : {"wrench", "thrusters"}
        Input ``tau_c[0..5]`` (the controller's body wrench, N and N m; the allocator's output is
        then left unread) or ``u[0..n-1]`` (thrust per thruster, N, by RC passthrough).
    name : str
    **options
        ``sysid``, ``state``, ``set_passthrough``, ``surface_pressure`` of :class:`ArduSubLink`;
        ``retry_s``, ``give_up_s``, ``signing_key``, ``keepalive_s``, ``hold_s`` of
        :class:`~auvtrack.links.MavlinkLink`.

    Returns
    -------
    Block
        States and outputs ``eta[0..5]``, ``nu[0..5]``; ``parameters["link"]`` is the
        :class:`ArduSubLink`; ``initial_state()`` connects it (arms, MANUAL).
    """
    link = ArduSubLink(vehicle, address, dt, mode=mode, command=command, **options)
    inputs = signal_labels("tau_c", 6) if command == "wrench" else signal_labels("u", vehicle.n_thrusters)
    return link_block(link, inputs, name)
