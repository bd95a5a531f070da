"""A ground station of the mission tests: real pymavlink frames over a real loopback socket to an
endpoint stepped by the test (its clock is the test's, so timeouts are exact)."""

import socket

from auvtrack.links.frames import FrameCheck, pack
from auvtrack.links.messages import new_mavlink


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
