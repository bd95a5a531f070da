"""The MAVLink link block: the drop-in for ``thrusters + plant`` across a UDP link.

Input ``u`` (thruster commands, N); outputs ``eta``, ``nu`` (the vehicle's ODOMETRY). Once per
sample the update function sends one ``HIL_ACTUATOR_CONTROLS`` (``controls[j] = u_j / limit_j``)
and reads the ``ODOMETRY`` of the next sample; the output function only returns the block
state, so nothing is sent from an output function.
"""

import select
import socket
import time

from ..core.block import Block
from ..core.signals import check_finite, signal_labels
from .messages import (CONTROLLER_SYSID, LOCKSTEP_FLAG, MSG_ODOMETRY, controls_from_thrust, enable_signing, mavlink,
                       new_mavlink, odometry_state, thrust_scale, time_usec)

__all__ = ["mavlink_link", "MavlinkLink", "LinkError", "parse_address"]


class LinkError(RuntimeError):
    """The vehicle endpoint did not answer in time (gone, or not listening)."""


def parse_address(address):
    """``"udpout:HOST:PORT"`` or ``(host, port)`` -> ``(host, port)``."""
    if isinstance(address, tuple):
        return address[0], int(address[1])
    text = str(address)
    if text.startswith("udpout:"):
        text = text[len("udpout:"):]
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit():
        raise ValueError(f"address must be udpout:HOST:PORT (got {address!r})")
    return host or "127.0.0.1", int(port)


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
        Sign every frame (MAVLink 2 signing).
    """

    def __init__(self, vehicle, address, dt, mode="lockstep", retry_s=0.02, give_up_s=1.5, signing_key=None):
        if mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be 'lockstep' or 'realtime' (got {mode!r})")
        self.vehicle, self.dt, self.mode = vehicle, float(dt), mode
        self.address = parse_address(address)
        self.retry_s, self.give_up_s = float(retry_s), float(give_up_s)
        self.mav = new_mavlink(CONTROLLER_SYSID, mavlink.MAV_COMP_ID_ONBOARD_COMPUTER)
        if signing_key is not None:
            enable_signing(self.mav, signing_key)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1" if self.address[0] in ("127.0.0.1", "localhost") else "0.0.0.0", 0))
        self.sock.setblocking(False)
        self.scale = thrust_scale(vehicle)
        self.stats = {"steps": 0, "retransmissions": 0, "ignored": 0, "wall_s": 0.0}

    def close(self):
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _send(self, msg):
        self.sock.sendto(msg.pack(self.mav), self.address)

    def _receive(self, want_usec, deadline):
        """The first ODOMETRY at ``want_usec`` (None: any) before ``deadline``, or None."""
        while True:
            wait = deadline - time.monotonic()
            if wait <= 0:
                return None
            ready, _, _ = select.select([self.sock], [], [], wait)
            if not ready:
                return None
            try:
                data, _ = self.sock.recvfrom(65536)
            except (BlockingIOError, ConnectionRefusedError):
                continue
            try:
                msg = self.mav.decode(bytearray(data))
            except Exception:  # noqa: BLE001 - pymavlink raises MAVError and struct errors on bad frames
                self.stats["ignored"] += 1
                continue
            if msg.get_msgId() != MSG_ODOMETRY or (want_usec is not None and msg.time_usec != want_usec):
                self.stats["ignored"] += 1
                continue
            return msg

    def _exchange(self, message, want_usec):
        start = time.monotonic()
        self._send(message)
        while True:
            reply = self._receive(want_usec, min(time.monotonic() + self.retry_s, start + self.give_up_s))
            if reply is not None:
                return reply
            if time.monotonic() - start >= self.give_up_s:
                raise LinkError(f"no ODOMETRY from the vehicle at udp:{self.address[0]}:{self.address[1]} for "
                                f"{self.give_up_s:g} s (waiting for time_usec {want_usec}): the endpoint is gone or "
                                "not listening; check that 'auvtrack serve' runs with the same --dt")
            self.stats["retransmissions"] += 1
            self._send(message)

    def connect(self):
        """Say hello and return the vehicle's state at its time 0 (lockstep) or now.

        Returns
        -------
        ndarray, shape (12,)
        """
        hello = self.mav.heartbeat_encode(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                          mavlink.MAV_STATE_ACTIVE)
        reply = self._exchange(hello, 0 if self.mode == "lockstep" else None)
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
            self._send(msg)
            reply = self._receive(None, time.monotonic() + self.give_up_s)
            if reply is None:
                raise LinkError(f"no ODOMETRY from udp:{self.address[0]}:{self.address[1]} for {self.give_up_s:g} s")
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
