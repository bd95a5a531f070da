"""The commander: the flight mode and its failsafe as one state machine, and the thrust each
mode applies.

The modes and what drives the thrust in each are the table of the MAVLink guide
(:mod:`auvtrack.hil.modes` names them): EXTERNAL holds the session peer's last actuator command,
or tracks its last setpoint with the onboard autopilot, whichever came last; MANUAL holds the
pilot's wrench; HOLD, AUTO, RTL and ALT_HOLD are the autopilot's (HOLD without one is zero
thrust). Inputs arrive through :meth:`Commander.hold_command`, :meth:`~Commander.pilot` and
:meth:`~Commander.setpoint`; one place (:meth:`~Commander.thrust`, through its input-age rule)
decides whether the input is fresh: an input counts from the first one since arming or the mode
change, and one older than ``command_timeout`` is a failsafe (zero thrust; with setpoints
station keeping; in ALT_HOLD the pilot's axes go to zero and the depth stays held), announced
once and cleared by the next input. The session side (:class:`~auvtrack.hil.endpoint.VehicleEndpoint`)
decides who may command; the commander decides what is applied.

Lockstep: a ``HIL_ACTUATOR_CONTROLS`` with the lockstep flag and ``time_usec`` equal to the
vehicle's time is applied for exactly one ``dt`` and answered with the ODOMETRY of the new
time; the same command again (its reply was lost) gets that ODOMETRY again; a *different*
command for the time just applied is refused (``conflict``); any other time is refused.
Real time: the plant runs on the wall clock, publishing ODOMETRY to the session peer at
``publish_hz``; a session starts by arming only. While armed it holds the last valid command
(mode EXTERNAL) or the pilot's input (MANUAL), and drops to zero thrust (a failsafe) when none
has come for ``command_timeout`` s; the clock starts at the first input after arming or a mode
change (until then the thrust is zero, and no failsafe is declared), and the next command (or
input) clears a failsafe. Thrust is applied only while armed (under ``--firmware ardusub``
disarmed, only by a passthrough output, which ArduSub drives armed or not); in HOLD only by the onboard
autopilot. With the autopilot (real time only), AUTO, HOLD, RTL, ALT_HOLD and EXTERNAL's
setpoints are its (:mod:`auvtrack.hil.autopilot`): in ALT_HOLD a silent pilot leaves the depth
held, and a setpoint stream that stops keeps station (a failsafe) rather than cutting thrust. A
thruster command from the session peer in a mode other than EXTERNAL is refused (``mode``) with
a STATUSTEXT of severity ERROR, which the link raises.
"""

import math
import time

import numpy as np

from ..links.messages import mavlink
from .autopilot import return_to_launch, station, target
from .modes import AUTOPILOT_MODES
from .setpoints import SetpointError, setpoint_target

__all__ = ["Commander", "START_MODE", "NEEDS_AUTOPILOT", "THRUST_FROM"]

#: The mode every session starts in (unless its peer set another).
START_MODE = "EXTERNAL"
#: How a refusal that needs the onboard autopilot reads (``what``: what needs it).
NEEDS_AUTOPILOT = "{what} the onboard autopilot (auvtrack serve --mode realtime --autopilot CONTROLLER)"
#: What drives the thrusters in each mode, armed: the :class:`Commander` method that gives the
#: thrust and any failsafe (the mode table's "thrust from"; one strategy a mode).
THRUST_FROM = {"EXTERNAL": "_external_thrust", "MANUAL": "_manual_thrust", "HOLD": "_autopilot_mode_thrust",
               "AUTO": "_autopilot_mode_thrust", "RTL": "_autopilot_mode_thrust", "ALT_HOLD": "_autopilot_mode_thrust"}
_SETPOINT_FIELDS = ("coordinate_frame", "type_mask", "x", "y", "z", "vx", "vy", "vz", "yaw")


class Commander:
    """The flight mode, the inputs held, the failsafe, and the thrust they give.

    Parameters
    ----------
    body : SimulatedVehicle
        The vehicle (its navigation's state, its clock, its truth for the distances reached).
    autopilot : Autopilot or None
    missions : MissionStore
    outbox : Outbox
    n_thrusters : int
    realtime : bool
        False: lockstep (no MANUAL).
    command_timeout : float
        A failsafe after this long without the mode's input (s).
    origin : callable
        ``origin()`` -> the NED origin ``(lat, lon, alt)`` now.
    rc : RcInput, optional
        ArduSub's RC input (:mod:`auvtrack.hil.rc_input`): MANUAL's thrust is its channels
        mixed as ArduSub mixes them (in lockstep too, one step per override frame), each held
        until ``RC_OVERRIDE_TIME``; None: the pilot's ``MANUAL_CONTROL`` wrench.
    start_mode : str
        The mode every session starts in.

    Attributes
    ----------
    mode : str
        The flight mode.
    failsafe : str or None
        Why the thrust was cut (or station kept), while it is.
    setpoint : dict or None
        The session peer's last setpoint, as the autopilot's target.
    u : ndarray
        The thrust being applied (N).
    """

    def __init__(self, body, autopilot, missions, outbox, n_thrusters, realtime, command_timeout, origin, rc=None,
                 start_mode=START_MODE):
        self.body, self.autopilot, self.missions, self.outbox = body, autopilot, missions, outbox
        self.realtime, self.command_timeout, self._origin = realtime, command_timeout, origin
        self.rc, self.start_mode = rc, start_mode
        self.mode, self.failsafe, self.setpoint = start_mode, None, None
        self.u = np.zeros(n_thrusters)
        self._armed_wall = self._mode_wall = -math.inf
        self._retarget = False                          # the autopilot's target changes at the next step
        self.forget_inputs()

    # -- the mode ---------------------------------------------------------------------------

    def refusal(self, mode):
        """Why ``mode`` cannot be entered now (None: it can)."""
        if mode in ("AUTO", "RTL", "ALT_HOLD") and self.autopilot is None:
            return NEEDS_AUTOPILOT.format(what=f"{mode} needs")
        if mode == "AUTO" and not len(self.missions):
            return "AUTO needs a mission: upload one first"
        if mode == "MANUAL" and not self.realtime and self.rc is None:
            return "MANUAL needs a real-time vehicle (--mode realtime)"
        return None

    def set_mode(self, mode):
        """Switch to ``mode`` (a key of :data:`~auvtrack.hil.modes.FLIGHT_MODES`) and say so."""
        if mode == self.mode:
            return
        self.mode, self._mode_wall = mode, time.monotonic()
        self._retarget = True
        if self.autopilot is not None and mode not in AUTOPILOT_MODES:
            self.autopilot.disengage()
        if mode != "EXTERNAL":          # a setpoint streamed before the switch to EXTERNAL counts there
            self._forget_setpoint()
        self.outbox.announce(f"mode {mode}", mavlink.MAV_SEVERITY_INFO)

    def mission_changed(self):
        """What AUTO flies changed (a mission stored, another current item): retarget in AUTO."""
        if self.mode == "AUTO":
            self._retarget = True

    def arm(self, now):
        """A session starts at wall time ``now``: inputs count from now; the autopilot starts afresh."""
        self._armed_wall = now
        if self.autopilot is not None:
            self.autopilot.disengage()

    def disarm(self):
        """The session ended: zero thrust, the autopilot stopped, no failsafe."""
        self.u = np.zeros_like(self.u)
        if self.autopilot is not None:
            self.autopilot.disengage()
        self._set_failsafe(None)

    def forget_inputs(self):
        """No pilot input, no held command, no setpoint, no failsafe (the start of a session)."""
        self.command_u, self.pilot_u = np.zeros_like(self.u), np.zeros_like(self.u)
        self.pilot_wrench = np.zeros(6)
        self._last_command_wall = self._last_pilot_wall = None
        if self.rc is not None:
            self.rc.release()
        self._forget_setpoint()
        self._set_failsafe(None)

    def reset(self):
        """The vehicle was reset: no thrust, no held command."""
        self.u = np.zeros_like(self.u)
        self.command_u = np.zeros_like(self.u)
        self._last_command_wall = None

    # -- inputs -----------------------------------------------------------------------------

    def hold_command(self, u, now):
        """Real time: hold the link's thrust command ``u`` (N), received at wall time ``now``."""
        self.command_u, self._last_command_wall = u, now

    def apply_command(self, u):
        """Lockstep: apply ``u`` (N) for the step about to be taken."""
        self.command_u = self.u = u

    def pilot(self, wrench, thrust, now):
        """Hold the pilot's body ``wrench`` (N, N m) and its allocation ``thrust`` (N)."""
        self.pilot_wrench, self.pilot_u, self._last_pilot_wall = np.asarray(wrench, float), thrust, now

    def setpoint_message(self, msg, now):
        """Take a ``SET_POSITION_TARGET_LOCAL_NED``: its target for EXTERNAL; a repeat only
        refreshes the stream's clock. Returns None, or why it is refused (the target kept).
        """
        key = tuple(None if math.isnan(v) else v for v in (float(getattr(msg, f)) for f in _SETPOINT_FIELDS))
        if key != self._setpoint_key or self._setpoint_lost:             # (NaN: a field left out)
            try:
                made = setpoint_target(msg, self.body.navigation_state[:6], self.setpoint,
                                       self.autopilot.settings["radius"])
            except SetpointError as exc:
                return str(exc)
            self.setpoint, self._setpoint_key, self._setpoint_lost = made, key, False
            if self.mode == "EXTERNAL":
                self._retarget = True
        self._last_setpoint_wall = now
        return None

    def _forget_setpoint(self):
        self.setpoint = self._setpoint_key = self._last_setpoint_wall = None
        self._setpoint_lost = False

    # -- the thrust -------------------------------------------------------------------------

    def thrust(self, now, armed):
        """Real time: the thrust the mode gives at wall time ``now`` (kept in ``u``); a stale
        input is a failsafe. The thrust is applied before the failsafe is announced, so that a
        station that reads "zero thrust" finds it so. Each mode's rule is one method
        (:data:`THRUST_FROM`, the mode table's "thrust from" column).
        """
        if armed:
            self.u, failsafe = getattr(self, THRUST_FROM[self.mode])(now)
        elif self.rc is not None:       # ArduSub: a passthrough output carries its channel disarmed too
            self.u, failsafe = self.rc.thrust(now, False), None
        else:
            self.u, failsafe = np.zeros_like(self.u), None
        self._set_failsafe(failsafe)
        return self.u

    def _external_thrust(self, now):
        """EXTERNAL: the session peer's setpoint tracked by the autopilot, or its held actuator
        command, whichever came last. Returns ``(u, failsafe)``.
        """
        if self._setpoints_lead():
            age = self._input_age(self._last_setpoint_wall, now, since_mode=False)
            failsafe = None
            if age is None or age > self.command_timeout:
                failsafe = f"failsafe: no setpoint for {self.command_timeout:g} s; keeping station"
                if not self._setpoint_lost:
                    self._setpoint_lost, self._retarget = True, True
            return self._autopilot_thrust(), failsafe
        if self.autopilot is not None and self.autopilot.engaged:
            self.autopilot.disengage()          # the commands took over from the setpoints
        return self._held_input(self._last_command_wall, self.command_u, "command", now)

    def _manual_thrust(self, now):
        """MANUAL: the pilot's wrench, allocated (or ArduSub's RC input mixed, held until its
        timeout: no failsafe). Returns ``(u, failsafe)``.
        """
        if self.rc is not None:
            return self.rc.thrust(now, True), None
        return self._held_input(self._last_pilot_wall, self.pilot_u, "pilot input", now)

    def _autopilot_mode_thrust(self, now):
        """HOLD, AUTO, RTL, ALT_HOLD: the onboard autopilot's thrust (in ALT_HOLD with the pilot's
        surge, sway and yaw, zero once stale: the depth stays held); HOLD without an autopilot
        (the only one of them entered without it): zero. Returns ``(u, failsafe)``.
        """
        if self.autopilot is None:
            return np.zeros_like(self.u), None
        pilot = None
        if self.mode == "ALT_HOLD":
            age = self._input_age(self._last_pilot_wall, now)
            pilot = self.pilot_wrench if age is not None and age <= self.command_timeout else np.zeros(6)
        return self._autopilot_thrust(pilot), None

    def _held_input(self, last, source, what, now):
        """An input held until it is stale: ``source`` while its last arrival ``last`` is within
        ``command_timeout``; zero (no failsafe) before the first one since arming or the mode
        change, zero and a failsafe after it went stale. Returns ``(u, failsafe)``.
        """
        age = self._input_age(last, now)
        if age is None:
            return np.zeros_like(self.u), None
        if age <= self.command_timeout:
            return source, None
        return np.zeros_like(self.u), f"failsafe: no {what} for {self.command_timeout:g} s; zero thrust"

    def _input_age(self, last, now, since_mode=True):
        """How long ago (s) an input last received at wall time ``last`` came, or None if none came
        since arming (and, with ``since_mode``, since the mode change).
        """
        start = max(self._armed_wall, self._mode_wall) if since_mode else self._armed_wall
        return None if last is None or last < start else now - last

    def _setpoints_lead(self):
        """Whether the session peer's setpoints, not its actuator commands, came last."""
        s, c = self._last_setpoint_wall, self._last_command_wall
        return self.autopilot is not None and s is not None and (c is None or s > c)

    def _set_failsafe(self, text):
        if text == self.failsafe:
            return
        self.failsafe = text
        self.outbox.announce(text or "failsafe cleared",
                             mavlink.MAV_SEVERITY_WARNING if text else mavlink.MAV_SEVERITY_NOTICE)

    def _autopilot_thrust(self, pilot=None):
        """The autopilot's thrust for this step (engaging it, or changing its target, first);
        ``pilot`` the pilot's wrench in depth hold.
        """
        ap, state = self.autopilot, self.body.navigation_state
        eta, nu = state[:6], state[6:]
        if self._retarget or not ap.engaged:
            ap.engage(self._target(eta), eta, nu, fresh=not ap.engaged)
            self._retarget = False
        u, before, after = ap.step(self.body.t, eta, nu, pilot)
        if after != before and self.mode == "AUTO":
            self._reached(before, after)
        return u

    def _target(self, eta):
        """What the mode flies: the mission from its current item, the launch point, the
        setpoint, a station.
        """
        s = self.autopilot.settings
        if self.mode == "EXTERNAL" and self.setpoint is not None and not self._setpoint_lost:
            return self.setpoint
        if self.mode == "AUTO":
            flown = self.missions.waypoints(self._origin(), s["speed"], s["radius"])
            if flown is not None:
                return flown
        if self.mode == "RTL":
            return target(return_to_launch(self.missions.launch_point(), s["radius"], s["speed"]))
        return station(eta, s["radius"])

    def _reached(self, before, after):
        """Waypoints ``before..after-1`` of the mission reached: a MISSION_ITEM_REACHED for each
        item whose last waypoint was (and for the DO items after it), the next item current.
        """
        items, points = self.autopilot.target["item"], self.autopilot.target["points"]
        t = self.body.t
        misses = [float(np.linalg.norm(self.body.x[:3] - points[w])) for w in range(before, min(after, len(items)))]
        for seq in self.missions.advance(items, before, after, t, misses):      # (the truth's distances)
            self.outbox.broadcast(self.outbox.mav.mission_item_reached_encode(seq))
            self.outbox.log(f"mission item {seq} reached at t = {t:.3f} s")
        if after >= len(items):
            self.outbox.announce("mission complete; holding the last waypoint", mavlink.MAV_SEVERITY_INFO)
