"""The endpoint's peers: who has sent it a valid frame lately, and so gets its telemetry.

A peer is a UDP address. Only a frame that passed the endpoint's checks (and, with a key, its
signature) makes or refreshes one, so garbage and forgeries take no place. A peer silent for
``timeout`` seconds is forgotten; when the table is full, the one heard from longest ago makes
room (never the session's), so strays can delay a newcomer by one frame at most, never lock it
out.
"""

__all__ = ["PeerTable"]


class PeerTable:
    """Addresses heard from lately, with the time each was last heard and its telemetry count.

    Parameters
    ----------
    capacity : int
        Most peers kept (16: ArduPilot's MAVLink routing table holds 20).
    timeout : float
        Forget a peer silent for this long (s of wall time).
    """

    def __init__(self, capacity=16, timeout=10.0):
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1 (got {capacity})")
        self.capacity, self.timeout = int(capacity), float(timeout)
        self._heard = {}          # address -> wall time last heard
        self.sent = {}            # address -> telemetry frames sent to it

    def __len__(self):
        return len(self._heard)

    def __iter__(self):
        return iter(list(self._heard))

    def __contains__(self, address):
        return address in self._heard

    def heard(self, address, now, keep=None):
        """Record a valid frame from ``address`` at ``now``; ``keep`` is never evicted."""
        if address not in self._heard and len(self._heard) >= self.capacity:
            candidates = [a for a in self._heard if a != keep]
            if candidates:
                self._drop(min(candidates, key=self._heard.get))
        self._heard[address] = now
        self.sent.setdefault(address, 0)

    def expire(self, now, keep=None):
        """Forget the peers silent for longer than ``timeout`` (``keep`` stays)."""
        for address, last in list(self._heard.items()):
            if now - last > self.timeout and address != keep:
                self._drop(address)

    def _drop(self, address):
        self._heard.pop(address, None)
        self.sent.pop(address, None)
