"""Software-in-the-loop over real UDP sockets on loopback (ephemeral ports, closed in teardown)."""

import select
import socket
import time

import numpy as np
import pytest

import auvtrack
from auvtrack.experiments import run
from auvtrack.links import LinkError, MavlinkLink
from auvtrack.links.frames import FrameCheck, enable_signing, pack
from auvtrack.links.messages import CONTROLLER_SYSID, LOCKSTEP_FLAG, new_mavlink, time_usec
from auvtrack.apps.sitl import start_endpoint, stop_endpoint
from loopback import Relay, client as _client, command as _command, hello as _hello, odometry as _odometry, settled


@pytest.fixture(scope="module")
def in_process():
    return run("line", "apism", duration=20.0, method="fused")


def _same(a, b, tol=1e-4):
    for sig in ("eta", "nu"):
        assert np.abs(a.signals[sig] - b.signals[sig]).max() < tol, sig


def test_lockstep_sitl_equals_in_process_run(endpoint, in_process):
    ep = endpoint()
    sitl = run("line", "apism", duration=20.0, link_address=ep.address)
    _same(sitl, in_process)
    assert sitl.feedback == "sitl" and sitl.options["link"]["steps"] == 2001
    # the endpoint counts a command after answering it: the last count may trail the last reply
    assert settled(lambda: ep.ep.stats["applied"] == 2001) and ep.ep.stats["rejected"] == 0


def test_lockstep_sitl_anitsmc_amplifies_the_wire_rounding(endpoint):
    # ANITSMC's tau1 ~ nu~^(1/3) has an unbounded slope at 0 (the chattering of claims.md), so
    # the float32 rounding of the wire (1e-7 relative) grows to a few 1e-4 in 20 s: the same
    # trajectory, to a looser bound than APISM's.
    ep = endpoint()
    sitl = run("line", "anitsmc", duration=20.0, link_address=ep.address)
    ref = run("line", "anitsmc", duration=20.0, method="fused")
    _same(sitl, ref, tol=1e-3)
    assert np.abs(sitl.signals["eta"][:3] - ref.signals["eta"][:3]).max() < 1e-4


def test_lockstep_sitl_through_a_lossy_relay(endpoint, in_process):
    ep = endpoint()
    relay = Relay(ep.ep.port, drop=0.1)
    try:
        sitl = run("line", "apism", duration=20.0, link_address=relay.address, link_options={"retry_s": 0.005})
        link = sitl.options["link"]
        # Exact accounting, whatever the timing: every datagram the link sent (the arming, one command
        # per step, the retransmissions, the disarming at close) either reached the endpoint or was
        # dropped by the relay. The relay keeps forwarding until it has: the disarming (or a last
        # retransmission) may still sit in its socket when run() returns.
        sent = 1 + link["steps"] + link["retransmissions"] + 1
        settled(lambda: ep.ep.stats["received"] + relay.dropped[0] >= sent)
    finally:
        relay.close()
    _same(sitl, in_process)
    up, down = relay.dropped[0], relay.dropped_down_odometry
    assert up > 100 and down > 100                       # both directions really lost datagrams
    stats = ep.ep.stats
    assert stats["received"] == sent - up
    assert stats["applied"] == link["steps"] == 2001      # nothing applied twice
    assert stats["rejected"] == 0 and stats["armed"] >= 1 and stats["disarmed"] <= 1
    assert stats["received"] == stats["applied"] + stats["repeated"] + stats["armed"] + stats["disarmed"], stats
    # Each transmission that arrives gets one ODOMETRY; a step ends on the first that comes back.
    # So a lost command or a lost reply costs a retransmission, and a lost reply means the
    # command came again and was answered without being applied again (COMMAND_ACK, ATTITUDE
    # and LOCAL_POSITION_NED also cross the relay, and their loss asks for nothing).
    lost_disarm = 1 - stats["disarmed"]
    assert link["retransmissions"] >= up - lost_disarm + down
    assert stats["repeated"] + stats["armed"] - 1 == link["retransmissions"] - (up - lost_disarm)


def test_every_bad_input_is_rejected_and_counted(endpoint):
    ep = endpoint()
    addr = ("127.0.0.1", ep.ep.port)
    sock, mav = _client(), new_mavlink(CONTROLLER_SYSID, 191)
    try:
        sock.sendto(_hello(mav), addr)
        assert _odometry(sock, at=0.0).time_usec == 0
        good = _command(mav, 0.0)
        corrupt = bytearray(good)
        corrupt[-1] ^= 0xFF                                                   # bad CRC
        other = new_mavlink(42, 1)                                             # unexpected system id
        bad = [
            (b"\x00garbage\xff" * 3, "malformed"),
            (good[:10], "malformed"),                                          # truncated frame
            (bytes(corrupt), "malformed"),
            (pack(mav, mav.attitude_encode(0, 0, 0, 0, 0, 0, 0)), "type"),     # another message type
            (_command(mav, 0.0, [float("nan")] + [0.0] * 7), "nonfinite"),
            (_command(mav, 0.0, [float("inf")] + [0.0] * 7), "nonfinite"),
            (_command(mav, 0.0, [1.5] + [0.0] * 7), "range"),
            (_command(other, 0.0), "sysid"),
            (_command(mav, 0.05), "no_session"),                               # future, and no session yet
            (_command(mav, 0.0, flags=0), "not_lockstep"),
            (_command(mav, 0.0, flags=LOCKSTEP_FLAG | 4), "flags"),            # a bit no one defined
            (b"\xfe" + good[1:], "mavlink1"),
            (good[:2] + bytes([0x02]) + good[3:], "incompat_flags"),
        ]
        for data, _ in bad:
            sock.sendto(data, addr)
        sock.sendto(good, addr)                                                # the valid stream goes on
        assert _odometry(sock, at=0.01).time_usec == time_usec(0.01)
        sock.sendto(_command(mav, 0.0), addr)                                  # a retransmission: not re-applied
        assert _odometry(sock, at=0.01).time_usec == time_usec(0.01)
        sock.sendto(_command(mav, 0.01), addr)
        assert _odometry(sock, at=0.02).time_usec == time_usec(0.02)
        sock.sendto(_command(mav, 0.0), addr)                                  # stale: two steps back
        sock.sendto(_command(mav, 0.02), addr)
        assert _odometry(sock, at=0.03).time_usec == time_usec(0.03)
        time.sleep(0.05)
        s = ep.ep.summary()
        want = {}
        for _, why in bad:
            want[why] = want.get(why, 0) + 1
        want["time"] = 1                                                       # the stale one
        assert s["rejected_by_reason"] == want
        assert s["applied"] == 3 and s["repeated"] == 1
        assert np.all(np.isfinite(ep.ep.x))
    finally:
        sock.close()


def test_signing_required_for_commands(endpoint):
    key, wrong = bytes(range(32)), bytes(range(1, 33))
    ep = endpoint(signing_key=key)
    addr = ("127.0.0.1", ep.ep.port)
    sock = _client()
    try:
        plain = new_mavlink(CONTROLLER_SYSID, 191)
        forged = new_mavlink(CONTROLLER_SYSID, 191)
        enable_signing(forged, wrong)
        signed = new_mavlink(CONTROLLER_SYSID, 191)
        enable_signing(signed, key)
        sock.sendto(_hello(plain), addr)                   # a signed endpoint answers only signed frames
        sock.sendto(_command(plain, 0.0), addr)
        sock.sendto(_command(forged, 0.0), addr)
        sock.sendto(_command(signed, 0.0), addr)
        reply = _odometry(sock, key)
        assert reply.time_usec == time_usec(0.01)
        time.sleep(0.05)
        assert ep.ep.summary()["rejected_by_reason"] == {"unsigned": 2, "signature": 1}
        assert ep.ep.stats["applied"] == 1
    finally:
        sock.close()


def test_realtime_rates_and_command_timeout(endpoint):
    ep = endpoint(mode="realtime", dt=0.01, publish_hz=50.0, command_timeout=0.3)
    addr = ("127.0.0.1", ep.ep.port)
    sock, mav = _client(), new_mavlink(CONTROLLER_SYSID, 191)
    try:
        sock.sendto(_hello(mav), addr)
        _odometry(sock)
        sock.sendto(pack(mav, mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)), addr)   # arm: a session
        _odometry(sock)
        t0, steps0, stamps = time.monotonic(), ep.ep.physics_steps, []
        next_cmd = t0
        while time.monotonic() - t0 < 3.0:
            if time.monotonic() >= next_cmd:
                sock.sendto(_command(mav, time.monotonic() - t0, [0.2] * 8, flags=0), addr)
                next_cmd += 0.02
            ready, _, _ = select.select([sock], [], [], 0.005)
            if ready:
                msg, _ = FrameCheck().check(sock.recvfrom(65536)[0])
                if msg.get_type() == "ODOMETRY":
                    stamps.append(msg.time_usec)
        wall = time.monotonic() - t0
        steps = ep.ep.physics_steps - steps0
        # behaviour, whatever the machine's load: the vehicle's clock never runs ahead of the wall
        # clock and catches up after a stall (the endpoint wakes at least every 0.1 s); telemetry
        # never bursts above its rate; the vehicle time it reports only moves forward
        assert steps <= wall / 0.01 + 2, steps
        assert steps >= (wall - 0.5) / 0.01, steps
        assert 0 < len(stamps) <= 50.0 * wall + 2, len(stamps)
        assert all(b > a for a, b in zip(stamps, stamps[1:]))
        assert np.allclose(ep.ep.u, 0.2 * 150.0)                       # the held command
        time.sleep(0.5)                                                 # commands stop: timeout 0.3 s
        assert np.all(ep.ep.u == 0.0)
        sock.sendto(_command(mav, 5.0, [0.1] * 8, flags=0), addr)       # and resume
        time.sleep(0.1)
        assert np.allclose(ep.ep.u, 15.0)
    finally:
        sock.close()


def test_killed_endpoint_raises_within_2_s():
    proc, address = start_endpoint("line")
    link = MavlinkLink(auvtrack.load_vehicle("odin"), address, 0.01, give_up_s=1.5)
    try:
        link.connect()
        for k in range(5):
            link.step(k * 0.01, np.zeros(8))
        proc.kill()
        proc.wait(timeout=5)
        start = time.monotonic()
        with pytest.raises(LinkError, match="endpoint is gone"):
            link.step(0.05, np.zeros(8))
        assert time.monotonic() - start < 2.0
    finally:
        link.close()
        if proc.poll() is None:
            proc.kill()
        proc.communicate()


def test_sigterm_exits_0_and_frees_the_port():
    proc, address = start_endpoint("line")
    port = int(address.rsplit(":", 1)[1])
    summary, code = stop_endpoint(proc)
    assert code == 0 and summary["rejected"] == 0 and "received" in summary
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", port))                                     # free again
    finally:
        s.close()


@pytest.mark.parametrize("address, match", [("tcp:localhost", "udpout:HOST:PORT"), ("udpout:127.0.0.1:99999", "1..65535"),
                                            ("udpout:127.0.0.1:0", "1..65535"), ("udpout:no.such.host.invalid:5", "resolve")])
def test_bad_address(address, match):
    with pytest.raises(ValueError, match=match):
        MavlinkLink(auvtrack.load_vehicle("odin"), address, 0.01)
