"""The MAVLink link block: the drop-in for ``thrusters + plant`` across a UDP link.

Input ``u`` (thruster commands, N); outputs ``eta``, ``nu`` (the vehicle's ODOMETRY). Once per
sample the update function sends one ``HIL_ACTUATOR_CONTROLS`` (``controls[j] = u_j / limit_j``)
and reads the ``ODOMETRY`` of the next sample; the output function only returns the block
state, so nothing is sent from an output function.

A session: :meth:`MavlinkLink.connect` arms the vehicle (``COMMAND_LONG``
``MAV_CMD_COMPONENT_ARM_DISARM``), which makes this link the session's only commander and, in
lockstep, starts the vehicle from its initial state at t = 0; :meth:`MavlinkLink.close`
disarms it, which ends the session, so the next client can start one. The link reads only
frames from the endpoint's address and system id, and, with a key, only frames signed with it.
"""

import select
import socket
import time

from ..core.block import Block
from ..core.signals import check_finite, signal_labels
from .frames import FrameCheck, enable_signing, pack
from .messages import (CONTROLLER_SYSID, LOCKSTEP_FLAG, VEHICLE_SYSID, controls_from_thrust, mavlink, new_mavlink,
                       odometry_state, thrust_scale, time_usec)

__all__ = ["mavlink_link", "MavlinkLink", "LinkError", "parse_address"]


class LinkError(RuntimeError):
    """The vehicle endpoint cannot serve the link: gone, not listening, busy with another
    session, or refusing a command (its STATUSTEXT is the message).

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


class MavlinkLink:
    """One UDP socket to a vehicle endpoint, and the lockstep exchange over it.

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
        Retransmit a command when its ODOMETRY has not come within this (s).
    give_up_s : float
        Raise :class:`LinkError` when nothing valid has come for this long (s).
    signing_key : bytes, optional
        32-byte key: sign every frame, and accept only frames signed with it.
    """

    def __init__(self, vehicle, address, dt, mode="lockstep", retry_s=0.02, give_up_s=1.5, signing_key=None):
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
        self.mav = new_mavlink(CONTROLLER_SYSID, mavlink.MAV_COMP_ID_ONBOARD_COMPUTER)
        if signing_key is not None:
            enable_signing(self.mav, signing_key)
        self.gate = FrameCheck(signing_key)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1" if self.address[0].startswith("127.") else "0.0.0.0", 0))
        self.sock.setblocking(False)
        self.scale = thrust_scale(vehicle)
        self.stats = {"steps": 0, "retransmissions": 0, "ignored": 0, "wall_s": 0.0}
        self.vehicle_time = None
        self.armed = False
        self._clock0 = 0.0       # real time: the vehicle time of the controller's t = 0 (s) ...
        self._latest = None      # ... and the newest ODOMETRY

    def close(self):
        """Disarm (end the session, one best-effort datagram) and close the socket."""
        if self.armed and self.sock.fileno() >= 0:
            try:
                self._send(self._arm_command(False))
            except OSError:
                pass
            self.armed = False
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _send(self, msg):
        self.sock.sendto(pack(self.mav, msg), self.address)

    def _arm_command(self, arm):
        return self.mav.command_long_encode(VEHICLE_SYSID, mavlink.MAV_COMP_ID_AUTOPILOT1,
                                            mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0 if arm else 0.0,
                                            0, 0, 0, 0, 0, 0)

    def _error(self, text):
        last = "no vehicle time yet" if self.vehicle_time is None else f"last vehicle time {self.vehicle_time:.3f} s"
        return LinkError(f"{text} ({self.where}, {last})", self.where, self.vehicle_time)

    def _receive(self, want_usec, deadline):
        """The first ODOMETRY at ``want_usec`` (None: any) before ``deadline``, or None.

        Raises :class:`LinkError` when the vehicle says (STATUSTEXT, severity ERROR or worse)
        that it cannot serve this link."""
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
            if sender == self.address:
                msg, _ = self.gate.check(data)
            if msg is None or msg.get_srcSystem() != VEHICLE_SYSID:
                self.stats["ignored"] += 1           # a stranger, a forgery or garbage
                continue
            kind = msg.get_type()
            if kind == "STATUSTEXT" and msg.severity <= mavlink.MAV_SEVERITY_ERROR:
                raise self._error(f"the vehicle says: {msg.text}")
            if kind == "ODOMETRY" and (want_usec is None or msg.time_usec == want_usec):
                self.vehicle_time = msg.time_usec * 1e-6
                return msg
            self.stats["ignored"] += 1

    def _exchange(self, message, want_usec):
        start = time.monotonic()
        self._send(message)
        while True:
            reply = self._receive(want_usec, min(time.monotonic() + self.retry_s, start + self.give_up_s))
            if reply is not None:
                return reply
            if time.monotonic() - start >= self.give_up_s:
                waiting = "any time" if want_usec is None else f"t = {want_usec * 1e-6:.3f} s"
                raise self._error(f"no ODOMETRY from the vehicle for {self.give_up_s:g} s (waiting for {waiting}): "
                                  "the endpoint is gone or not listening; check that 'auvtrack serve' runs there "
                                  "with the same --dt and, if it signs, the same --signing-key")
            self.stats["retransmissions"] += 1
            self._send(message)

    def _paced(self, msg, until):
        """Real time: send ``msg``; return the newest ODOMETRY once the vehicle's clock has
        reached ``until`` (s). The controller's samples follow the vehicle's clock whatever the
        telemetry rate: with ODOMETRY at half the sample rate, every other sample gets the
        state that is already there, instead of every sample waiting for a new one."""
        self._send(msg)
        deadline = time.monotonic() + self.give_up_s
        while self._latest is None or self._latest.time_usec < time_usec(until) - 1:
            got = self._receive(None, deadline)
            if got is None:
                raise self._error(f"no ODOMETRY from the vehicle for {self.give_up_s:g} s")
            self._latest = got
        while (got := self._receive(None, 0.0)) is not None:     # and whatever newer has come
            self._latest = got
        return self._latest

    def connect(self):
        """Arm the vehicle (start a session) and return its state: at its time 0 (lockstep) or now.

        Returns
        -------
        ndarray, shape (12,)

        Raises
        ------
        LinkError
            If it does not answer, or is busy with another session.
        """
        reply = self._exchange(self._arm_command(True), 0 if self.mode == "lockstep" else None)
        self.armed = True
        self._clock0, self._latest = reply.time_usec * 1e-6, reply
        return odometry_state(reply)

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
        """
        check_finite("link", "input u", u)
        flags = LOCKSTEP_FLAG if self.mode == "lockstep" else 0
        msg = self.mav.hil_actuator_controls_encode(time_usec(t), controls_from_thrust(u, self.scale).tolist(), 0,
                                                    flags)
        start = time.perf_counter()
        if self.mode == "lockstep":
            reply = self._exchange(msg, time_usec(t + self.dt))
        else:
            reply = self._paced(msg, self._clock0 + t + self.dt)
        self.stats["wall_s"] += time.perf_counter() - start
        self.stats["steps"] += 1
        return odometry_state(reply, previous_psi)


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
        ``retry_s``, ``give_up_s``, ``signing_key`` of :class:`MavlinkLink`.

    Returns
    -------
    Block
        Input ``u[0..n-1]``; states and outputs ``eta[0..5]``, ``nu[0..5]``; no feedthrough.
        ``parameters["link"]`` is the :class:`MavlinkLink` (``link.connect()`` gives the
        vehicle's state; ``link.stats``; ``link.close()``); ``initial_state()`` asks the
        vehicle for its state (lockstep: at its time 0).
    """
    link = MavlinkLink(vehicle, address, dt, mode=mode, **options)
    states = signal_labels("eta", 6) + signal_labels("nu", 6)
    return Block(lambda t, x, u, p: link.step(t, u, previous_psi=x[5]), lambda t, x, u, p: x,
                 inputs=signal_labels("u", vehicle.n_thrusters), outputs=states, states=states, dt=dt, name=name,
                 direct_feedthrough=False, parameters={"link": link, "vehicle": vehicle},
                 initial_state=lambda vehicle_state, reference: link.connect())
