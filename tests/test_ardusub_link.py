"""The link's ArduSub profile: its mixer inverse against ArduSub's forward path, and flights over
real UDP sockets on loopback against ``auvtrack serve --firmware ardusub`` (ephemeral ports,
closed in teardown), compared with the same loop in process.
"""

import dataclasses
import json
import time

import numpy as np
import pytest
from loopback import Relay, Running, settled

import auvtrack
from auvtrack.apps.cli import main
from auvtrack.blocks import closed_loop
from auvtrack.core.block import Block
from auvtrack.core.signals import signal_labels
from auvtrack.experiments import get_scenario, run, scenario_for
from auvtrack.experiments.runs import build_loop
from auvtrack.links import ArduSubLink, LinkError
from auvtrack.links.ardusub import ARDUSUB_ACCEPTS
from auvtrack.links.ardusub_axes import WrenchAxes
from auvtrack.links.frames import FrameCheck, pack
from auvtrack.links.messages import mavlink, new_mavlink
from auvtrack.plant.ardupilot import AXES, mix_vectored_6dof, motor_pwm
from auvtrack.plant.ardusub_pilot import RC_MAX, RC_MIN, channels_for_axes
from auvtrack.plant.disturbances import tenth_paper_disturbance
from auvtrack.sim import simulate
from auvtrack.testing import free_udp_port


@pytest.fixture(scope="module")
def heavy():
    return auvtrack.load_vehicle("bluerov2_heavy")


@pytest.fixture(scope="module")
def inverse(heavy):
    return WrenchAxes(heavy)


def _largest_slope(curve, low, high):
    """The curve's largest slope (N/us) over the PWM interval [low, high] (us)."""
    pwm, thrust = np.asarray(curve.pwm, float), np.asarray(curve.thrust, float)
    slopes = np.diff(thrust) / np.diff(pwm)
    touches = (pwm[1:] >= low) & (pwm[:-1] <= high)
    return float(slopes[touches].max()) if touches.any() else 0.0


def quantisation_bound(inverse, axes):
    """The wrench error (N, N m, per degree of freedom) that whole-us RC channels can leave about
    the mix of ``axes``.

    Each channel rounded by at most 0.5 us moves thruster ``j``'s motor PWM by at most
    ``0.5 sum_k |R_jk|`` us (400 us per unit axis on both sides), ``calc_thrust_to_pwm``
    truncates it by less than 1 us, and the wrench asked for came itself from truncated PWM
    (1 us more, which the continuous inverse cannot undo where the mix is not one-to-one): a
    window of ``w_j = 0.5 sum_k |R_jk| + 2`` us. The thrust moves by at most the curve's largest
    slope within the window times its width. A thruster whose window reaches into the dead band
    (where a group of motors tied by the frame's rows cannot all leave it at once) may sit
    anywhere across it: its window widens by the dead band's half-width. The wrench moves by
    ``|B|`` times that.
    """
    curve = inverse.frame.curve
    low, high = curve.dead_band
    pwm = 1500.0 + 400.0 * (inverse.rows @ axes)
    window = 0.5 * np.abs(inverse.rows).sum(axis=1) + 2.0
    touches = (pwm + window > low) & (pwm - window < high)
    window = np.where(touches, window + (high - low) / 2.0, window)
    thrust_error = np.array([w * _largest_slope(curve, p - w, p + w) for p, w in zip(pwm, window, strict=True)])
    return np.abs(inverse.B) @ thrust_error


def _directions(n, seed=7):
    d = np.random.default_rng(seed).normal(size=(n, 6))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_the_wrench_inverse_reproduces_every_direction_inside_saturation(inverse):
    # Directions of the attainable wrench set: pilot axes in every direction of the six,
    # scaled to 5..95 % of the edge of the unsaturated region (the largest motor output 1),
    # mixed by ArduSub's forward path on whole-us channels (an exactly attainable wrench).
    rng = np.random.default_rng(3)
    worst, clear = 0.0, 0
    for d in _directions(400):
        edge = 1.0 / np.abs(inverse.rows @ d).max()
        axes = d * edge * rng.uniform(0.05, 0.95)
        tau = inverse.wrench(np.rint(channels_for_axes(axes)).astype(int))
        channels = inverse.channels(tau)
        assert channels.dtype.kind == "i" and np.all((channels >= RC_MIN) & (channels <= RC_MAX))
        exact = inverse.demand(tau)
        low, high = inverse.frame.curve.dead_band
        pwm = 1500.0 + 400.0 * (inverse.rows @ exact)
        if np.all((pwm < low - 5.0) | (pwm > high + 5.0)):       # one-to-one there: the exact preimage
            clear += 1
            np.testing.assert_allclose(inverse.continuous_wrench(exact), tau, atol=1e-9 * inverse.scale.max())
        bound = quantisation_bound(inverse, exact)
        error = np.abs(inverse.wrench(channels) - tau)
        assert np.all(error <= bound + 1e-9), (tau, error, bound)
        worst = max(worst, float((error / inverse.scale).max()))
    assert worst > 0.0 and clear > 50    # the quantisation is there; a sixth of the samples clear of dead bands


def test_the_wrench_inverse_saturates_as_ardusub_does(inverse):
    # Beyond the frame's reach: the demand (the extended curve's exact preimage) handed to
    # ArduSub's own mixer, which scales the roll-pitch-throttle and the yaw-forward-lateral
    # parts down together, gives the wrench the link's whole-us channels give.
    frame = inverse.frame
    for d in _directions(200, seed=11):
        edge = 1.0 / np.abs(inverse.rows @ d).max()
        for beyond in (1.3, 2.5, 6.0):
            axes = d * edge * beyond
            tau = inverse.continuous_wrench(axes, extended=True)
            demand = inverse.demand(tau)
            pwm = 1500.0 + 400.0 * (inverse.rows @ axes)
            if np.all(np.abs(pwm - 1500.0) > 30.0):         # one-to-one there: the demand is the axes
                np.testing.assert_allclose(demand, axes, atol=1e-7)
            outputs = mix_vectored_6dof(frame.factors, **dict(zip(AXES, demand, strict=True)))   # ArduSub's saturation
            pwm = motor_pwm(outputs)[frame.motors - 1]
            ardusub = inverse.B @ (frame.directions * frame.curve.thrust_at(pwm))
            realised = inverse.wrench(inverse.channels(tau))
            saturated = inverse.saturate(demand, frame.factors)
            assert np.abs(realised - ardusub).max() <= quantisation_bound(inverse, saturated).max() + 1e-9
            assert np.abs(inverse.rows @ saturated).max() == pytest.approx(1.0)      # at the edge, not inside


def test_the_wrench_inverse_refuses_a_wrench_that_is_not_finite(inverse):
    with pytest.raises(ValueError, match="finite"):
        inverse.channels([np.nan, 0, 0, 0, 0, 0])


# -- flights: in process, over the auvtrack protocol, over the ArduSub profile ---------------------

#: The BlueROV2 Heavy's helix as the benchmark flies it, without the thrusters' lag (the vehicle
#: endpoint applies a thruster's command at once, as ArduSub's outputs do).
HELIX = dataclasses.replace(get_scenario("helix_bluerov2"), thruster_dynamics=False)


def _endpoint(firmware, mode="lockstep"):
    return Running(vehicle="bluerov2_heavy", firmware=firmware, dt=HELIX.Ts, eta0=HELIX.eta0, mode=mode,
                   disturbance=tenth_paper_disturbance, substeps=HELIX.substeps)


def _position_rms(a, b):
    """RMS over the run of the position difference's norm (m)."""
    d = a[:3] - b[:3]
    return float(np.sqrt(np.mean(np.sum(d ** 2, axis=0))))


def _perturbed_thrusters(vehicle, dt, delta_us, seed):
    """The thrusters as the link's passthrough drives them, each PWM rounded to whole us and then
    moved by ``delta_us`` (us) with a sign drawn per thruster and sample (``seed``; or, for a
    sign +-1 instead of a seed, the same sign throughout): the in-process loop's sensitivity to
    the wire's quantisation.
    """
    frame = vehicle.ardupilot
    signs = (np.random.default_rng(seed).choice((-1.0, 1.0), size=(100_000, vehicle.n_thrusters))
             if seed is not None else None)

    def output(t, x, u, _):
        k = int(round(t / dt))
        sign = signs[k] if signs is not None else 1.0
        pwm = np.rint(frame.curve.pwm_for(frame.directions * u)) + delta_us * sign
        return vehicle.B @ (frame.directions * frame.curve.thrust_at(pwm))
    return Block(None, output, inputs=signal_labels("u", vehicle.n_thrusters), outputs=signal_labels("tau", 6),
                 dt=dt, name="thrusters", direct_feedthrough=True)


def _in_process(duration, thrusters=None, allocator=None):
    """The helix in process: ``eta`` (6, N); with ``thrusters`` or ``allocator``, those blocks
    instead of the ideal thrusters and the pseudo-inverse allocation.
    """
    if thrusters is None and allocator is None:
        return run(HELIX, "pid", duration=duration).signals["eta"]
    built = build_loop(HELIX, "pid")
    loop = closed_loop(built.vehicle, built.controller, built.blocks[0], dt=HELIX.Ts, allocator=allocator,
                       disturbance=HELIX.disturbance, substeps=HELIX.substeps, thrusters=thrusters)
    t = np.arange(0.0, duration + HELIX.Ts / 2, HELIX.Ts)
    resp = simulate(loop, t, 0, built.x0)
    rows = [loop.output_labels.index(f"eta[{i}]") for i in range(6)]
    return resp.outputs[rows]


@pytest.fixture(scope="module")
def sensitivity(heavy):
    """What the wire's whole microseconds explain, measured in process on the run the flights
    fly: ``sensitivity(command, duration) -> (reference eta, bound m)``.

    The reference is the in-process loop of the command: the ideal thrusters ("thrusters"), or
    ArduSub's mix of the wrench in place of the allocator, unrounded ("wrench"; the served
    vehicle, like the thrusters block, then holds each thrust within the file's limits). The bound is the
    largest position RMS difference from it of the same loop with every thruster's PWM moved
    by the most the wire's rounding can move it: 0.5 us for passthrough (a channel rounded to the
    nearest us); ``0.5 sum_k |R_jk| + 1`` = 2.5 us for the wrench (three channels rounded, and
    ArduSub's ``calc_thrust_to_pwm`` truncating), with a random sign per thruster and sample,
    and with one sign throughout, each way (a bias, which the loop rejects most slowly).
    """
    cache = {}

    def measure(command, duration):
        if (command, duration) not in cache:
            dt = HELIX.Ts
            if command == "thrusters":
                def flown(delta, seed):
                    return _in_process(duration, thrusters=_perturbed_thrusters(heavy, dt, delta, seed))
                reference, delta = _in_process(duration), 0.5
            else:
                def flown(delta, seed):
                    return _in_process(duration, allocator=_ardusub_mixer(heavy, dt, delta, seed))
                reference, delta = flown(0.0, None), 2.5
            bound = max(_position_rms(flown(d, seed), reference) for d, seed in ((delta, 1), (delta, None),
                                                                                  (-delta, None)))
            cache[(command, duration)] = reference, bound
        return cache[(command, duration)]
    return measure


def _fly(ep, mode, protocol, command=None, duration=20.0):
    options = {"protocol": protocol, "mode": mode}
    if protocol == "ardusub":
        options.update(command=command, set_passthrough=command == "thrusters")
    return run(HELIX, "pid", duration=duration, link_address=ep.address, link_options=options)


def _only_ardusub_messages(ep, link):
    """The flight used nothing ArduSub does not take (``link`` its counts), the vehicle refused
    nothing, and the link read the state ArduSub publishes.
    """
    assert ep.ep.rejected.get("not_ardusub", 0) == 0 and ep.ep.stats["rejected"] == 0, ep.ep.rejected
    assert set(link["sent"]) <= ARDUSUB_ACCEPTS, set(link["sent"]) - ARDUSUB_ACCEPTS
    assert link["sent"]["RC_CHANNELS_OVERRIDE"] >= link["steps"] and link["source"] == "local_position"


def _ardusub_mixer(vehicle, dt, delta_us=0.0, seed=None):
    """ArduSub's MANUAL mix of the controller's wrench in process, as an allocator block: the
    link's demand and saturation (:class:`WrenchAxes`), each motor's PWM unrounded (the wire's
    whole microseconds left out), moved by ``delta_us`` (us) with a sign per thruster and sample
    (``seed``; None: the same sign throughout); output the thrust per thruster (N).
    """
    inverse = WrenchAxes(vehicle)
    frame = inverse.frame
    signs = (np.random.default_rng(seed).choice((-1.0, 1.0), size=(100_000, vehicle.n_thrusters))
             if seed is not None else None)

    def output(t, x, tau_c, _):
        sign = signs[int(round(t / dt))] if signs is not None else 1.0
        axes = inverse.saturate(inverse.demand(tau_c), frame.factors)
        pwm = 1500.0 + 400.0 * (inverse.rows @ axes) + delta_us * sign
        return frame.directions * frame.curve.thrust_at(pwm)
    return Block(None, output, inputs=signal_labels("tau_c", 6), outputs=signal_labels("u", vehicle.n_thrusters),
                 dt=dt, name="allocator", direct_feedthrough=True)


LOCKSTEP_S = 20.0


def test_lockstep_over_the_auvtrack_protocol_is_the_in_process_run(sensitivity):
    reference, _ = sensitivity("thrusters", LOCKSTEP_S)
    ep = _endpoint("px4")
    try:
        r = _fly(ep, "lockstep", "auvtrack", duration=LOCKSTEP_S)
    finally:
        ep.close()
    assert _position_rms(r.signals["eta"], reference) < 1e-6            # the wire's float32, nothing more


@pytest.mark.parametrize("command", ["thrusters", "wrench"])
def test_lockstep_over_ardusub_differs_from_in_process_by_the_quantisation(sensitivity, heavy, command):
    reference, bound = sensitivity(command, LOCKSTEP_S)
    ep = _endpoint("ardusub")
    try:
        r = _fly(ep, "lockstep", "ardusub", command, duration=LOCKSTEP_S)
        link = r.options["link"]
    finally:
        ep.close()
    assert link["steps"] == int(round(LOCKSTEP_S / HELIX.Ts)) + 1
    _only_ardusub_messages(ep, link)
    difference = _position_rms(r.signals["eta"], reference)
    assert 0.0 < difference <= bound, (difference, bound)
    if command == "thrusters":          # the same loop with the wire's rounding in process: the same run
        rounded = _in_process(LOCKSTEP_S, thrusters=_perturbed_thrusters(heavy, HELIX.Ts, 0.0, None))
        assert _position_rms(r.signals["eta"], rounded) < 1e-5


# -- the session: lost answers, a vehicle that leaves MANUAL or goes, a thruster not passed through

def _steps(link, x, k0, k1, u):
    for k in range(k0, k1):
        x = link.step(k * HELIX.Ts, u, previous_psi=x[5])
    return x


def test_lost_answers_are_asked_again_with_the_identical_frame_and_not_stepped_twice(heavy):
    # A relay that drops a fifth of the datagrams each way: the link sends the same frame again
    # (the same header seq), which the vehicle answers without stepping; the run is the run
    # without losses.
    u = np.array([2.0, 0.0, -3.0, 0.5, 0.0, 0.2])
    runs = []
    for drop in (0.0, 0.2):
        ep = _endpoint("ardusub")
        relay = Relay(ep.ep.port, drop=drop, seed=4)
        link = ArduSubLink(heavy, relay.address, HELIX.Ts, command="wrench", retry_s=0.01, give_up_s=3.0)
        try:
            x = _steps(link, link.connect(), 0, 300, u)
        finally:
            link.close()
            relay.close()
            ep.close()
        runs.append((x, link.stats["retransmissions"], ep.ep.stats))
    (clean, _, clean_stats), (lossy, resent, lossy_stats) = runs
    np.testing.assert_array_equal(lossy, clean)
    assert resent > 0 and lossy_stats["repeated"] > 0
    assert lossy_stats["applied"] == clean_stats["applied"] == 300


def test_the_link_sets_manual_before_it_arms_with_its_own_component_id(heavy):
    # A vehicle left in ALT_HOLD (2) must not be armed under depth control, not even for a moment;
    # the link is MAV_COMP_ID_ONBOARD_COMPUTER (191), not QGroundControl's 190: ArduSub checks the
    # sysid alone (GCS_MAVLink_Sub.cpp, sysid_is_gcs(msg.sysid))
    ep = _endpoint("ardusub")
    seen, handle, parser = [], ep.ep.handle, new_mavlink(0, 0)

    def recording(data, addr, now=None):
        msg = parser.parse_char(data)
        command = (msg.command, msg.param1) if msg.get_type() == "COMMAND_LONG" else None
        seen.append((msg.get_srcComponent(), command))
        return handle(data, addr, now)
    ep.ep.handle = recording
    link = ArduSubLink(heavy, ep.address, HELIX.Ts, command="wrench")
    try:
        _steps(link, link.connect(), 0, 5, np.zeros(6))
    finally:
        link.close()
        ep.close()
    commands = [c for _, c in seen if c is not None and c[0] != mavlink.MAV_CMD_SET_MESSAGE_INTERVAL]
    assert commands[:2] == [(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
                            (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)], commands
    assert {component for component, _ in seen} == {mavlink.MAV_COMP_ID_ONBOARD_COMPUTER}


def test_the_link_stops_when_the_vehicle_leaves_manual_and_disarms_it(heavy):
    ep = _endpoint("ardusub")
    link = ArduSubLink(heavy, ep.address, HELIX.Ts, command="wrench")
    try:
        x = _steps(link, link.connect(), 0, 10, np.zeros(6))
        assert ep.ep.armed and ep.ep.flight_mode == "MANUAL"
        ep.ep.set_flight_mode("ALT_HOLD")               # the vehicle switches (a pilot's button, a failsafe)
        with pytest.raises(LinkError, match="left MANUAL for ALT_HOLD"):
            _steps(link, x, 10, 10_000, np.zeros(6))    # its 1 Hz HEARTBEAT says so
    finally:
        link.close()
    try:
        assert settled(lambda: not ep.ep.armed)         # closing disarmed it
    finally:
        ep.close()


def test_a_vehicle_that_stops_answering_is_named_within_give_up_s(heavy):
    ep = _endpoint("ardusub")
    link = ArduSubLink(heavy, ep.address, HELIX.Ts, command="wrench", give_up_s=0.5)
    try:
        x = _steps(link, link.connect(), 0, 5, np.zeros(6))
        ep.close()
        start = time.monotonic()
        with pytest.raises(LinkError, match="no state"):
            _steps(link, x, 5, 10, np.zeros(6))
        assert time.monotonic() - start < 1.5
    finally:
        link.close()
        ep.close()


def test_thrusters_not_passed_through_are_refused_by_name(heavy):
    ep = _endpoint("ardusub")              # ArduSub's defaults: SERVOn_FUNCTION = motor n
    link = ArduSubLink(heavy, ep.address, HELIX.Ts, command="thrusters")
    try:
        with pytest.raises(LinkError, match="SERVO1_FUNCTION is 33, not an RC passthrough"):
            link.connect()
        assert not ep.ep.armed             # it stopped before arming
    finally:
        link.close()
        ep.close()


def test_another_component_of_the_vehicles_system_does_not_speak_for_its_autopilot(heavy):
    # Behind BlueOS the MAVLink router forwards every component of system 1 on the same port,
    # and its camera manager (component 100) sends a HEARTBEAT of its own: MAV_TYPE_CAMERA,
    # base_mode 0, no SAFETY_ARMED bit. ArduSub's armed state and mode are its autopilot's
    # (component 1) HEARTBEAT; the link must not stop for the camera's.
    ep = _endpoint("ardusub")
    relay = Relay(ep.ep.port)                   # the router: one address for all of system 1
    link = ArduSubLink(heavy, relay.address, HELIX.Ts, command="wrench")
    camera = new_mavlink(1, mavlink.MAV_COMP_ID_CAMERA)
    try:
        x = _steps(link, link.connect(), 0, 5, np.zeros(6))
        beat = camera.heartbeat_encode(mavlink.MAV_TYPE_CAMERA, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                       mavlink.MAV_STATE_ACTIVE)
        for k in range(5, 55, 10):
            relay.sock_client.sendto(pack(camera, beat), relay.client)
            x = _steps(link, x, k, k + 10, np.zeros(6))
        assert ep.ep.armed and ep.ep.flight_mode == "MANUAL" and link.stats["steps"] == 55
    finally:
        link.close()
        relay.close()
        ep.close()


def _overrides(datagrams):
    """The RC_CHANNELS_OVERRIDE frames among ``datagrams``, as lists of their 18 channels (us)."""
    gate, found = FrameCheck(None, not_before=0), []
    for data in datagrams:
        msg, _ = gate.check(data)
        if msg is not None and msg.get_type() == "RC_CHANNELS_OVERRIDE":
            found.append([getattr(msg, f"chan{i}_raw") for i in range(1, 19)])
    return found


def test_closing_stops_the_passthrough_thrusters_before_it_releases_their_channels(heavy):
    # ArduPilot passes an RCINn output through whatever the vehicle's arming
    # (SRV_Channel::output_ch, libraries/SRV_Channel/SRV_Channel_aux.cpp), and a channel whose
    # override is released or timed out keeps its last radio_in when no RC receiver was ever seen
    # (RC_Channel::update, libraries/RC_Channel/RC_Channel.cpp) -- a BlueROV2's case. Neither the
    # disarm nor ArduSub's failsafes (set_neutral_controls: channels 1-6 only) stop such a
    # thruster: the link's last overrides must, with each thruster's zero-thrust pulse.
    ep = _endpoint("ardusub", mode="realtime")
    relay = Relay(ep.ep.port)
    link = ArduSubLink(heavy, relay.address, HELIX.Ts, mode="realtime", command="thrusters", set_passthrough=True)
    try:
        x = link.connect()
        _steps(link, x, 0, 20, np.full(heavy.n_thrusters, 5.0))
    finally:
        link.close()
    try:
        assert settled(lambda: not ep.ep.armed)
        # the endpoint, as ArduSub, runs a passthrough thruster disarmed: only the zero pulse stopped it
        assert settled(lambda: not np.any(ep.ep.commander.u)) and np.all(ep.ep.firmware.rc.radio_in[8:16] == 1500)
        sent = _overrides(relay.up)
        first = sent.index(next(c for c in sent if c[8] not in (0, 1500)))        # the first thrust sent
        stopped = [k for k, c in enumerate(sent) if k > first and c[8:16] == [1500] * 8]
        released = [k for k, c in enumerate(sent) if c[8:] == [0xFFFE] * 10]
        assert stopped and released and stopped[0] < released[0] == len(sent) - 1
        zero = np.rint(heavy.ardupilot.curve.pwm_for(np.zeros(heavy.n_thrusters)))
        np.testing.assert_array_equal(zero, 1500)          # (the T200's zero thrust)
    finally:
        relay.close()
        ep.close()


def test_closing_a_wrench_link_leaves_the_sticks_neutral_not_where_they_were(heavy):
    # A released channel keeps its last pulse (RC_Channel::update, no RC receiver): the next arming
    # in MANUAL would mix the link's last wrench. The link centres channels 1-6 before releasing.
    ep = _endpoint("ardusub", mode="realtime")
    link = ArduSubLink(heavy, ep.address, HELIX.Ts, mode="realtime", command="wrench")
    try:
        _steps(link, link.connect(), 0, 20, np.array([40.0, 0.0, 0.0, 0.0, 0.0, 5.0]))
        assert ep.ep.firmware.rc.radio_in[4] > 1500                      # forward stick pushed
    finally:
        link.close()
    try:
        assert settled(lambda: not ep.ep.armed)
        np.testing.assert_array_equal(ep.ep.firmware.rc.radio_in[:6], 1500)
    finally:
        ep.close()


def test_the_profile_refuses_a_lockstep_dt_of_no_whole_ms_and_an_unknown_command(heavy):
    with pytest.raises(ValueError, match="whole number of ms"):
        ArduSubLink(heavy, "udpout:127.0.0.1:9", 0.0125)
    with pytest.raises(ValueError, match="command must be one of"):
        ArduSubLink(heavy, "udpout:127.0.0.1:9", 0.01, command="torque")


#: Real time: the controller samples the vehicle's newest state on its own tick, so now and then a
#: sample is one physics step early or late, and the override waits in the vehicle until its next
#: step; the closed loop meets delays of one dt that the lockstep run never has. Measured here
#: (a 20 s helix on this 2-core machine): 2 to 3 mm; the bound leaves 4x for a loaded machine.
REALTIME_BOUND_M = 0.01
REALTIME_S = 20.0


@pytest.mark.slow
@pytest.mark.parametrize("command", ["thrusters", "wrench"])
def test_realtime_over_ardusub_follows_the_in_process_run(sensitivity, command):
    reference, _ = sensitivity(command, REALTIME_S)
    ep = _endpoint("ardusub", mode="realtime")
    try:
        r = _fly(ep, "realtime", "ardusub", command, duration=REALTIME_S)
        link = r.options["link"]
    finally:
        ep.close()
    _only_ardusub_messages(ep, link)
    assert link["steps"] == int(round(REALTIME_S / HELIX.Ts)) + 1 and not link["warnings"]
    assert _position_rms(r.signals["eta"], reference) <= REALTIME_BOUND_M


def test_sitl_flies_the_bluerov2_heavy_helix_over_ardusub_and_records_it(tmp_path, capsys):
    code = main(["sitl", "--vehicle", "bluerov2_heavy", "--scenario", "helix", "--controller", "pid",
                 "--vehicle-protocol", "ardusub", "--command", "thrusters", "--duration", "2", "--out", str(tmp_path)])
    records = json.loads((tmp_path / "sitl.json").read_text())
    assert code == 0 and len(records) == 1, capsys.readouterr().err
    record = records[0]
    assert record["complete"] and record["scenario"] == "helix_bluerov2" and record["vehicle"] == "bluerov2_heavy"
    assert record["link_protocol"] == "ardusub" and record["link_command"] == "thrusters"
    assert record["link_steps"] == 201 and record["endpoint"]["rejected"] == 0
    assert record["endpoint"]["rejected_by_reason"] == {}


def test_the_link_listens_for_a_vehicle_that_sends_to_it_as_blueos_does(heavy):
    # BlueOS's MAVLink router sends the vehicle's telemetry to the topside's port 14550: the link
    # listens there (here an ephemeral port), and answers the sender of system 1's first frame.
    port = free_udp_port()
    link = ArduSubLink(heavy, f"udpin:127.0.0.1:{port}", HELIX.Ts, mode="realtime", command="wrench")
    ep = Running(vehicle="bluerov2_heavy", firmware="ardusub", dt=HELIX.Ts, eta0=HELIX.eta0, mode="realtime",
                 out=[("127.0.0.1", port)])
    try:
        x = link.connect()
        np.testing.assert_allclose(x[:3], HELIX.eta0[:3], atol=0.05)
        _steps(link, x, 0, 20, np.zeros(6))
        assert ep.ep.armed and ep.ep.flight_mode == "MANUAL" and link.address[1] == ep.ep.port
    finally:
        link.close()
        ep.close()


def test_a_vehicle_flies_its_own_version_of_a_scenario_or_the_scenario_itself():
    assert scenario_for("helix", "bluerov2_heavy") is get_scenario("helix_bluerov2")
    assert scenario_for("line") is get_scenario("line") and scenario_for("line", "odin") is get_scenario("line")
    swapped = scenario_for("line", "rexrov")
    assert swapped.vehicle == "rexrov" and swapped.trajectory is get_scenario("line").trajectory
    with pytest.raises(ValueError, match="unknown scenario"):
        scenario_for("spiral", "odin")
