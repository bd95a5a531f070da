"""MAVLink 2 frames, checked before pymavlink decodes them, and packed with a sequence number.

pymavlink decodes whatever it is given and leaves two rules to its caller:

- the framing rules of MAVLink 2: a MAVLink 1 frame (magic ``0xFE``) or a frame with an
  incompatibility flag this side does not know must be dropped (MAVLink 2 serialisation,
  "incompat_flags"); ``MAVLink.pack`` does not advance the sequence number (only ``send``
  does, and it needs a file), so every frame would carry ``seq = 0``;
- sound signing: its ``check_signature`` stores a stream's timestamp *before* it verifies the
  signature (one forged frame stamped ``2**48 - 1`` locks the real sender out for good), and
  it accepts a new stream up to a minute older than its own clock, so frames recorded from
  one session are accepted by an endpoint restarted with the same key.

:class:`FrameCheck` does both checks itself and changes no state until a frame has passed
every one: the signature (SHA-256 of the key and the frame, MAVLink 2 message signing),
then the timestamp (strictly later than the stream's last, and a new stream stamped no
earlier than the moment the checker was made), then pymavlink's decode (CRC, payload). Its
own pymavlink decoder carries no key, so pymavlink's signing code never runs.
"""

import hashlib
import time

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["FrameCheck", "pack", "signing_time", "enable_signing", "REASONS"]

MAGIC_V2 = 0xFD
MAGIC_V1 = 0xFE
IFLAG_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
HEADER_LEN = 10
CRC_LEN = 2
SIGNATURE_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN
_SIGNING_EPOCH = 1420070400  # 2015-01-01 00:00 UTC: MAVLink 2 signing timestamps count 10 us from here

#: Why :meth:`FrameCheck.check` refuses a frame.
REASONS = {
    "malformed": "not a MAVLink 2 frame (short, wrong length, bad CRC or payload)",
    "mavlink1": "a MAVLink 1 frame: this link speaks MAVLink 2 only",
    "incompat_flags": "an incompatibility flag this side does not know (MAVLink 2 says drop it)",
    "unknown_message": "a message id the common dialect does not define",
    "unsigned": "unsigned, and a signing key is set",
    "signature": "the signature does not verify with the key",
    "replay": "signed, but stamped no later than the stream's last frame, or before this side started",
}


def signing_time(now=None):
    """MAVLink 2 signing timestamp (units of 10 us since 2015-01-01) of ``now`` (``time.time()``)."""
    return int(((time.time() if now is None else now) - _SIGNING_EPOCH) * 1e5)


def enable_signing(mav, key):
    """Sign every frame that ``mav`` packs with the 32-byte ``key`` (link id 0)."""
    if len(key) != 32:
        raise ValueError(f"a MAVLink 2 signing key has 32 bytes (got {len(key)})")
    mav.signing.secret_key = bytes(key)
    mav.signing.sign_outgoing = True
    mav.signing.link_id = 0
    mav.signing.timestamp = signing_time()


def pack(mav, msg):
    """The bytes of one frame of ``msg``, and ``mav``'s sequence number advanced.

    A signed frame's timestamp is never behind the wall clock (MAVLink 2 signing asks for a
    timestamp that tracks real time), so a receiver started later accepts it.
    """
    if mav.signing.sign_outgoing:
        mav.signing.timestamp = max(mav.signing.timestamp, signing_time())
    data = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    mav.total_packets_sent += 1
    mav.total_bytes_sent += len(data)
    return data


class FrameCheck:
    """The gate every received datagram passes before anything reads it.

    Parameters
    ----------
    key : bytes, optional
        32-byte signing key: only frames signed with it pass. None: unsigned frames pass (and
        signed ones, their signature unchecked).
    not_before : int, optional
        Signing timestamp before which a new stream's first frame is a replay (default: now,
        so nothing recorded before this checker existed is accepted).

    Attributes
    ----------
    streams : dict
        ``(link_id, system, component) -> last accepted timestamp``.
    """

    def __init__(self, key=None, not_before=None):
        if key is not None and len(key) != 32:
            raise ValueError(f"a MAVLink 2 signing key has 32 bytes (got {len(key)})")
        self.key = None if key is None else bytes(key)
        self.not_before = signing_time() if not_before is None else int(not_before)
        self.streams = {}
        self._decoder = mavlink.MAVLink(None)

    def check(self, data):
        """``(message, None)`` for a frame that passes, ``(None, reason)`` otherwise.

        ``reason`` is a key of :data:`REASONS`. A frame that does not pass changes nothing.
        """
        n = len(data)
        if n < HEADER_LEN + CRC_LEN:
            return None, "malformed"
        if data[0] == MAGIC_V1:
            return None, "mavlink1"
        if data[0] != MAGIC_V2:
            return None, "malformed"
        incompat = data[2]
        if incompat & ~IFLAG_SIGNED:
            return None, "incompat_flags"
        signed = bool(incompat & IFLAG_SIGNED)
        if n != HEADER_LEN + data[1] + CRC_LEN + (SIGNATURE_LEN if signed else 0):
            return None, "malformed"
        stream = timestamp = None
        if self.key is not None:
            if not signed:
                return None, "unsigned"
            if hashlib.sha256(self.key + bytes(data[:-6])).digest()[:6] != bytes(data[-6:]):
                return None, "signature"
            stream = (data[-SIGNATURE_LEN], data[5], data[6])
            timestamp = int.from_bytes(data[-12:-6], "little")
            last = self.streams.get(stream)
            if timestamp <= (self.not_before - 1 if last is None else last):
                return None, "replay"
        try:
            msg = self._decoder.decode(bytearray(data))
        except Exception:  # noqa: BLE001 - MAVError, struct.error, IndexError on garbage
            return None, "malformed"
        if msg.get_type().startswith("UNKNOWN"):
            return None, "unknown_message"
        if msg.get_msgId() < 0 or msg.get_type() == "BAD_DATA":
            return None, "malformed"
        if stream is not None:
            self.streams[stream] = timestamp      # only now: a refused frame changed nothing
        return msg, None
