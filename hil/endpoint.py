"""The simulated vehicle endpoint: ``thrusters + plant`` (and the disturbance) behind MAVLink 2
over UDP.

Every datagram passes :class:`~auvtrack.links.frames.FrameCheck` first (MAVLink 2 framing and,
with a key, sound signing); whatever fails is dropped and counted by reason, and draws no
reply. Peers are learnt from valid frames only (:class:`~auvtrack.hil.peers.PeerTable`) and
get a HEARTBEAT (MAV_TYPE_SUBMARINE) at 1 Hz of wall time.

Sessions. The vehicle is commanded by one peer at a time, its *session peer* (address,
system id and component id). A session starts when a peer arms the vehicle (COMMAND_LONG
``MAV_CMD_COMPONENT_ARM_DISARM``, param1 = 1) or, in lockstep, sends a command at
``time_usec = 0``, while no other session runs; in lockstep it starts the vehicle again from
``eta0`` at t = 0. It ends when its peer disarms, when it has been silent for
``session_timeout`` s, or when the vehicle's state diverges. Commands and arming from anyone
else are refused (``not_session_peer``) with a STATUSTEXT the client can show ("busy with
another session at t = 12.300 s"), at most one per second per address.

Lockstep: a ``HIL_ACTUATOR_CONTROLS`` with the lockstep flag and ``time_usec`` equal to the
vehicle's time is applied for exactly one ``dt`` and answered with the ODOMETRY of the new
time; the same command again (its reply was lost) gets that ODOMETRY again; a *different*
command for the time just applied is refused (``conflict``); any other time is refused.
Real time: the plant runs on the wall clock, holding the last valid command, publishing
ODOMETRY at ``publish_hz``, and dropping to zero thrust when no valid command has come for
``command_timeout`` s.

The vehicle never dies: its attitude is a unit quaternion (:mod:`auvtrack.plant.quaternion`),
so any finite, in-range command can be simulated for ever; a state that still diverges
(non-finite or beyond :data:`STATE_LIMIT`) is reported, the session ended and the vehicle
reset to ``eta0`` at t = 0.
"""

import math
import select
import socket
import time
from dataclasses import dataclass

import numpy as np

from ..links.frames import FrameCheck, enable_signing, pack
from ..links.messages import (CONTROLLER_SYSID, LOCKSTEP_FLAG, VEHICLE_SYSID, mavlink, new_mavlink,
                              thrust_from_controls, thrust_scale, time_usec)
from ..plant.disturbances import DISTURBANCES, paper_disturbance
from ..plant.propulsion import thrust_wrench
from ..plant.quaternion import euler_from_quaternion, quaternion_rotation, quaternion_state, quaternion_step
from .peers import PeerTable
from .servable import check_servable

__all__ = ["VehicleEndpoint", "DISTURBANCES", "STATE_LIMIT", "MODES"]

#: The endpoint's modes.
MODES = ("lockstep", "realtime")
#: A state component beyond this (m, m/s, rad/s) counts as diverged: far beyond any vehicle,
#: and well inside float32, which the telemetry carries.
STATE_LIMIT = 1e6
_NAN_COV = [float("nan")] + [0.0] * 20
_TELL_INTERVAL = 1.0                 # s between two refusals told to one address


@dataclass
class Session:
    """The peer commanding the vehicle."""

    peer: tuple                      # ((host, port), system id, component id)
    started_wall: float              # time.monotonic() (s)
    last_wall: float                 # last frame from the peer (s)
    last_time_usec: int = -1         # lockstep: the last command applied ...
    last_controls: tuple = ()        # ... and its controls


def _positive_finite(name, value):
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0 (got {value!r})")
    return value


class VehicleEndpoint:
    """A vehicle behind a UDP socket.

    Parameters
    ----------
    vehicle : Vehicle
    dt : float
        Physics step (s): one lockstep command advances the vehicle by ``dt``.
    eta0, nu0 : array_like, shape (6,)
        Where every session starts (m, rad; m/s, rad/s).
    mode : {"lockstep", "realtime"}
    bind : tuple
        ``(host, port)``; port 0 picks a free one (see :attr:`port`).
    disturbance : callable
        ``tau_d(t)`` (N, N m), ``t`` the vehicle time (s).
    substeps : int
        RK4 steps per ``dt``.
    signing_key : bytes, optional
        32-byte key: every frame received must be signed with it (others draw no reply), and
        every frame sent is.
    controller_sysid : int
        The system id commands must come from.
    publish_hz : float
        Real time: ODOMETRY rate (Hz).
    command_timeout : float
        Real time: zero thrust after this long without a valid command (s).
    session_timeout : float
        End a session whose peer has been silent this long (s).
    log : callable, optional
        ``log(text)`` for session starts and ends, divergence (the CLI prints to stderr).

    Raises
    ------
    ValueError
        For an argument out of range, or a vehicle the endpoint cannot serve
        (:func:`~auvtrack.hil.servable.check_servable`).
    """

    def __init__(self, vehicle, dt, eta0=(0.0,) * 6, nu0=(0.0,) * 6, mode="lockstep", bind=("127.0.0.1", 0),
                 disturbance=paper_disturbance, substeps=1, signing_key=None, controller_sysid=CONTROLLER_SYSID,
                 publish_hz=50.0, command_timeout=0.5, session_timeout=5.0, log=None):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES} (got {mode!r})")
        self.dt = _positive_finite("dt", dt)
        self.publish_hz = _positive_finite("publish_hz", publish_hz)
        self.command_timeout = _positive_finite("command_timeout", command_timeout)
        self.session_timeout = _positive_finite("session_timeout", session_timeout)
        self.substeps = int(substeps)
        if self.substeps < 1:
            raise ValueError(f"substeps must be >= 1 (got {substeps!r})")
        check_servable(vehicle, self.dt, self.substeps)
        self.vehicle, self.mode = vehicle, mode
        x12 = np.concatenate((np.asarray(eta0, float), np.asarray(nu0, float)))
        if x12.shape != (12,) or not np.all(np.isfinite(x12)):
            raise ValueError("eta0 and nu0 must be 6 finite numbers each")
        self.x0 = quaternion_state(x12)          # [p, q, nu]
        self.x = self.x0.copy()
        self.k = 0
        self.disturbance = disturbance
        self.controller_sysid = controller_sysid
        self.scale = thrust_scale(vehicle)
        self.u = np.zeros(vehicle.n_thrusters)          # the thrust being applied (N)
        self.log = log or (lambda text: None)
        # compile (or load) the physics now, not at the first command: a real-time vehicle
        # must not stall for seconds once a controller starts talking to it
        self._step(self.x, self.u, 0.0)
        self.mav = new_mavlink(VEHICLE_SYSID, mavlink.MAV_COMP_ID_AUTOPILOT1)
        if signing_key is not None:
            enable_signing(self.mav, signing_key)
        self.gate = FrameCheck(signing_key)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind)
        self.port = self.sock.getsockname()[1]
        self.peers = PeerTable(timeout=max(10.0, 2 * self.session_timeout))
        self.session = None
        #: every datagram received, and what became of it (:meth:`handle`'s answers)
        self.stats = dict.fromkeys(("received", "applied", "repeated", "rejected", "hello", "armed", "disarmed",
                                    "acked"), 0)
        self.rejected = {}
        self.sessions = {"started": 0, "ended": {}, "resets": 0}
        self._told = {}
        self._last_heartbeat = -math.inf
        self._last_command_wall = None
        self.physics_steps = 0
        self.published = 0

    # -- state ------------------------------------------------------------------------------

    @property
    def t(self):
        """Vehicle time (s)."""
        return self.k * self.dt

    @property
    def armed(self):
        """Whether a session runs (thrust is applied only then)."""
        return self.session is not None

    def _step(self, x, u, t):
        v = self.vehicle
        tau = thrust_wrench(v.B, u, v.u_min, v.u_max)                      # the thrusters block's own
        tau_d = np.asarray(self.disturbance(t), float)
        return quaternion_step(v.model, x, tau, tau_d, self.dt, self.substeps)

    def _advance(self, u, now):
        """One ``dt``; False if the state diverged (then the vehicle is reset)."""
        x = self._step(self.x, u, self.t)
        self.physics_steps += 1
        if not (math.isfinite(x.sum()) and np.max(np.abs(x)) < STATE_LIMIT):
            self._diverged(now)
            return False
        self.x = x
        self.k += 1
        return True

    def _reset(self):
        self.x, self.k = self.x0.copy(), 0
        self.u = np.zeros_like(self.u)
        self._last_command_wall = None

    def _diverged(self, now):
        text = f"diverged at t = {self.t:.3f} s; vehicle reset to t = 0"
        self.sessions["resets"] += 1
        self.log(text)
        self._end_session("diverged", now)
        self._reset()
        for peer in self.peers:
            self._statustext(peer, text, mavlink.MAV_SEVERITY_CRITICAL)

    # -- sessions ---------------------------------------------------------------------------

    def _start_session(self, peer, now):
        if self.mode == "lockstep" and self.k != 0:
            self._reset()
        self.session = Session(peer, now, now)
        self.sessions["started"] += 1
        self.log(f"session {self.sessions['started']} started by {peer[0][0]}:{peer[0][1]} (system {peer[1]}, "
                 f"component {peer[2]}) at t = {self.t:.3f} s")

    def _end_session(self, why, now):
        if self.session is None:
            return
        peer = self.session.peer
        self.session = None
        self.u = np.zeros_like(self.u)
        self.sessions["ended"][why] = self.sessions["ended"].get(why, 0) + 1
        self.log(f"session {self.sessions['started']} of {peer[0][0]}:{peer[0][1]} ended ({why}) at "
                 f"t = {self.t:.3f} s")

    def _expire(self, now):
        if self.session is not None and now - self.session.last_wall > self.session_timeout:
            self._end_session(f"silent for {self.session_timeout:g} s", now)
        self.peers.expire(now, keep=None if self.session is None else self.session.peer[0])

    def _busy_text(self):
        return f"busy with another session at t = {self.t:.3f} s"

    # -- sending ----------------------------------------------------------------------------

    def _send(self, msg, addr):
        try:
            self.sock.sendto(pack(self.mav, msg), addr)
        except OSError:
            pass  # a peer that went away must not stop the vehicle

    def _statustext(self, addr, text, severity):
        self._send(self.mav.statustext_encode(severity, text[:50].encode()), addr)

    def _tell(self, addr, text, now):
        """A refusal, told to ``addr`` at most once per second (a flood draws no flood)."""
        if now - self._told.get(addr, -math.inf) < _TELL_INTERVAL:
            return
        if len(self._told) > 256:
            self._told.clear()
        self._told[addr] = now
        self._statustext(addr, text, mavlink.MAV_SEVERITY_ERROR)

    def _ack(self, addr, command, result):
        self._send(self.mav.command_ack_encode(command, result), addr)

    def _odometry(self, addr):
        p, q, nu = self.x[:3], self.x[3:7], self.x[7:]
        self._send(self.mav.odometry_encode(time_usec(self.t), mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
                                            *p, q.tolist(), *nu[:3], *nu[3:], _NAN_COV, _NAN_COV), addr)
        self.published += 1
        count = self.peers.sent.get(addr, 0)
        if addr in self.peers:
            self.peers.sent[addr] = count + 1
        if count % 10 == 0:  # for ground stations, at a tenth of the rate, counted per peer
            ms = int(self.t * 1e3) & 0xFFFFFFFF
            self._send(self.mav.attitude_encode(ms, *euler_from_quaternion(*q), *nu[3:6]), addr)
            v = quaternion_rotation(q) @ nu[:3]          # NED velocity
            self._send(self.mav.local_position_ned_encode(ms, *p, *v), addr)

    def _heartbeat(self, now):
        if now - self._last_heartbeat < 1.0:
            return
        self._last_heartbeat = now
        hb = self.mav.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_GENERIC,
                                       mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0, 0,
                                       mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY)
        for p in self.peers:
            self._send(hb, p)

    # -- receiving --------------------------------------------------------------------------

    def _reject(self, why):
        self.stats["rejected"] += 1
        self.rejected[why] = self.rejected.get(why, 0) + 1
        return f"rejected:{why}"

    def handle(self, data, addr, now=None):
        """Process one datagram (the endpoint's whole input path).

        Returns
        -------
        str
            What happened: ``"applied"``, ``"repeated"``, ``"hello"``, ``"armed"``,
            ``"disarmed"``, ``"acked"`` or ``"rejected:<why>"``.
        """
        now = time.monotonic() if now is None else now
        self.stats["received"] += 1
        outcome = self._handle(data, addr, now)
        if not outcome.startswith("rejected"):
            self.stats[outcome] += 1
        return outcome

    def _handle(self, data, addr, now):
        msg, why = self.gate.check(data)
        if msg is None:
            return self._reject(why)
        session_addr = None if self.session is None else self.session.peer[0]
        self.peers.heard(addr, now, keep=session_addr)
        peer = (addr, msg.get_srcSystem(), msg.get_srcComponent())
        self._expire(now)
        if self.session is not None and self.session.peer == peer:
            self.session.last_wall = now
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self._odometry(addr)           # a hello: here is the current state
            return "hello"
        if kind == "COMMAND_LONG":
            return self._command_long(msg, peer, now)
        if kind == "HIL_ACTUATOR_CONTROLS":
            return self._actuator_controls(msg, peer, now)
        return self._reject("type")

    def _command_long(self, msg, peer, now):
        addr = peer[0]
        if msg.target_system not in (0, VEHICLE_SYSID):
            return self._reject("target")              # for another vehicle: not ours to answer
        if msg.command != mavlink.MAV_CMD_COMPONENT_ARM_DISARM or msg.param1 not in (0.0, 1.0):
            self._ack(addr, msg.command, mavlink.MAV_RESULT_UNSUPPORTED)
            return "acked"
        mine = self.session is not None and self.session.peer == peer
        if msg.param1 == 1.0:
            if self.session is None:
                self._start_session(peer, now)
            elif not mine:
                self._tell(addr, self._busy_text(), now)
                self._ack(addr, msg.command, mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
                return self._reject("not_session_peer")
            self._ack(addr, msg.command, mavlink.MAV_RESULT_ACCEPTED)
            self._odometry(addr)
            return "armed"
        if self.session is not None and not mine:
            self._tell(addr, self._busy_text(), now)
            self._ack(addr, msg.command, mavlink.MAV_RESULT_DENIED)
            return self._reject("not_session_peer")
        self._end_session("disarmed by its peer", now)
        self._ack(addr, msg.command, mavlink.MAV_RESULT_ACCEPTED)
        return "disarmed"

    def _actuator_controls(self, msg, peer, now):
        addr = peer[0]
        if peer[1] != self.controller_sysid:
            return self._reject("sysid")
        if msg.flags & ~LOCKSTEP_FLAG:
            return self._reject("flags")                 # a bit HIL_ACTUATOR_CONTROLS_FLAGS does not define
        controls = tuple(msg.controls[:self.vehicle.n_thrusters])
        if not all(map(math.isfinite, controls)):
            return self._reject("nonfinite")
        if max(map(abs, controls)) > 1.0:
            return self._reject("range")
        lockstep = self.mode == "lockstep"
        if lockstep and not msg.flags & LOCKSTEP_FLAG:
            return self._reject("not_lockstep")
        if self.session is None:
            if lockstep and msg.time_usec != 0:
                self._tell(addr, f"no session; arm first (vehicle at t = {self.t:.3f} s)", now)
                return self._reject("no_session")
            self._start_session(peer, now)
        elif self.session.peer != peer:
            self._tell(addr, self._busy_text(), now)
            return self._reject("not_session_peer")
        u = thrust_from_controls(controls, self.scale)
        if not lockstep:
            self.u = u                             # real time: hold it
            self._last_command_wall = now
            return "applied"
        session = self.session
        if msg.time_usec == time_usec(self.t):
            self.u = u
            if not self._advance(u, now):
                return self._reject("diverged")
            session.last_time_usec, session.last_controls = msg.time_usec, controls
            self._odometry(addr)
            return "applied"
        if msg.time_usec == session.last_time_usec:
            if controls != session.last_controls:
                return self._reject("conflict")        # another command for an applied time: never a repeat
            self._odometry(addr)                       # its reply was lost: send it again, do not re-apply
            return "repeated"
        return self._reject("time")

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
            self._expire(now)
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
                    if not (fresh and self.armed):
                        self.u = np.zeros_like(self.u)
                    self._advance(self.u, now)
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
        """What the endpoint received, applied and rejected, and its sessions."""
        return {**self.stats, "rejected_by_reason": dict(self.rejected), "vehicle_time_s": self.t,
                "physics_steps": self.physics_steps, "published": self.published, "peers": len(self.peers),
                "sessions_started": self.sessions["started"], "sessions_ended": dict(self.sessions["ended"]),
                "resets": self.sessions["resets"], "session_active": self.armed}

    def close(self):
        self.sock.close()
