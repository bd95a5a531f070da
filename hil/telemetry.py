"""What the vehicle tells its peers: the telemetry messages, and each peer's streams.

Every message is built from the endpoint's state on demand (:func:`build`). Each peer has its
own streams (:class:`Streams`): a rate per message, ArduSub's defaults for a ground station,
changed by ``SET_MESSAGE_INTERVAL`` and ``REQUEST_DATA_STREAM``. A stream is due when its
interval has passed in vehicle time, so a lockstep run that goes 30 times faster than real
time shows its watchers 30 times as many messages per second (as their budgets allow), and
never waits for them; while the vehicle's time stands still (a lockstep vehicle between
sessions), when its interval has passed in wall time instead.

``GPS_RAW_INT`` carries the fix of a simulated underwater positioning system (a USBL or Water
Linked's UGPS, which ArduSub also reports as a GPS): a 3D fix of the true position, 1 m
accuracy claimed. Depth is the body origin's ``z``; the pressure sensor (``SCALED_PRESSURE2``,
ArduSub's external depth sensor) reads ``p = p_atm + rho g z``. The battery is a display, not a
model: 16 V (a 4S pack), 18 Ah, drawing 1 A plus 0.1 A per newton of thrust while armed
(:func:`battery_current`).

Every integer field is saturated to its type's range (:func:`saturate`): a vehicle at 400 m/s
reports ``vx = 32767`` cm/s in ``GLOBAL_POSITION_INT``, a battery current beyond 327.67 A
reports 327.67 A, a latitude beyond the pole reports the pole; no state the endpoint serves
makes a message it cannot pack. A stream runs at most :data:`MAX_RATE_HZ`, and what a peer is
sent is bounded by its budget (:mod:`auvtrack.hil.peers`) besides.
"""

import math

import numpy as np

from ..blocks.guidance.waypoint_guidance import GUIDANCE_STATES
from ..links.messages import mavlink, time_usec
from ..plant.ardupilot import servo_pwm_for
from ..plant.quaternion import euler_from_quaternion, quaternion_rotation
from .flat_earth import ned_to_geodetic

__all__ = ["build", "message_name", "Streams", "battery_current", "saturate", "DEFAULT_RATES_HZ",
           "CONTROLLER_RATES_HZ", "DATA_STREAM_GROUPS", "SUPPORTED", "SENSORS", "HEALTHY_ABSENT", "BATTERY_CAPACITY_AH",
           "MAX_RATE_HZ", "servo_pwm", "slant_range", "ALTIMETER_RANGE_CM"]

_NAN_COV = [float("nan")] + [0.0] * 20
_P_ATM_HPA = 1013.25
BATTERY_VOLTAGE = 16.0          # V
BATTERY_CAPACITY_AH = 18.0      # Ah
_IDLE_A, _A_PER_N = 1.0, 0.1    # A, A/N
_MAX_CURRENT_A = 327.67         # A: SYS_STATUS and BATTERY_STATUS carry the current as int16 cA

#: The sensors the vehicle simulates, for SYS_STATUS (present, enabled and healthy alike), and
#: the pre-arm check (passed: the vehicle can always be armed).
SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
           | mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_PREARM_CHECK)

#: The highest rate of any stream (Hz), however it is asked for (``SR_*``,
#: ``SET_MESSAGE_INTERVAL``, ``REQUEST_DATA_STREAM``).
MAX_RATE_HZ = 50.0

#: Health bits SYS_STATUS sets for what the vehicle does not have: a ground station reads a clear
#: GEOFENCE health bit as a fence breach whether a fence is present or not (MAVProxy's fence
#: module does), so, as ArduPilot does, a vehicle without a fence reports its fence healthy.
HEALTHY_ABSENT = mavlink.MAV_SYS_STATUS_GEOFENCE

#: A ground station's streams, as ArduSub's defaults (Hz of vehicle time).
DEFAULT_RATES_HZ = {"SYS_STATUS": 1.0, "BATTERY_STATUS": 1.0, "ATTITUDE": 10.0, "ATTITUDE_QUATERNION": 10.0,
                    "GLOBAL_POSITION_INT": 5.0, "LOCAL_POSITION_NED": 5.0, "VFR_HUD": 4.0, "SCALED_PRESSURE2": 5.0,
                    "ODOMETRY": 10.0, "GPS_RAW_INT": 2.0, "HOME_POSITION": 0.5, "GPS_GLOBAL_ORIGIN": 0.5,
                    "MISSION_CURRENT": 1.0, "NAV_CONTROLLER_OUTPUT": 2.0, "POSITION_TARGET_LOCAL_NED": 2.0,
                    "SERVO_OUTPUT_RAW": 2.0, "DISTANCE_SENSOR": 5.0}
#: The link's: ODOMETRY only (in lockstep it comes as the answer to each command instead).
CONTROLLER_RATES_HZ = {}
#: REQUEST_DATA_STREAM's groups (MAV_DATA_STREAM_*), as ArduPilot maps them.
DATA_STREAM_GROUPS = {
    mavlink.MAV_DATA_STREAM_RAW_SENSORS: ("SCALED_PRESSURE2", "DISTANCE_SENSOR"),
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "BATTERY_STATUS", "GPS_RAW_INT", "MISSION_CURRENT",
                                              "NAV_CONTROLLER_OUTPUT"),
    mavlink.MAV_DATA_STREAM_RC_CHANNELS: ("SERVO_OUTPUT_RAW",),
    mavlink.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    mavlink.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE", "ATTITUDE_QUATERNION"),
    mavlink.MAV_DATA_STREAM_EXTRA2: ("VFR_HUD",),
    mavlink.MAV_DATA_STREAM_EXTRA3: ("ODOMETRY",),
}
DATA_STREAM_GROUPS[mavlink.MAV_DATA_STREAM_ALL] = tuple(n for g in DATA_STREAM_GROUPS.values() for n in g)


_RANGES = {"int8": (-2**7, 2**7 - 1), "uint8": (0, 2**8 - 1), "int16": (-2**15, 2**15 - 1),
           "uint16": (0, 2**16 - 1), "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1)}


def saturate(value, kind, unknown=0):
    """``round(value)`` clipped to the range of the MAVLink integer type ``kind``.

    Parameters
    ----------
    value : float
    kind : {"int8", "uint8", "int16", "uint16", "int32", "uint32"}
    unknown : int
        What a NaN becomes (the field's "unknown" value).
    """
    low, high = _RANGES[kind]
    value = float(value)
    if math.isnan(value):
        return unknown
    return int(round(min(max(value, low), high)))


def _ms(t):
    return (int(round(t * 1e6)) // 1000) & 0xFFFFFFFF        # (whole us first: k dt is k dt ms, not 1 us short)


def _geodetic(ep, p):
    """``(lat, lon, alt)`` of the NED position ``p`` as MAVLink's degE7, degE7 and mm."""
    lat, lon, alt = ned_to_geodetic(*p, ep.origin)
    if not -180.0 <= lon <= 180.0:
        lon = (lon + 180.0) % 360.0 - 180.0
    return (saturate(max(-90.0, min(90.0, lat)) * 1e7, "int32"), saturate(lon * 1e7, "int32"),
            saturate(alt * 1e3, "int32"))


def _state(ep):
    x = ep.body.reported_x
    p, q, nu = x[:3], x[3:7], x[7:]
    return p, q, nu, euler_from_quaternion(*q), quaternion_rotation(q) @ nu[:3]


def _odometry(ep, mav):
    p, q, nu = ep.body.x[:3], ep.body.x[3:7], ep.body.x[7:]          # (once a lockstep step: no angles needed)
    return mav.odometry_encode(time_usec(ep.t), mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD, *p, q.tolist(),
                               *nu[:3], *nu[3:], _NAN_COV, _NAN_COV)


def _attitude(ep, mav):
    _, _, nu, euler, _ = _state(ep)
    return mav.attitude_encode(_ms(ep.t), *euler, *nu[3:])


def _attitude_quaternion(ep, mav):
    _, q, nu, _, _ = _state(ep)
    return mav.attitude_quaternion_encode(_ms(ep.t), *q, *nu[3:])


def _local_position(ep, mav):
    p, _, _, _, v = _state(ep)
    return mav.local_position_ned_encode(_ms(ep.t), *p, *v)


def _heading_cdeg(psi):
    return int(round(math.degrees(psi) * 100)) % 36000


def _global_position(ep, mav):
    p, _, _, euler, v = _state(ep)
    return mav.global_position_int_encode(_ms(ep.t), *_geodetic(ep, p), saturate(-p[2] * 1e3, "int32"),
                                          *(saturate(c * 100, "int16") for c in v), _heading_cdeg(euler[2]))


def _gps_raw(ep, mav):
    p, _, _, _, v = _state(ep)
    course = int(round(math.degrees(math.atan2(v[1], v[0])) * 100)) % 36000
    return mav.gps_raw_int_encode(time_usec(ep.t), mavlink.GPS_FIX_TYPE_3D_FIX, *_geodetic(ep, p), 100, 100,
                                  saturate(math.hypot(v[0], v[1]) * 100, "uint16", 65535), course, 10)


def _vfr_hud(ep, mav):
    p, _, nu, euler, v = _state(ep)
    limit = np.maximum(np.abs(ep.vehicle.u_min), np.abs(ep.vehicle.u_max))
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(limit > 0, np.abs(ep.commander.u) / np.where(limit > 0, limit, 1.0), 0.0)
    throttle = saturate(100 * float(np.mean(share)), "uint16")
    return mav.vfr_hud_encode(float(np.linalg.norm(nu[:3])), float(math.hypot(v[0], v[1])),
                              _heading_cdeg(euler[2]) // 100, throttle, -float(p[2]), -float(v[2]))


def _scaled_pressure(ep, mav):
    v = ep.vehicle
    return mav.scaled_pressure2_encode(_ms(ep.t), _P_ATM_HPA + v.rho * v.g * max(ep.body.x[2], 0.0) / 100.0, 0.0, 1500)


#: The downward altimeter's range (cm): DISTANCE_SENSOR's min_distance and max_distance.
ALTIMETER_RANGE_CM = (10, 5000)


def slant_range(depth, seabed, phi, theta):
    """What a downward altimeter reads (m) at ``depth`` over a flat seabed at ``seabed`` (m), the
    vehicle rolled ``phi`` and pitched ``theta`` (rad): the altitude along the body's z axis.
    ``inf`` when the beam does not meet the seabed (tilted 90 deg or more).
    """
    tilt = math.cos(phi) * math.cos(theta)
    return max(seabed - depth, 0.0) / tilt if tilt > 1e-9 else math.inf


def _distance_sensor(ep, mav):
    phi, theta, _ = euler_from_quaternion(*ep.body.x[3:7])                              # the truth's: a sensor
    low, high = ALTIMETER_RANGE_CM
    reading = slant_range(float(ep.body.x[2]), ep.seabed, phi, theta) * 100
    current = int(round(reading)) if low <= reading <= high else 65535              # UINT16_MAX: no reading
    return mav.distance_sensor_encode(_ms(ep.t), low, high, current, mavlink.MAV_DISTANCE_SENSOR_ULTRASOUND, 0,
                                      mavlink.MAV_SENSOR_ROTATION_PITCH_270, 255)       # covariance: unknown


def battery_current(u, armed):
    """The battery display's current (A) with thrust ``u`` (N)."""
    return _IDLE_A + _A_PER_N * float(np.sum(np.abs(u))) if armed else _IDLE_A


def _battery(ep):
    """The current (A, at most the 327.67 A an int16 of cA carries) and the charge left (%)."""
    amps = min(battery_current(ep.commander.u, ep.armed), _MAX_CURRENT_A)
    remaining = max(0, int(round(100 * (1 - ep.body.charge_used_as / 3600 / BATTERY_CAPACITY_AH))))
    return amps, remaining


def _sys_status(ep, mav):
    amps, remaining = _battery(ep)
    return mav.sys_status_encode(SENSORS, SENSORS, SENSORS | HEALTHY_ABSENT, 0, int(BATTERY_VOLTAGE * 1000),
                                 int(amps * 100), remaining, 0, 0, 0, 0, 0, 0)


def _battery_status(ep, mav):
    amps, remaining = _battery(ep)
    cells = [int(BATTERY_VOLTAGE * 1000)] + [65535] * 9
    return mav.battery_status_encode(0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, cells,
                                     int(amps * 100), saturate(ep.body.charge_used_as / 3.6, "int32"), -1, remaining)


def _home(ep, mav):
    x, y, z = (float(v) for v in ep.missions.launch_point())                  # the launch point: where RTL returns
    return mav.home_position_encode(*_geodetic(ep, (x, y, z)), x, y, z, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0)


def _mission_current(ep, mav):
    n = len(ep.missions)
    state = (mavlink.MISSION_STATE_NO_MISSION if n == 0 else mavlink.MISSION_STATE_COMPLETE if ep.missions.complete
             else mavlink.MISSION_STATE_ACTIVE if ep.flight_mode == "AUTO" and ep.armed
             else mavlink.MISSION_STATE_PAUSED if ep.missions.started
             else mavlink.MISSION_STATE_NOT_STARTED)
    return mav.mission_current_encode(min(ep.missions.current, max(n - 1, 0)), n, state)


_P_D, _V_D = slice(0, 3), slice(3, 6)                 # the guidance's reference position, velocity ...
_PSI_D, _R_D = GUIDANCE_STATES.index("psi_d"), GUIDANCE_STATES.index("r_d")      # ... yaw and yaw rate


def _target(ep):
    """The autopilot's reference: ``(position, velocity, yaw, yaw rate)``, or None when it does not fly."""
    ap = ep.autopilot
    if ap is None or not ap.engaged:
        return None
    r = ap.reference
    return r[_P_D], r[_V_D], float(r[_PSI_D]), float(r[_R_D])


def _nav_controller_output(ep, mav):
    p, _, _, euler, _ = _state(ep)
    ap, target = ep.autopilot, _target(ep)
    if target is None:
        return mav.nav_controller_output_encode(*(math.degrees(a) for a in euler[:2]), _heading_cdeg(euler[2]) // 100,
                                                0, 0, 0.0, 0.0, 0.0)
    goal = ap.target["points"][min(ap.waypoint(), len(ap.target["points"]) - 1)]
    d = np.asarray(goal) - p
    bearing = int(round(math.degrees(math.atan2(d[1], d[0])))) % 360
    return mav.nav_controller_output_encode(0.0, 0.0, _heading_cdeg(target[2]) // 100, bearing,
                                            saturate(float(np.linalg.norm(d)), "uint16", 65535),
                                            float(p[2] - goal[2]), 0.0, 0.0)


def _position_target(ep, mav):
    target = _target(ep)
    if target is None:           # nothing targeted: every field ignored
        return mav.position_target_local_ned_encode(_ms(ep.t), mavlink.MAV_FRAME_LOCAL_NED, 0xFFF, *[0.0] * 11)
    pos, vel, yaw, rate = target
    return mav.position_target_local_ned_encode(_ms(ep.t), mavlink.MAV_FRAME_LOCAL_NED, 0b0000_0001_1100_0000,
                                                *pos, *vel, 0.0, 0.0, 0.0, yaw, rate)


def servo_pwm(u, u_min, u_max):
    """Thrust (N) as ArduSub's motor outputs: 1500 us at rest, 1100..1900 us at the limits."""
    u = np.asarray(u, float)
    scale = np.where(u >= 0, np.where(u_max > 0, u / np.where(u_max > 0, u_max, 1.0), 0.0),
                     np.where(u_min < 0, -u / np.where(u_min < 0, u_min, -1.0), 0.0))
    return [int(round(1500 + 400 * min(max(float(v), -1.0), 1.0))) for v in scale]


def _servo_output(ep, mav):
    v, rc = ep.vehicle, ep.firmware.rc
    if rc is not None and ep.flight_mode == "MANUAL" and ep.armed:     # ArduSub: what its mixer or passthrough wrote
        pwm = [int(p) for p in rc.servo]
    elif rc is not None:                                                 # another mode: the PWM of the thrust
        pwm = [int(round(p)) for p in servo_pwm_for(v.ardupilot, ep.commander.u)]
    else:
        pwm = servo_pwm(ep.commander.u, np.asarray(v.u_min, float), np.asarray(v.u_max, float))[:16]
    return mav.servo_output_raw_encode(time_usec(ep.t) & 0xFFFFFFFF, 0, *(pwm + [0] * (16 - len(pwm))))


def _rc_channels(ep, mav):
    rc = ep.firmware.rc                     # ArduSub's RC input; none under px4
    ch = [65535] * 18 if rc is None else [int(c) for c in rc.radio_in] + [65535, 65535]
    return mav.rc_channels_encode(_ms(ep.t), 0 if rc is None else 16, *ch, 255)


def _origin(ep, mav):
    return mav.gps_global_origin_encode(*_geodetic(ep, (0.0, 0.0, 0.0)))


def _autopilot_version(ep, mav):
    caps = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT)
    major, minor, patch = _version_numbers(ep.version)
    sw = (major << 24) | (minor << 16) | (patch << 8) | 255                # 255: FIRMWARE_VERSION_TYPE_OFFICIAL
    caps, sw = ep.firmware.autopilot_version() or (caps, sw)             # ArduSub's, under --firmware ardusub
    return mav.autopilot_version_encode(caps, sw, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)


def _version_numbers(version):
    """``(major, minor, patch)`` of a version string, each 0..255 (a part that is not a number: 0)."""
    parts = [int(p) if p.isdigit() else 0 for p in str(version).split(".")[:3]]
    return tuple(min(n, 255) for n in parts + [0] * (3 - len(parts)))


_BUILDERS = {"ODOMETRY": _odometry, "ATTITUDE": _attitude, "ATTITUDE_QUATERNION": _attitude_quaternion,
             "LOCAL_POSITION_NED": _local_position, "GLOBAL_POSITION_INT": _global_position, "GPS_RAW_INT": _gps_raw,
             "VFR_HUD": _vfr_hud,
             "SCALED_PRESSURE2": _scaled_pressure, "SYS_STATUS": _sys_status, "BATTERY_STATUS": _battery_status,
             "HOME_POSITION": _home, "GPS_GLOBAL_ORIGIN": _origin, "AUTOPILOT_VERSION": _autopilot_version,
             "MISSION_CURRENT": _mission_current, "NAV_CONTROLLER_OUTPUT": _nav_controller_output,
             "POSITION_TARGET_LOCAL_NED": _position_target, "SERVO_OUTPUT_RAW": _servo_output,
             "RC_CHANNELS": _rc_channels,
             "DISTANCE_SENSOR": _distance_sensor}
#: The messages the vehicle can send on request or as a stream, by name -> message id.
SUPPORTED = {name: getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in _BUILDERS}
_BY_ID = {v: k for k, v in SUPPORTED.items()}


def build(name, ep, mav):
    """The message ``name`` (a key of :data:`SUPPORTED`) of the endpoint ``ep``'s state now."""
    return _BUILDERS[name](ep, mav)


def message_name(msg_id):
    """The name of a supported message id (a whole number, as a float param carries it), or None."""
    try:
        return _BY_ID.get(int(msg_id)) if float(msg_id) == int(msg_id) else None
    except (ValueError, OverflowError):
        return None


class Streams:
    """One peer's telemetry: a rate per message, and when each was last sent.

    Parameters
    ----------
    rates_hz : dict
        Message name -> rate (Hz); copied.
    after : Streams, optional
        The streams these replace: what they last sent counts as sent, so no message repeats
        a vehicle time.
    controller : bool
        The streams of a controller (the link), which ``SR_*`` do not change.

    Attributes
    ----------
    asked : set
        The messages whose rate the peer asked for itself (``SET_MESSAGE_INTERVAL``,
        ``REQUEST_DATA_STREAM``), which ``SR_*`` do not change either.
    """

    def __init__(self, rates_hz, after=None, controller=False):
        self.interval = {name: 1.0 / hz for name, hz in rates_hz.items() if hz > 0}
        self._last = {} if after is None else dict(after._last)   # name -> (vehicle time, wall time) last sent
        self.controller = controller
        self.asked = set()

    def set_rate(self, name, hz):
        """Stream ``name`` at ``hz`` (Hz, at most :data:`MAX_RATE_HZ`), as the peer asked; 0 or less stops it."""
        self.asked.add(name)
        self._set(name, hz)

    def set_default(self, name, hz):
        """The vehicle's default rate of ``name`` changed to ``hz`` (Hz): follow it, unless the
        peer asked for its own rate or is a controller.
        """
        if not self.controller and name not in self.asked:
            self._set(name, hz)

    def _set(self, name, hz):
        if hz > 0:
            self.interval[name] = 1.0 / min(float(hz), MAX_RATE_HZ)
        else:
            self.interval.pop(name, None)

    def due(self, t, wall):
        """The names due at vehicle time ``t`` and wall time ``wall`` (s), marked as sent."""
        out = []
        for name, interval in self.interval.items():
            last = self._last.get(name)
            if last is None or t < last[0] or t - last[0] >= interval - 1e-9:     # (t < last: a new session)
                self._last[name] = (t, wall)
            elif t == last[0] and wall - last[1] >= interval - 1e-9:
                # on the wall clock's grid, so that late passes do not lower the rate
                self._last[name] = (t, last[1] + interval if wall - last[1] < 2 * interval else wall)
            else:
                continue
            out.append(name)
        return out
