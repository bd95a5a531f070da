"""The endpoint's peers: who has sent it a valid frame lately, and what each may be sent.

A peer is a UDP address. Only a frame that passed the endpoint's checks (and, with a key, its
signature) makes or refreshes one, so garbage and forgeries take no place and earn nothing.

Room. A peer silent for ``timeout`` seconds is forgotten. When the table is full, a newcomer
takes the place of the peer heard from longest ago among those that do not *speak*; a peer
speaks when it has sent at least two frames and the last one less than :data:`SPEAKING_S` ago
(a ground station's 1 Hz HEARTBEAT, a controller's commands). The session's peer (``keep``) and
a peer that speaks are never evicted: strays take each other's places, not theirs, and while
every place is held by a peer that speaks, a newcomer is not admitted (its frames are not
handled) until one falls silent. Pinned peers (``serve --out``: a ground station listening on
a port) are never forgotten and take no place.

Output budget. Every valid frame of ``b`` bytes from a peer credits it with
``amplification * b`` bytes (at most ``credit_cap`` held), and every frame sent to it spends
its length; a frame the credit does not cover is not sent. So whatever a peer asks for, it is
sent at most ``amplification`` bytes per byte it has sent, replies, streams and announcements
together; a datagram that fails the checks earns no byte for anyone. Pinned peers, named by
the operator, have no budget.
"""

import math

__all__ = ["PeerTable", "AMPLIFICATION", "CREDIT_CAP", "SPEAKING_S"]

#: Most bytes sent to a peer per byte of valid frames received from it. A ground station's
#: HEARTBEAT (21 bytes, once a second) earns 10.7 kB/s, three times the default streams.
AMPLIFICATION = 512
#: Most credit a peer holds (bytes): a peer cannot save up for a burst beyond this.
CREDIT_CAP = 65536
#: A peer that has sent two frames or more, the last less than this long ago (s), speaks.
SPEAKING_S = 3.0


class PeerTable:
    """Addresses heard from lately, each with the time last heard, a budget and a payload.

    Parameters
    ----------
    make : callable
        ``make(address)`` -> the payload of a new peer.
    capacity : int
        Most peers kept besides the pinned ones (16: ArduPilot's MAVLink routing table holds 20).
    timeout : float
        Forget a peer silent for this long (s of wall time).
    pinned : sequence of tuple
        Addresses always served, heard from or not, without a budget.
    amplification : float
        Bytes a peer may be sent per byte of valid frames it sent.
    credit_cap : float
        Most bytes of credit a peer holds.
    """

    def __init__(self, make, capacity=16, timeout=10.0, pinned=(), amplification=AMPLIFICATION,
                 credit_cap=CREDIT_CAP):
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1 (got {capacity})")
        self.make, self.capacity, self.timeout = make, int(capacity), float(timeout)
        self.amplification, self.credit_cap = float(amplification), float(credit_cap)
        self.pinned = tuple(pinned)
        self._heard = {}          # address -> (wall time last heard, frames heard)
        self._credit = {}         # address -> bytes it may still be sent
        self.data = {a: make(a) for a in self.pinned}

    def __len__(self):
        return len(self.data)

    def __iter__(self):
        return iter(list(self.data))

    def __contains__(self, address):
        return address in self.data

    def speaks(self, address, now):
        """Whether ``address`` has sent two frames or more, the last within :data:`SPEAKING_S`."""
        last, frames = self._heard.get(address, (-math.inf, 0))
        return frames >= 2 and now - last < SPEAKING_S

    def heard(self, address, now, nbytes=0, keep=None):
        """Record a valid frame of ``nbytes`` from ``address`` at ``now``.

        Returns
        -------
        bool
            False if the table is full of peers that may not be evicted (``keep``, the pinned
            and those that speak): the frame is then not to be handled.
        """
        if address not in self.data:
            unpinned = [a for a in self._heard if a not in self.pinned]
            if len(unpinned) >= self.capacity:
                candidates = [a for a in unpinned if a != keep and not self.speaks(a, now)]
                if not candidates:
                    return False
                self._drop(min(candidates, key=lambda a: self._heard[a][0]))
            self.data[address] = self.make(address)
        frames = self._heard.get(address, (now, 0))[1]
        self._heard[address] = (now, frames + 1)
        self._credit[address] = min(self.credit_cap, self._credit.get(address, 0.0) + self.amplification * nbytes)
        return True

    def spend(self, address, nbytes):
        """Take ``nbytes`` from the budget of ``address``; False (nothing taken) if it does not cover them."""
        if address in self.pinned:
            return True
        credit = self._credit.get(address, 0.0)
        if credit < nbytes:
            return False
        self._credit[address] = credit - nbytes
        return True

    def expire(self, now, keep=None):
        """Forget the peers silent for longer than ``timeout`` (``keep`` and the pinned stay)."""
        for address, (last, _) in list(self._heard.items()):
            if now - last > self.timeout and address != keep and address not in self.pinned:
                self._drop(address)

    def last_heard(self, address):
        """Wall time ``address`` was last heard from (-inf: never, a pinned peer)."""
        return self._heard.get(address, (-math.inf, 0))[0]

    def _drop(self, address):
        self._heard.pop(address, None)
        self._credit.pop(address, None)
        if address not in self.pinned:
            self.data.pop(address, None)
