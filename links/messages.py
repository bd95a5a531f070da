"""The MAVLink side of the link, shared by the link block and the vehicle endpoint.

MAVLink 2, common dialect. pymavlink's ``mavutil`` picks the protocol version from the
environment variable ``MAVLINK20`` at import time; this module never imports ``mavutil``: it
imports the MAVLink 2 common dialect directly, so the version is fixed here, in one place,
whatever the environment says. Frames are encoded and decoded one per UDP datagram.
"""

import hashlib
import math
import time
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from ..core.angles import unwrap_angle

__all__ = ["mavlink", "new_mavlink", "euler_to_quaternion", "quaternion_to_euler", "time_usec",
           "odometry_state", "load_signing_key", "enable_signing", "CONTROLLER_SYSID", "VEHICLE_SYSID",
           "thrust_scale", "controls_from_thrust", "thrust_from_controls", "N_CONTROLS",
           "LOCKSTEP_FLAG", "MSG_HIL_ACTUATOR_CONTROLS", "MSG_ODOMETRY", "MSG_HEARTBEAT"]

CONTROLLER_SYSID = 255     # a ground-control / offboard controller
VEHICLE_SYSID = 1
LOCKSTEP_FLAG = mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
MSG_HIL_ACTUATOR_CONTROLS = mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
MSG_ODOMETRY = mavlink.MAVLINK_MSG_ID_ODOMETRY
MSG_HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
_SIGNING_EPOCH = 1420070400  # 2015-01-01, MAVLink 2 signing timestamps count 10 us from here
#: HIL_ACTUATOR_CONTROLS carries this many normalised controls.
N_CONTROLS = 16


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


def new_mavlink(system, component):
    """A pymavlink MAVLink 2 encoder/decoder with no file of its own."""
    return mavlink.MAVLink(None, srcSystem=system, srcComponent=component)


def time_usec(t):
    """Simulation time (s) as the integer microseconds of MAVLink's ``time_usec``."""
    return int(round(t * 1e6))


def euler_to_quaternion(phi, theta, psi):
    """``(w, x, y, z)`` of the ZYX Euler angles (rad), body to NED."""
    cf, sf = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cp, sp = math.cos(psi / 2), math.sin(psi / 2)
    return (cf * ct * cp + sf * st * sp, sf * ct * cp - cf * st * sp,
            cf * st * cp + sf * ct * sp, cf * ct * sp - sf * st * cp)


def quaternion_to_euler(w, x, y, z):
    """ZYX Euler angles ``(phi, theta, psi)`` (rad) of a unit quaternion."""
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return phi, theta, psi


def odometry_state(msg, previous_psi=None):
    """``[eta, nu]`` from an ODOMETRY message; ``psi`` continued from ``previous_psi``
    (the wire carries a quaternion, so a heading that keeps growing must be unwrapped)."""
    phi, theta, psi = quaternion_to_euler(*msg.q)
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


def enable_signing(mav, key, sign_outgoing=True, require_for=()):
    """Sign outgoing frames with ``key`` and accept unsigned incoming frames except the
    message ids in ``require_for`` (for those a valid signature is required)."""
    mav.signing.secret_key = bytes(key)
    mav.signing.sign_outgoing = sign_outgoing
    mav.signing.link_id = 0
    mav.signing.timestamp = int((time.time() - _SIGNING_EPOCH) * 1e5)
    required = set(require_for)
    mav.signing.allow_unsigned_callback = lambda m, msg_id: msg_id not in required
