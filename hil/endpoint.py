"""The simulated vehicle endpoint: ``thrusters + plant`` (and the disturbance) behind MAVLink 2
over UDP.

It learns its peers from the datagrams it receives, sends them HEARTBEAT (MAV_TYPE_SUBMARINE)
at 1 Hz of wall time, and answers commands with ODOMETRY (plus ATTITUDE and
LOCAL_POSITION_NED for ground stations). Every datagram that is not a valid command is
dropped and counted; nothing that is not finite and within limits reaches the plant.

Lockstep: vehicle time starts at 0; a ``HIL_ACTUATOR_CONTROLS`` with the lockstep flag and
``time_usec`` equal to the vehicle's time is applied for exactly one ``dt`` and answered with
the ODOMETRY of the new time; a repeat of the command just applied gets that ODOMETRY again;
any other time is rejected. Real time: the plant runs on the wall clock, holding the last valid
command, publishing ODOMETRY at ``publish_hz``, and dropping to zero thrust when no valid
command has come for ``command_timeout`` s.
"""

import math
import select
import socket
import time

import numpy as np

from ..links.messages import (CONTROLLER_SYSID, LOCKSTEP_FLAG, MSG_HIL_ACTUATOR_CONTROLS, VEHICLE_SYSID,
                              enable_signing, euler_to_quaternion, mavlink, new_mavlink, thrust_from_controls,
                              thrust_scale, time_usec)
from ..plant import J1, plant_step
from ..plant.disturbances import DISTURBANCES, paper_disturbance
from ..plant.propulsion import thrust_wrench

__all__ = ["VehicleEndpoint", "DISTURBANCES"]
_MAX_PEERS = 8
_NAN_COV = [float("nan")] + [0.0] * 20


class VehicleEndpoint:
    """A vehicle behind a UDP socket.

    Parameters
    ----------
    vehicle : Vehicle
    dt : float
        Physics step (s): one lockstep command advances the vehicle by ``dt``.
    eta0, nu0 : array_like, shape (6,)
    mode : {"lockstep", "realtime"}
    bind : tuple
        ``(host, port)``; port 0 picks a free one (see :attr:`port`).
    disturbance : callable
        ``tau_d(t)``.
    substeps : int
        RK4 steps per ``dt``.
    signing_key : bytes, optional
        Require MAVLink 2 signatures on commands.
    controller_sysid : int
        The system id commands must come from.
    publish_hz : float
        Real time: ODOMETRY rate.
    command_timeout : float
        Real time: zero thrust after this long without a valid command (s).
    """

    def __init__(self, vehicle, dt, eta0=(0.0,) * 6, nu0=(0.0,) * 6, mode="lockstep", bind=("127.0.0.1", 0),
                 disturbance=paper_disturbance, substeps=1, signing_key=None, controller_sysid=CONTROLLER_SYSID,
                 publish_hz=50.0, command_timeout=0.5):
        if mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be 'lockstep' or 'realtime' (got {mode!r})")
        if not dt > 0:
            raise ValueError(f"dt must be > 0 (got {dt!r})")
        self.vehicle, self.dt, self.mode = vehicle, float(dt), mode
        self.x = np.concatenate((np.asarray(eta0, float), np.asarray(nu0, float)))
        if self.x.shape != (12,) or not np.all(np.isfinite(self.x)):
            raise ValueError("eta0 and nu0 must be 6 finite numbers each")
        self.k = 0
        self.disturbance, self.substeps = disturbance, int(substeps)
        self.controller_sysid = controller_sysid
        self.publish_hz, self.command_timeout = float(publish_hz), float(command_timeout)
        self.scale = thrust_scale(vehicle)
        self.u = np.zeros(vehicle.n_thrusters)          # the thrust being applied (N)
        # compile (or load) the physics now, not at the first command: a real-time vehicle
        # must not stall for seconds once a controller starts talking to it
        tau = thrust_wrench(vehicle.B, self.u, vehicle.u_min, vehicle.u_max)
        plant_step(vehicle.model, self.x, tau, np.asarray(disturbance(0.0), float), self.dt, self.substeps)
        J1(*self.x[3:6])
        self.mav = new_mavlink(VEHICLE_SYSID, mavlink.MAV_COMP_ID_AUTOPILOT1)
        if signing_key is not None:
            enable_signing(self.mav, signing_key, require_for=(MSG_HIL_ACTUATOR_CONTROLS,))
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind)
        self.port = self.sock.getsockname()[1]
        self.peers = []
        self.stats = {"received": 0, "applied": 0, "repeated": 0, "rejected": 0}
        self.rejected = {}
        self._last_heartbeat = 0.0
        self._last_command_wall = None
        self.physics_steps = 0
        self.published = 0

    # -- state ------------------------------------------------------------------------------

    @property
    def t(self):
        """Vehicle time (s)."""
        return self.k * self.dt

    def _advance(self, u):
        t = self.t
        v = self.vehicle
        tau = thrust_wrench(v.B, u, v.u_min, v.u_max)                      # the thrusters block's own
        tau_d = np.asarray(self.disturbance(t), float)
        x = plant_step(v.model, self.x, tau, tau_d, self.dt, self.substeps)  # and the plant's
        if not math.isfinite(x.sum()):
            raise FloatingPointError(f"vehicle state became non-finite at t = {t:.3f} s")
        self.x = x
        self.k += 1
        self.physics_steps += 1

    # -- messages ---------------------------------------------------------------------------

    def _reject(self, why):
        self.stats["rejected"] += 1
        self.rejected[why] = self.rejected.get(why, 0) + 1

    def _send(self, msg, addr):
        try:
            self.sock.sendto(msg.pack(self.mav), addr)
        except OSError:
            pass  # a peer that went away must not stop the vehicle

    def _odometry(self, addr):
        eta, nu = self.x[:6], self.x[6:]
        q = euler_to_quaternion(*eta[3:6])
        self._send(self.mav.odometry_encode(time_usec(self.t), mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
                                            *eta[:3], q, *nu[:3], *nu[3:], _NAN_COV, _NAN_COV), addr)
        self.published += 1
        if self.published % 10 == 1:  # for ground stations, at a tenth of the rate
            ms = int(self.t * 1e3) & 0xFFFFFFFF
            self._send(self.mav.attitude_encode(ms, *eta[3:6], *nu[3:6]), addr)
            v = J1(*eta[3:6]) @ nu[:3]          # NED velocity
            self._send(self.mav.local_position_ned_encode(ms, *eta[:3], *v), addr)

    def _heartbeat(self, now):
        if now - self._last_heartbeat < 1.0:
            return
        self._last_heartbeat = now
        hb = self.mav.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0,
                                       mavlink.MAV_STATE_ACTIVE)
        for p in self.peers:
            self._send(hb, p)

    def handle(self, data, addr, now=None):
        """Process one datagram (the endpoint's whole input path).

        Returns
        -------
        str
            What happened: ``"applied"``, ``"repeated"``, ``"hello"``, ``"other"`` or
            ``"rejected:<why>"``.
        """
        now = time.monotonic() if now is None else now
        self.stats["received"] += 1
        try:
            msg = self.mav.decode(bytearray(data))
        except Exception as exc:  # noqa: BLE001 - MAVError, struct.error, IndexError on garbage
            why = "signature" if "signature" in str(exc).lower() else "malformed"
            self._reject(why)
            return f"rejected:{why}"
        if msg.get_type() == "BAD_DATA" or msg.get_msgId() < 0:
            self._reject("malformed")
            return "rejected:malformed"
        if addr not in self.peers and len(self.peers) < _MAX_PEERS:
            self.peers.append(addr)
        if msg.get_msgId() != MSG_HIL_ACTUATOR_CONTROLS:
            if msg.get_type() == "HEARTBEAT":
                self._odometry(addr)           # a hello: here is the current state
                return "hello"
            self._reject("type")
            return "rejected:type"
        if msg.get_srcSystem() != self.controller_sysid:
            self._reject("sysid")
            return "rejected:sysid"
        controls = msg.controls[:self.vehicle.n_thrusters]
        if not all(map(math.isfinite, controls)):
            self._reject("nonfinite")
            return "rejected:nonfinite"
        if max(map(abs, controls)) > 1.0:
            self._reject("range")
            return "rejected:range"
        u = thrust_from_controls(controls, self.scale)
        if self.mode == "lockstep":
            if not msg.flags & LOCKSTEP_FLAG:
                self._reject("not_lockstep")
                return "rejected:not_lockstep"
            if msg.time_usec == time_usec(self.t):
                self.u = u
                self._advance(u)
                self.stats["applied"] += 1
                self._odometry(addr)
                return "applied"
            if self.k > 0 and msg.time_usec == time_usec(self.t - self.dt):
                self.stats["repeated"] += 1
                self._odometry(addr)           # its reply was lost: send it again, do not re-apply
                return "repeated"
            self._reject("time")
            return "rejected:time"
        self.u = u                             # real time: hold it
        self._last_command_wall = now
        self.stats["applied"] += 1
        return "applied"

    # -- loops ------------------------------------------------------------------------------

    def serve(self, should_stop, max_wall_s=None):
        """Serve until ``should_stop()`` is true (checked at least every 0.1 s).

        Returns
        -------
        dict
            :meth:`summary`.
        """
        start = time.monotonic()
        next_physics = start + self.dt
        next_publish = start
        while not should_stop():
            now = time.monotonic()
            if max_wall_s is not None and now - start > max_wall_s:
                break
            self._heartbeat(now)
            if self.mode == "lockstep":
                timeout = 0.1
            else:
                timeout = max(0.0, min(next_physics, next_publish) - now)
            ready, _, _ = select.select([self.sock], [], [], min(timeout, 0.1))
            if ready:
                try:
                    data, addr = self.sock.recvfrom(65536)
                except OSError:
                    continue
                self.handle(data, addr)
            if self.mode == "realtime":
                now = time.monotonic()
                while now >= next_physics:
                    fresh = self._last_command_wall is not None and now - self._last_command_wall <= self.command_timeout
                    if not fresh:
                        self.u = np.zeros_like(self.u)
                    self._advance(self.u)
                    next_physics += self.dt
                if now >= next_publish:
                    for p in self.peers:
                        self._odometry(p)
                    # never catch up with a burst after a stall: a burst would repeat one
                    # vehicle time (nothing stepped between its messages) and flood the peers
                    next_publish += 1.0 / self.publish_hz
                    if next_publish <= now:
                        next_publish = now + 1.0 / self.publish_hz
        return self.summary()

    def summary(self):
        """What the endpoint received, applied and rejected."""
        return {**self.stats, "rejected_by_reason": dict(self.rejected), "vehicle_time_s": self.t,
                "physics_steps": self.physics_steps, "published": self.published, "peers": len(self.peers)}

    def close(self):
        self.sock.close()
