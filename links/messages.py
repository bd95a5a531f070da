"""The MAVLink side of the link, shared by the link block and the vehicle endpoint.

MAVLink 2, common dialect. pymavlink's ``mavutil`` picks the protocol version from the
environment variable ``MAVLINK20`` at import time; this module never imports ``mavutil``: it
imports the MAVLink 2 common dialect directly, so the version is fixed here, in one place,
whatever the environment says. Frames are encoded and decoded one per UDP datagram.
"""

import hashlib
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from ..core.angles import unwrap_angle
from ..plant.quaternion import euler_from_quaternion

__all__ = ["mavlink", "new_mavlink", "time_usec", "odometry_state", "load_signing_key", "CONTROLLER_SYSID",
           "VEHICLE_SYSID", "ARDUSUB_MODE_NAMES",
           "thrust_scale", "controls_from_thrust", "thrust_from_controls", "N_CONTROLS",
           "LOCKSTEP_FLAG", "MSG_HIL_ACTUATOR_CONTROLS", "MSG_ODOMETRY", "MSG_HEARTBEAT", "EXTERNAL_MODE",
           "mode_name", "enum_name"]

CONTROLLER_SYSID = 255     # a ground-control / offboard controller
VEHICLE_SYSID = 1
LOCKSTEP_FLAG = mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
MSG_HIL_ACTUATOR_CONTROLS = mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
MSG_ODOMETRY = mavlink.MAVLINK_MSG_ID_ODOMETRY
MSG_HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
#: HIL_ACTUATOR_CONTROLS carries this many normalised controls.
N_CONTROLS = 16
#: The vehicle applies the link's thrust only while armed and in this mode: HEARTBEAT
#: ``custom_mode`` in the PX4 layout (main mode in bits 16-23), main mode 6 (OFFBOARD), which
#: the endpoint calls EXTERNAL.
EXTERNAL_MODE = 6 << 16
#: The endpoint's modes by ``custom_mode`` (its HEARTBEAT's), for messages.
_MODE_NAMES = {EXTERNAL_MODE: "EXTERNAL", 1 << 16: "MANUAL", 2 << 16: "ALT_HOLD", (4 << 16) | (3 << 24): "HOLD",
               (4 << 16) | (4 << 24): "AUTO", (4 << 16) | (5 << 24): "RTL"}
#: ArduSub's flight modes by custom mode number (``ArduSub/mode.h``, ``Mode::Number``; 21
#: SURFTRAK in newer releases): the one table the link's ArduSub profile and the endpoint's
#: ArduSub firmware read.
ARDUSUB_MODE_NAMES = {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 7: "CIRCLE", 9: "SURFACE",
                      16: "POSHOLD", 19: "MANUAL", 20: "MOTOR_DETECT", 21: "SURFTRAK"}


def thrust_scale(vehicle):
    """The thrust (N) that ``controls[j] = 1`` stands for, per thruster: ``max(|u_min|, |u_max|)``."""
    return np.maximum(np.abs(vehicle.u_min), np.abs(vehicle.u_max))


def controls_from_thrust(u, scale):
    """``HIL_ACTUATOR_CONTROLS.controls`` (16 float32 in [-1, 1]) from thrust commands ``u`` (N)."""
    controls = np.zeros(N_CONTROLS, dtype=np.float32)
    controls[:u.size] = np.clip(u / scale, -1.0, 1.0)
    return controls


def thrust_from_controls(controls, scale):
    """Thrust commands (N) from the first ``scale.size`` normalised controls."""
    return np.asarray(controls[:scale.size], dtype=float) * scale


def mode_name(custom_mode):
    """The name of a HEARTBEAT ``custom_mode`` (``"HOLD"``), or ``"custom_mode N"``."""
    return _MODE_NAMES.get(int(custom_mode), f"custom_mode {int(custom_mode)}")


def enum_name(enum, value):
    """The name of a value of a MAVLink enum without its prefix: ``enum_name("MAV_RESULT", 1)``
    is ``"TEMPORARILY_REJECTED"``; a value the enum does not define is ``"<value> (not a MAV_RESULT)"``.
    """
    entry = mavlink.enums.get(enum, {}).get(int(value))
    if entry is None or entry.name.endswith("_ENUM_END"):
        return f"{int(value)} (not a {enum})"
    return entry.name[len(enum) + 1:] if entry.name.startswith(enum + "_") else entry.name


def new_mavlink(system, component):
    """A pymavlink MAVLink 2 encoder/decoder with no file of its own."""
    return mavlink.MAVLink(None, srcSystem=system, srcComponent=component)


def time_usec(t):
    """Simulation time (s) as the integer microseconds of MAVLink's ``time_usec``."""
    return int(round(t * 1e6))


def odometry_state(msg, previous_psi=None):
    """``[eta, nu]`` from an ODOMETRY message; ``psi`` continued from ``previous_psi``
    (the wire carries a quaternion, so a heading that keeps growing must be unwrapped).
    """
    phi, theta, psi = euler_from_quaternion(*msg.q)
    if previous_psi is not None:
        psi = float(unwrap_angle(psi, previous_psi))
    return np.array([msg.x, msg.y, msg.z, phi, theta, psi,
                     msg.vx, msg.vy, msg.vz, msg.rollspeed, msg.pitchspeed, msg.yawspeed], dtype=float)


def load_signing_key(path):
    """A 32-byte MAVLink 2 signing key from a file.

    The file holds 32 raw bytes, 64 hexadecimal characters, or a passphrase (its SHA-256 is
    the key, as MAVProxy derives it).
    """
    data = Path(path).read_bytes()
    if len(data) == 32:
        return data
    text = data.decode("utf-8", errors="replace").strip()
    try:
        key = bytes.fromhex(text)
        if len(key) == 32:
            return key
    except ValueError:
        pass
    if not text:
        raise ValueError(f"{path}: empty signing key file; give 32 bytes, 64 hex digits or a passphrase")
    return hashlib.sha256(text.encode()).digest()
