"""``auvtrack serve --firmware ardusub``: the vehicle answers as ArduSub does.

Real pymavlink frames over real loopback sockets to an endpoint the test steps (its clock is the
test's, so timeouts are exact; :mod:`stations`). ArduPilot's numbers are written down here from
its source, not taken from auvtrack's code:

- ``ArduSub/mode.h``: MANUAL 19, STABILIZE 0, ALT_HOLD 2, AUTO 3, GUIDED 4, SURFACE 9, POSHOLD 16.
- ``ArduSub/GCS_Mavlink.cpp`` (``base_mode``): STABILIZE_ENABLED | MANUAL_INPUT_ENABLED |
  CUSTOM_MODE_ENABLED, GUIDED_ENABLED in AUTO/GUIDED/POSHOLD, SAFETY_ARMED when armed.
- ``libraries/AP_Motors/AP_Motors6DOF.cpp``: the SUB_FRAME_VECTORED_6DOF rows; ``1500 + 400 out``.
- ``ArduSub/radio.cpp``: channel 1 pitch, 2 roll, 3 throttle, 4 yaw, 5 forward, 6 lateral.
- ``libraries/RC_Channel/RC_Channel.cpp``: ``norm_input = (pwm - 1500) / 400`` at the defaults.
- ``libraries/RC_Channel/RC_Channels.cpp``: ``RC_OVERRIDE_TIME`` 3 s.
- ``libraries/SRV_Channel/SRV_Channel.h``: motors 33..40, RCIN1..16 51..66.
- ``libraries/GCS_MAVLink/GCS_Common.cpp``: overrides from ``SYSID_MYGCS`` (255) only; on
  channels 1-8 ``UINT16_MAX`` leaves a channel alone and 0 releases it.
- ``libraries/RC_Channel/RC_Channel.cpp`` (``RC_Channel::update``): no override and no RC receiver
  ever seen, ``radio_in`` is left as it was; ``libraries/SRV_Channel/SRV_Channel_aux.cpp``
  (``SRV_Channel::output_ch``): an ``RCINn`` output carries ``radio_in`` armed or not.
- ``ArduSub/joystick.cpp`` (``transform_manual_control_to_rc_override``): ``MANUAL_CONTROL`` as
  overrides of channels 1-11, ``0.4 gain`` per 1000 of ``x``, ``y``, ``r``; ``JS_GAIN_DEFAULT`` 0.5.
- ``ArduSub/Parameters.cpp``, ``ArduSub/failsafe.cpp``: ``FS_GCS_ENABLE`` 0 disabled, 1 warn only,
  2 disarm, 3 ALT_HOLD, 4 SURFACE.
"""

import importlib.util
import re
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from stations import Stations
from test_ground_stations import MavProxy

from auvtrack.apps import cli
from auvtrack.apps.sitl import start_endpoint, stop_endpoint
from auvtrack.hil.autopilot import Autopilot
from auvtrack.hil.endpoint import DISTURBANCES, VehicleEndpoint
from auvtrack.hil.rc_input import RcInput
from auvtrack.hil.simulated_vehicle import SimulatedVehicle
from auvtrack.links.frames import FrameCheck, pack
from auvtrack.links.messages import LOCKSTEP_FLAG, mavlink, new_mavlink, time_usec
from auvtrack.plant import load_vehicle
from auvtrack.testing import free_udp_port

M = mavlink
HEAVY = load_vehicle("bluerov2_heavy")
DT = 0.01
ETA0 = (0.0, 0.0, 5.0, 0.0, 0.0, 0.0)
# AP_Motors6DOF.cpp, SUB_FRAME_VECTORED_6DOF: roll, pitch, yaw, throttle, forward, lateral per motor
ROWS = np.array([[0, 0, 1, 0, -1, 1], [0, 0, -1, 0, -1, -1], [0, 0, -1, 0, 1, 1], [0, 0, 1, 0, 1, -1],
                 [1, -1, 0, -1, 0, 0], [-1, -1, 0, -1, 0, 0], [1, 1, 0, -1, 0, 0], [-1, 1, 0, -1, 0, 0]], float)
# ArduSub's channel -> the factor column it drives (radio.cpp, mode_manual.cpp)
COLUMN = {1: 1, 2: 0, 3: 3, 4: 2, 5: 4, 6: 5}
# the BlueROV2 Heavy's T200 table (bluerov2_heavy.toml): thrust (N) at 1800 us and 1200 us
T1800, T1200 = 27.69, -21.46
NEUTRAL = [1500] * 6 + [65535] * 12


@pytest.fixture
def vehicle():
    def make(mode="realtime", **kw):
        ep = VehicleEndpoint(HEAVY, kw.pop("dt", DT), eta0=ETA0, mode=mode, surface=False,
                             disturbance=DISTURBANCES["none"], firmware="ardusub", **kw)
        made.append(ep)
        stations = Stations(ep)
        made.append(stations)
        return ep, stations
    made = []
    yield make
    for part in made:
        part.close()


def arm(gs, now=0.0):
    assert gs.say(gs.mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0),
                  now) == "armed"


def override(gs, channels, now, target=1):
    ch = list(channels) + [65535] * (18 - len(channels))
    return gs.say(gs.mav.rc_channels_override_encode(target, 1, *ch), now)


def said(gs):
    return "".join(m.text for m in gs.heard("STATUSTEXT"))


def heartbeat(ep, gs, now):
    ep._last_heartbeat = -np.inf
    ep._heartbeat(now)
    return gs.heard("HEARTBEAT")[-1]


def channel(k, pwm):
    ch = [1500] * 6
    ch[k - 1] = pwm
    return ch


# -- who it says it is --------------------------------------------------------------------------

def test_the_heartbeat_is_ardusubs_and_pymavlink_names_its_mode(vehicle):
    ep, stations = vehicle()
    gs = stations()
    gs.say(gs.mav.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0), 0.0)
    hb = heartbeat(ep, gs, 0.0)
    assert (hb.type, hb.autopilot) == (M.MAV_TYPE_SUBMARINE, M.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert hb.custom_mode == 19 and mavutil.mode_mapping_sub[hb.custom_mode] == "MANUAL"     # it starts in MANUAL
    assert mavutil.mode_string_v10(hb) == "MANUAL"
    flags = (M.MAV_MODE_FLAG_STABILIZE_ENABLED | M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
             | M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    assert hb.base_mode == flags
    arm(gs)
    for number, name, guided in [(4, "GUIDED", True), (16, "POSHOLD", True), (19, "MANUAL", False)]:
        gs.say(gs.mav.set_mode_encode(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number), 0.0)
        assert gs.heard("COMMAND_ACK")[-1].result == M.MAV_RESULT_ACCEPTED
        hb = heartbeat(ep, gs, 0.0)
        assert hb.custom_mode == number and mavutil.mode_string_v10(hb) == name
        assert hb.base_mode == flags | M.MAV_MODE_FLAG_SAFETY_ARMED | (M.MAV_MODE_FLAG_GUIDED_ENABLED if guided else 0)


@pytest.mark.parametrize("number, name", [(0, "STABILIZE"), (9, "SURFACE"), (1, "ACRO")])
def test_an_ardusub_mode_it_does_not_fly_is_refused_by_name(vehicle, number, name):
    ep, stations = vehicle()
    gs = stations()
    gs.set_mode(number, 0, 0.0)
    assert gs.heard("COMMAND_ACK")[-1].result == M.MAV_RESULT_DENIED
    assert name in said(gs) and ep.flight_mode == "MANUAL"


def test_px4_mode_numbers_are_not_read(vehicle):
    ep, stations = vehicle()
    gs = stations()
    gs.say(gs.mav.set_mode_encode(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6 << 16), 0.0)      # PX4's OFFBOARD
    assert gs.heard("COMMAND_ACK")[-1].result == M.MAV_RESULT_DENIED and ep.flight_mode == "MANUAL"


def test_autopilot_version_is_ardupilots(vehicle):
    ep, stations = vehicle()
    gs = stations()
    gs.say(gs.mav.command_long_encode(1, 1, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, 1, 0, 0, 0, 0, 0, 0), 0.0)
    v = gs.heard("AUTOPILOT_VERSION")[-1]
    assert v.flight_sw_version >> 8 == (4 << 16) | (1 << 8) | 2                  # 4.1.2
    assert v.flight_sw_version & 0xFF == M.FIRMWARE_VERSION_TYPE_OFFICIAL
    assert v.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert v.capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    assert not v.capabilities & M.MAV_PROTOCOL_CAPABILITY_FTP                    # it NAKs FTP


def read_param(gs, name):
    gs.say(gs.mav.param_request_read_encode(1, 1, name.encode(), -1), 0.0)
    return gs.heard("PARAM_VALUE")[-1].param_value


def test_ardusubs_parameter_names_and_defaults(vehicle):
    ep, stations = vehicle()
    gs = stations()
    assert read_param(gs, "SYSID_MYGCS") == 255 and read_param(gs, "RC_OVERRIDE_TIME") == 3.0
    assert [read_param(gs, f"SERVO{n}_FUNCTION") for n in range(1, 10)] == [33, 34, 35, 36, 37, 38, 39, 40, 0]
    assert [read_param(gs, f"RC{n}_DZ") for n in range(1, 7)] == [30, 30, 30, 40, 30, 30]
    assert (read_param(gs, "RC3_MIN"), read_param(gs, "RC3_TRIM"), read_param(gs, "RC3_MAX")) == (1100, 1500, 1900)
    assert read_param(gs, "FS_GCS_ENABLE") == 2                     # FS_GCS_DISARM, ArduSub's default


@pytest.mark.parametrize("value", [7, 1, 41, 67, 33.5, 0])
def test_a_servo_function_ardusub_does_not_offer_a_thruster_is_refused_as_the_protocol_refuses(vehicle, value):
    ep, stations = vehicle()
    gs = stations()
    gs.say(gs.mav.param_set_encode(1, 1, b"SERVO3_FUNCTION", value, M.MAV_PARAM_TYPE_REAL32), 0.0)
    assert gs.heard("PARAM_ERROR")[-1].error == M.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
    assert gs.heard("PARAM_VALUE")[-1].param_value == 35                            # the old value
    np.testing.assert_array_equal(ep.firmware.rc.functions[:8], range(33, 41))


# -- pilot input: each channel, each thruster ---------------------------------------------------

def fly(ep, gs, channels, seconds=1.0, now=0.0):
    """Arm, send ``channels`` once, step ``seconds`` of real-time physics on the test's clock."""
    arm(gs, now)
    assert override(gs, channels, now) == "piloted"
    for k in range(round(seconds / DT)):
        ep.physics_step(now + k * DT)
    return ep.eta_nu


@pytest.mark.parametrize("k, axis, sign", [(5, 0, 1), (6, 1, 1), (3, 2, -1), (4, 5, 1), (2, 3, 1), (1, 4, 1)])
def test_each_rc_channel_alone_drives_the_vehicle_its_way_with_the_mixers_thrust(vehicle, k, axis, sign):
    # 5 forward (+u), 6 lateral (+v), 3 throttle (up: -w), 4 yaw (+r), 2 roll (+p), 1 pitch (+q)
    ep, stations = vehicle()
    gs = stations()
    x = fly(ep, gs, channel(k, 1800), seconds=0.5)
    nu = x[6:]
    assert sign * nu[axis] > 0.02, nu
    # 3/4 stick: each motor 1500 + 300 factor us, its T200 thrust, pushing against its column
    pwm = 1500 + 300 * ROWS[:, COLUMN[k]]
    expected = -np.select([pwm == 1800, pwm == 1200], [T1800, T1200], 0.0)
    np.testing.assert_allclose(ep.commander.u, expected)
    ep.outbox.send_named("SERVO_OUTPUT_RAW", gs.sock.getsockname())
    raw = gs.heard("SERVO_OUTPUT_RAW")[-1]
    assert [getattr(raw, f"servo{i}_raw") for i in range(1, 9)] == pwm.astype(int).tolist()


def test_rc_channels_reports_the_override(vehicle):
    ep, stations = vehicle()
    gs = stations()
    fly(ep, gs, [1400, 1550, 1500, 1600, 1700, 1450, 1234], seconds=0.05)
    ep.outbox.send_named("RC_CHANNELS", gs.sock.getsockname())
    rc = gs.heard("RC_CHANNELS")[-1]
    assert rc.chancount == 16
    assert [getattr(rc, f"chan{i}_raw") for i in range(1, 8)] == [1400, 1550, 1500, 1600, 1700, 1450, 1234]


@pytest.mark.parametrize("thruster", range(1, 9))
def test_each_passthrough_output_drives_its_thruster_by_the_curve(vehicle, thruster):
    ep, stations = vehicle()
    gs = stations()
    rc_in = 8 + thruster                                    # RCIN9..16: channels ArduSub's mixer does not read
    gs.say(gs.mav.param_set_encode(1, 1, f"SERVO{thruster}_FUNCTION".encode(), 50 + rc_in,
                                   M.MAV_PARAM_TYPE_REAL32), 0.0)
    assert gs.heard("PARAM_VALUE")[-1].param_value == 50 + rc_in
    for pwm, thrust in [(1800, T1800), (1200, T1200), (1725, 11.21 + (18.53 - 11.21) / 2)]:
        ch = [1500] * 6 + [65535] * 2 + [1500] * 8
        ch[rc_in - 1] = pwm
        arm(gs)
        override(gs, ch, 0.0)
        ep.physics_step(0.0)
        expected = np.zeros(8)
        expected[thruster - 1] = -thrust                   # pushing against its column for a positive thrust
        np.testing.assert_allclose(ep.commander.u, expected)


def test_an_override_that_times_out_leaves_the_channel_where_it_was(vehicle):
    # RC_Channel::update: no override and no RC receiver ever seen -> radio_in is left as it was
    ep, stations = vehicle()
    gs = stations()
    arm(gs, 10.0)
    override(gs, channel(5, 1800), 10.0)
    ep.physics_step(10.0 + 2.99)
    held = ep.commander.u.copy()
    assert np.all(held[:4] != 0)
    ep.physics_step(10.0 + 3.0)                             # RC_OVERRIDE_TIME passed: the pulse stays
    np.testing.assert_array_equal(ep.commander.u, held)
    gs.say(gs.mav.param_set_encode(1, 1, b"RC_OVERRIDE_TIME", 0.5, M.MAV_PARAM_TYPE_REAL32), 14.0)
    override(gs, channel(5, 1500), 14.0)                    # only a new pulse changes it
    ep.physics_step(14.6)
    np.testing.assert_array_equal(ep.commander.u, 0)


def test_uint16_max_leaves_a_channel_alone_and_0_releases_it(vehicle):
    ep, stations = vehicle()
    gs = stations()
    arm(gs)
    override(gs, channel(5, 1800), 0.0)
    override(gs, [65535] * 6, 1.0)                            # no channel touched: the forward stick stays
    ep.physics_step(2.5)
    held = ep.commander.u.copy()
    assert np.all(held[:4] != 0)
    override(gs, [65535] * 4 + [0], 4.1)                      # channel 5 released: it keeps its last pulse
    ep.physics_step(4.2)
    np.testing.assert_array_equal(ep.commander.u, held)
    assert ep.firmware.rc.radio_in[4] == 1800


def test_a_passthrough_thruster_runs_on_after_a_disarm_and_a_timeout_as_on_ardusub(vehicle):
    # SRV_Channel::output_ch writes radio_in to an RCINn output armed or not; set_neutral_controls
    # (the pilot-input failsafe) resets channels 1-6 only
    ep, stations = vehicle()
    gs = stations()
    gs.say(gs.mav.param_set_encode(1, 1, b"SERVO1_FUNCTION", 51 + 8, M.MAV_PARAM_TYPE_REAL32), 0.0)   # RCIN9
    arm(gs)
    override(gs, [1500] * 6 + [65535] * 2 + [1800], 0.0)
    ep.physics_step(0.0)
    expected = np.zeros(8)
    expected[0] = -T1800
    np.testing.assert_allclose(ep.commander.u, expected)
    gs.say(gs.mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0), 1.0)
    assert not ep.keeper.armed
    ep.physics_step(10.0)                                   # disarmed, and long past RC_OVERRIDE_TIME
    np.testing.assert_allclose(ep.commander.u, expected)
    # what the link's close() does first: the zero-thrust pulse, and only then the release
    arm(gs, 11.0)
    override(gs, [65535] * 8 + [1500], 11.0)
    override(gs, [65535] * 8 + [65534], 11.1)
    ep.physics_step(20.0)
    np.testing.assert_array_equal(ep.commander.u, 0)


def test_a_strangers_override_is_ignored(vehicle):
    ep, stations = vehicle()
    gs, other_sysid, other_peer = stations(), stations(sysid=200), stations()
    arm(gs)
    assert override(other_sysid, channel(5, 1900), 0.0) == "rejected:sysid"
    assert "SYSID_MYGCS" in said(other_sysid)
    assert override(other_peer, channel(5, 1900), 0.0) == "rejected:not_session_peer"
    assert "busy" in said(other_peer)
    ep.physics_step(0.0)
    np.testing.assert_array_equal(ep.commander.u, 0)
    assert ep.rejected == {"sysid": 1, "not_session_peer": 1}
    # and the session peer's own override is taken
    assert override(gs, channel(5, 1900), 0.1) == "piloted"
    ep.physics_step(0.1)
    assert np.all(ep.commander.u[:4] != 0)


def test_sysid_mygcs_names_who_may_pilot(vehicle):
    ep, stations = vehicle()
    gs = stations(sysid=42)
    gs.say(gs.mav.param_set_encode(1, 1, b"SYSID_MYGCS", 42, M.MAV_PARAM_TYPE_REAL32), 0.0)
    arm(gs)
    assert override(gs, channel(5, 1900), 0.0) == "piloted"


def test_auvtracks_own_messages_are_refused_as_not_ardusub(vehicle):
    ep, stations = vehicle(mode="lockstep")
    gs = stations()
    arm(gs)
    controls = [0.5] * 8 + [0.0] * 8
    assert gs.say(gs.mav.hil_actuator_controls_encode(time_usec(0.0), controls, 0, LOCKSTEP_FLAG), 0.0) \
        == "rejected:not_ardusub"
    assert ep.t == 0.0 and ep.summary()["rejected_by_reason"] == {"not_ardusub": 1}


def test_a_hello_gets_no_odometry(vehicle):
    ep, stations = vehicle()
    gs = stations()
    gs.say(gs.mav.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0), 0.0)
    arm(gs)
    assert gs.heard("ODOMETRY") == []


# -- lockstep (auvtrack's extension) ------------------------------------------------------------

def lockstep_reply(gs):
    got = [m for m in gs.drain() if m.get_type() in ("ATTITUDE", "LOCAL_POSITION_NED", "SCALED_PRESSURE2")]
    gs.inbox = []
    return got


def test_each_lockstep_frame_steps_one_dt_and_is_answered_at_the_new_time(vehicle):
    ep, stations = vehicle(mode="lockstep", dt=0.02)
    gs = stations()
    arm(gs)
    gs.drain()
    gs.inbox = []
    for k in range(1, 6):
        assert override(gs, channel(5, 1800), 0.0) == "applied"
        assert ep.body.k == k
        reply = lockstep_reply(gs)
        assert [m.get_type() for m in reply][:3] == ["ATTITUDE", "LOCAL_POSITION_NED", "SCALED_PRESSURE2"]
        assert {m.time_boot_ms for m in reply} == {20 * k}
    assert ep.eta_nu[6] > 0                                  # forward
    lp = reply[1]
    assert (lp.x, lp.y, lp.z) == pytest.approx(tuple(ep.eta_nu[:3]), abs=1e-6)      # float32 on the wire


def ardusub_thrust(channels):
    """Each thruster's thrust (N) for RC channels 1-6 in MANUAL, written from ArduPilot's source:
    norm_input, ModeManual::run's axes, output_armed_stabilizing_vectored_6dof, calc_thrust_to_pwm,
    then the vehicle file's T200 table (motor k drives thruster k, pushing against its column)."""
    x = (np.asarray(channels, float) - 1500) / 400
    roll, pitch, throttle, yaw, forward, lateral = x[1], x[0], x[2], x[3], x[4], x[5]
    rpt = roll * ROWS[:, 0] + pitch * ROWS[:, 1] + throttle * ROWS[:, 3]
    yfl = yaw * ROWS[:, 2] + forward * ROWS[:, 4] + lateral * ROWS[:, 5]
    out = np.clip(rpt / max(1, np.abs(rpt).max()) + yfl / max(1, np.abs(yfl).max()), -1, 1)
    pwm = np.clip(np.trunc(1500 + 400 * out), 1100, 1900)
    return -np.interp(pwm, HEAVY.ardupilot.curve.pwm, HEAVY.ardupilot.curve.thrust)


def test_lockstep_frames_fly_the_vehicle_as_the_plant_under_ardusubs_thrust(vehicle):
    ep, stations = vehicle(mode="lockstep")
    gs = stations()
    arm(gs)
    reference = SimulatedVehicle(HEAVY, DT, np.r_[ETA0, np.zeros(6)], 1, DISTURBANCES["none"], False, "truth", 0)
    rng = np.random.default_rng(7)
    for _ in range(40):
        ch = rng.integers(1100, 1901, 6)
        assert override(gs, ch.tolist(), 0.0) == "applied"
        np.testing.assert_allclose(ep.commander.u, ardusub_thrust(ch), rtol=1e-12, atol=1e-12)
        reference.advance(ardusub_thrust(ch), True)
    np.testing.assert_allclose(ep.body.x, reference.x, rtol=1e-12, atol=1e-12)
    assert np.linalg.norm(ep.body.x[7:]) > 0.01                            # it moved


def test_a_repeated_lockstep_frame_is_answered_again_and_not_stepped(vehicle):
    ep, stations = vehicle(mode="lockstep")
    gs = stations()
    arm(gs)
    frame = pack(gs.mav, gs.mav.rc_channels_override_encode(1, 1, *channel(5, 1800), *[65535] * 12))
    for outcome, k in [("applied", 1), ("repeated", 1), ("repeated", 1)]:
        gs.sock.sendto(frame, ("127.0.0.1", ep.port))
        data, addr = ep.sock.recvfrom(65536)
        assert ep.handle(data, addr, 0.0) == outcome and ep.body.k == k
        assert {m.time_boot_ms for m in lockstep_reply(gs)} == {10}
    # the same sticks in a new frame (another header seq) are a new step
    assert override(gs, channel(5, 1800), 0.0) == "applied" and ep.body.k == 2


def test_without_a_frame_lockstep_time_stands_still(vehicle):
    ep, stations = vehicle(mode="lockstep")
    gs = stations()
    arm(gs)
    for now in (0.0, 1.0, 5.0):
        ep._publish(now)
        gs.say(gs.mav.param_request_read_encode(1, 1, b"SYSID_MYGCS", -1), now)
    assert ep.body.k == 0


def test_a_lockstep_override_in_another_mode_is_refused(vehicle):
    ep, stations = vehicle(mode="lockstep")
    gs = stations()
    arm(gs)
    gs.set_mode(16, 0, 0.0)                                  # POSHOLD
    assert override(gs, channel(5, 1800), 0.0) == "rejected:not_manual" and ep.body.k == 0


@pytest.mark.parametrize("dt", [0.0125, 0.0005])
def test_a_lockstep_dt_that_is_not_whole_milliseconds_is_refused_by_name(dt):
    with pytest.raises(ValueError, match="whole number of ms"):
        VehicleEndpoint(HEAVY, dt, mode="lockstep", firmware="ardusub")


def test_a_vehicle_without_the_ardupilot_table_is_refused():
    with pytest.raises(ValueError, match=r"\[ardupilot\]"):
        VehicleEndpoint(load_vehicle("odin"), DT, firmware="ardusub")


# -- the guide's tables are what the vehicle does -----------------------------------------------

GUIDE = Path(__file__).parents[1] / "docs" / "guide" / "mavlink.md"


def _section():
    text = GUIDE.read_text()
    return text[text.index("## The vehicle as ArduSub"):]


def test_the_guides_mode_table_is_the_vehicles(vehicle):
    ep, stations = vehicle()
    gs = stations()
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in _section().splitlines()
            if re.match(r"\| [A-Z_]+ \| \d+ \| [A-Z_]+:", line)]
    assert len(rows) == 5
    arm(gs)
    for name, number, meaning in rows:
        assert mavutil.mode_mapping_sub[int(number)] == name                  # pymavlink's ArduSub table
        gs.set_mode(int(number), 0, 0.0)
        if gs.heard("COMMAND_ACK")[-1].result == M.MAV_RESULT_DENIED:         # needs --autopilot (and AUTO a
            assert "autopilot" in meaning and ep.commander.refusal(meaning.split(":")[0])          # mission)
            continue
        assert ep.flight_mode == meaning.split(":")[0] and heartbeat(ep, gs, 0.0).custom_mode == int(number)


def test_the_guides_parameter_table_is_the_vehicles(vehicle):
    ep, stations = vehicle()
    gs = stations()
    rows = {line.split("|")[1].strip(): line.split("|")[2].strip() for line in _section().splitlines()
            if line.startswith("| `")}
    assert float(rows["`SYSID_MYGCS`"]) == read_param(gs, "SYSID_MYGCS")
    assert float(rows["`RC_OVERRIDE_TIME`"]) == read_param(gs, "RC_OVERRIDE_TIME")
    assert float(rows["`FS_GCS_ENABLE`"]) == read_param(gs, "FS_GCS_ENABLE")
    assert rows["`JS_GAIN_DEFAULT`, `JS_GAIN_MIN`, `JS_GAIN_MAX`"] == ", ".join(
        f"{read_param(gs, f'JS_GAIN_{p}'):g}" for p in ("DEFAULT", "MIN", "MAX"))
    assert float(rows["`JS_THR_GAIN`"]) == read_param(gs, "JS_THR_GAIN")
    assert rows["`RCn_MIN`, `RCn_TRIM`, `RCn_MAX` (n = 1..16)"] == ", ".join(
        f"{read_param(gs, f'RC16_{p}'):g}" for p in ("MIN", "TRIM", "MAX"))
    dz = ", ".join(f"{read_param(gs, f'RC{n}_DZ'):g}" for n in range(1, 7))
    assert rows["`RCn_DZ`"] == f"{dz} (n = 1..6), {read_param(gs, 'RC7_DZ'):g}"
    first = [int(read_param(gs, f"SERVO{n}_FUNCTION")) for n in (1, 8, 9)]
    assert rows["`SERVOn_FUNCTION` (n = 1..16)"] == f"{first[0]}..{first[1]} (n = 1..8), {first[2]}"


def test_frame_config_is_the_vehicle_files_frame(vehicle):
    ep, stations = vehicle()
    gs = stations()
    assert read_param(gs, "FRAME_CONFIG") == 2                              # SUB_FRAME_VECTORED_6DOF
    row = next(line for line in _section().splitlines() if line.startswith("| `FRAME_CONFIG`"))
    assert row.split("|")[2].strip() == "2 for `vectored_6dof`" and HEAVY.ardupilot.frame == "vectored_6dof"


def test_streams_are_asked_for_as_ardupilots_ground_stations_ask(vehicle):
    ep, stations = vehicle()
    gs = stations()
    gs.say(gs.mav.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0), 0.0)
    streams = ep.peers.data[gs.sock.getsockname()]
    assert "ODOMETRY" not in streams.interval and streams.interval["RC_CHANNELS"] == pytest.approx(0.5)
    gs.say(gs.mav.request_data_stream_encode(1, 1, M.MAV_DATA_STREAM_RC_CHANNELS, 10, 1), 0.0)
    assert streams.interval["RC_CHANNELS"] == pytest.approx(0.1) == streams.interval["SERVO_OUTPUT_RAW"]
    gs.say(gs.mav.command_long_encode(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, M.MAVLINK_MSG_ID_SCALED_PRESSURE2,
                                      40_000, 0, 0, 0, 0, 0), 0.0)
    assert gs.heard("COMMAND_ACK")[-1].result == M.MAV_RESULT_ACCEPTED
    assert streams.interval["SCALED_PRESSURE2"] == pytest.approx(0.04)


# -- through the endpoint's own loop, on the wall clock ------------------------------------------

class Served:
    """An ArduSub endpoint serving in a thread (its own loop and clock), and a raw pymavlink client."""

    def __init__(self, mode, dt=DT):
        self.ep = VehicleEndpoint(HEAVY, dt, eta0=ETA0, mode=mode, surface=False, disturbance=DISTURBANCES["none"],
                                  firmware="ardusub")
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.ep.serve, args=(self.stop.is_set,), daemon=True)
        self.thread.start()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.5)
        self.mav, self.gate = new_mavlink(255, 190), FrameCheck(None, not_before=0)

    def send(self, msg):
        self.sock.sendto(pack(self.mav, msg), ("127.0.0.1", self.ep.port))

    def wait(self, kind, condition=lambda m: True, timeout=5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                data, _ = self.sock.recvfrom(65536)
            except TimeoutError:
                continue
            msg, _ = self.gate.check(data)
            if msg is not None and msg.get_type() == kind and condition(msg):
                return msg
        raise AssertionError(f"no {kind} within {timeout} s")

    def close(self):
        self.stop.set()
        self.thread.join(timeout=5)
        self.sock.close()
        self.ep.close()


@pytest.fixture
def served():
    made = []

    def make(mode, **kw):
        made.append(Served(mode, **kw))
        return made[-1]
    yield make
    for s in made:
        s.close()


def test_real_time_the_held_override_drives_the_vehicle_past_its_timeout(served):
    s = served("realtime")
    s.send(s.mav.param_set_encode(1, 1, b"RC_OVERRIDE_TIME", 0.5, M.MAV_PARAM_TYPE_REAL32))
    assert s.wait("PARAM_VALUE", lambda m: m.param_id == "RC_OVERRIDE_TIME").param_value == 0.5
    s.send(s.mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    s.wait("HEARTBEAT", lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and m.custom_mode == 19)
    s.send(s.mav.rc_channels_override_encode(1, 1, *channel(5, 1800), *[65535] * 12))   # once: held ...
    held = s.wait("SERVO_OUTPUT_RAW", lambda m: m.servo3_raw == 1800)
    assert (held.servo1_raw, held.servo2_raw, held.servo4_raw) == (1200, 1200, 1800)
    time.sleep(1.0)                                                                     # past RC_OVERRIDE_TIME:
    s.wait("SERVO_OUTPUT_RAW", lambda m: m.servo3_raw == 1800, timeout=3.0)            # the pulse stays (no receiver)
    assert s.ep.eta_nu[6] > 0.0                                                         # surging ahead
    s.send(s.mav.rc_channels_override_encode(1, 1, *channel(5, 1500), *[65535] * 12))   # until a new one
    s.wait("SERVO_OUTPUT_RAW", lambda m: m.servo3_raw == 1500, timeout=3.0)
    assert s.ep.stats["piloted"] == 2


def test_lockstep_through_the_loop_one_reply_per_frame_at_each_new_time(served):
    s = served("lockstep", dt=0.02)
    s.send(s.mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    s.wait("COMMAND_ACK", lambda m: m.result == M.MAV_RESULT_ACCEPTED)
    for k in range(1, 21):
        s.send(s.mav.rc_channels_override_encode(1, 1, *channel(5, 1900), *[65535] * 12))
        for kind in ("ATTITUDE", "LOCAL_POSITION_NED", "SCALED_PRESSURE2"):
            s.wait(kind, lambda m, k=k: m.time_boot_ms == 20 * k)
    time.sleep(0.2)
    assert s.ep.body.k == 20 and s.ep.stats["applied"] == 20 and s.ep.rejected == {}


# -- the command, and the ground stations that read it --------------------------------------------

@pytest.mark.parametrize("argv, said", [
    (["--mode", "lockstep", "--dt", "0.0125"], "whole milliseconds"),
    (["--vehicle", "odin"], "[ardupilot] table"),
    (["--protocol", "ardupilot-json"], "--firmware: MAVLink endpoint options"),
])
def test_serve_refuses_what_the_ardusub_profile_cannot_serve_by_name(argv, said, capsys):
    args = ["serve", "--vehicle", "bluerov2_heavy", "--port", "0", "--firmware", "ardusub"]
    assert cli.main(args + argv) == 2
    assert said in capsys.readouterr().err


@pytest.mark.slow
def test_mavproxy_reads_it_as_ardusub(tmp_path):
    if importlib.util.find_spec("MAVProxy") is None:
        pytest.skip("MAVProxy is not installed (pip install '.[test]' installs it)")
    port = free_udp_port()
    proc, _ = start_endpoint("helix_bluerov2", mode="realtime",
                             extra_args=["--firmware", "ardusub", "--out", f"udp:127.0.0.1:{port}"])
    mpx = MavProxy(port, tmp_path)
    try:
        mpx.expect(r"MANUAL>", timeout=30)                                  # ArduSub's mode, by ArduSub's name
        mpx.type("mode POSHOLD")                                            # MAVProxy's mode table for a sub
        mpx.expect(r"POSHOLD>")
    finally:
        mpx.close()
        summary, code = stop_endpoint(proc)
    assert code == 0 and summary["rejected_by_reason"].get("not_ardusub", 0) == 0


def test_channels_9_to_16_follow_ardupilots_rules():
    # GCS_Common.cpp: on channels 9-18, 0 and UINT16_MAX leave a channel alone, UINT16_MAX - 1 releases it
    rc = RcInput(HEAVY.ardupilot)
    rc.take([65535] * 8 + [1700, 1800], 0.0)
    rc.take([65535] * 8 + [0, 65535], 0.1)
    np.testing.assert_array_equal(rc.read(0.2)[8:10], [1700, 1800])
    rc.take([65535] * 8 + [65534, 0], 0.3)
    np.testing.assert_array_equal(rc.read(0.4)[8:10], [1700, 1800])        # released: its last pulse stays
    rc.take([1600] * 6, 0.5)
    rc.take([0] * 6, 0.6)                                                 # channels 1-8: 0 releases
    np.testing.assert_array_equal(rc.read(0.7)[:6], 1600)                 # ... and the pulse stays
    rc.take([65535] * 8 + [1200], 1.0)
    np.testing.assert_array_equal(rc.read(1.0 + 3.0)[8], 1200)            # RC_OVERRIDE_TIME: still there


def _manual_control(gs, x, y, z, r, now, target=1):
    return gs.say(gs.mav.manual_control_encode(target, x, y, z, r, 0), now)


def test_manual_control_feeds_the_rc_path_as_ardusubs_joystick(vehicle):
    # joystick.cpp at JS_GAIN_DEFAULT 0.5: x = 1000 is ch5 1700 us; z = 500 neutral, z = 0 is ch3 1300 us
    ep, stations = vehicle()
    gs = stations()
    arm(gs)
    assert _manual_control(gs, 1000, 0, 500, 0, 0.0) == "piloted"
    ep.physics_step(0.0)
    np.testing.assert_array_equal(ep.firmware.rc.radio_in[:11],
                                  [1500, 1500, 1500, 1500, 1700, 1500, 1500, 1500, 1100, 1100, 1100])
    by_override = VehicleEndpoint(HEAVY, DT, eta0=ETA0, mode="realtime", surface=False,
                                  disturbance=DISTURBANCES["none"], firmware="ardusub")
    other = Stations(by_override)
    try:
        station = other()
        arm(station)
        override(station, channel(5, 1700), 0.0)
        by_override.physics_step(0.0)
        np.testing.assert_array_equal(ep.commander.u, by_override.commander.u)    # the same RC path, the same mix
        assert np.all(ep.commander.u[:4] != 0)
    finally:
        other.close()
        by_override.close()
    # JS_GAIN_DEFAULT 1 and JS_THR_GAIN 2: full down throttle clips at 1100 us
    for name, value in ((b"JS_GAIN_DEFAULT", 1.0), (b"JS_THR_GAIN", 2.0)):
        gs.say(gs.mav.param_set_encode(1, 1, name, value, M.MAV_PARAM_TYPE_REAL32), 0.1)
    _manual_control(gs, -1000, 0, 0, 0, 0.1)
    np.testing.assert_array_equal(ep.firmware.rc.read(0.1)[[2, 4]], [1100, 1100])


def test_manual_control_only_from_sysid_mygcs_to_this_vehicle(vehicle):
    ep, stations = vehicle()
    gs, stranger = stations(), stations(sysid=200)
    arm(gs)
    assert _manual_control(stranger, 1000, 0, 500, 0, 0.0) == "rejected:sysid"
    assert _manual_control(gs, 1000, 0, 500, 0, 0.0, target=7) == "rejected:target"
    ep.physics_step(0.0)
    np.testing.assert_array_equal(ep.commander.u, 0)


def test_in_alt_hold_the_channels_are_the_autopilots_pilot_axes():
    # ArduSub's ALT_HOLD (2) is the endpoint's: its autopilot holds the depth, the sticks steer
    ep = VehicleEndpoint(HEAVY, DT, eta0=ETA0, mode="realtime", surface=False, disturbance=DISTURBANCES["none"],
                         autopilot=Autopilot(HEAVY, DT, "pid"), firmware="ardusub")
    stations = Stations(ep)
    try:
        gs = stations()
        arm(gs)
        gs.set_mode(2, 0, 0.0)
        assert gs.heard("COMMAND_ACK")[-1].result == M.MAV_RESULT_ACCEPTED and ep.flight_mode == "ALT_HOLD"
        assert heartbeat(ep, gs, 0.0).custom_mode == 2
        assert override(gs, channel(5, 1900), 0.0) == "piloted"
        wrench = ep.commander.pilot_wrench
        assert wrench[0] == pytest.approx(ep.pilot.max_wrench[0]) and np.all(wrench[1:] == 0)   # full surge
    finally:
        stations.close()
        ep.close()


# -- FS_GCS_ENABLE in ArduSub's numbers (Parameters.cpp; failsafe.cpp, failsafe_gcs_check):
#    0 disabled, 1 warn only, 2 disarm, 3 enter depth hold (ALT_HOLD), 4 enter surface mode

def _silent_in_poshold(vehicle, action):
    ep, stations = vehicle(autopilot=Autopilot(HEAVY, DT, "pid"), session_timeout=1.0)
    gs, other = stations(), stations(sysid=200)
    arm(gs)
    if action is not None:
        gs.say(gs.mav.param_set_encode(1, 1, b"FS_GCS_ENABLE", action, M.MAV_PARAM_TYPE_REAL32), 0.0)
        assert ep.keeper.gcs_failsafe == action
    gs.set_mode(16, 0, 0.0)                                       # POSHOLD: the endpoint's HOLD, its autopilot's
    assert ep.flight_mode == "HOLD"
    gs.heard("STATUSTEXT")
    other.say(other.mav.heartbeat_encode(6, 8, 0, 0, 4), 1.5)      # (any datagram: time passes)
    return ep, gs


@pytest.mark.parametrize("action, armed, mode, text", [(0, True, "HOLD", None),
                                                       (1, True, "HOLD", "flying on"),
                                                       (2, False, "MANUAL", None),
                                                       (3, True, "ALT_HOLD", "holding depth in ALT_HOLD")])
def test_fs_gcs_enable_takes_ardusubs_meanings(vehicle, action, armed, mode, text):
    ep, gs = _silent_in_poshold(vehicle, action)
    assert ep.armed == armed and (ep.flight_mode == mode or not armed)
    told = said(gs)
    assert (text in told) if text else "failsafe" not in told, told


def test_fs_gcs_enable_4_surface_is_refused_by_name(vehicle):
    ep, stations = vehicle()
    gs = stations()
    gs.say(gs.mav.param_set_encode(1, 1, b"FS_GCS_ENABLE", 4, M.MAV_PARAM_TYPE_REAL32), 0.0)
    assert gs.heard("PARAM_ERROR")[-1].error == M.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
    assert gs.heard("PARAM_VALUE")[-1].param_value == 2                 # kept: FS_GCS_DISARM
    assert "no SURFACE mode" in said(gs)


def test_px4_keeps_fs_gcs_enable_3_as_hold():
    ep = VehicleEndpoint(HEAVY, DT, eta0=ETA0, mode="realtime", surface=False, disturbance=DISTURBANCES["none"],
                         autopilot=Autopilot(HEAVY, DT, "pid"))
    try:
        assert ep.keeper.hold_mode == "HOLD" and ep.keeper.gcs_failsafe == 3
        p = ep.params.parameters[ep.params.lookup(b"FS_GCS_ENABLE")]
        assert (p.low, p.high) == (1, 3)
    finally:
        ep.close()
