"""What the vehicle tells its peers: the telemetry messages, and each peer's streams.

Every message is built from the endpoint's state on demand (:func:`build`). Each peer has its
own streams (:class:`Streams`): a rate per message, ArduSub's defaults for a ground station,
changed by ``SET_MESSAGE_INTERVAL`` and ``REQUEST_DATA_STREAM``. A stream is due when its
interval has passed in vehicle time, so a lockstep run that goes 30 times faster than real
time shows its watchers 30 times as many messages per second, and never waits for them; while
the vehicle's time stands still (a lockstep vehicle between sessions), when its interval has
passed in wall time instead.

``GPS_RAW_INT`` carries the fix of a simulated underwater positioning system (a USBL or Water
Linked's UGPS, which ArduSub also reports as a GPS): a 3D fix of the true position, 1 m
accuracy claimed. Depth is the body origin's ``z``; the pressure sensor (``SCALED_PRESSURE2``,
ArduSub's external depth sensor) reads ``p = p_atm + rho g z``. The battery is a display, not a
model: 16 V (a 4S pack), 18 Ah, drawing 1 A plus 0.1 A per newton of thrust while armed
(:func:`battery_current`).
"""

import math

import numpy as np

from ..links.messages import mavlink, time_usec
from ..plant.quaternion import euler_from_quaternion, quaternion_rotation
from .flat_earth import ned_to_geodetic

__all__ = ["build", "message_name", "Streams", "battery_current", "DEFAULT_RATES_HZ", "CONTROLLER_RATES_HZ",
           "DATA_STREAM_GROUPS", "SUPPORTED", "SENSORS", "HEALTHY_ABSENT", "BATTERY_CAPACITY_AH"]

_NAN_COV = [float("nan")] + [0.0] * 20
_P_ATM_HPA = 1013.25
BATTERY_VOLTAGE = 16.0          # V
BATTERY_CAPACITY_AH = 18.0      # Ah
_IDLE_A, _A_PER_N = 1.0, 0.1    # A, A/N

#: The sensors the vehicle simulates, for SYS_STATUS (present, enabled and healthy alike), and
#: the pre-arm check (passed: the vehicle can always be armed).
SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
           | mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_PREARM_CHECK)

#: Health bits SYS_STATUS sets for what the vehicle does not have: a ground station reads a clear
#: GEOFENCE health bit as a fence breach whether a fence is present or not (MAVProxy's fence
#: module does), so, as ArduPilot does, a vehicle without a fence reports its fence healthy.
HEALTHY_ABSENT = mavlink.MAV_SYS_STATUS_GEOFENCE

#: A ground station's streams, as ArduSub's defaults (Hz of vehicle time).
DEFAULT_RATES_HZ = {"SYS_STATUS": 1.0, "BATTERY_STATUS": 1.0, "ATTITUDE": 10.0, "ATTITUDE_QUATERNION": 10.0,
                    "GLOBAL_POSITION_INT": 5.0, "LOCAL_POSITION_NED": 5.0, "VFR_HUD": 4.0, "SCALED_PRESSURE2": 5.0,
                    "ODOMETRY": 10.0, "GPS_RAW_INT": 2.0, "HOME_POSITION": 0.5, "GPS_GLOBAL_ORIGIN": 0.5}
#: The link's: ODOMETRY only (in lockstep it comes as the answer to each command instead).
CONTROLLER_RATES_HZ = {}
#: REQUEST_DATA_STREAM's groups (MAV_DATA_STREAM_*), as ArduPilot maps them.
DATA_STREAM_GROUPS = {
    mavlink.MAV_DATA_STREAM_RAW_SENSORS: ("SCALED_PRESSURE2",),
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "BATTERY_STATUS", "GPS_RAW_INT"),
    mavlink.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    mavlink.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE", "ATTITUDE_QUATERNION"),
    mavlink.MAV_DATA_STREAM_EXTRA2: ("VFR_HUD",),
    mavlink.MAV_DATA_STREAM_EXTRA3: ("ODOMETRY",),
}
DATA_STREAM_GROUPS[mavlink.MAV_DATA_STREAM_ALL] = tuple(n for g in DATA_STREAM_GROUPS.values() for n in g)


def _ms(t):
    return int(t * 1e3) & 0xFFFFFFFF


def _state(ep):
    p, q, nu = ep.x[:3], ep.x[3:7], ep.x[7:]
    return p, q, nu, euler_from_quaternion(*q), quaternion_rotation(q) @ nu[:3]


def _odometry(ep, mav):
    p, q, nu = ep.x[:3], ep.x[3:7], ep.x[7:]          # (once a lockstep step: no angles needed)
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
    lat, lon, alt = ned_to_geodetic(*p, ep.origin)
    return mav.global_position_int_encode(_ms(ep.t), int(round(lat * 1e7)), int(round(lon * 1e7)),
                                          int(round(alt * 1e3)), int(round(-p[2] * 1e3)),
                                          *(int(round(c * 100)) for c in v), _heading_cdeg(euler[2]))


def _gps_raw(ep, mav):
    p, _, _, _, v = _state(ep)
    lat, lon, alt = ned_to_geodetic(*p, ep.origin)
    course = int(round(math.degrees(math.atan2(v[1], v[0])) * 100)) % 36000
    return mav.gps_raw_int_encode(time_usec(ep.t), mavlink.GPS_FIX_TYPE_3D_FIX, int(round(lat * 1e7)),
                                  int(round(lon * 1e7)), int(round(alt * 1e3)), 100, 100,
                                  int(round(math.hypot(v[0], v[1]) * 100)), course, 10)


def _vfr_hud(ep, mav):
    p, _, nu, euler, v = _state(ep)
    limit = np.maximum(np.abs(ep.vehicle.u_min), np.abs(ep.vehicle.u_max))
    throttle = int(round(100 * float(np.mean(np.abs(ep.u) / limit))))
    return mav.vfr_hud_encode(float(np.linalg.norm(nu[:3])), float(math.hypot(v[0], v[1])),
                              _heading_cdeg(euler[2]) // 100, throttle, -float(p[2]), -float(v[2]))


def _scaled_pressure(ep, mav):
    v = ep.vehicle
    return mav.scaled_pressure2_encode(_ms(ep.t), _P_ATM_HPA + v.rho * v.g * max(ep.x[2], 0.0) / 100.0, 0.0, 1500)


def battery_current(u, armed):
    """The battery display's current (A) with thrust ``u`` (N)."""
    return _IDLE_A + _A_PER_N * float(np.sum(np.abs(u))) if armed else _IDLE_A


def _battery(ep):
    amps = battery_current(ep.u, ep.armed)
    remaining = max(0, int(round(100 * (1 - ep.charge_used_as / 3600 / BATTERY_CAPACITY_AH))))
    return amps, remaining


def _sys_status(ep, mav):
    amps, remaining = _battery(ep)
    return mav.sys_status_encode(SENSORS, SENSORS, SENSORS | HEALTHY_ABSENT, 0, int(BATTERY_VOLTAGE * 1000),
                                 int(amps * 100), remaining, 0, 0, 0, 0, 0, 0)


def _battery_status(ep, mav):
    amps, remaining = _battery(ep)
    cells = [int(BATTERY_VOLTAGE * 1000)] + [65535] * 9
    return mav.battery_status_encode(0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, cells,
                                     int(amps * 100), int(ep.charge_used_as / 3.6), -1, remaining)


def _home(ep, mav):
    lat, lon, alt = ep.origin
    return mav.home_position_encode(int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1e3)), 0.0, 0.0, 0.0,
                                    [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0)


def _origin(ep, mav):
    lat, lon, alt = ep.origin
    return mav.gps_global_origin_encode(int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1e3)))


def _autopilot_version(ep, mav):
    caps = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT)
    major, minor, patch = (list(map(int, ep.version.split(".")[:3])) + [0, 0, 0])[:3]
    sw = (major << 24) | (minor << 16) | (patch << 8) | 255                # 255: FIRMWARE_VERSION_TYPE_OFFICIAL
    return mav.autopilot_version_encode(caps, sw, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)


_BUILDERS = {"ODOMETRY": _odometry, "ATTITUDE": _attitude, "ATTITUDE_QUATERNION": _attitude_quaternion,
             "LOCAL_POSITION_NED": _local_position, "GLOBAL_POSITION_INT": _global_position, "GPS_RAW_INT": _gps_raw,
             "VFR_HUD": _vfr_hud,
             "SCALED_PRESSURE2": _scaled_pressure, "SYS_STATUS": _sys_status, "BATTERY_STATUS": _battery_status,
             "HOME_POSITION": _home, "GPS_GLOBAL_ORIGIN": _origin, "AUTOPILOT_VERSION": _autopilot_version}
#: The messages the vehicle can send on request or as a stream, by name -> message id.
SUPPORTED = {name: getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in _BUILDERS}
_BY_ID = {v: k for k, v in SUPPORTED.items()}


def build(name, ep, mav):
    """The message ``name`` (a key of :data:`SUPPORTED`) of the endpoint ``ep``'s state now."""
    return _BUILDERS[name](ep, mav)


def message_name(msg_id):
    """The name of a supported message id, or None."""
    return _BY_ID.get(int(msg_id))


class Streams:
    """One peer's telemetry: a rate per message, and when each was last sent.

    Parameters
    ----------
    rates_hz : dict
        Message name -> rate (Hz); copied.
    after : Streams, optional
        The streams these replace: what they last sent counts as sent, so no message repeats
        a vehicle time.
    """

    def __init__(self, rates_hz, after=None):
        self.interval = {name: 1.0 / hz for name, hz in rates_hz.items() if hz > 0}
        self._last = {} if after is None else dict(after._last)   # name -> (vehicle time, wall time) last sent

    def set_rate(self, name, hz):
        """Stream ``name`` at ``hz`` (Hz); 0 or less stops it."""
        if hz > 0:
            self.interval[name] = 1.0 / hz
        else:
            self.interval.pop(name, None)

    def due(self, t, wall):
        """The names due at vehicle time ``t`` and wall time ``wall`` (s), marked as sent."""
        out = []
        for name, interval in self.interval.items():
            last = self._last.get(name)
            if (last is None or t < last[0] or t - last[0] >= interval - 1e-9     # (t < last: a new session)
                    or (t == last[0] and wall - last[1] >= interval)):
                self._last[name] = (t, wall)
                out.append(name)
        return out
