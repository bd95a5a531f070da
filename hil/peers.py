"""The endpoint's peers: who has sent it a valid frame lately, and so gets its telemetry.

A peer is a UDP address. Only a frame that passed the endpoint's checks (and, with a key, its
signature) makes or refreshes one, so garbage and forgeries take no place. A peer silent for
``timeout`` seconds is forgotten; when the table is full, the one heard from longest ago makes
room (never the session's), so strays can delay a newcomer by one frame at most, never lock it
out. Pinned peers (``serve --out``: a ground station listening on a port) are never forgotten.
Each peer carries a payload of its own (its telemetry streams), made by ``make``.
"""

import math

__all__ = ["PeerTable"]


class PeerTable:
    """Addresses heard from lately, each with the time last heard and a payload.

    Parameters
    ----------
    make : callable
        ``make(address)`` -> the payload of a new peer.
    capacity : int
        Most peers kept besides the pinned ones (16: ArduPilot's MAVLink routing table holds 20).
    timeout : float
        Forget a peer silent for this long (s of wall time).
    pinned : sequence of tuple
        Addresses always served, heard from or not.
    """

    def __init__(self, make, capacity=16, timeout=10.0, pinned=()):
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1 (got {capacity})")
        self.make, self.capacity, self.timeout = make, int(capacity), float(timeout)
        self.pinned = tuple(pinned)
        self._heard = {}          # address -> wall time last heard
        self.data = {a: make(a) for a in self.pinned}

    def __len__(self):
        return len(self.data)

    def __iter__(self):
        return iter(list(self.data))

    def __contains__(self, address):
        return address in self.data

    def heard(self, address, now, keep=None):
        """Record a valid frame from ``address`` at ``now``; ``keep`` is never evicted."""
        if address not in self.data:
            unpinned = [a for a in self._heard if a not in self.pinned]
            candidates = [a for a in unpinned if a != keep]
            if len(unpinned) >= self.capacity and candidates:
                self._drop(min(candidates, key=self._heard.get))
            self.data[address] = self.make(address)
        self._heard[address] = now

    def expire(self, now, keep=None):
        """Forget the peers silent for longer than ``timeout`` (``keep`` and the pinned stay)."""
        for address, last in list(self._heard.items()):
            if now - last > self.timeout and address != keep and address not in self.pinned:
                self._drop(address)

    def last_heard(self, address):
        """Wall time ``address`` was last heard from (-inf: never, a pinned peer)."""
        return self._heard.get(address, -math.inf)

    def _drop(self, address):
        self._heard.pop(address, None)
        self.data.pop(address, None)
