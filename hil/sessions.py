"""Sessions and arming: who commands the vehicle, from what state, and for how long.

The vehicle is commanded by one peer at a time, its *session peer* (address, system id and
component id); the endpoint's module docstring states the rules. :class:`SessionKeeper` holds
them: arming and disarming (:meth:`~SessionKeeper.arm`, :meth:`~SessionKeeper.disarm`), the
start of a session from a known state (:meth:`~SessionKeeper.start`: the start settings, the
launch point, the commander armed), its end (:meth:`~SessionKeeper.end`), the silence of its
peer (:meth:`~SessionKeeper.expire`: the ground-station failsafe ``FS_GCS_ENABLE`` in a mode the
autopilot flies, the end of the session otherwise), and who set which setting
(:meth:`~SessionKeeper.setting_set`).

Sessions. The vehicle is commanded by one peer at a time, its *session peer* (address,
system id and component id). A session starts when a peer arms the vehicle (COMMAND_LONG
``MAV_CMD_COMPONENT_ARM_DISARM``, param1 = 1) or, in lockstep, sends a command at
``time_usec = 0``, while no other session runs; in lockstep it starts the vehicle again from
``eta0`` at t = 0. It ends when its peer disarms, when it has been silent for
``session_timeout`` s, or when the vehicle's state diverges. Commands and arming from anyone
else are refused (``not_session_peer``) with a STATUSTEXT the client can show ("busy with
another session at t = 12.300 s"), at most one per second per address.

A session starts from a known state (:meth:`SessionKeeper.start_settings`): mode EXTERNAL
and the start-up value of every writable parameter (``CMD_TIMEOUT``, ``SESSION_TIMEOUT``,
``DIST_*``, ``SR_*``, ``ORIGIN_*``) but those its own peer set; no pilot input, no held
command, no failsafe. While the vehicle is free, anyone may set the mode and the parameters
that do not touch the physics (``CMD_TIMEOUT``, ``SESSION_TIMEOUT``, ``SR_*``, ``ORIGIN_*``),
and ask for streams of its own; what it sets lasts until a session of another peer starts.
The disturbance (``DIST_*``) and pilot input are the session peer's alone, and
``SESSION_TIMEOUT`` is never longer than ``session_timeout``: nobody but the session's peer
changes the physics, and nobody holds the vehicle longer than the operator allowed.

Every session starts from a known state, the mission's included: the stored mission is flown
from its first item (a finished mission can be flown again; an item set current before arming
does not carry into the session), and arming tells every station the mission it will fly: its
items, its uploader and its MAVLink checksum (:func:`~auvtrack.hil.planning.mission_checksum`),
and ``MISSION_CURRENT`` at item 0.

Planning is a session too (:mod:`auvtrack.hil.planning`): while the vehicle is free, the station
that holds the plan (:attr:`SessionKeeper.plan`) alone uploads, clears, sets the current item
and sets ``ORIGIN_*`` (:meth:`SessionKeeper.plan_refusal`); arming or disarming ends the hold.

A session peer silent for ``session_timeout`` in a mode the onboard autopilot flies (AUTO, RTL,
HOLD, ALT_HOLD) is the ground-station failsafe instead (``FS_GCS_ENABLE``: 1 warn and fly on, 2
disarm, 3 hold station in HOLD, the default); the session is kept for the peer's return, whose
next frame clears it. Under ``--firmware ardusub`` the numbers mean what ArduSub's do
(``ArduSub/Parameters.cpp``, ``Sub::failsafe_gcs_check`` in ``ArduSub/failsafe.cpp``): 0 no action,
1 warn only, 2 disarm (the default), 3 depth hold (ALT_HOLD; disarm if it cannot be entered);
ArduSub's 4, surface, is refused, the vehicle having no SURFACE mode. In a mode the autopilot does
not fly, a silent peer's session ends whatever the value (the endpoint's own rule).
"""

from dataclasses import dataclass

from ..links.messages import mavlink
from .planning import PlanHold, mission_summary

__all__ = ["Session", "SessionKeeper", "GCS_FAILSAFE_OFF", "GCS_FAILSAFE_WARN", "GCS_FAILSAFE_DISARM",
           "GCS_FAILSAFE_HOLD"]

#: ``FS_GCS_ENABLE``'s actions (ArduSub's numbers): none, warn and fly on, disarm, hold (station
#: in HOLD; under ``--firmware ardusub`` depth in ALT_HOLD, :attr:`SessionKeeper.hold_mode`).
GCS_FAILSAFE_OFF, GCS_FAILSAFE_WARN, GCS_FAILSAFE_DISARM, GCS_FAILSAFE_HOLD = 0, 1, 2, 3


@dataclass
class Session:
    """The peer commanding the vehicle."""

    peer: tuple                      # ((host, port), system id, component id)
    started_wall: float              # time.monotonic() (s)
    last_wall: float                 # last frame from the peer (s)
    last_time_usec: int = -1         # lockstep: the last command applied ...
    last_controls: tuple = ()        # ... and its controls


class SessionKeeper:
    """The current session, if any, and the rules of starting and ending one.

    Parameters
    ----------
    commander : Commander
    missions : MissionStore
    outbox : Outbox
    body : SimulatedVehicle
    session_timeout : float
        End (or, in a mode the autopilot flies, the failsafe of) a session whose peer has been
        silent this long (s).
    flown_by_autopilot : callable
        ``flown_by_autopilot()``: whether the mode now is one the onboard autopilot flies.
    on_start : callable
        ``on_start(peer)``: what the endpoint does first when a session starts (the lockstep
        reset, an upload by another station given up).

    Attributes
    ----------
    session : Session or None
    session_timeout : float
    gcs_failsafe : int
        ``FS_GCS_ENABLE``.
    hold_mode : str
        The mode ``FS_GCS_ENABLE`` 3 enters: HOLD, or ALT_HOLD under ``--firmware ardusub``.
    gcs_lost : bool
        The ground-station failsafe acted, and the peer has not spoken since.
    plan : PlanHold
        Who holds the plan while the vehicle is free (:class:`~auvtrack.hil.planning.PlanHold`).
    counts : dict
        ``started``, ``ended`` (by why) and ``resets``.
    """

    def __init__(self, commander, missions, outbox, body, session_timeout, flown_by_autopilot, on_start):
        self.commander, self.missions, self.outbox, self.body = commander, missions, outbox, body
        self.session_timeout = session_timeout
        self._flown_by_autopilot, self._on_start = flown_by_autopilot, on_start
        self.session, self.gcs_failsafe, self.gcs_lost = None, GCS_FAILSAFE_HOLD, False
        self.hold_mode = "HOLD"          # FS_GCS_ENABLE 3's mode: ALT_HOLD under --firmware ardusub
        self.counts = {"started": 0, "ended": {}, "resets": 0}
        self._params, self._start_values = None, {}
        self._set_by = {}                # setting name ("MODE" or a parameter's) -> the peer that set it
        self.plan = PlanHold(lambda: self.session_timeout)

    def keep_start_values(self, params):
        """The writable parameters of ``params`` (a ParameterTable) now are their start-up values."""
        self._params = params
        self._start_values = {p.name: p.get() for p in params.writable()}

    @property
    def armed(self):
        """Whether a session runs."""
        return self.session is not None

    def address(self):
        """The session peer's ``(host, port)``, or None."""
        return None if self.session is None else self.session.peer[0]

    def is_peer(self, peer):
        """Whether ``peer`` (``((host, port), system id, component id)``) holds the current session."""
        return self.session is not None and self.session.peer == peer

    def busy_text(self):
        """What a peer that is not the session's is told."""
        return f"busy with another session at t = {self.body.t:.3f} s"

    def setting_set(self, name, peer):
        """``peer`` set ``name`` (``"MODE"`` or a parameter's): it keeps it into its own sessions."""
        self._set_by[name] = peer

    def heard(self, peer, now):
        """A valid frame from ``peer`` at wall time ``now``: the session's clock, and the end of a
        ground-station failsafe; the plan holder's silence.
        """
        self.plan.heard(peer, now)
        if not self.is_peer(peer):
            return
        self.session.last_wall = now
        if self.gcs_lost:
            self.gcs_lost = False
            self.outbox.announce("ground station back; failsafe cleared", mavlink.MAV_SEVERITY_NOTICE)

    def plan_refusal(self, peer, now):
        """Why ``peer`` may not change the mission or the origin at wall time ``now`` (another
        peer's session runs, or another station holds the plan), or None.
        """
        if self.session is not None:
            return None if self.is_peer(peer) else self.busy_text()
        return self.plan.refusal(peer, now)

    def planned(self, peer, now):
        """``peer`` stored a mission or set the current item at ``now``: while the vehicle is free,
        it holds the plan.
        """
        if self.session is None:
            self.plan.take(peer, now)

    def arm(self, peer, now):
        """Arm for ``peer`` (start its session); returns None or the refusal to tell."""
        if self.session is None:
            self.start(peer, now)
        elif not self.is_peer(peer):
            return self.busy_text()
        return None

    def disarm(self, peer, now):
        """Disarm for ``peer`` (end its session); returns None or the refusal to tell."""
        if self.session is not None and not self.is_peer(peer):
            return self.busy_text()
        self.end("disarmed by its peer", now)
        return None

    def start_settings(self, peer):
        """Put the vehicle in the state a session of ``peer`` starts from: the start mode
        (EXTERNAL; MANUAL under ``--firmware ardusub``) and the
        start-up value of every writable parameter, except those ``peer`` itself set; no pilot
        input, no held command, no failsafe.
        """
        for p in self._params.writable():
            if self._set_by.get(p.name) != peer and p.get() != self._start_values[p.name]:
                p.set(self._start_values[p.name])
                self.outbox.log(f"parameter {p.name} = {self._start_values[p.name]:g} (its start-up value)")
        if self._set_by.get("MODE") != peer:
            self.commander.set_mode(self.commander.start_mode)
        self._set_by = {k: v for k, v in self._set_by.items() if v == peer}
        self.commander.forget_inputs()

    def start(self, peer, now):
        """Start ``peer``'s session at wall time ``now``."""
        self._on_start(peer)
        self.start_settings(peer)
        self.session = Session(peer, now, now)
        self.missions.rewind()                                       # a known state, the mission's too
        self.plan.release()                                          # the session holds the mission now
        self.missions.set_launch(self.body.navigation_state[:3])     # home: where the vehicle believes it is
        self.commander.arm(now)
        self.counts["started"] += 1
        self.outbox.announce(f"session {self.counts['started']} started, t = {self.body.t:.3f} s",
                             mavlink.MAV_SEVERITY_INFO,
                             f" by {peer[0][0]}:{peer[0][1]} (system {peer[1]}, component {peer[2]})")
        self.outbox.announce(mission_summary(self.missions.mission.items, self.missions.uploader),
                             mavlink.MAV_SEVERITY_INFO)
        for addr in self.outbox.peers:
            self.outbox.send_named("MISSION_CURRENT", addr)             # item 0

    def end(self, why, now):
        """End the session (if one runs), saying ``why``."""
        if self.session is None:
            return
        self.session, self.gcs_lost = None, False
        self.plan.release()
        self.missions.end_of_session()
        self.commander.disarm()
        self.counts["ended"][why] = self.counts["ended"].get(why, 0) + 1
        self.outbox.announce(f"session {self.counts['started']} ended ({why})", mavlink.MAV_SEVERITY_INFO,
                             f" at t = {self.body.t:.3f} s")

    def expire(self, now):
        """The session peer silent for ``session_timeout`` at wall time ``now``: in a mode the
        autopilot flies by itself, the ground-station failsafe (``FS_GCS_ENABLE``: none, warn and
        fly on, or hold in :attr:`hold_mode`), once, the session kept for the peer's return;
        otherwise (or with ``FS_GCS_ENABLE`` 2, or a hold mode that cannot be entered) the
        session ends, as a disarm.
        """
        if self.session is None or now - self.session.last_wall <= self.session_timeout:
            return
        if not self._flown_by_autopilot() or self.gcs_failsafe == GCS_FAILSAFE_DISARM:
            self.end(f"silent for {self.session_timeout:g} s", now)
            return
        if self.gcs_lost or self.gcs_failsafe == GCS_FAILSAFE_OFF:
            return
        hold = self.gcs_failsafe == GCS_FAILSAFE_HOLD
        if hold and (why := self.commander.refusal(self.hold_mode)) is not None:
            self.end(f"silent for {self.session_timeout:g} s; {self.hold_mode}: {why}", now)   # as ArduSub: disarm
            return
        self.gcs_lost = True
        action = ("flying on" if not hold else "holding station" if self.hold_mode == "HOLD"
                  else f"holding depth in {self.hold_mode}")
        self.outbox.announce(f"failsafe: ground station silent for {self.session_timeout:g} s; {action}",
                             mavlink.MAV_SEVERITY_WARNING)
        if hold:
            self.commander.set_mode(self.hold_mode)

