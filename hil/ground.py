"""The ground station's side of the vehicle: commands, modes, parameters, streams, the joystick.

One handler per MAVLink message a ground station sends (:data:`HANDLERS`), each
``handler(endpoint, msg, peer, now) -> outcome`` (the outcomes of
:meth:`~auvtrack.hil.endpoint.VehicleEndpoint.handle`). Messages addressed to another system
or component are not ours to answer (``rejected:target``).

While a session runs, whatever would change its course (arming, disarming, a mode, a
parameter, pilot input, setpoints (:mod:`auvtrack.hil.setpoints`)) is the session peer's
alone; everyone may read and ask for streams.
While the vehicle is free, anyone may set the mode and the parameters that do not change the
physics (``CMD_TIMEOUT``, ``SESSION_TIMEOUT`` up to its start-up value, ``SR_*``; ``ORIGIN_*`` only
the plan holder, if a station holds it, :mod:`auvtrack.hil.planning`),
and each session starts from the start-up values of all those its own peer did not set
(:meth:`~auvtrack.hil.sessions.SessionKeeper.start_settings`). The physics (``DIST_ENABLE``,
``DIST_SCALE``) and pilot input are the session peer's alone, and refused while the vehicle is
free. ``SR_*`` change the rate of the streams their peers did not ask for themselves.

Commands (``COMMAND_LONG`` and ``COMMAND_INT``) all get a ``COMMAND_ACK``:

=========================================== ===========================================
command                                     result
=========================================== ===========================================
``MAV_CMD_COMPONENT_ARM_DISARM`` (400)      arm: start a session; disarm: end it
``MAV_CMD_DO_SET_MODE`` (176)               :mod:`auvtrack.hil.modes`; MANUAL only in real time;
                                            while armed, from the session peer only
``MAV_CMD_SET_MESSAGE_INTERVAL`` (511)      a stream's rate for this peer (-1 off, 0 default)
``MAV_CMD_REQUEST_MESSAGE`` (512)           the message, once
``MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES``  ``AUTOPILOT_VERSION``
``MAV_CMD_GET_HOME_POSITION`` (410)         ``HOME_POSITION`` (the launch point)
``MAV_CMD_MISSION_START`` (300)             AUTO from item param1 (as the session peer or, while
                                            the vehicle is free, anyone unless another station
                                            holds the plan, :mod:`auvtrack.hil.planning`)
``MAV_CMD_DO_SET_MISSION_CURRENT`` (224)    the item flown next (param1; the same rule)
anything else                               ``MAV_RESULT_UNSUPPORTED``
=========================================== ===========================================

A command whose parameters are not what it takes (NaN, inf, a fraction or a number out of its
field's range where a whole number is meant) gets ``MAV_RESULT_DENIED`` and a STATUSTEXT that
names the parameter. Stream rates are at most
:data:`~auvtrack.hil.telemetry.MAX_RATE_HZ` (50 Hz), however asked.

The mission protocol is :mod:`auvtrack.hil.mission_service`'s. No file system: every MAVLink
FTP request (``FILE_TRANSFER_PROTOCOL``) gets the protocol's NAK with
``ERR_UnknownCommand``, so a ground station falls back at once (MAVProxy to
``PARAM_REQUEST_LIST`` for the parameters) instead of retrying until it times out;
``AUTOPILOT_VERSION`` does not advertise ``MAV_PROTOCOL_CAPABILITY_FTP``.
"""

import math
import struct
import time

import numpy as np

from ..links.messages import mavlink
from . import mission_service
from .addressing import for_vehicle
from .commander import NEEDS_AUTOPILOT
from .modes import ModeRequestError
from .parameters import Parameter
from .telemetry import DEFAULT_RATES_HZ, MAX_RATE_HZ, message_name

__all__ = ["HANDLERS", "parameters", "input_state", "RC_NEUTRAL"]

_CMD = mavlink
#: RC_CHANNELS_OVERRIDE's neutral pulse (us); 1100..1900 is full range, ArduSub's channel map.
RC_NEUTRAL = 1500


def _whole(value, low, high):
    """``value`` as an int if it is a whole number in ``low..high``, else None."""
    return int(value) if math.isfinite(value) and value == int(value) and low <= value <= high else None


def _refuse(ep, addr, cmd, now, text):
    ep.outbox.tell(addr, text, now, mavlink.MAV_SEVERITY_WARNING)
    ep.outbox.ack(addr, cmd, _CMD.MAV_RESULT_DENIED)
    return "acked"


def _command(ep, msg, peer, now):
    if not for_vehicle(msg):
        return ep.reject("target")
    addr, cmd = peer[0], msg.command
    p = (msg.param1, msg.param2, msg.param3, msg.param4)
    if cmd == _CMD.MAV_CMD_COMPONENT_ARM_DISARM:
        if p[0] not in (0.0, 1.0):
            return _refuse(ep, addr, cmd, now, f"arm: param1 must be 1 (arm) or 0 (disarm), not {p[0]:g}")
        refusal = ep.keeper.arm(peer, now) if p[0] == 1.0 else ep.keeper.disarm(peer, now)
        if refusal is not None:
            ep.outbox.tell(addr, refusal, now)
            ep.outbox.ack(addr, cmd, _CMD.MAV_RESULT_TEMPORARILY_REJECTED if p[0] == 1.0 else _CMD.MAV_RESULT_DENIED)
            return ep.reject("not_session_peer")
        ep.outbox.ack(addr, cmd, _CMD.MAV_RESULT_ACCEPTED)
        if p[0] == 1.0:
            if ep.firmware.hello:
                ep.outbox.send_named(ep.firmware.hello, addr)    # the session's first state, for the link
            return "armed"
        return "disarmed"
    if cmd == _CMD.MAV_CMD_DO_SET_MODE:
        numbers = _whole(p[0], 0, 255), _whole(p[1], 0, 2**32 - 1), _whole(p[2], 0, 255)
        for i, (number, high) in enumerate(zip(numbers, (255, 2**32 - 1, 255), strict=True)):
            if number is None:
                return _refuse(ep, addr, cmd, now, f"set mode: param{i + 1} must be a whole number in 0..{high}"
                                                   f", not {p[i]:g}")
        ep.outbox.ack(addr, cmd, _set_mode(ep, peer, *numbers, now))
        return "acked"
    if cmd == _CMD.MAV_CMD_SET_MESSAGE_INTERVAL:
        if _whole(p[0], 0, 2**24 - 1) is None or not math.isfinite(p[1]):
            return _refuse(ep, addr, cmd, now, f"message interval: param1 must be a message id and param2 an "
                                               f"interval (us), not {p[0]:g}, {p[1]:g}")
        name = message_name(p[0])
        if name is None or name in ("AUTOPILOT_VERSION",):
            ep.outbox.ack(addr, cmd, _CMD.MAV_RESULT_UNSUPPORTED)
            return "acked"
        interval_us = p[1]
        hz = (0.0 if interval_us < 0 else DEFAULT_RATES_HZ.get(name, 1.0) if interval_us == 0
              else min(1e6 / interval_us, MAX_RATE_HZ))
        ep.peers.data[addr].set_rate(name, hz)
        ep.outbox.ack(addr, cmd, _CMD.MAV_RESULT_ACCEPTED)
        return "acked"
    if cmd in (_CMD.MAV_CMD_REQUEST_MESSAGE, _CMD.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
               _CMD.MAV_CMD_GET_HOME_POSITION):
        if cmd == _CMD.MAV_CMD_REQUEST_MESSAGE and _whole(p[0], 0, 2**24 - 1) is None:
            return _refuse(ep, addr, cmd, now, f"request message: param1 must be a message id, not {p[0]:g}")
        name = {_CMD.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: "AUTOPILOT_VERSION",
                _CMD.MAV_CMD_GET_HOME_POSITION: "HOME_POSITION"}.get(cmd) or message_name(p[0])
        if name is None:
            ep.outbox.ack(addr, cmd, _CMD.MAV_RESULT_UNSUPPORTED)
            return "acked"
        ep.outbox.ack(addr, cmd, _CMD.MAV_RESULT_ACCEPTED)
        ep.outbox.send_named(name, addr)
        return "answered"
    if cmd in (_CMD.MAV_CMD_MISSION_START, _CMD.MAV_CMD_DO_SET_MISSION_CURRENT):
        return _mission_command(ep, peer, cmd, p, now)
    ep.outbox.ack(addr, cmd, _CMD.MAV_RESULT_UNSUPPORTED)
    return "acked"


def _mission_command(ep, peer, cmd, p, now):
    addr = peer[0]
    refusal = ep.keeper.plan_refusal(peer, now)               # the session's peer, or the plan holder
    if refusal is not None:
        ep.outbox.tell(addr, refusal, now)
        ep.outbox.ack(addr, cmd, _CMD.MAV_RESULT_DENIED)
        return ep.reject("not_session_peer")
    first = 0 if cmd == _CMD.MAV_CMD_MISSION_START and p[0] in (0.0, -1.0) else _whole(p[0], 0, len(ep.missions) - 1)
    if first is None:
        return _refuse(ep, addr, cmd, now, f"mission: no item {p[0]:g} (the mission has {len(ep.missions)})")
    if cmd == _CMD.MAV_CMD_DO_SET_MISSION_CURRENT:
        ep.missions.set_current(first)
        ep.keeper.planned(peer, now)
        ep.outbox.ack(addr, cmd, _CMD.MAV_RESULT_ACCEPTED)
        return "acked"
    refusal = ep.commander.refusal("AUTO")
    if refusal is not None:
        return _refuse(ep, addr, cmd, now, refusal)
    ep.missions.set_current(first)
    ep.keeper.planned(peer, now)
    ep.set_flight_mode("AUTO", peer)
    ep.outbox.ack(addr, cmd, _CMD.MAV_RESULT_ACCEPTED)
    return "acked"


def _set_mode(ep, peer, base_mode, custom_mode, sub_mode, now):
    # while a session runs, only its peer changes the mode (a stranger's HOLD would steer it too)
    addr = peer[0]
    if ep.armed and not ep.keeper.is_peer(peer):
        ep.outbox.tell(addr, ep.keeper.busy_text(), now)
        return _CMD.MAV_RESULT_DENIED
    try:
        mode = ep.firmware.mode_from_request(base_mode, custom_mode, sub_mode, ep.mode_numbers)
    except ModeRequestError as exc:
        ep.outbox.tell(addr, str(exc), now, mavlink.MAV_SEVERITY_WARNING)
        return _CMD.MAV_RESULT_DENIED
    if mode is None:
        ep.outbox.tell(addr, f"unknown mode {int(custom_mode)}; see the README's table", now,
                       mavlink.MAV_SEVERITY_WARNING)
        return _CMD.MAV_RESULT_DENIED
    refusal = ep.commander.refusal(mode)
    if refusal is not None:
        ep.outbox.tell(addr, refusal, now, mavlink.MAV_SEVERITY_WARNING)
        return _CMD.MAV_RESULT_DENIED
    ep.set_flight_mode(mode, peer)
    return _CMD.MAV_RESULT_ACCEPTED


def _set_mode_message(ep, msg, peer, now):
    if not for_vehicle(msg, component=False):
        return ep.reject("target")
    ep.outbox.ack(peer[0], mavlink.MAVLINK_MSG_ID_SET_MODE, _set_mode(ep, peer, msg.base_mode, msg.custom_mode, 0, now))
    return "acked"


def input_state(ep):
    """The state a warning about ignored input is told once in: the session, armed, the mode."""
    return ep.sessions["started"], ep.armed, ep.flight_mode


def _pilot_input(ep, wrench, peer, now):
    """Hold the pilot's body wrench (N, N m); counts only from the session peer in MANUAL
    (all six axes) and ALT_HOLD (surge, sway, yaw).
    """
    if not ep.keeper.armed:
        ep.outbox.tell_once(peer[0], "pilot input ignored: not armed; arm first", input_state(ep))
        return ep.reject("no_session")
    if not ep.keeper.is_peer(peer):
        ep.outbox.tell(peer[0], ep.keeper.busy_text(), now)
        return ep.reject("not_session_peer")
    if ep.flight_mode not in ("MANUAL", "ALT_HOLD"):
        ep.outbox.tell_once(peer[0], f"pilot input ignored: mode {ep.flight_mode}, not MANUAL or ALT_HOLD",
                            input_state(ep))
        return ep.reject("not_manual")
    ep.commander.pilot(wrench, ep.pilot.thrust(wrench), now)
    return "piloted"


def _setpoint(ep, msg, peer, now):
    """Take a ``SET_POSITION_TARGET_LOCAL_NED`` (:mod:`auvtrack.hil.setpoints`) from the
    session peer: its target for EXTERNAL; a repeat only refreshes the stream's clock.
    """
    refusal = None
    if ep.autopilot is None:                    # (an endpoint with one runs in real time)
        refusal = NEEDS_AUTOPILOT.format(what="setpoints need")
    elif not ep.keeper.armed:
        refusal = "setpoint ignored: not armed; arm first"
    elif not ep.keeper.is_peer(peer):
        ep.outbox.tell(peer[0], ep.keeper.busy_text(), now)
        return ep.reject("not_session_peer")
    if refusal is not None:
        ep.outbox.tell(peer[0], refusal, now, mavlink.MAV_SEVERITY_WARNING)
        return ep.reject("setpoint")
    why = ep.commander.setpoint_message(msg, now)
    if why is not None:
        ep.outbox.tell(peer[0], why, now, mavlink.MAV_SEVERITY_WARNING)
        return ep.reject("setpoint")
    return "setpoint"


def _manual_control(ep, msg, peer, now):
    if not for_vehicle(msg, component=False):
        return ep.reject("target")
    return _pilot_input(ep, ep.pilot.wrench(msg), peer, now)


def _position_target(ep, msg, peer, now):
    if not for_vehicle(msg):
        return ep.reject("target")
    return _setpoint(ep, msg, peer, now)


def _rc_override(ep, msg, peer, now):
    # ArduSub's channel map: 1 pitch, 2 roll, 3 throttle (heave, up), 4 yaw, 5 forward, 6 lateral
    if not for_vehicle(msg):
        return ep.reject("target")
    raw = [msg.chan1_raw, msg.chan2_raw, msg.chan3_raw, msg.chan4_raw, msg.chan5_raw, msg.chan6_raw]
    stick = [0.0 if c in (0, 65535) else (c - RC_NEUTRAL) / 400.0 for c in raw]
    axes = np.clip([stick[4], stick[5], -stick[2], stick[1], stick[0], stick[3]], -1.0, 1.0)
    return _pilot_input(ep, axes * ep.pilot.max_wrench, peer, now)


def _request_data_stream(ep, msg, peer, now):
    if not for_vehicle(msg):
        return ep.reject("target")
    names = ep.firmware.stream_groups.get(msg.req_stream_id)
    if names is None:
        return ep.reject("stream")
    for name in names:
        ep.peers.data[peer[0]].set_rate(name, min(float(msg.req_message_rate), MAX_RATE_HZ) if msg.start_stop else 0.0)
    return "answered"


def _param_request_list(ep, msg, peer, now):
    if not for_vehicle(msg):
        return ep.reject("target")
    for i in range(len(ep.params)):
        ep.outbox.send(ep.params.value_message(ep.mav, i), peer[0])
    return "answered"


def _param_id(msg):
    # pymavlink decodes char[16] to str; PARAM_ERROR's encoder wants bytes
    return msg.param_id.encode() if isinstance(msg.param_id, str) else msg.param_id


def _param_request_read(ep, msg, peer, now):
    if not for_vehicle(msg):
        return ep.reject("target")
    i = ep.params.lookup(msg.param_id, msg.param_index)
    if i is None:
        ep.outbox.send(ep.mav.param_error_encode(peer[1], peer[2], _param_id(msg), msg.param_index,
                                          mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST), peer[0])
        return "answered"
    ep.outbox.send(ep.params.value_message(ep.mav, i), peer[0])
    return "answered"


def _gcs_failsafe_parameter(ep):
    """``FS_GCS_ENABLE`` in the firmware's numbers (:mod:`auvtrack.hil.sessions`); a value the
    vehicle cannot act on (ArduSub's 4, SURFACE) is refused and named.
    """
    values = ep.firmware.gcs_failsafe_values
    hold = "hold depth in ALT_HOLD" if ep.firmware.gcs_hold_mode == "ALT_HOLD" else "hold station in HOLD"
    doc = (("0 no action, " if 0 in values else "") + "1 warn (fly on), 2 disarm (end the session), "
           f"3 {hold}: the session peer silent in a mode the autopilot flies")
    why = None
    if ep.firmware.rc is not None:
        doc += "; ArduSub's 4 (surface) is refused: no SURFACE mode here"

        def why(value):
            return "FS_GCS_ENABLE 4 (surface) refused: this vehicle has no SURFACE mode; use 2 or 3" \
                if value == 4 else None

    def set_(value):
        ep.keeper.gcs_failsafe = int(round(value))
    return Parameter("FS_GCS_ENABLE", lambda: float(ep.keeper.gcs_failsafe), set_, min(values),
                     max(values) + (why is not None), doc, valid=lambda v: v in values, why=why)


def _param_set(ep, msg, peer, now):
    if not for_vehicle(msg):
        return ep.reject("target")
    i = ep.params.lookup(msg.param_id)
    p = None if i is None else ep.params.parameters[i]
    # the origin is the plan's: the session peer's, or while the vehicle is free the plan holder's
    planning = ep.keeper.plan_refusal(peer, now) if p is not None and p.name.startswith("ORIGIN_") else None
    if (ep.armed and not ep.keeper.is_peer(peer)           # a stranger's DIST_SCALE would steer the session
            or p is not None and p.session_only and not ep.armed       # nobody's physics while it is free
            or planning is not None):
        i, error = -1 if i is None else i, mavlink.MAV_PARAM_ERROR_PERMISSION_DENIED
        if p is not None and p.session_only and not ep.armed:
            why = f"{p.name} is set by the session's peer only: arm first"
        else:
            why = f"{p.name if p else 'parameter'} refused: {planning or ep.keeper.busy_text()}"
        ep.outbox.tell(peer[0], why, now, mavlink.MAV_SEVERITY_WARNING)
    else:
        i, error = ep.params.set(msg.param_id, msg.param_value)
    if error is not None:
        if error == mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE and (why := ep.params.parameters[i].why) is not None \
                and (text := why(msg.param_value)) is not None:
            ep.outbox.tell(peer[0], text, now, mavlink.MAV_SEVERITY_WARNING)
        ep.outbox.send(ep.mav.param_error_encode(peer[1], peer[2], _param_id(msg), i, error), peer[0])
        if i >= 0:
            ep.outbox.send(ep.params.value_message(ep.mav, i), peer[0])        # the value unchanged
        return "answered"
    ep.keeper.setting_set(ep.params.parameters[i].name, peer)
    ep.outbox.send(ep.params.value_message(ep.mav, i), peer[0])
    ep.log(f"parameter {ep.params.parameters[i].name} = {msg.param_value:g}")
    return "answered"


def _ping(ep, msg, peer, now):
    if msg.target_system != 0:
        return ep.reject("target")                 # a reply to someone's ping, not a request
    ep.outbox.send(ep.mav.ping_encode(msg.time_usec, msg.seq, peer[1], peer[2]), peer[0])
    return "answered"


def _timesync(ep, msg, peer, now):
    if msg.tc1 != 0:
        return ep.reject("target")                 # a reply, not a request
    ep.outbox.send(ep.mav.timesync_encode(time.monotonic_ns(), msg.ts1), peer[0])
    return "answered"


#: MAVLink FTP (the payload of FILE_TRANSFER_PROTOCOL): its header, and the NAK's opcode and error.
_FTP_HEADER = struct.Struct("<HBBBBBBI")      # seq, session, opcode, size, req_opcode, burst_complete, padding, offset
_FTP_NAK, _FTP_ERR_UNKNOWN_COMMAND = 129, 7


def _file_transfer(ep, msg, peer, now):
    # no file system: NAK every request at once (a reply, opcode >= 128, is not a request)
    if not for_vehicle(msg):
        return ep.reject("target")
    seq, session, opcode = _FTP_HEADER.unpack_from(bytes(msg.payload))[:3]
    if opcode >= 128:
        return ep.reject("target")
    nak = (_FTP_HEADER.pack((seq + 1) & 0xFFFF, session, _FTP_NAK, 1, opcode, 0, 0, 0)
           + bytes([_FTP_ERR_UNKNOWN_COMMAND]))
    ep.outbox.send(ep.mav.file_transfer_protocol_encode(0, peer[1], peer[2], list(nak.ljust(251, b"\0"))), peer[0])
    return "answered"


#: Message type -> handler.
HANDLERS = {"COMMAND_LONG": _command, "COMMAND_INT": _command, "SET_MODE": _set_mode_message,
            "MANUAL_CONTROL": _manual_control, "RC_CHANNELS_OVERRIDE": _rc_override,
            "SET_POSITION_TARGET_LOCAL_NED": _position_target,
            "REQUEST_DATA_STREAM": _request_data_stream, "PARAM_REQUEST_LIST": _param_request_list,
            "PARAM_REQUEST_READ": _param_request_read, "PARAM_SET": _param_set, "PING": _ping,
            "TIMESYNC": _timesync, "FILE_TRANSFER_PROTOCOL": _file_transfer, **mission_service.HANDLERS}


def _rate_parameter(ep, name, messages, doc):
    def get():
        return ep.default_rates_hz.get(messages[0], 0.0)

    def set_(hz):
        for m in messages:
            ep.default_rates_hz[m] = hz
            for streams in ep.peers.data.values():
                streams.set_default(m, hz)
    return Parameter(name, get, set_, 0.0, MAX_RATE_HZ, doc)


def _origin_parameter(ep, name, i, low, high):
    def set_(value):
        origin = list(ep.origin)
        origin[i] = value
        if tuple(origin) != ep.origin:
            ep.outbox.announce(f"origin {name} = {value:g}; a stored mission keeps the waypoints it was checked "
                               "with", mavlink.MAV_SEVERITY_NOTICE)
        ep.origin = tuple(origin)
    return Parameter(name, lambda: ep.origin[i], set_, low, high, "the NED origin (deg, deg, m)")


def parameters(ep):
    """The endpoint's parameters: its settings (writable) and the vehicle's (read-only)."""
    v = ep.vehicle

    def setter(attr, kind=float, of=ep):
        return lambda value: setattr(of, attr, kind(value))

    table = [
        Parameter("CMD_TIMEOUT", lambda: ep.commander.command_timeout, setter("command_timeout", of=ep.commander),
                  0.01, 60.0,
                  "real time: a failsafe after this long without a command, setpoint or pilot input (s)"),
        Parameter("SESSION_TIMEOUT", lambda: ep.keeper.session_timeout, setter("session_timeout", of=ep.keeper),
                  min(0.1, ep.keeper.session_timeout), ep.keeper.session_timeout,
                  "end a silent session after this long (s); at most its start-up value"),
        Parameter("DIST_ENABLE", lambda: float(ep.body.disturbance_enabled),
                  setter("disturbance_enabled", bool, ep.body), 0, 1,
                  "1: the disturbance acts; 0: calm water", session_only=True),
        Parameter("DIST_SCALE", lambda: ep.body.disturbance_scale, setter("disturbance_scale", of=ep.body), 0.0, 10.0,
                  "disturbance multiplier", session_only=True),
        _rate_parameter(ep, "SR_ATTITUDE", ("ATTITUDE", "ATTITUDE_QUATERNION"), "ATTITUDE* rate (Hz)"),
        _rate_parameter(ep, "SR_POSITION", ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"), "position rate (Hz)"),
        _rate_parameter(ep, "SR_VFR_HUD", ("VFR_HUD",), "VFR_HUD rate (Hz)"),
        _rate_parameter(ep, "SR_DEPTH", ("SCALED_PRESSURE2",), "depth sensor rate (Hz)"),
        _rate_parameter(ep, "SR_STATUS", ("SYS_STATUS", "BATTERY_STATUS"), "status rate (Hz)"),
        _rate_parameter(ep, "SR_ODOMETRY", ("ODOMETRY",), "ODOMETRY rate for ground stations (Hz)"),
        _origin_parameter(ep, "ORIGIN_LAT", 0, -89.0, 89.0),
        _origin_parameter(ep, "ORIGIN_LON", 1, -180.0, 180.0),
        _origin_parameter(ep, "ORIGIN_ALT", 2, -11000.0, 9000.0),
        _gcs_failsafe_parameter(ep),
        Parameter("SIM_DT", lambda: ep.dt, doc="physics step (s)"),
        Parameter("SIM_SUBSTEPS", lambda: ep.substeps, doc="RK4 steps per physics step"),
        Parameter("SIM_LOCKSTEP", lambda: float(ep.mode == "lockstep"), doc="1: lockstep, 0: real time"),
        Parameter("VEH_MASS", lambda: v.mass, doc="mass (kg)"),
        Parameter("VEH_WEIGHT", lambda: v.weight, doc="weight (N)"),
        Parameter("VEH_BUOYANCY", lambda: v.buoyancy, doc="buoyancy (N)"),
        Parameter("THR_COUNT", lambda: v.n_thrusters, doc="thrusters"),
    ]
    for j in range(v.n_thrusters):
        table.append(Parameter(f"THR{j + 1}_MIN", lambda j=j: v.u_min[j], doc=f"thruster {j + 1} limit (N)"))
        table.append(Parameter(f"THR{j + 1}_MAX", lambda j=j: v.u_max[j], doc=f"thruster {j + 1} limit (N)"))
    return table

