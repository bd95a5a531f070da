"""The MAVLink link block: the drop-in for ``thrusters + plant`` across a UDP link.

Input ``u`` (thruster commands, N); outputs ``eta``, ``nu`` (the vehicle's ODOMETRY). Once per
sample the update function sends one ``HIL_ACTUATOR_CONTROLS`` (``controls[j] = u_j / limit_j``)
and reads the ``ODOMETRY`` of the next sample; the output function only returns the block
state, so nothing is sent from an output function.

A session: :meth:`MavlinkLink.connect` arms the vehicle (``COMMAND_LONG``
``MAV_CMD_COMPONENT_ARM_DISARM``), which makes this link the session's only commander and, in
lockstep, starts the vehicle from its initial state at t = 0; :meth:`MavlinkLink.close`
disarms it, which ends the session, so the next client can start one. Armed, the link sets
the vehicle's mode to EXTERNAL (``MAV_CMD_DO_SET_MODE``, custom_mode
:data:`~auvtrack.links.messages.EXTERNAL_MODE`), the only mode in which it applies the link's
thrust, as an offboard controller does with PX4's OFFBOARD: whatever mode the vehicle was left
in, the run starts in EXTERNAL, or not at all. Between arming and the first step (while the
caller builds or compiles its loop, which may take longer than the endpoint's session timeout)
the link keeps the session alive: a thread sends a HEARTBEAT every ``keepalive_s`` and reads
what the vehicle says. In real time the controller's t = 0 is the vehicle's time at the first
step, not at arming.

What the vehicle says is checked, not only its ODOMETRY:

- ``COMMAND_ACK`` of the arming and of the mode: a refusal raises :class:`LinkError` naming
  the ``MAV_RESULT`` and the vehicle's last ``STATUSTEXT``;
- ``HEARTBEAT``: once the mode is accepted, one that says disarmed, or a mode other than
  EXTERNAL, raises (the vehicle would not apply the link's thrust);
- ``STATUSTEXT``: severity ERROR or worse raises (the vehicle refuses the link: busy,
  diverged, no session); a WARNING during the run (a failsafe: thrust cut) is kept in
  ``warnings``, so that the run is not taken for a complete one.

The link reads only frames from the endpoint's address and system id, and, with a key, only
frames signed with it.
"""

import collections
import math
import select
import socket
import threading
import time

from ..core.block import Block
from ..core.signals import check_finite, signal_labels
from .frames import FrameCheck, enable_signing, pack
from .messages import (
    CONTROLLER_SYSID,
    EXTERNAL_MODE,
    LOCKSTEP_FLAG,
    VEHICLE_SYSID,
    controls_from_thrust,
    enum_name,
    mavlink,
    mode_name,
    new_mavlink,
    odometry_state,
    thrust_scale,
    time_usec,
)

__all__ = ["mavlink_link", "link_block", "MavlinkLink", "LinkError", "parse_address"]


class LinkError(RuntimeError):
    """The vehicle endpoint cannot serve the link: gone, not listening, busy with another
    session, refusing a command (its ``COMMAND_ACK`` result and ``STATUSTEXT`` are in the
    message), or in a mode in which it does not apply the link's thrust.

    Attributes
    ----------
    address : str
        ``udp:HOST:PORT`` of the endpoint.
    vehicle_time : float or None
        The last vehicle time the link received (s).
    """

    def __init__(self, message, address=None, vehicle_time=None):
        super().__init__(message)
        self.address, self.vehicle_time = address, vehicle_time


def parse_address(address):
    """``"udpout:HOST:PORT"`` or ``(host, port)`` -> ``(host, port)``, the port in 1..65535.

    Parameters
    ----------
    address : str or tuple
        ``"udpout:HOST:PORT"``, ``"udp:HOST:PORT"`` or ``(host, port)``.
    """
    if isinstance(address, tuple):
        host, port = address[0], int(address[1])
    else:
        text = str(address)
        if text.startswith("udpout:"):
            text = text[len("udpout:"):]
        host, sep, port_text = text.rpartition(":")
        if not sep or not port_text.isdigit():
            raise ValueError(f"address must be udpout:HOST:PORT (got {address!r})")
        host, port = host or "127.0.0.1", int(port_text)
    if not 1 <= port <= 65535:
        raise ValueError(f"address {address!r}: the port must be in 1..65535 (got {port})")
    return host, port


_ARM_DISARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
_SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
_SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
#: Before the first step, the vehicle is taken as gone after this long without a frame (s): five
#: of its 1 Hz HEARTBEATs missed, as ground stations count a lost link.
_SILENT_BEFORE_STEP_S = 5.0
_POLL_S = 0.02            # the keep-alive thread's longest wait (s): the first step waits at most this for it
_COMMAND_RETRY_S = 0.25   # the arming and the mode are sent again after this long without their answer (s)


class MavlinkLink:
    """One UDP socket to a vehicle endpoint, and the lockstep exchange over it.

    The wire is auvtrack's own: ``HIL_ACTUATOR_CONTROLS`` out, ``ODOMETRY`` back. A subclass
    speaks another protocol over the same session machinery (:class:`~auvtrack.links.ArduSubLink`)
    by overriding the hooks ``_sample`` (the state messages it reads), ``_state``,
    ``_actuators``, ``_check_mode``, ``_hello`` and ``_resend``.

    Parameters
    ----------
    vehicle : Vehicle
        For the thrust limits of the normalised ``controls``.
    address : str or tuple
        ``udpout:HOST:PORT`` of the endpoint.
    dt : float
        Sample time (s); must equal the endpoint's.
    mode : {"lockstep", "realtime"}
    retry_s : float
        Retransmit a thruster command when its ODOMETRY has not come within this (s); the
        arming and the mode command wait 0.25 s (or ``retry_s``, if longer).
    give_up_s : float
        Raise :class:`LinkError` when nothing valid has come for this long (s).
    signing_key : bytes, optional
        32-byte key: sign every frame, and accept only frames signed with it.
    keepalive_s : float
        Between arming and the first step, a HEARTBEAT every this long (s); must be shorter than
        the endpoint's session timeout (``auvtrack serve --session-timeout``, default 5 s).
    hold_s : float
        Keep the session alive for at most this long without a step (s); then the endpoint's
        session timeout ends it (a caller that armed and went away does not hold the vehicle).
    sysid, component : int
        This side's MAVLink system and component ids (default 255, an onboard computer's 191).

    Attributes
    ----------
    stats : dict
        ``steps`` (commands answered), ``retransmissions`` (datagrams sent again: the arming
        and the mode command whose answer had not come within 0.25 s, thruster commands whose
        ODOMETRY had not come within ``retry_s``), ``keepalives`` (HEARTBEATs
        sent before the first step), ``ignored`` (datagrams that were not a valid frame of the
        vehicle's: a stranger's, a forgery, garbage), ``unawaited`` (the vehicle's own frames
        that no exchange waited for: its HEARTBEATs, STATUSTEXTs, COMMAND_ACKs, ground-station
        telemetry, the answers to keep-alives and ODOMETRY of another time), ``wall_s``
        (wall time spent waiting in :meth:`step`, s), ``vehicle_time_s`` (the last vehicle time
        received, s) and ``warnings`` (``warnings``).
    warnings : list of (float or None, str)
        The vehicle's ``STATUSTEXT`` warnings from the first step on: its vehicle time (s) and
        text (a failsafe: the vehicle cut the link's thrust).
    heard : collections.deque of str
        The vehicle's last ``STATUSTEXT`` texts (any severity).
    refusal : int or None
        The ``MAV_RESULT`` of the last command the vehicle refused.
    """

    #: The messages ``_sample`` reads, and how errors name them.
    STATE_MESSAGES, STATE_NAME = ("ODOMETRY",), "ODOMETRY"

    def __init__(self, vehicle, address, dt, mode="lockstep", retry_s=0.02, give_up_s=1.5, signing_key=None,
                 keepalive_s=0.25, hold_s=600.0, sysid=CONTROLLER_SYSID,
                 component=mavlink.MAV_COMP_ID_ONBOARD_COMPUTER):
        if mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be 'lockstep' or 'realtime' (got {mode!r})")
        self.vehicle, self.dt, self.mode = vehicle, float(dt), mode
        host, port = parse_address(address)
        try:
            self.address = (socket.gethostbyname(host), port)
        except OSError as exc:
            raise ValueError(f"address {address!r}: cannot resolve {host!r} ({exc})") from None
        self.where = f"udp:{host}:{port}"
        self.retry_s, self.give_up_s = float(retry_s), float(give_up_s)
        self.keepalive_s, self.hold_s = float(keepalive_s), float(hold_s)
        if not (math.isfinite(self.keepalive_s) and self.keepalive_s > 0 and self.hold_s >= 0):
            raise ValueError(f"keepalive_s must be a finite number > 0 and hold_s >= 0 (got {keepalive_s!r}, "
                             f"{hold_s!r})")
        self.mav = new_mavlink(sysid, component)
        if signing_key is not None:
            enable_signing(self.mav, signing_key)
        self.gate = FrameCheck(signing_key)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1" if self.address[0].startswith("127.") else "0.0.0.0", 0))
        self.sock.setblocking(False)
        self.scale = thrust_scale(vehicle)
        self.warnings = []
        self.stats = {"steps": 0, "retransmissions": 0, "keepalives": 0, "ignored": 0, "unawaited": 0, "wall_s": 0.0,
                      "vehicle_time_s": None, "warnings": self.warnings}
        self.heard = collections.deque(maxlen=8)
        self.vehicle_time = None
        self.armed = False
        self.refusal = None          # the MAV_RESULT of the last refused command
        self._awaiting = None        # (command id, what it asks) whose COMMAND_ACK is checked ...
        self._accepted = False       # ... and whether it came, accepted
        self._checking = False       # HEARTBEATs are checked: armed, in EXTERNAL since its COMMAND_ACK
        self._stepping = False       # the first step has begun
        self._keeper = self._keeper_stop = self._keeper_error = None
        self._heard_wall = -math.inf  # time.monotonic() of the vehicle's last frame
        self._clock0 = 0.0       # real time: the vehicle time of the controller's t = 0 (s) ...
        self._latest = None      # ... and the newest ODOMETRY

    def close(self):
        """Disarm (end the session, one best-effort datagram) and close the socket."""
        self._stop_keeping()
        if self.armed and self.sock.fileno() >= 0:
            try:
                self._send(self._arm_command(False))
            except OSError:
                pass
            self.armed = False
        self._checking = False
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _send(self, msg):
        self.sock.sendto(pack(self.mav, msg), self.address)

    def _resend(self, msg):
        """Send a command again whose answer has not come (a new frame: the endpoint matches
        ``HIL_ACTUATOR_CONTROLS`` by its ``time_usec``).
        """
        self._send(msg)

    def _sample(self, msg):
        """A state message of :data:`STATE_MESSAGES` -> a sample (with ``time_usec``), or None
        while it is incomplete. Here: the ODOMETRY itself.
        """
        return msg

    def _state(self, sample, previous_psi=None):
        """``[eta, nu]`` of a sample; ``psi`` continued from ``previous_psi``."""
        return odometry_state(sample, previous_psi)

    def _actuators(self, t, u):
        """The command of controller time ``t`` (s) for the block input ``u``."""
        flags = LOCKSTEP_FLAG if self.mode == "lockstep" else 0
        return self.mav.hil_actuator_controls_encode(time_usec(t), controls_from_thrust(u, self.scale).tolist(), 0,
                                                     flags)

    def _hello(self):
        """The HEARTBEAT that keeps the session alive before the first step."""
        return self.mav.heartbeat_encode(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                         mavlink.MAV_STATE_ACTIVE)

    def _arm_command(self, arm):
        return self.mav.command_long_encode(VEHICLE_SYSID, mavlink.MAV_COMP_ID_AUTOPILOT1, _ARM_DISARM, 0,
                                            1.0 if arm else 0.0, 0, 0, 0, 0, 0, 0)

    def _error(self, text):
        last = "no vehicle time yet" if self.vehicle_time is None else f"last vehicle time {self.vehicle_time:.3f} s"
        return LinkError(f"{text} ({self.where}, {last})", self.where, self.vehicle_time)

    def _last_said(self):
        return f"; it said: {self.heard[-1]!r}" if self.heard else ""

    # -- what the vehicle says ----------------------------------------------------------------

    def _next(self, deadline):
        """The next valid frame from the vehicle before ``deadline`` (``time.monotonic()``), or None."""
        looked = False
        while True:
            wait = deadline - time.monotonic()
            if wait < 0 and looked:          # a flood of strangers' frames must not hold the link past it
                return None
            looked = True                    # (called past its deadline: one look, no wait)
            ready, _, _ = select.select([self.sock], [], [], max(0.0, wait))
            if not ready:
                return None
            try:
                data, sender = self.sock.recvfrom(65536)
            except (BlockingIOError, ConnectionRefusedError):
                continue
            msg = None
            if sender == self.address or self.address is None:
                msg, _ = self.gate.check(data)
            if msg is None or msg.get_srcSystem() != VEHICLE_SYSID:
                self.stats["ignored"] += 1           # a stranger, a forgery or garbage
                continue
            if self.address is None:                 # listening (udpin): the vehicle is who spoke first
                self.address = sender
            self._heard_wall = time.monotonic()
            return msg

    def _take(self, msg):
        """Act on a frame from the vehicle; returns a complete state sample, else None.

        Raises :class:`LinkError` when the vehicle says it cannot serve this link.
        """
        kind = msg.get_type()
        if kind in self.STATE_MESSAGES:
            return self._sample(msg)
        self.stats["unawaited"] += 1
        if kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
            self.heard.append(text)
            if msg.severity <= mavlink.MAV_SEVERITY_ERROR:
                raise self._error(f"the vehicle says: {text}")
            if msg.severity == mavlink.MAV_SEVERITY_WARNING and self._stepping:
                self.warnings.append((self.vehicle_time, text))
        elif kind == "COMMAND_ACK" and self._awaiting is not None and msg.command == self._awaiting[0]:
            if msg.result == mavlink.MAV_RESULT_ACCEPTED:
                self._accepted = True
            elif msg.result != mavlink.MAV_RESULT_IN_PROGRESS:
                self.refusal = int(msg.result)
                raise self._error(f"the vehicle refused {self._awaiting[1]}: COMMAND_ACK "
                                  f"{enum_name('MAV_RESULT', msg.result)}" + self._last_said())
        elif kind == "HEARTBEAT" and self._checking:
            self._check_mode(msg)
        return None

    def _check_mode(self, heartbeat):
        """Raise unless a HEARTBEAT says the vehicle applies the link's thrust (armed, EXTERNAL)."""
        if not heartbeat.base_mode & _SAFETY_ARMED:
            raise self._error("the vehicle is disarmed: its session ended" + (self._last_said() or
                              " (it may have timed out; check --session-timeout)"))
        if heartbeat.custom_mode != EXTERNAL_MODE:
            raise self._error(f"the vehicle is in mode {mode_name(heartbeat.custom_mode)}, in which it does not apply "
                              f"the link's thrust (the link set EXTERNAL, custom_mode {EXTERNAL_MODE}, when it "
                              "armed; something switched it since)" + self._last_said())

    def _receive(self, want_usec, deadline):
        """The first state sample at ``want_usec`` (None: any) before ``deadline``, or None; every
        other frame of the vehicle's is acted on (:meth:`_take`).
        """
        while True:
            msg = self._next(deadline)
            if msg is None:
                return None
            msg = self._take(msg)
            if msg is None:
                continue
            if want_usec is None or msg.time_usec == want_usec:
                self.vehicle_time = self.stats["vehicle_time_s"] = msg.time_usec * 1e-6
                return msg
            self.stats["unawaited"] += 1

    def _exchange(self, message, want_usec, retry_s=None):
        retry_s = self.retry_s if retry_s is None else retry_s
        start = time.monotonic()
        self._send(message)
        while True:
            reply = self._receive(want_usec, min(time.monotonic() + retry_s, start + self.give_up_s))
            if reply is not None:
                return reply
            if time.monotonic() - start >= self.give_up_s:
                waiting = "any time" if want_usec is None else f"t = {want_usec * 1e-6:.3f} s"
                raise self._error(f"no {self.STATE_NAME} from the vehicle for {self.give_up_s:g} s (waiting for "
                                  f"{waiting}): "
                                  "the endpoint is gone or not listening; check that 'auvtrack serve' runs there "
                                  "with the same --dt and, if it signs, the same --signing-key" + self._last_said())
            self.stats["retransmissions"] += 1
            self._resend(message)

    def _command(self, message, command, what):
        """Send a ``COMMAND_LONG`` until its ``COMMAND_ACK`` accepts it (sent again every
        ``_COMMAND_RETRY_S``); the newest ODOMETRY meanwhile becomes :attr:`_latest`.

        Raises :class:`LinkError` if it is refused, or nothing answers within ``give_up_s``.
        """
        retry_s = max(self.retry_s, _COMMAND_RETRY_S)
        start = time.monotonic()
        resend = start + retry_s
        self._awaiting, self._accepted = (command, what), False
        self._send(message)
        try:
            while not self._accepted:
                now = time.monotonic()
                if now - start >= self.give_up_s:
                    raise self._error(f"no COMMAND_ACK from the vehicle for {self.give_up_s:g} s (asking for {what}): "
                                      "the endpoint is gone or not listening" + self._last_said())
                if now >= resend:
                    self.stats["retransmissions"] += 1
                    self._send(message)
                    resend = now + retry_s
                msg = self._next(min(resend, start + self.give_up_s))
                if msg is not None and (got := self._take(msg)) is not None:
                    self._latest = got
        finally:
            self._awaiting = None

    def _paced(self, msg, until):
        """Real time: send ``msg``; return the newest ODOMETRY once the vehicle's clock has
        reached ``until`` (s). The controller's samples follow the vehicle's clock whatever the
        telemetry rate: with ODOMETRY at half the sample rate, every other sample gets the
        state that is already there, instead of every sample waiting for a new one.
        """
        self._send(msg)
        deadline = time.monotonic() + self.give_up_s
        while self._latest is None or self._latest.time_usec < time_usec(until) - 1:
            got = self._receive(None, deadline)
            if got is None:
                raise self._error(f"no {self.STATE_NAME} from the vehicle for {self.give_up_s:g} s" + self._last_said())
            self._latest = got
        self._drain()
        return self._latest

    def _drain(self):
        """Act on whatever has come; the newest ODOMETRY becomes :attr:`_latest`."""
        while (got := self._receive(None, 0.0)) is not None:
            self._latest = got

    # -- the session before its first step ------------------------------------------------------

    def _keep(self, done):
        """Send a HEARTBEAT every ``keepalive_s`` and act on what the vehicle says until
        ``done()``; the newest ODOMETRY becomes :attr:`_latest`.

        Raises :class:`LinkError` when nothing has come from the vehicle for ``give_up_s``, or
        for ``_SILENT_BEFORE_STEP_S`` if that is longer: before the first step a lockstep
        vehicle only sends its 1 Hz HEARTBEAT, and a link is lost after several are missed.
        """
        quiet_s = max(self.give_up_s, _SILENT_BEFORE_STEP_S)
        hello = self._hello()
        beat = time.monotonic() + self.keepalive_s
        while not done():
            now = time.monotonic()
            if now - self._heard_wall > quiet_s:
                raise self._error(f"nothing from the vehicle for {quiet_s:g} s (waiting for the first step): the "
                                  "endpoint is gone" + self._last_said())
            if now >= beat:
                self._send(hello)
                self.stats["keepalives"] += 1
                beat = now + self.keepalive_s
            got = self._receive(None, min(now + _POLL_S, beat))
            if got is not None:
                self._latest = got

    def _keep_alive(self, stop):
        """The keep-alive thread: :meth:`_keep` until ``stop`` is set or ``hold_s`` has passed;
        an error is kept for the first step.
        """
        until = time.monotonic() + self.hold_s
        try:
            self._keep(lambda: stop.is_set() or time.monotonic() > until)
        except LinkError as exc:
            self._keeper_error = exc
        except OSError as exc:
            self._keeper_error = self._error(f"cannot send to the vehicle: {exc}")

    def _stop_keeping(self):
        if self._keeper is not None:
            self._keeper_stop.set()
            self._keeper.join()
            self._keeper = None

    def _start_stepping(self):
        """Before the first step: stop the keep-alive (raising what it met) and, in real time,
        take the vehicle's time now as the controller's t = 0.
        """
        self._stop_keeping()
        if self._keeper_error is not None:
            raise self._keeper_error
        if self.mode == "realtime":
            self._drain()
            self._clock0 = self._latest.time_usec * 1e-6
        self._stepping = True

    def connect(self):
        """Arm the vehicle (start a session), set its mode to EXTERNAL and return its state: at
        its time 0 (lockstep) or now.

        Until the first :meth:`step` the link keeps the session alive (a HEARTBEAT every
        ``keepalive_s``, at most ``hold_s``): the caller may build and compile its loop for as
        long as that takes.

        Returns
        -------
        ndarray, shape (12,)

        Raises
        ------
        LinkError
            If it does not answer, is busy with another session, or refuses to arm or to switch
            to EXTERNAL.
        """
        self._awaiting = (_ARM_DISARM, "to arm")
        try:
            reply = self._exchange(self._arm_command(True), 0 if self.mode == "lockstep" else None,
                                   max(self.retry_s, _COMMAND_RETRY_S))
        finally:
            self._awaiting = None
        self.armed = True
        self._clock0, self._latest = reply.time_usec * 1e-6, reply
        self._command(self.mav.command_long_encode(VEHICLE_SYSID, mavlink.MAV_COMP_ID_AUTOPILOT1, _SET_MODE, 0,
                                                   mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, EXTERNAL_MODE, 0, 0,
                                                   0, 0, 0), _SET_MODE, "mode EXTERNAL")
        self._start_keeping()
        return self._state(reply if self.mode == "lockstep" else self._latest)

    def _start_keeping(self):
        """Check the vehicle's HEARTBEATs from now on, and keep the session alive until the first step."""
        self._checking = True
        self._keeper_stop = threading.Event()
        self._keeper = threading.Thread(target=self._keep_alive, args=(self._keeper_stop,), daemon=True,
                                        name=f"auvtrack link keep-alive {self.where}")
        self._keeper.start()

    def step(self, t, u, previous_psi=None):
        """Send the command of time ``t`` and return the state at ``t + dt``.

        Parameters
        ----------
        t : float
            Controller time (s).
        u : ndarray, shape (n,)
            Thrust commands (N).
        previous_psi : float, optional
            The heading of the last state (rad): the new one is unwrapped against it (the wire
            carries a quaternion). The block passes its own state's, so the link remembers
            nothing between steps that is not block state.

        Returns
        -------
        ndarray, shape (12,)

        Raises
        ------
        LinkError
            If the vehicle is gone, refuses the command, or does not apply the link's thrust
            (disarmed, or in a mode other than EXTERNAL).
        """
        check_finite("link", "input u", u)
        if not self._stepping:
            if not self.armed:
                raise self._error("not connected: call connect() before step()")
            self._start_stepping()
        msg = self._actuators(t, u)
        start = time.perf_counter()
        if self.mode == "lockstep":
            reply = self._exchange(msg, time_usec(self._clock0 + t + self.dt))
        else:
            reply = self._paced(msg, self._clock0 + t + self.dt)
        self.stats["wall_s"] += time.perf_counter() - start
        self.stats["steps"] += 1
        return self._state(reply, previous_psi)


def mavlink_link(vehicle, address, dt, mode="lockstep", name="plant", **options):
    """The MAVLink link as a block (the drop-in for ``thrusters + plant``).

    Parameters
    ----------
    vehicle : Vehicle
    address : str
        ``udpout:HOST:PORT`` of a vehicle endpoint (``auvtrack serve``).
    dt : float
        Sample time (s).
    mode : {"lockstep", "realtime"}
    name : str
    **options
        ``retry_s``, ``give_up_s``, ``signing_key``, ``keepalive_s``, ``hold_s`` of :class:`MavlinkLink`.

    Returns
    -------
    Block
        Input ``u[0..n-1]``; states and outputs ``eta[0..5]``, ``nu[0..5]``; no feedthrough.
        ``parameters["link"]`` is the :class:`MavlinkLink` (``link.connect()`` gives the
        vehicle's state; ``link.stats``, ``link.warnings``; ``link.close()``);
        ``initial_state()`` arms the vehicle and asks it for its state (lockstep: at its time 0);
        the session is kept alive until the first step.
    """
    return link_block(MavlinkLink(vehicle, address, dt, mode=mode, **options), signal_labels("u", vehicle.n_thrusters),
                      name)


def link_block(link, inputs, name="plant"):
    """A link as a block: each sample's update sends the input and returns the vehicle's next state.

    Parameters
    ----------
    link : MavlinkLink
        Any link of this package (its ``step``, ``connect``, ``dt`` and ``vehicle``).
    inputs : list of str
        The block's input labels.
    name : str

    Returns
    -------
    Block
        States and outputs ``eta[0..5]``, ``nu[0..5]``; no feedthrough; ``parameters["link"]``
        is the link; ``initial_state()`` connects it.
    """
    states = signal_labels("eta", 6) + signal_labels("nu", 6)
    return Block(lambda t, x, u, p: link.step(t, u, previous_psi=x[5]), lambda t, x, u, p: x,
                 inputs=inputs, outputs=states, states=states, dt=link.dt, name=name,
                 direct_feedthrough=False, parameters={"link": link, "vehicle": link.vehicle},
                 initial_state=lambda vehicle_state, reference: link.connect())
