"""The simulated vehicle endpoint: ``thrusters + plant`` (and the disturbance) behind MAVLink 2
over UDP.

Every datagram passes :class:`~auvtrack.links.frames.FrameCheck` first (MAVLink 2 framing and,
with a key, sound signing); whatever fails is dropped and counted by reason, and draws no
byte, to anyone. Peers are learnt from valid frames only (:class:`~auvtrack.hil.peers.PeerTable`)
and get a HEARTBEAT (MAV_TYPE_SUBMARINE, its mode, armed or not) at 1 Hz of wall time.

Bounded output. A peer is sent at most :data:`~auvtrack.hil.peers.AMPLIFICATION` (512) bytes
per byte of valid frames it has sent, replies, streams and announcements together (``--out``
peers, named by the operator, excepted); a stream runs at most
:data:`~auvtrack.hil.telemetry.MAX_RATE_HZ` (50 Hz) however it is asked for. Telemetry is paced
by the vehicle's clock: a publish pass runs when the vehicle's time has advanced (a lockstep
step, a real-time physics step) or, while it stands still, every 1/100 s of wall time, never
because a datagram came.

The parts, each with one job, which the others use through their methods
(``docs/architecture.md`` draws them): the simulated vehicle
(:class:`~auvtrack.hil.simulated_vehicle.SimulatedVehicle`: state, physics step, navigation,
battery, divergence and reset); sessions and arming
(:class:`~auvtrack.hil.sessions.SessionKeeper`: who may command, the start settings, the
peer's silence and the ground-station failsafe); the commander
(:class:`~auvtrack.hil.commander.Commander`: the flight mode and its failsafe, the thrust each
mode applies, one rule for input freshness); the missions
(:class:`~auvtrack.hil.mission_store.MissionStore`); the outbox
(:class:`~auvtrack.hil.outbox.Outbox`: sends, acks, STATUSTEXT chunks, the per-peer budget);
and this class, the server: the socket loop, the receive path, publishing and heartbeats, with
the link's commands (:mod:`auvtrack.hil.lockstep`) and the ground station's
(:mod:`auvtrack.hil.ground`, :mod:`auvtrack.hil.mission_service`) as handlers beside it. A
datagram goes one way: the frame check, the peer table, the session's clock, one handler, a part's
method; the physics step reads the commander's thrust and steps the vehicle.

Real time: the plant runs on the wall clock, publishing ODOMETRY to the session peer at
``publish_hz``; a session starts by arming only. Lockstep: one ``dt`` per command
(:mod:`auvtrack.hil.lockstep`).

Ground stations (:mod:`auvtrack.hil.ground`): flight modes (:mod:`auvtrack.hil.modes`),
commands with COMMAND_ACK, parameters, per-peer telemetry streams
(:mod:`auvtrack.hil.telemetry`), MANUAL_CONTROL, PING and TIMESYNC. ``out`` peers (``serve
--out``) are sent telemetry without speaking first.

The vehicle never dies: its attitude is a unit quaternion (:mod:`auvtrack.plant.quaternion`),
so any finite, in-range command can be simulated for ever; a state that still diverges
(non-finite or beyond :data:`STATE_LIMIT`) is reported, the session ended and the vehicle
reset to ``eta0`` at t = 0; an ``eta0`` or ``nu0`` beyond :data:`START_LIMIT` is refused at
start-up, naming the component. Every telemetry field is saturated to its type's range
(:func:`~auvtrack.hil.telemetry.saturate`), and each datagram, physics step and publish pass
is guarded: an error in one is counted and logged, and the vehicle goes on.
"""

import math
import select
import socket
import time

import numpy as np

from ..core.angles import wrap_angle
from ..links.frames import FrameCheck, enable_signing
from ..links.messages import (
    CONTROLLER_SYSID,
    VEHICLE_SYSID,
    mavlink,
    new_mavlink,
    thrust_scale,
)
from ..plant.disturbances import DISTURBANCES, paper_disturbance
from . import ardusub, ground, lockstep, mission_service
from .commander import Commander
from .firmware import NOT_ARDUSUB, Firmware
from .flat_earth import DEFAULT_ORIGIN
from .mission_store import MissionStore
from .modes import AUTOPILOT_MODES, MODE_NUMBERINGS, PilotMap
from .navigation import NAVIGATIONS
from .outbox import Outbox
from .parameters import ParameterTable
from .peers import PeerTable
from .servable import check_servable, package_version, positive_finite
from .sessions import GCS_FAILSAFE_DISARM, GCS_FAILSAFE_HOLD, GCS_FAILSAFE_WARN, SessionKeeper
from .simulated_vehicle import START_LIMIT, STATE_LIMIT, SimulatedVehicle
from .telemetry import DEFAULT_RATES_HZ, MAX_RATE_HZ, SUPPORTED, Streams, build

__all__ = ["VehicleEndpoint", "DISTURBANCES", "STATE_LIMIT", "START_LIMIT", "MODES", "GCS_FAILSAFE_WARN",
           "GCS_FAILSAFE_DISARM", "GCS_FAILSAFE_HOLD"]

#: The endpoint's modes.
MODES = ("lockstep", "realtime")
_NAN_COV = [float("nan")] + [0.0] * 20
_PUBLISH_TICK = 0.5 / MAX_RATE_HZ    # s between two publish passes while the vehicle's time stands still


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
        Real time: a failsafe after this long without a valid command, setpoint or, in MANUAL,
        pilot input (s): zero thrust, or with setpoints station keeping; in ALT_HOLD the pilot's
        axes go to zero and the depth stays held.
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
    autopilot : Autopilot, optional
        The onboard autopilot (:class:`~auvtrack.hil.autopilot.Autopilot`), which flies AUTO,
        HOLD, RTL, ALT_HOLD and setpoints on the vehicle's navigation (``mode="realtime"``
        only); None: no autopilot (AUTO, RTL, ALT_HOLD and setpoints are refused, HOLD is zero
        thrust).
    navigation : {"truth", "ins"}, optional
        What the autopilot flies on and the vehicle reports as its pose (ATTITUDE,
        LOCAL_POSITION_NED, GLOBAL_POSITION_INT, ...): the simulated state, or its inertial
        navigation on its simulated sensors (:mod:`auvtrack.hil.navigation`). ODOMETRY, the
        link's plant output, is the truth either way.
    navigation_seed : int, optional
        The sensors' and the IMU's noise with ``"ins"``.
    seabed : float, optional
        Depth (m) of the flat seabed that the downward altimeter (DISTANCE_SENSOR) sees.
    mode_numbers : {"px4", "ardusub"}, optional
        How a DO_SET_MODE main mode that PX4 and ArduSub read differently (3, 4 without a sub
        mode) is read (:data:`~auvtrack.hil.modes.MODE_NUMBERINGS`): as PX4's (refused, said
        why) or as ArduSub's (AUTO, EXTERNAL), for MAVProxy.
    firmware : {"px4", "ardusub"}, optional
        What the vehicle presents itself as (:mod:`auvtrack.hil.firmware`): today's endpoint,
        or ArduSub (its HEARTBEAT, modes, parameters, RC pilot input; only its messages).

    Raises
    ------
    ValueError
        For an argument out of range, or a vehicle the endpoint cannot serve
        (:func:`~auvtrack.hil.servable.check_servable`).
    """

    def __init__(self, vehicle, dt, eta0=(0.0,) * 6, nu0=(0.0,) * 6, mode="lockstep", bind=("127.0.0.1", 0),
                 disturbance=paper_disturbance, substeps=1, signing_key=None, controller_sysid=CONTROLLER_SYSID,
                 publish_hz=None, command_timeout=0.5, session_timeout=5.0, log=None, out=(),
                 origin=DEFAULT_ORIGIN, surface=True, autopilot=None, navigation="truth", navigation_seed=0,
                 seabed=100.0, mode_numbers="px4", firmware="px4"):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES} (got {mode!r})")
        self.dt = positive_finite("dt", dt)
        self.publish_hz = positive_finite("publish_hz", 1.0 / self.dt if publish_hz is None else publish_hz)
        command_timeout = positive_finite("command_timeout", command_timeout)
        session_timeout = positive_finite("session_timeout", session_timeout)
        self.substeps = int(substeps)
        if self.substeps < 1:
            raise ValueError(f"substeps must be >= 1 (got {substeps!r})")
        check_servable(vehicle, self.dt, self.substeps)
        self.firmware = Firmware(firmware, vehicle, self.dt, mode)
        self.vehicle, self.mode = vehicle, mode
        if navigation not in NAVIGATIONS:
            raise ValueError(f"navigation must be one of {NAVIGATIONS} (got {navigation!r})")
        x12 = np.concatenate((np.asarray(eta0, float), np.asarray(nu0, float)))
        self.body = SimulatedVehicle(vehicle, self.dt, x12, self.substeps, disturbance, surface, navigation,
                                     navigation_seed)
        self.origin = tuple(float(v) for v in origin)
        self.seabed = positive_finite("seabed", seabed)
        if mode_numbers not in MODE_NUMBERINGS:
            raise ValueError(f"mode_numbers must be one of {MODE_NUMBERINGS} (got {mode_numbers!r})")
        self.mode_numbers = mode_numbers
        self.controller_sysid = controller_sysid
        self.scale = thrust_scale(vehicle)
        self.pilot = PilotMap(vehicle)
        if autopilot is not None and (autopilot.vehicle is not vehicle or autopilot.dt != self.dt):
            raise ValueError("autopilot: build it for the endpoint's vehicle and dt (Autopilot(vehicle, dt, ...))")
        if autopilot is not None and mode != "realtime":
            raise ValueError("the onboard autopilot flies on the vehicle's own clock: serve it with --mode realtime "
                             "(lockstep steps only on a link's commands)")
        self.autopilot = autopilot
        self.navigation = navigation
        self.missions = MissionStore(self.body.x0[:3], lambda: self.commander.mission_changed(),
                                     lambda text: self.log(text))
        self.version = package_version()
        self.log = log or (lambda text: None)
        self.mav = new_mavlink(VEHICLE_SYSID, mavlink.MAV_COMP_ID_AUTOPILOT1)
        if signing_key is not None:
            enable_signing(self.mav, signing_key)
        self.gate = FrameCheck(signing_key)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind)
        self.port = self.sock.getsockname()[1]
        self.default_rates_hz = {k: v for k, v in {**DEFAULT_RATES_HZ, **self.firmware.rates_hz}.items() if v > 0}
        self.peers = PeerTable(lambda addr: Streams(self.default_rates_hz), timeout=max(10.0, 2 * session_timeout),
                               pinned=[(h, int(p)) for h, p in out])
        self.outbox = Outbox(self.mav, self.sock, self.peers, lambda name: build(name, self, self.mav), self.log)
        self.errors = self.outbox.errors                # where -> internal errors caught (the vehicle went on)
        self.commander = Commander(self.body, autopilot, self.missions, self.outbox, vehicle.n_thrusters,
                                   mode == "realtime", command_timeout, lambda: self.origin, self.firmware.rc,
                                   self.firmware.start_mode)
        self.keeper = SessionKeeper(self.commander, self.missions, self.outbox, self.body, session_timeout,
                                    lambda: autopilot is not None and self.commander.mode in AUTOPILOT_MODES,
                                    self._session_starts)
        self.sessions = self.keeper.counts              # sessions started, ended (by why), resets
        self.keeper.gcs_failsafe = self.firmware.gcs_failsafe or self.keeper.gcs_failsafe
        self.keeper.hold_mode = self.firmware.gcs_hold_mode
        self.params = ParameterTable(ground.parameters(self) + self.firmware.parameters())
        self.keeper.keep_start_values(self.params)
        #: every datagram received, and what became of it (:meth:`handle`'s answers)
        self.stats = dict.fromkeys(("received", "applied", "repeated", "rejected", "hello", "armed", "disarmed",
                                    "acked", "answered", "piloted", "setpoint"), 0)
        self.rejected = {}
        self._published = (None, -math.inf)             # (vehicle step, wall time) of the last publish pass
        self._last_heartbeat = -math.inf
        self._warm()

    def _warm(self):
        """Compile (or load) what a physics step and a publish pass run, before the endpoint
        serves: a lockstep link gives up on a first reply that waits seconds for numba, and a
        real-time vehicle must not stall at its first step. The state, the counters and the
        navigation's states are put back as they were.
        """
        kept = self.body.snapshot()
        self.body.advance(self.commander.u, False)
        for name in SUPPORTED:
            build(name, self, self.mav)
        self.body.restore(kept)

    # -- state ------------------------------------------------------------------------------

    @property
    def t(self):
        """Vehicle time (s)."""
        return self.body.t

    @property
    def armed(self):
        """Whether a session runs (thrust is applied only then)."""
        return self.keeper.armed

    @property
    def eta_nu(self):
        """The vehicle's true ``[eta, nu]`` (12,), its yaw unwrapped as the quaternion plant block's."""
        return self.body.eta_nu

    @property
    def flight_mode(self):
        """The flight mode (:class:`~auvtrack.hil.commander.Commander`'s)."""
        return self.commander.mode

    @property
    def failsafe(self):
        """Why the thrust was cut (or station kept), while it is; None otherwise."""
        return self.commander.failsafe

    def advance(self, u, now):
        """One ``dt`` under thrust ``u`` (N); False if the state diverged (then the session is
        ended, the vehicle reset and every peer told).
        """
        if self.body.advance(u, self.armed):
            return True
        self._diverged(now)
        return False

    def _reset(self):
        self.body.reset()
        self.commander.reset()

    def _diverged(self, now):
        text = f"diverged at t = {self.t:.3f} s; vehicle reset to t = 0"
        self.keeper.counts["resets"] += 1
        self.log(text)
        self.keeper.end("diverged", now)
        self._reset()
        for peer in self.peers:
            self.outbox.statustext(peer, text, mavlink.MAV_SEVERITY_CRITICAL)

    def set_flight_mode(self, mode, peer=None):
        """Switch to ``mode`` (a key of :data:`~auvtrack.hil.modes.FLIGHT_MODES`), as ``peer``
        asked (None: the endpoint itself), and say so.
        """
        if peer is not None:
            self.keeper.setting_set("MODE", peer)
        self.commander.set_mode(mode)

    # -- sessions ---------------------------------------------------------------------------

    def start_session(self, peer, now):
        """Start ``peer``'s session at wall time ``now`` (in lockstep, from ``eta0`` at t = 0)."""
        self.keeper.start(peer, now)

    def _session_starts(self, peer):
        # what the endpoint does first when a session starts
        if self.mode == "lockstep" and self.body.k != 0:
            self._reset()
        if self.missions.upload is not None and self.missions.upload.peer != peer:
            mission_service.cancel_upload(self, "another station armed the vehicle", mavlink.MAV_MISSION_DENIED)

    def _expire(self, now):
        mission_service.tick(self, now)
        self.keeper.expire(now)
        self.peers.expire(now, keep=self.keeper.address())

    # -- sending ----------------------------------------------------------------------------

    def odometry(self, addr):
        """Send ``addr`` the ODOMETRY of the vehicle's state now (the link's plant output)."""
        self.outbox.send_named("ODOMETRY", addr)

    def _heartbeat(self, now):
        if now - self._last_heartbeat < 1.0:
            return
        self._last_heartbeat = now
        status = (mavlink.MAV_STATE_CRITICAL if self.failsafe or self.keeper.gcs_lost
                  else mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY)
        hb = self.mav.heartbeat_encode(*self.firmware.heartbeat(self.flight_mode, self.armed), status)
        for p in self.peers:
            self.outbox.send(hb, p)

    def _publish(self, now):
        """Every peer's due telemetry streams: once per step of the vehicle's time or, while it
        stands still, once per ``1 / (2 MAX_RATE_HZ)`` s (0.01 s) of wall time.
        """
        if self.body.k == self._published[0] and now - self._published[1] < _PUBLISH_TICK:
            return
        self._published = (self.body.k, now)
        t = self.t
        for addr, streams in list(self.peers.data.items()):
            for name in streams.due(t, now):
                self.outbox.send_named(name, addr)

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
        if not self.peers.heard(addr, now, len(data), keep=self.keeper.address()):
            return self.reject("peers_full")       # every place held by a peer that speaks
        peer = (addr, msg.get_srcSystem(), msg.get_srcComponent())
        self.keeper.heard(peer, now)
        kind = msg.get_type()
        if not self.firmware.accepts(kind):
            return self.reject(NOT_ARDUSUB)       # (an ArduSub vehicle takes none of auvtrack's own)
        if kind == "HEARTBEAT":
            if self.firmware.hello:
                self.outbox.send_named(self.firmware.hello, addr)      # a hello: here is the current state
            return "hello"
        if kind == "HIL_ACTUATOR_CONTROLS":
            return lockstep.actuator_controls(self, msg, peer, now)
        handler = (ardusub.HANDLERS if self.firmware.rc else {}).get(kind) or ground.HANDLERS.get(kind)
        if handler is None:
            return self.reject("type")
        return handler(self, msg, peer, now)

    # -- loops ------------------------------------------------------------------------------

    def serve(self, should_stop, max_wall_s=None):
        """Serve until ``should_stop()`` is true (checked at least every 0.05 s).

        Each datagram, each physics step and each publish pass is guarded: an internal error
        in one is counted (``errors`` in the summary; a datagram's as ``internal_error`` too)
        and logged, and the vehicle goes on.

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
            self._guarded("heartbeat", self._heartbeat, now)
            timeout = 0.05 if self.mode == "lockstep" else max(0.0, min(next_physics - now, 0.05))
            timeout = max(0.0, min(timeout, self._published[1] + _PUBLISH_TICK - now))
            ready, _, _ = select.select([self.sock], [], [], timeout)
            if not ready:
                self._guarded("expiry", self._expire, time.monotonic())     # (a datagram handled expires them)
            else:
                try:
                    data, addr = self.sock.recvfrom(65536)
                except OSError:
                    continue
                received = self.stats["received"]
                try:
                    self.handle(data, addr)
                except Exception as exc:  # noqa: BLE001 - a bug in one message's handling must not stop the vehicle
                    if self.stats["received"] == received:      # (not counted yet: counted once, as refused)
                        self.reject("internal_error")
                        self.stats["received"] += 1
                    self.outbox.caught("a datagram's handling", exc)
            now = time.monotonic()
            if self.mode == "realtime":
                while now >= next_physics:
                    self._guarded("a physics step", self.physics_step, now)
                    next_physics += self.dt
                    if now - next_physics > 1.0:             # stalled for a second: do not sprint
                        next_physics = now
            self._guarded("a publish pass", self._publish, now)
        return self.summary()

    def physics_step(self, now):
        """One step of the real-time loop at wall time ``now`` (s): the thrust the mode gives
        (the autopilot's, the link's, the pilot's), the navigation's sample, ``dt`` of physics.
        :meth:`serve` calls it on the wall clock; a test or a benchmark may call it as fast as it goes.
        """
        self.advance(self.commander.thrust(now, self.armed), now)

    def _guarded(self, where, function, *args):
        try:
            function(*args)
        except Exception as exc:  # noqa: BLE001 - see serve()
            self.outbox.caught(where, exc)

    def summary(self):
        """What the endpoint received, applied and rejected, and its sessions; ``eta`` the final
        pose, its angles wrapped to (-pi, pi] (rad).
        """
        return {**self.stats, "rejected_by_reason": dict(self.rejected), "vehicle_time_s": self.t,
                "physics_steps": self.body.physics_steps, "published": self.outbox.sent.get("ODOMETRY", 0),
                "sent_by_message": dict(self.outbox.sent), "throttled": self.outbox.throttled,
                "errors": dict(self.errors),
                "peers": len(self.peers),
                "sessions_started": self.sessions["started"], "sessions_ended": dict(self.sessions["ended"]),
                "resets": self.sessions["resets"], "session_active": self.armed, "flight_mode": self.flight_mode,
                "mission_items": len(self.missions), "mission_reached": [list(r) for r in self.missions.reached],
                "navigation": self.navigation,
                "eta": [float(v) for v in self.eta_nu[:3]] + [float(v) for v in wrap_angle(self.eta_nu[3:6])]}

    def close(self):
        """Close the endpoint's UDP socket."""
        self.sock.close()

