"""A ground station of the mission tests: real pymavlink frames over a real loopback socket to an
endpoint stepped by the test (its clock is the test's, so timeouts are exact)."""

import socket

from auvtrack.links.frames import FrameCheck, pack
from auvtrack.links.messages import mavlink, new_mavlink


class Station:
    """A ground station (system ``sysid``) talking to ``ep``, an endpoint the test steps.

    ``say(msg, now)`` sends a frame to the endpoint's socket and has the endpoint take it at
    ``now``; ``heard(kind)`` drains what came back and keeps the messages of type ``kind``.
    """

    def __init__(self, ep, sysid=255, component=190):
        self.ep, self.mav = ep, new_mavlink(sysid, component)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.gate = FrameCheck(None, not_before=0)
        self.inbox = []

    def say(self, msg, now):
        self.sock.sendto(pack(self.mav, msg), ("127.0.0.1", self.ep.port))
        data, addr = self.ep.sock.recvfrom(65536)
        return self.ep.handle(data, addr, now)

    def set_mode(self, main, sub, now):
        """``MAV_CMD_DO_SET_MODE`` with a custom mode (PX4's main and sub mode, or ArduSub's number
        and 0); returns the endpoint's outcome."""
        return self.say(self.mav.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0,
                                                     mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub,
                                                     0, 0, 0, 0), now)

    def drain(self):
        self.sock.settimeout(0.05)
        while True:
            try:
                data, _ = self.sock.recvfrom(65536)
            except TimeoutError:
                return self.inbox
            msg, _ = self.gate.check(data)
            if msg is not None:
                self.inbox.append(msg)

    def heard(self, kind):
        """The messages of type ``kind`` received so far (drained now), oldest first; forgets them."""
        self.drain()
        out = [m for m in self.inbox if m.get_type() == kind]
        self.inbox = [m for m in self.inbox if m.get_type() != kind]
        return out

    def close(self):
        self.sock.close()


class Stations:
    """The stations of one test, all talking to ``ep``: ``stations(sysid)`` makes one;
    :meth:`close` closes them all."""

    def __init__(self, ep):
        self.ep, self.made = ep, []

    def __call__(self, sysid=255):
        s = Station(self.ep, sysid)
        self.made.append(s)
        return s

    def close(self):
        for s in self.made:
            s.close()
