"""MAVLink 2 signing as the endpoint and the link use it: forged, tampered and replayed frames
accepted 0 times, and the keyed client unaffected."""

import threading
import time

import numpy as np
import pytest
from loopback import Relay, client, command, hello, settled

import auvtrack
from auvtrack.links import LinkError, MavlinkLink
from auvtrack.links.frames import FrameCheck, enable_signing, pack, signing_time
from auvtrack.links.messages import CONTROLLER_SYSID, VEHICLE_SYSID, mavlink, new_mavlink, time_usec

ODIN = auvtrack.load_vehicle("odin")
KEY, WRONG = bytes(range(32)), bytes(range(1, 33))


def _signer(key, system=CONTROLLER_SYSID, component=191):
    mav = new_mavlink(system, component)
    enable_signing(mav, key)
    return mav


def _drive(address, steps=200, key=KEY):
    with MavlinkLink(ODIN, address, 0.01, signing_key=key) as link:
        states = [link.connect()]
        for k in range(steps):
            states.append(link.step(k * 0.01, np.full(8, 10.0 * np.sin(0.02 * k)), previous_psi=states[-1][5]))
    return np.array(states), link.stats


def test_the_frame_check_changes_nothing_until_a_frame_passes():
    gate = FrameCheck(KEY)
    good = _signer(KEY)
    poison = _signer(WRONG)
    poison.signing.timestamp = 2**48 - 2                       # a forgery stamped at the end of time
    frame = pack(poison, poison.heartbeat_encode(18, 8, 0, 0, 4))
    assert gate.check(frame) == (None, "signature") and gate.streams == {}
    ok = pack(good, good.heartbeat_encode(18, 8, 0, 0, 4))
    assert gate.check(ok)[0] is not None                       # the real sender is not locked out
    assert gate.check(ok) == (None, "replay")                  # the same frame again
    tampered = bytearray(pack(good, good.heartbeat_encode(18, 8, 0, 0, 4)))
    tampered[-13] ^= 1                                          # the link id
    assert gate.check(bytes(tampered)) == (None, "signature")
    swapped = bytearray(pack(good, good.heartbeat_encode(18, 8, 0, 0, 4)))
    swapped[10] ^= 0x40                                         # a payload byte
    assert gate.check(bytes(swapped)) == (None, "signature")
    assert FrameCheck(KEY).check(pack(new_mavlink(1, 1), good.heartbeat_encode(18, 8, 0, 0, 4))) == (None, "unsigned")
    old = _signer(KEY)
    old.signing.timestamp = signing_time() - 10 * 100_000      # stamped 10 s ago, before this gate
    stale = old.heartbeat_encode(18, 8, 0, 0, 4).pack(old)      # (pack() would move it to now)
    assert FrameCheck(KEY).check(stale) == (None, "replay")


def test_attacks_on_a_signed_endpoint_accepted_zero_times(endpoint):
    clean, _ = _drive(endpoint(signing_key=KEY).address)
    ep = endpoint(signing_key=KEY)
    addr = ("127.0.0.1", ep.ep.port)
    sock = client()
    try:
        poison = _signer(WRONG)
        poison.signing.timestamp = 2**48 - 2
        good = _signer(KEY)
        captured = command(good, 0.0)
        attacks = [command(poison, 0.0), command(_signer(WRONG), 0.0), captured[:-13] + bytes([1]) + captured[-12:],
                   captured[:12] + bytes([captured[12] ^ 1]) + captured[13:], command(new_mavlink(255, 191), 0.0),
                   hello(new_mavlink(255, 191))]
        for frame in attacks:
            sock.sendto(frame, addr)
        settled(lambda: ep.ep.stats["received"] >= len(attacks))
        assert ep.ep.stats["applied"] == 0
        assert ep.ep.rejected == {"signature": 4, "unsigned": 2}
        attacked, _ = _drive(ep.address)                      # the keyed client, not locked out
        np.testing.assert_array_equal(attacked, clean)
        sock.sendto(captured, addr)                          # same-endpoint replay, after that session
        # waited for by its outcome: the session's disarming may still be on its way, and counting
        # datagrams would then stop one short of the replay
        settled(lambda: ep.ep.rejected.get("replay", 0) or ep.ep.stats["applied"] > 200)
        assert ep.ep.rejected.get("replay") == 1 and ep.ep.stats["applied"] == 200, (ep.ep.rejected, ep.ep.stats)
    finally:
        sock.close()


def test_no_replay_across_restarts(endpoint):
    first = endpoint(signing_key=KEY)
    sock = client()
    try:
        signer = _signer(KEY)
        recorded = [command(signer, k * 0.01) for k in range(5)]
        for frame in recorded:
            sock.sendto(frame, ("127.0.0.1", first.ep.port))
        settled(lambda: first.ep.stats["received"] >= 5)
        assert first.ep.stats["applied"] == 5
        time.sleep(0.01)
        second = endpoint(signing_key=KEY)                    # restarted, with the same key
        for frame in recorded:
            sock.sendto(frame, ("127.0.0.1", second.ep.port))
        settled(lambda: second.ep.stats["received"] >= 5)
        assert second.ep.stats["applied"] == 0 and second.ep.rejected == {"replay": 5}
    finally:
        sock.close()


def test_a_signed_endpoint_draws_no_reply_from_the_unauthenticated(endpoint):
    ep = endpoint(signing_key=KEY)
    addr = ("127.0.0.1", ep.ep.port)
    sock = client()
    sock.settimeout(0.3)
    try:
        plain = new_mavlink(255, 191)
        arm = pack(plain, plain.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
        for frame in (hello(plain), command(plain, 0.0), arm, command(_signer(WRONG), 0.0), b"\xfd" * 40):
            sock.sendto(frame, addr)
        replies = 0
        deadline = time.monotonic() + 1.2                    # past a HEARTBEAT tick
        while time.monotonic() < deadline:
            try:
                replies += len(sock.recvfrom(65536)[0])
            except OSError:
                pass
        assert replies == 0 and len(ep.ep.peers) == 0
    finally:
        sock.close()


class Spoofer(threading.Thread):
    """Floods the link's socket with ODOMETRY for every time it will wait for: unsigned, signed
    with the wrong key, and signed with the right key but claiming to be another system."""

    def __init__(self, port, steps):
        super().__init__(daemon=True)
        self.port, self.steps, self.stop, self.sent = port, steps, threading.Event(), 0
        self.sock = client()
        self.senders = [new_mavlink(VEHICLE_SYSID, 1), _signer(WRONG, VEHICLE_SYSID, 1), _signer(KEY, 7, 1)]

    def run(self):
        while not self.stop.is_set():
            for k in range(self.steps + 1):
                for mav in self.senders:
                    msg = mav.odometry_encode(time_usec(k * 0.01), 1, 12, 50.0, 50.0, 50.0, [1, 0, 0, 0], 9, 9, 9,
                                              0, 0, 0, [float("nan")] + [0.0] * 20, [float("nan")] + [0.0] * 20)
                    self.sock.sendto(pack(mav, msg), ("127.0.0.1", self.port))
                    self.sent += 1
                if self.stop.is_set():
                    break

    def close(self):
        self.stop.set()
        self.join(timeout=5)
        self.sock.close()


@pytest.mark.parametrize("key", [KEY, None], ids=["signed", "unsigned"])
def test_the_link_ignores_spoofed_odometry(endpoint, key):
    clean, _ = _drive(endpoint(signing_key=key).address, key=key)
    ep = endpoint(signing_key=key)
    link = MavlinkLink(ODIN, ep.address, 0.01, signing_key=key)
    spoofer = Spoofer(link.sock.getsockname()[1], 200)
    spoofer.start()
    try:
        time.sleep(0.05)
        states = [link.connect()]
        for k in range(200):
            states.append(link.step(k * 0.01, np.full(8, 10.0 * np.sin(0.02 * k)), previous_psi=states[-1][5]))
    finally:
        spoofer.close()
        link.close()
    assert spoofer.sent > 600 and link.stats["ignored"] > 300
    np.testing.assert_array_equal(np.array(states), clean)


class ForgingRelay(Relay):
    """A man in the middle: forwards both ways, and answers each command first with a forged
    ODOMETRY of the time the link waits for (unsigned, or signed with the wrong key)."""

    def __init__(self, target_port, forger):
        self.forger, self.forged, self.gate = forger, 0, FrameCheck(not_before=0)
        super().__init__(target_port)

    def on_up(self, data, addr):
        msg, _ = self.gate.check(data)
        if msg is not None and msg.get_type() == "HIL_ACTUATOR_CONTROLS":
            fake = self.forger.odometry_encode(msg.time_usec + 10_000, 1, 12, 50.0, 50.0, 50.0, [1, 0, 0, 0], 9, 9, 9,
                                               0, 0, 0, [float("nan")] + [0.0] * 20, [float("nan")] + [0.0] * 20)
            self.sock_client.sendto(pack(self.forger, fake), addr)
            self.forged += 1


@pytest.mark.parametrize("key", [KEY, None], ids=["signed", "unsigned"])
def test_signing_defeats_a_man_in_the_middle(endpoint, key):
    clean, _ = _drive(endpoint(signing_key=key).address, key=key)
    ep = endpoint(signing_key=key)
    relay = ForgingRelay(ep.ep.port, _signer(WRONG, VEHICLE_SYSID, 1) if key else new_mavlink(VEHICLE_SYSID, 1))
    try:
        states, stats = _drive(relay.address, key=key)
    finally:
        relay.close()
    assert relay.forged >= 200
    if key is not None:
        np.testing.assert_array_equal(states, clean)          # every forgery ignored
        assert stats["ignored"] >= 200
    else:
        assert np.abs(states[1:, 0] - 50.0).max() == 0        # what signing is for: unsigned, it is fooled


def test_a_flood_does_not_hold_the_link_past_its_deadline(endpoint):
    # the vehicle goes away while a stranger floods the link's socket: LinkError within give_up_s
    ep = endpoint()
    link = MavlinkLink(ODIN, ep.address, 0.01, give_up_s=1.0)
    spoofer = Spoofer(link.sock.getsockname()[1], 50)
    try:
        link.connect()
        ep.close()
        spoofer.start()
        start = time.monotonic()
        with pytest.raises(LinkError, match="no ODOMETRY from the vehicle"):
            link.step(0.0, np.zeros(8))
        assert time.monotonic() - start < 1.6 and spoofer.sent > 100
    finally:
        spoofer.close()
        link.close()
