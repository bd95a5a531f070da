"""The simulated vehicle endpoint: ``thrusters + plant`` (and the disturbance) behind MAVLink 2
over UDP.

Every datagram passes :class:`~auvtrack.links.frames.FrameCheck` first (MAVLink 2 framing and,
with a key, sound signing); whatever fails is dropped and counted by reason, and draws no
reply. Peers are learnt from valid frames only (:class:`~auvtrack.hil.peers.PeerTable`) and
get a HEARTBEAT (MAV_TYPE_SUBMARINE, its mode, armed or not) at 1 Hz of wall time.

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
Real time: the plant runs on the wall clock, publishing ODOMETRY to the session peer at
``publish_hz``; while armed it holds the last valid command (mode EXTERNAL) or the pilot's
input (MANUAL), and drops to zero thrust (a failsafe) when none has come for
``command_timeout`` s; the clock starts at the first input after arming or a mode change
(until then the thrust is zero, and no failsafe is declared). Thrust is applied only while
armed, and never in HOLD.

Ground stations (:mod:`auvtrack.hil.ground`): flight modes (:mod:`auvtrack.hil.modes`),
commands with COMMAND_ACK, parameters, per-peer telemetry streams
(:mod:`auvtrack.hil.telemetry`), MANUAL_CONTROL, PING and TIMESYNC. ``out`` peers (``serve
--out``) are sent telemetry without speaking first.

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
from importlib import metadata

import numpy as np

from ..links.frames import FrameCheck, enable_signing, pack
from ..links.messages import (CONTROLLER_SYSID, LOCKSTEP_FLAG, VEHICLE_SYSID, mavlink, new_mavlink,
                              thrust_from_controls, thrust_scale, time_usec)
from ..plant.disturbances import DISTURBANCES, paper_disturbance
from ..plant.propulsion import thrust_wrench
from ..plant.quaternion import quaternion_state, quaternion_step
from ..plant.surface import equivalent_radius
from . import ground
from .flat_earth import DEFAULT_ORIGIN
from .modes import PilotMap, heartbeat_modes
from .parameters import ParameterTable
from .peers import PeerTable
from .servable import check_servable
from .telemetry import CONTROLLER_RATES_HZ, DEFAULT_RATES_HZ, Streams, battery_current, build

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
    publish_hz : float, optional
        Real time: the session peer's ODOMETRY rate (Hz); default the physics rate ``1/dt``.
    command_timeout : float
        Real time: zero thrust (failsafe) after this long without a valid command or, in
        MANUAL, pilot input (s).
    session_timeout : float
        End a session whose peer has been silent this long (s).
    log : callable, optional
        ``log(text)`` for session starts and ends, mode changes, failsafes, divergence.
    out : sequence of tuple, optional
        ``(host, port)`` of ground stations to stream to without their speaking first.
    origin : tuple, optional
        ``(lat_deg, lon_deg, alt_m)`` of the NED origin (:mod:`auvtrack.hil.flat_earth`).
    surface : bool, optional
        Buoyancy fades above ``z = 0`` (:mod:`auvtrack.plant.surface`); False: deep water.

    Raises
    ------
    ValueError
        For an argument out of range, or a vehicle the endpoint cannot serve
        (:func:`~auvtrack.hil.servable.check_servable`).
    """

    def __init__(self, vehicle, dt, eta0=(0.0,) * 6, nu0=(0.0,) * 6, mode="lockstep", bind=("127.0.0.1", 0),
                 disturbance=paper_disturbance, substeps=1, signing_key=None, controller_sysid=CONTROLLER_SYSID,
                 publish_hz=None, command_timeout=0.5, session_timeout=5.0, log=None, out=(),
                 origin=DEFAULT_ORIGIN, surface=True):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES} (got {mode!r})")
        self.dt = _positive_finite("dt", dt)
        self.publish_hz = _positive_finite("publish_hz", 1.0 / self.dt if publish_hz is None else publish_hz)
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
        self.disturbance_enabled, self.disturbance_scale = True, 1.0
        self.surface_radius = equivalent_radius(vehicle) if surface else 0.0
        self.origin = tuple(float(v) for v in origin)
        self.controller_sysid = controller_sysid
        self.scale = thrust_scale(vehicle)
        self.pilot = PilotMap(vehicle)
        self.u = np.zeros(vehicle.n_thrusters)          # the thrust being applied (N)
        self.command_u = np.zeros(vehicle.n_thrusters)  # the last command (EXTERNAL) ...
        self.pilot_u = np.zeros(vehicle.n_thrusters)    # ... and the pilot's (MANUAL), N
        self.flight_mode = "EXTERNAL"
        self.failsafe = None                            # why thrust was cut, while it is
        self.charge_used_as = 0.0                       # the battery display's (A s)
        self.version = _version()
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
        self.default_rates_hz = dict(DEFAULT_RATES_HZ)
        self.peers = PeerTable(lambda addr: Streams(self.default_rates_hz), timeout=max(10.0, 2 * self.session_timeout),
                               pinned=[(h, int(p)) for h, p in out])
        self.controllers = set()                        # peers that have sent thruster commands
        self.params = ParameterTable(ground.parameters(self))
        self.session = None
        #: every datagram received, and what became of it (:meth:`handle`'s answers)
        self.stats = dict.fromkeys(("received", "applied", "repeated", "rejected", "hello", "armed", "disarmed",
                                    "acked", "answered", "piloted"), 0)
        self.rejected = {}
        self.sessions = {"started": 0, "ended": {}, "resets": 0}
        self.sent = {}                                  # message name -> frames sent
        self._told = {}
        self._last_heartbeat = -math.inf
        self._last_command_wall = None
        self._last_pilot_wall = None
        self._mode_wall = -math.inf
        self.physics_steps = 0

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
        if self.disturbance_enabled:
            tau_d = self.disturbance_scale * np.asarray(self.disturbance(t), float)
        else:
            tau_d = np.zeros(6)
        return quaternion_step(v.model, x, tau, tau_d, self.dt, self.substeps, None, self.surface_radius)

    def _advance(self, u, now):
        """One ``dt``; False if the state diverged (then the vehicle is reset)."""
        x = self._step(self.x, u, self.t)
        self.physics_steps += 1
        if not (math.isfinite(x.sum()) and np.max(np.abs(x)) < STATE_LIMIT):
            self._diverged(now)
            return False
        self.x = x
        self.k += 1
        self.charge_used_as += battery_current(u, self.armed) * self.dt
        return True

    def _reset(self):
        self.x, self.k = self.x0.copy(), 0
        self.u = np.zeros_like(self.u)
        self.command_u = np.zeros_like(self.u)
        self._last_command_wall = None

    def _diverged(self, now):
        text = f"diverged at t = {self.t:.3f} s; vehicle reset to t = 0"
        self.sessions["resets"] += 1
        self.log(text)
        self._end_session("diverged", now)
        self._reset()
        for peer in self.peers:
            self._statustext(peer, text, mavlink.MAV_SEVERITY_CRITICAL)

    def _apply_thrust_now(self, now):
        """Real time: apply the thrust the mode gives now; a stale source is a failsafe (zero
        thrust). The thrust is applied before the failsafe is announced, so that a station
        that reads "zero thrust" finds it so."""
        failsafe = None
        if not self.armed or self.flight_mode == "HOLD":
            self.u = np.zeros_like(self.u)
        else:
            last, source = ((self._last_command_wall, self.command_u) if self.flight_mode == "EXTERNAL"
                            else (self._last_pilot_wall, self.pilot_u))
            # the clock starts at the source's first input since arming or the mode change: until
            # then the thrust is zero, and a vehicle armed and waiting is no failsafe
            if last is None or last < max(self.session.started_wall, self._mode_wall):
                self.u = np.zeros_like(self.u)
            elif now - last <= self.command_timeout:
                self.u = source
            else:
                what = "command" if self.flight_mode == "EXTERNAL" else "pilot input"
                failsafe = f"failsafe: no {what} for {self.command_timeout:g} s; zero thrust"
                self.u = np.zeros_like(self.u)
        self._set_failsafe(failsafe)

    def _set_failsafe(self, text):
        if text == self.failsafe:
            return
        self.failsafe = text
        self.announce(text or "failsafe cleared", mavlink.MAV_SEVERITY_WARNING if text else mavlink.MAV_SEVERITY_NOTICE)

    def set_flight_mode(self, mode):
        """Switch to ``mode`` (a key of :data:`~auvtrack.hil.modes.FLIGHT_MODES`) and say so."""
        if mode != self.flight_mode:
            self.flight_mode, self._mode_wall = mode, time.monotonic()
            self.announce(f"mode {mode}", mavlink.MAV_SEVERITY_INFO)

    # -- sessions ---------------------------------------------------------------------------

    def _start_session(self, peer, now):
        if self.mode == "lockstep" and self.k != 0:
            self._reset()
        self.session = Session(peer, now, now)
        self.sessions["started"] += 1
        self.announce(f"session {self.sessions['started']} started, t = {self.t:.3f} s", mavlink.MAV_SEVERITY_INFO,
                      f" by {peer[0][0]}:{peer[0][1]} (system {peer[1]}, component {peer[2]})")

    def _end_session(self, why, now):
        if self.session is None:
            return
        self.session = None
        self.u = np.zeros_like(self.u)
        self._set_failsafe(None)
        self.sessions["ended"][why] = self.sessions["ended"].get(why, 0) + 1
        self.announce(f"session {self.sessions['started']} ended ({why})"[:50], mavlink.MAV_SEVERITY_INFO,
                      f" at t = {self.t:.3f} s")

    def _expire(self, now):
        if self.session is not None and now - self.session.last_wall > self.session_timeout:
            self._end_session(f"silent for {self.session_timeout:g} s", now)
        self.peers.expire(now, keep=None if self.session is None else self.session.peer[0])

    def busy_text(self):
        """What a peer that is not the session's is told."""
        return f"busy with another session at t = {self.t:.3f} s"

    def is_session_peer(self, peer):
        return self.session is not None and self.session.peer == peer

    # -- sending ----------------------------------------------------------------------------

    def send(self, msg, addr):
        """Pack (signed, with a sequence number) and send ``msg`` to ``addr``; never raises."""
        try:
            self.sock.sendto(pack(self.mav, msg), addr)
        except OSError:
            return  # a peer that went away must not stop the vehicle
        name = msg.get_type()
        self.sent[name] = self.sent.get(name, 0) + 1

    def send_named(self, name, addr):
        """Send telemetry message ``name`` (:data:`~auvtrack.hil.telemetry.SUPPORTED`) now."""
        self.send(build(name, self, self.mav), addr)

    def _statustext(self, addr, text, severity):
        self.send(self.mav.statustext_encode(severity, text[:50].encode()), addr)

    def announce(self, text, severity, detail=""):
        """STATUSTEXT ``text`` to every peer, and ``text + detail`` to the log."""
        self.log(text + detail)
        for peer in self.peers:
            self._statustext(peer, text, severity)

    def tell(self, addr, text, now, severity=mavlink.MAV_SEVERITY_ERROR):
        """A refusal, told to ``addr`` at most once per second (a flood draws no flood)."""
        if now - self._told.get(addr, -math.inf) < _TELL_INTERVAL:
            return
        if len(self._told) > 256:
            self._told.clear()
        self._told[addr] = now
        self._statustext(addr, text, severity)

    def ack(self, addr, command, result):
        self.send(self.mav.command_ack_encode(command, result), addr)

    def _odometry(self, addr):
        self.send_named("ODOMETRY", addr)

    def _heartbeat(self, now):
        if now - self._last_heartbeat < 1.0:
            return
        self._last_heartbeat = now
        base, custom = heartbeat_modes(self.flight_mode, self.armed)
        status = (mavlink.MAV_STATE_CRITICAL if self.failsafe else mavlink.MAV_STATE_ACTIVE if self.armed
                  else mavlink.MAV_STATE_STANDBY)
        hb = self.mav.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_GENERIC, base, custom, status)
        for p in self.peers:
            self.send(hb, p)

    def _publish(self, now):
        """Every peer's due telemetry streams."""
        t = self.t
        for addr, streams in list(self.peers.data.items()):
            for name in streams.due(t, now):
                self.send_named(name, addr)

    # -- receiving --------------------------------------------------------------------------

    def reject(self, why):
        """Count a refused datagram by reason; returns ``"rejected:<why>"``."""
        self.stats["rejected"] += 1
        self.rejected[why] = self.rejected.get(why, 0) + 1
        return f"rejected:{why}"

    def handle(self, data, addr, now=None):
        """Process one datagram (the endpoint's whole input path).

        Returns
        -------
        str
            What happened: ``"applied"``, ``"repeated"``, ``"hello"``, ``"armed"``,
            ``"disarmed"``, ``"acked"``, ``"answered"``, ``"piloted"`` or ``"rejected:<why>"``.
        """
        now = time.monotonic() if now is None else now
        outcome = self._handle(data, addr, now)
        if not outcome.startswith("rejected"):
            self.stats[outcome] += 1
        self.stats["received"] += 1            # last: a reader in another thread sees whole datagrams
        return outcome

    def _handle(self, data, addr, now):
        self._expire(now)                      # first: a flood of garbage must not keep a dead session alive
        msg, why = self.gate.check(data)
        if msg is None:
            return self.reject(why)
        session_addr = None if self.session is None else self.session.peer[0]
        self.peers.heard(addr, now, keep=session_addr)
        peer = (addr, msg.get_srcSystem(), msg.get_srcComponent())
        if self.is_session_peer(peer):
            self.session.last_wall = now
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self._odometry(addr)           # a hello: here is the current state
            return "hello"
        if kind == "HIL_ACTUATOR_CONTROLS":
            return self._actuator_controls(msg, peer, now)
        handler = ground.HANDLERS.get(kind)
        if handler is None:
            return self.reject("type")
        return handler(self, msg, peer, now)

    def arm(self, peer, now):
        """Arm for ``peer`` (start its session); returns None or the refusal to tell."""
        if self.session is None:
            self._start_session(peer, now)
        elif not self.is_session_peer(peer):
            return self.busy_text()
        return None

    def disarm(self, peer, now):
        """Disarm for ``peer`` (end its session); returns None or the refusal to tell."""
        if self.session is not None and not self.is_session_peer(peer):
            return self.busy_text()
        self._end_session("disarmed by its peer", now)
        return None

    def pilot_input(self, wrench, peer, now):
        """Hold the pilot's body wrench (N, N m); counts only from the session peer in MANUAL."""
        if self.session is not None and not self.is_session_peer(peer):
            self.tell(peer[0], self.busy_text(), now)
            return self.reject("not_session_peer")
        if self.flight_mode != "MANUAL":
            self.tell(peer[0], f"pilot input ignored: mode {self.flight_mode}, not MANUAL", now,
                      mavlink.MAV_SEVERITY_WARNING)
            return self.reject("not_manual")
        self.pilot_u = self.pilot.thrust(wrench)
        self._last_pilot_wall = now
        return "piloted"

    def _make_controller(self, addr):
        # the link: no ground station streams; in real time, ODOMETRY at publish_hz
        if addr in self.controllers or addr not in self.peers:
            return
        self.controllers.add(addr)
        self.peers.data[addr] = Streams({"ODOMETRY": self.publish_hz} if self.mode == "realtime"
                                        else CONTROLLER_RATES_HZ, after=self.peers.data[addr])

    def _actuator_controls(self, msg, peer, now):
        addr = peer[0]
        if peer[1] != self.controller_sysid:
            return self.reject("sysid")
        if msg.flags & ~LOCKSTEP_FLAG:
            return self.reject("flags")                 # a bit HIL_ACTUATOR_CONTROLS_FLAGS does not define
        controls = tuple(msg.controls[:self.vehicle.n_thrusters])
        if not all(map(math.isfinite, controls)):
            return self.reject("nonfinite")
        if max(map(abs, controls)) > 1.0:
            return self.reject("range")
        lockstep = self.mode == "lockstep"
        if lockstep and not msg.flags & LOCKSTEP_FLAG:
            return self.reject("not_lockstep")
        if self.session is None:
            if lockstep and msg.time_usec != 0:
                self.tell(addr, f"no session; arm first (vehicle at t = {self.t:.3f} s)", now)
                return self.reject("no_session")
            self._start_session(peer, now)
        elif self.session.peer != peer:
            self.tell(addr, self.busy_text(), now)
            return self.reject("not_session_peer")
        self._make_controller(addr)
        u = thrust_from_controls(controls, self.scale)
        if not lockstep:
            self.command_u = u                         # real time: hold it
            self._last_command_wall = now
            return "applied"
        session = self.session
        if msg.time_usec == time_usec(self.t):
            self.command_u = u
            self.u = u if self.flight_mode == "EXTERNAL" else np.zeros_like(u)   # HOLD: zero thrust
            if not self._advance(self.u, now):
                return self.reject("diverged")
            session.last_time_usec, session.last_controls = msg.time_usec, controls
            self._odometry(addr)
            self._publish(now)                         # watchers, at vehicle-time rates
            return "applied"
        if msg.time_usec == session.last_time_usec:
            if controls != session.last_controls:
                return self.reject("conflict")        # another command for an applied time: never a repeat
            self._odometry(addr)                       # its reply was lost: send it again, do not re-apply
            return "repeated"
        return self.reject("time")

    # -- loops ------------------------------------------------------------------------------

    def serve(self, should_stop, max_wall_s=None):
        """Serve until ``should_stop()`` is true (checked at least every 0.05 s).

        Returns
        -------
        dict
            :meth:`summary`.
        """
        start = time.monotonic()
        next_physics = start + self.dt
        while not should_stop():
            now = time.monotonic()
            if max_wall_s is not None and now - start > max_wall_s:
                break
            self._heartbeat(now)
            timeout = 0.05 if self.mode == "lockstep" else max(0.0, min(next_physics - now, 0.05))
            ready, _, _ = select.select([self.sock], [], [], timeout)
            if not ready:
                self._expire(time.monotonic())     # (every datagram handled expires them itself)
            else:
                try:
                    data, addr = self.sock.recvfrom(65536)
                except OSError:
                    continue
                try:
                    self.handle(data, addr)
                except Exception as exc:  # noqa: BLE001 - a bug in one message's handling must not stop the vehicle
                    self.reject("internal_error")
                    self.log(f"internal error on a datagram from {addr[0]}:{addr[1]} (dropped): {exc!r}")
            now = time.monotonic()
            if self.mode == "realtime":
                while now >= next_physics:
                    self._apply_thrust_now(now)
                    self._advance(self.u, now)
                    next_physics += self.dt
                    if now - next_physics > 1.0:             # stalled for a second: do not sprint
                        next_physics = now
            self._publish(now)
        return self.summary()

    def summary(self):
        """What the endpoint received, applied and rejected, and its sessions."""
        return {**self.stats, "rejected_by_reason": dict(self.rejected), "vehicle_time_s": self.t,
                "physics_steps": self.physics_steps, "published": self.sent.get("ODOMETRY", 0),
                "sent_by_message": dict(self.sent), "peers": len(self.peers),
                "sessions_started": self.sessions["started"], "sessions_ended": dict(self.sessions["ended"]),
                "resets": self.sessions["resets"], "session_active": self.armed, "flight_mode": self.flight_mode}

    def close(self):
        self.sock.close()


def _version():
    try:
        return metadata.version("auvtrack")
    except metadata.PackageNotFoundError:
        return "0.0.0"
