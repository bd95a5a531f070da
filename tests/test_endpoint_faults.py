"""A vehicle that never dies: any in-range command for ever, vehicle files refused with the field
named, a diverged state reset, 10,000 fuzzed datagrams, and MAVLink conformance on the wire."""

import math
import re
import threading
import time

import numpy as np
import pytest
from loopback import Relay, client, command, hello

import auvtrack
from auvtrack.apps.cli import main
from auvtrack.apps.sitl import start_endpoint, stop_endpoint
from auvtrack.links import LinkError, MavlinkLink
from auvtrack.links.frames import FrameCheck, pack
from auvtrack.links.messages import CONTROLLER_SYSID, mavlink, new_mavlink
from auvtrack.plant import VEHICLE_DIR

ODIN = auvtrack.load_vehicle("odin")
ODIN_TOML = (VEHICLE_DIR / "odin.toml").read_text()


def _variant(tmp_path, name, edit):
    path = tmp_path / f"{name}.toml"
    path.write_text(edit(ODIN_TOML))
    auvtrack.load_vehicle(str(path))             # a vehicle file the loader accepts ...
    return str(path)


def _seventeen_thrusters(text):
    first = text[text.index("[[thrusters]]"):text.index("[[thrusters]]", text.index("[[thrusters]]") + 1)]
    return text + "\n" + first * 9


VARIANTS = {
    "seventeen": (_seventeen_thrusters, r"thrusters: 17 thrusters, but HIL_ACTUATOR_CONTROLS carries 16"),
    "huge_thrust": (lambda t: t.replace("u_max = { value = 150.0", "u_max = { value = 1e11", 1),
                    r"thrusters\[0\]\.u_max = 1e\+11 N would accelerate"),
    "huge_damping": (lambda t: re.sub(r"linear_damping = \{ value = \[20\.0", "linear_damping = { value = [1e7", t),
                     r"hydrodynamics\.linear_damping\[0\] = 1e\+07 gives a damping time constant"),
    "huge_buoyancy": (lambda t: t.replace("buoyancy = { value = 1227.2", "buoyancy = { value = 1e9"),
                      r"rigid_body\.buoyancy = 1e\+09 N"),
}


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_vehicle_files_the_endpoint_cannot_serve_are_refused_by_field(tmp_path, capsys, name):
    edit, message = VARIANTS[name]
    path = _variant(tmp_path, name, edit)            # ... but the endpoint cannot serve
    assert main(["serve", "--vehicle", path, "--port", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(message, err[0]), err


@pytest.mark.slow
def test_a_pitch_over_command_for_60_s_and_a_summary_on_sigterm():
    # the command, which made 'serve' exit 2 at t = 6.2 s on the Euler model
    proc, address = start_endpoint("line")
    controls = np.zeros(8)
    controls[4], controls[6] = -150.0, 150.0
    try:
        with MavlinkLink(ODIN, address, 0.01) as link:
            x = link.connect()
            pitches = []
            for k in range(6000):
                x = link.step(k * 0.01, controls, previous_psi=x[5])
                pitches.append(x[4])
        assert np.all(np.isfinite(x)) and max(np.abs(pitches)) > math.radians(89)
    finally:
        summary, code = stop_endpoint(proc)
    assert code == 0 and summary["applied"] == 6000 and summary["vehicle_time_s"] == pytest.approx(60.0)
    assert summary["resets"] == 0 and summary["rejected"] == 0


def test_a_diverging_vehicle_is_reset_and_the_endpoint_lives_on(tmp_path, endpoint, monkeypatch):
    # quadratic damping of 1e9 blows up explicit RK4 as soon as the vehicle moves. Every endpoint
    # refuses such a file at start-up (check_servable's stiffness check, tests/test_vehicle_flyable.py);
    # that check is switched off here, so that the net under it, the reset, is what is tested
    monkeypatch.setattr("auvtrack.hil.servable.check_integrable", lambda vehicle, dt: None)
    path = _variant(tmp_path, "stiff", lambda t: re.sub(r"quadratic_damping = \{ value = \[93\.0",
                                                         "quadratic_damping = { value = [1e9", t))
    ep = endpoint(vehicle=path)
    with pytest.raises(LinkError, match=r"the vehicle says: diverged at t = \d+\.\d+ s; vehicle reset to t = 0"):
        with MavlinkLink(ODIN, ep.address, 0.01) as link:
            link.connect()
            for k in range(500):
                link.step(k * 0.01, np.full(8, 150.0))
    s = ep.ep.summary()
    assert s["resets"] == 1 and s["sessions_ended"] == {"diverged": 1} and np.all(np.isfinite(ep.ep.body.x))
    with MavlinkLink(ODIN, ep.address, 0.01) as link:       # a new session from eta0 at t = 0
        x0 = link.connect()
        x1 = link.step(0.0, np.zeros(8))
    np.testing.assert_allclose(x0[:3], ep.ep.body.x0[:3], atol=1e-6)
    assert np.all(np.isfinite(x1))


def _fuzz_frames(rng, n):
    """``n`` datagrams: random bytes, and valid frames of many kinds mutated (bit flips,
    truncation, extension, header fields). No arming among them: unsigned, the first to arm a
    free vehicle takes it, by design."""
    stranger = new_mavlink(CONTROLLER_SYSID, 191)
    bases = [command(stranger, 0.37), hello(stranger),
             pack(stranger, stranger.command_long_encode(1, 1, 511, 0, 30, 1e5, 0, 0, 0, 0, 0)),
             pack(stranger, stranger.command_long_encode(1, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0)),   # disarm
             pack(stranger, stranger.param_request_list_encode(1, 1)),
             pack(stranger, stranger.attitude_encode(1, 0.1, 0.2, 0.3, 0, 0, 0)),
             pack(stranger, stranger.statustext_encode(6, b"hello"))]
    frames = []
    for i in range(n):
        kind = i % 5
        if kind == 0:
            frames.append(rng.bytes(int(rng.integers(0, 300))))
            continue
        f = bytearray(bases[int(rng.integers(len(bases)))])
        if kind == 1:
            for _ in range(int(rng.integers(1, 6))):
                j = int(rng.integers(len(f)))
                f[j] ^= 1 << int(rng.integers(8))
        elif kind == 2:
            f = f[:int(rng.integers(len(f)))]
        elif kind == 3:
            f += rng.bytes(int(rng.integers(1, 40)))
        else:
            f[int(rng.integers(1, 10))] = int(rng.integers(256))      # a header field
        frames.append(bytes(f))
    return frames


def test_fuzz_10000_datagrams_nothing_applied_and_a_later_run_unchanged(endpoint, rng):
    def session(address):
        with MavlinkLink(ODIN, address, 0.01) as link:
            xs = [link.connect()]
            for k in range(100):
                xs.append(link.step(k * 0.01, np.full(8, 20.0), previous_psi=xs[-1][5]))
        return np.array(xs)

    clean = session(endpoint().address)
    ep = endpoint()
    addr = ("127.0.0.1", ep.ep.port)
    frames = _fuzz_frames(rng, 10_000)
    sock = client()
    start = time.monotonic()
    try:
        for i in range(0, len(frames), 200):          # paced, so the kernel's buffer never drops one
            for f in frames[i:i + 200]:
                sock.sendto(f, addr)
            while ep.ep.stats["received"] < min(i + 200, len(frames)) and time.monotonic() - start < 10:
                time.sleep(0.001)
    finally:
        sock.close()
    s = ep.ep.summary()
    assert s["received"] == 10_000 and time.monotonic() - start < 10
    assert s["applied"] == s["armed"] == s["repeated"] == 0 and not s["session_active"]
    outcomes = ("applied", "repeated", "hello", "armed", "disarmed", "acked", "answered", "piloted")
    assert s["rejected"] == sum(s["rejected_by_reason"].values())
    assert s["rejected"] + sum(s[k] for k in outcomes) == 10_000        # every datagram counted, by reason
    assert s["rejected_by_reason"]["malformed"] > 5_000
    np.testing.assert_array_equal(session(ep.address), clean)


def test_sequence_numbers_advance_and_attitude_yaw_is_wrapped(endpoint):
    # a spinning vehicle (yaw thrust for 20 s: psi passes +-pi several times); the link's traffic
    # recorded on the wire both ways, and a ground station watching
    ep = endpoint()
    relay = Relay(ep.ep.port)
    watcher, watched, done = client(), [], threading.Event()
    watcher.settimeout(0.2)
    station = new_mavlink(200, 1)

    def watch():                                               # read as it comes: the kernel's
        said = time.monotonic()                                # buffer holds a few hundred only
        while not done.is_set():
            if time.monotonic() - said > 1.0:                  # a ground station's HEARTBEAT, 1 Hz
                watcher.sendto(hello(station), ("127.0.0.1", ep.ep.port))
                said = time.monotonic()
            try:
                watched.append(watcher.recvfrom(65536)[0])
            except OSError:
                pass
    reader = threading.Thread(target=watch, daemon=True)
    reader.start()
    watcher.sendto(hello(station), ("127.0.0.1", ep.ep.port))
    no_odometry = station.command_long_encode(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                              mavlink.MAVLINK_MSG_ID_ODOMETRY, -1, 0, 0, 0, 0, 0)
    watcher.sendto(pack(station, no_odometry), ("127.0.0.1", ep.ep.port))   # within its budget, at 10x
    try:
        with MavlinkLink(ODIN, relay.address, 0.01) as link:
            x = link.connect()
            for k in range(2000):
                x = link.step(k * 0.01, np.array([150.0] * 4 + [0.0] * 4), previous_psi=x[5])
        assert x[5] > 4 * math.pi                              # the link's heading keeps counting
        time.sleep(0.3)
    finally:
        done.set()
        reader.join(timeout=5)
        relay.close()
        watcher.close()
    up = [f[4] for f in relay.up]                              # the link: one sender, nothing lost
    assert len(up) > 2000 and all((b - a) % 256 == 1 for a, b in zip(up, up[1:], strict=False))
    for frames in (relay.down, watched):                       # the vehicle's one counter, shared by
        seqs = [f[4] for f in frames]                          # its two peers: it advances, gaps and all
        assert len(seqs) > 200 and all((b - a) % 256 != 0 for a, b in zip(seqs, seqs[1:], strict=False))
    gate = FrameCheck(not_before=0)
    yaws = [m.yaw for m in (gate.check(f)[0] for f in watched) if m is not None and m.get_type() == "ATTITUDE"]
    assert len(yaws) >= 150 and all(-math.pi < y <= math.pi for y in yaws)
    assert max(yaws) - min(yaws) > 6                          # it really went round
