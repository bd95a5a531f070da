"""What a review of the vehicle endpoint found (issue 34), each seen on real frames over loopback
to an endpoint the test steps: ambiguous mode numbers, the MISSION_ACK's mission type, the
ground-station failsafe, a warning told once, the retarget that rebuilds nothing, the summary's
yaw, what ``serve`` does by default."""

import inspect
import math
import re
import time
from pathlib import Path

import numpy as np
import pytest
from stations import Stations
from test_mission import POINTS, fly_onboard, upload, waypoint

import auvtrack
from auvtrack.apps.cli import SHIPPED_VEHICLES, build_parser
from auvtrack.blocks.guidance.waypoint_guidance import waypoint_guidance
from auvtrack.hil.autopilot import Autopilot, station
from auvtrack.hil.commander import THRUST_FROM, Commander
from auvtrack.hil.endpoint import GCS_FAILSAFE_DISARM, GCS_FAILSAFE_WARN, VehicleEndpoint
from auvtrack.hil.modes import FLIGHT_MODES, ModeRequestError, mode_from_request
from auvtrack.links.messages import mavlink as M
from auvtrack.plant.disturbances import DISTURBANCES
from auvtrack.plant.vehicle import vehicle_names

ODIN = auvtrack.load_vehicle("odin")
DT = 0.05
ETA0 = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
AUTOPILOT = Autopilot(ODIN, DT, "anitsmc")


@pytest.fixture
def vehicle():
    def make(**kw):
        ep = VehicleEndpoint(ODIN, DT, eta0=kw.pop("eta0", ETA0), mode="realtime", surface=False,
                             autopilot=AUTOPILOT, disturbance=DISTURBANCES["none"], **kw)
        made.append(ep)
        return ep, Stations(ep)
    made = []
    yield make
    for ep in made:
        ep.close()


def _arm(gs, now):
    assert gs.say(gs.mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0),
                  now) == "armed"


def _said(gs):
    """Every STATUSTEXT received since last asked, joined (a long one comes in chunks)."""
    return "|".join(m.text for m in gs.heard("STATUSTEXT")).replace("|", "")


# -- mode numbers -------------------------------------------------------------------------------

@pytest.mark.parametrize("main, meant", [(3, "POSCTL"), (4, "without a sub mode")])
def test_a_px4_number_that_is_an_ardusub_mode_is_refused_not_flown(vehicle, main, meant):
    ep, stations = vehicle()
    gs = stations()
    assert upload(gs, [waypoint(gs.mav, i, *p, ep.origin) for i, p in enumerate(POINTS)]) == M.MAV_MISSION_ACCEPTED
    _arm(gs, 0.0)
    gs.heard("STATUSTEXT")
    gs.set_mode(main, 0, 0.0)                                 # MAVSDK's POSCTL; PX4's AUTO, no sub mode
    assert gs.heard("COMMAND_ACK")[-1].result == M.MAV_RESULT_DENIED
    assert ep.flight_mode == "EXTERNAL"                       # not AUTO: the stored mission is not flown
    said = _said(gs)
    assert meant in said and "--mode-numbers ardusub" in said, said


def test_the_ambiguous_numbers_are_ardusubs_when_served_so_and_the_others_either_way(vehicle):
    with pytest.raises(ModeRequestError, match="POSCTL"):
        mode_from_request(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3, 0)
    assert mode_from_request(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3, 0, "ardusub") == "AUTO"
    assert mode_from_request(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 0, "ardusub") == "EXTERNAL"
    for numbering in ("px4", "ardusub"):                      # the numbers that mean one mode in both
        assert mode_from_request(1, 4, 4, numbering) == "AUTO" and mode_from_request(1, 4, 3, numbering) == "HOLD"
        assert mode_from_request(1, 19, 0, numbering) == "MANUAL" and mode_from_request(1, 16, 0, numbering) == "HOLD"
    ep, stations = vehicle(mode_numbers="ardusub")
    gs = stations()
    gs.set_mode(4, 0, 0.0)
    assert gs.heard("COMMAND_ACK")[-1].result == M.MAV_RESULT_ACCEPTED and ep.flight_mode == "EXTERNAL"


# -- the mission protocol's acknowledgements ---------------------------------------------------

@pytest.mark.parametrize("kind", [M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY])
def test_a_refused_fence_or_rally_upload_is_acked_with_its_own_type(vehicle, kind):
    ep, stations = vehicle()
    gs = stations()
    gs.say(gs.mav.mission_count_encode(1, 1, 2, kind), 0.0)
    (ack,) = gs.heard("MISSION_ACK")
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_UNSUPPORTED, kind)


def test_clear_all_of_type_all_is_acked_with_type_all(vehicle):
    ep, stations = vehicle()
    gs = stations()
    gs.say(gs.mav.mission_clear_all_encode(1, 1, M.MAV_MISSION_TYPE_ALL), 0.0)
    (ack,) = gs.heard("MISSION_ACK")
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_TYPE_ALL)


# -- the ground station that falls silent -------------------------------------------------------

def _flying_the_mission(vehicle, **kw):
    ep, stations = vehicle(session_timeout=1.0, **kw)
    gs = stations()
    assert upload(gs, [waypoint(gs.mav, i, *p, ep.origin) for i, p in enumerate(POINTS)]) == M.MAV_MISSION_ACCEPTED
    now = time.monotonic()
    _arm(gs, now)
    gs.say(gs.mav.command_long_encode(1, 1, M.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0), now)
    assert ep.flight_mode == "AUTO"
    for _ in range(10):
        ep.physics_step(now)
    gs.heard("STATUSTEXT")
    return ep, stations, gs, now


def test_a_silent_ground_station_in_auto_is_a_failsafe_that_holds_station_armed(vehicle):
    ep, stations, gs, now = _flying_the_mission(vehicle)
    other = stations(sysid=200)
    other.say(other.mav.heartbeat_encode(6, 8, 0, 0, 4), now + 1.5)         # (any datagram: time passes)
    assert ep.armed and ep.flight_mode == "HOLD"                             # not disarmed mid-mission
    said = _said(gs)
    assert "failsafe: ground station silent for 1 s; holding station" in said, said
    other.say(other.mav.heartbeat_encode(6, 8, 0, 0, 4), now + 3.0)
    assert ep.armed and ep.summary()["sessions_ended"] == {}                 # said once, the session kept
    assert "ground station silent" not in _said(gs)
    gs.say(gs.mav.heartbeat_encode(6, 8, 0, 0, 4), now + 3.1)                # it comes back
    assert "ground station back; failsafe cleared" in _said(gs)
    assert ep.armed and ep.flight_mode == "HOLD"                             # the mode as the failsafe left it


@pytest.mark.parametrize("action, armed, mode", [(GCS_FAILSAFE_WARN, True, "AUTO"),
                                                 (GCS_FAILSAFE_DISARM, False, "AUTO")])
def test_the_ground_station_failsafe_action_is_fs_gcs_enable(vehicle, action, armed, mode):
    ep, stations, gs, now = _flying_the_mission(vehicle)
    gs.say(gs.mav.param_set_encode(1, 1, b"FS_GCS_ENABLE", action, M.MAV_PARAM_TYPE_REAL32), now)
    assert ep.keeper.gcs_failsafe == action
    other = stations(sysid=200)
    other.say(other.mav.heartbeat_encode(6, 8, 0, 0, 4), now + 1.5)
    assert (ep.armed, ep.flight_mode) == (armed, mode)


def test_a_silent_ground_station_in_external_ends_the_session_as_before(vehicle):
    ep, stations = vehicle(session_timeout=1.0)
    gs, other = stations(), stations(sysid=200)
    _arm(gs, 0.0)
    other.say(other.mav.heartbeat_encode(6, 8, 0, 0, 4), 1.5)
    assert not ep.armed and ep.summary()["sessions_ended"] == {"silent for 1 s": 1}


# -- a warning said once per state --------------------------------------------------------------

def test_pilot_input_while_disarmed_is_told_once_per_state_not_every_second(vehicle):
    ep, stations = vehicle()
    gs = stations()
    rc = gs.mav.rc_channels_override_encode(1, 1, *[1500] * 8)
    for k in range(5):                                         # MAVProxy's RC override, 1 Hz and more
        assert gs.say(rc, 1.5 * k) == "rejected:no_session"
    assert _said(gs).count("not armed") == 1
    _arm(gs, 10.0)                                             # armed, EXTERNAL: another state, told once
    for k in range(3):
        gs.say(rc, 11.0 + 1.5 * k)
    assert _said(gs).count("not MANUAL or ALT_HOLD") == 1


# -- the retarget in the physics step -----------------------------------------------------------

def test_a_retarget_changes_the_guidance_parameters_and_rebuilds_nothing():
    ap = Autopilot(ODIN, DT, "anitsmc")
    rest = np.zeros(6)
    ap.engage(station(rest, 0.5), rest, rest, fresh=True)
    plan, system = ap.plan, ap.system
    points = np.array(POINTS)
    mission = {"points": points, "yaw": np.array([np.nan, 0.3, np.nan]), "radius": np.full(3, 0.3),
               "hold": np.array([0.0, 2.0, 0.0]), "speed": None, "item": np.arange(3)}
    ap.engage(mission, rest, rest, fresh=False)
    assert ap.plan is plan and ap.system is system             # the same diagram and plan: parameters only
    built = ap.guidance_block(points, mission["yaw"], mission["radius"], mission["hold"]).kernel.params
    made = ap.guidance_params(points, mission["yaw"], mission["radius"], mission["hold"])
    for name, a, b in zip(built._fields, built, made, strict=True):          # what the block would hold
        np.testing.assert_array_equal(a, b, err_msg=name)
    assert waypoint_guidance(points, dt=DT).kernel.params._fields == made._fields


# -- the onboard controller's model, the summary, serve's defaults -----------------------------

def test_the_autopilot_flies_on_a_model_of_the_vehicle_as_the_scenarios_do():
    assert build_parser().parse_args(["serve", "--model-scale", "0.8"]).model_scale == 0.8
    assert build_parser().parse_args(["serve"]).model_scale == 1.0
    scaled = Autopilot(ODIN, DT, "anitsmc", model=ODIN.scaled(0.8))
    assert scaled.model.mass == pytest.approx(0.8 * ODIN.mass) and scaled.vehicle is ODIN
    rest, off = np.zeros(6), np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    exact = Autopilot(ODIN, DT, "anitsmc")
    thrusts = []
    for ap in (exact, scaled):
        ap.engage(station(rest, 0.5), off, rest, fresh=True)
        thrusts.append(ap.step(0.0, off, rest)[0])
    assert not np.allclose(*thrusts)                            # another model, another command


def test_the_summary_gives_the_final_yaw_wrapped(vehicle):
    ep, _ = vehicle(eta0=(0.0, 0.0, 1.0, 0.0, 0.0, 7.0))
    assert ep.summary()["eta"][5] == pytest.approx(7.0 - 2 * math.pi)


def test_serve_applies_no_disturbance_unless_asked_and_lists_every_shipped_vehicle(capsys):
    from auvtrack.hil.serve import serve

    assert build_parser().parse_args(["serve"]).disturbance == "none"
    assert inspect.signature(serve).parameters["disturbance"].default == "none"
    assert SHIPPED_VEHICLES == tuple(vehicle_names()) and "rexrov" in SHIPPED_VEHICLES
    with pytest.raises(SystemExit):
        build_parser().parse_args(["serve", "--help"])
    shown = " ".join(capsys.readouterr().out.split())
    assert all(name in shown for name in vehicle_names())


# -- the mode table of the docs, row by row -----------------------------------------------------

def _mode_table():
    """The rows of the commander's table in docs/guide/mavlink.md: mode -> its cells."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "guide" / "mavlink.md").read_text()
    block = text.split("| mode | entered when | thrust from | leaves when | failsafe |")[1].split("\n\n")[0]
    rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in block.strip().splitlines()[1:]]
    return {r[0]: r[1:] for r in rows}


def test_the_docs_mode_table_is_what_the_vehicle_does_row_by_row(vehicle):
    table = _mode_table()
    assert sorted(table) == sorted(FLIGHT_MODES)                              # every mode, once
    for mode, (entered, _thrust, _leaves, failsafe) in table.items():
        ep, stations = vehicle(session_timeout=1.0)
        gs, other = stations(), stations(sysid=200)
        assert upload(gs, [waypoint(gs.mav, i, *p, ep.origin) for i, p in enumerate(POINTS)]) == \
            M.MAV_MISSION_ACCEPTED
        now = time.monotonic()
        _arm(gs, now)
        assert ep.flight_mode == "EXTERNAL" and ("start of every session" in entered) == (mode == "EXTERNAL")
        numbers = re.search(r"DO_SET_MODE (\d+)(?:, (\d+))?", entered)
        gs.set_mode(int(numbers[1]), int(numbers[2] or 0), now)
        assert ep.flight_mode == mode, (mode, entered)
        ep.physics_step(now)
        other.say(other.mav.heartbeat_encode(6, 8, 0, 0, 4), now + 1.5)        # the peer silent
        if "FS_GCS_ENABLE" in failsafe:
            assert ep.armed and ep.flight_mode == "HOLD", mode                 # the default action: hold
        else:
            assert "the session ends" in failsafe and not ep.armed, mode
        ep.close()


# -- the house rules of hil/ ---------------------------------------------------------------------

def test_no_class_in_hil_is_over_25_methods_and_no_module_over_480_lines():
    import ast

    hil = Path(__file__).resolve().parents[1] / "hil"
    for path in sorted(hil.glob("*.py")):
        source = path.read_text()
        assert len(source.splitlines()) <= 480, f"{path.name}: {len(source.splitlines())} lines"
        for node in ast.parse(source).body:
            if isinstance(node, ast.ClassDef):
                methods = [f for f in node.body if isinstance(f, ast.FunctionDef)]
                assert len(methods) <= 25, f"{path.name}: {node.name} has {len(methods)} methods"


#: The endpoint's layers, from a datagram to a thrust: the server, the handlers it calls, the
#: parts they call, and what the parts build on. A module imports only from its own layer's
#: helpers or below, so no part can call back up into a handler or the server.
HIL_LAYERS = (
    {"serve"},                                                          # the command's entry
    {"endpoint", "ardupilot_json"},                                     # the servers (MAVLink; ArduPilot JSON)
    {"ground", "lockstep", "mission_service", "ardusub"},               # the handlers
    {"sessions"},                                                       # who may: calls the commander
    {"commander", "outbox", "mission_store", "simulated_vehicle", "telemetry", "parameters", "peers", "planning",
     "water", "firmware", "rc_input"},
    {"autopilot", "setpoints", "mission", "modes", "navigation", "flat_earth", "addressing", "servable",
     "ardupilot_wire", "ardusub_identity"},
)


def test_a_datagram_goes_one_way_no_part_imports_a_handler_or_the_server():
    import ast

    hil = Path(__file__).resolve().parents[1] / "hil"
    layer = {name: i for i, names in enumerate(HIL_LAYERS) for name in names}
    modules = {p.stem for p in hil.glob("*.py")} - {"__init__"}
    assert modules <= set(layer), f"place the new hil modules in HIL_LAYERS: {sorted(modules - set(layer))}"
    for name in modules:
        tree = ast.parse((hil / f"{name}.py").read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                imported = [node.module] if node.module else [a.name for a in node.names]
                for other in imported:
                    other = other.split(".")[0]
                    assert layer[other] >= layer[name], f"hil/{name}.py imports the higher layer hil/{other}.py"


# -- issue 35: every session starts from a known state, the mission's too -----------------------

def test_a_finished_mission_is_flown_again_in_the_next_session_from_its_first_item(vehicle):
    ep, stations = vehicle()
    gs = stations()
    items = [waypoint(gs.mav, 0, 1.0, 0.0, 1.0, ep.origin)]                  # one waypoint, 1 m ahead
    fly_onboard(ep, gs, items, round(20.0 / DT))
    assert ep.missions.complete and ep.missions.current == 0
    gs.say(gs.mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0), 0.0)
    gs.say(gs.mav.mission_set_current_encode(1, 1, 0), 0.0)
    two = [waypoint(gs.mav, i, *p, ep.origin) for i, p in enumerate(POINTS)]
    assert upload(gs, two) == M.MAV_MISSION_ACCEPTED
    gs.say(gs.mav.mission_set_current_encode(1, 1, 2), 0.0)                   # planned while free ...
    for _ in range(3):                                                        # ... then flown to the end
        gs.say(gs.mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0), 0.0)
        assert (ep.missions.current, ep.missions.complete) == (0, False)     # a new session: from item 0
        ep.outbox.send_named("MISSION_CURRENT", gs.sock.getsockname())
        assert gs.heard("MISSION_CURRENT")[-1].seq == 0
        gs.set_mode(4, 4, 0.0)                                                # AUTO, as MAVSDK's start_mission
        ep.physics_step(0.0)
        assert ep.autopilot.target["item"][0] == 0 and not ep.missions.complete   # flown, not "complete" at once
        ep.missions.set_current(2)                                            # (as if flown to its last item)
        gs.say(gs.mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0), 0.0)


# -- issue 35: ALT_HOLD holds the heading the pilot leaves -------------------------------------

def test_alt_hold_holds_the_heading_where_the_pilot_centres_the_yaw_stick(vehicle):
    ep, stations = vehicle(eta0=(0.0, 0.0, 2.0, 0.0, 0.0, 0.0))
    gs = stations()
    now = time.monotonic()
    _arm(gs, now)
    gs.set_mode(2, 0, now)
    assert ep.flight_mode == "ALT_HOLD"
    turn = gs.mav.manual_control_encode(1, 0, 0, 500, 30, 0)                 # a little yaw only
    for _ in range(round(6.0 / DT)):
        gs.say(turn, time.monotonic())
        ep.physics_step(time.monotonic())
    turned = ep.eta_nu[5]
    assert turned > 0.3
    centred = gs.mav.manual_control_encode(1, 0, 0, 500, 0, 0)
    headings = []
    for _ in range(round(14.0 / DT)):                                         # the stick centred, 14 s
        gs.say(centred, time.monotonic())
        ep.physics_step(time.monotonic())
        headings.append(ep.eta_nu[5])
    settled = headings[round(2.0 / DT)]                                       # where it stopped turning
    assert abs(settled - turned) < 0.3                                        # near where the pilot let go
    assert abs(headings[-1] - settled) < 0.05, (turned, settled, headings[-1])   # held there, not drifting back


# -- issue 35: the origin does not move the mission ---------------------------------------------

@pytest.mark.parametrize("name, value", [("ORIGIN_LAT", 0.04), ("ORIGIN_LON", -0.05), ("ORIGIN_ALT", 9000.0),
                                         ("ORIGIN_ALT", -11000.0)])
def test_an_origin_change_after_upload_moves_no_waypoint_beyond_the_limits(vehicle, name, value):
    from auvtrack.hil.mission import MAX_DEPTH_M, MAX_RANGE_M

    ep, stations = vehicle()
    owner, stranger = stations(), stations(sysid=200)
    far = [waypoint(owner.mav, 0, 4900.0, 0.0, 2.0, ep.origin),                # 4.9 km out: within 5 km
           waypoint(owner.mav, 1, 0.0, -4900.0, 3.0, ep.origin, frame=M.MAV_FRAME_GLOBAL_INT)]  # an absolute altitude
    assert upload(owner, far) == M.MAV_MISSION_ACCEPTED
    before = ep.missions.waypoints(ep.origin, 0.5, 0.5)["points"].copy()
    moved = ep.origin[{"ORIGIN_LAT": 0, "ORIGIN_LON": 1, "ORIGIN_ALT": 2}[name]] + value
    kept = ep.origin
    stranger.say(stranger.mav.param_set_encode(1, 1, name.encode(), moved, M.MAV_PARAM_TYPE_REAL32), 0.0)
    assert ep.origin == kept                                                  # the plan holder's, not a stranger's
    owner.say(owner.mav.param_set_encode(1, 1, name.encode(), moved, M.MAV_PARAM_TYPE_REAL32), 0.0)
    assert ep.origin != kept and "origin" in _said(owner)                     # the holder's, announced
    now = time.monotonic()
    _arm(owner, now)
    owner.say(owner.mav.command_long_encode(1, 1, M.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0), now)
    ep.physics_step(now)
    points = ep.autopilot.target["points"]
    np.testing.assert_allclose(points, before)                                # flown where it was checked
    assert np.all(np.hypot(points[:, 0], points[:, 1]) <= MAX_RANGE_M)
    assert np.all((points[:, 2] >= 0) & (points[:, 2] <= MAX_DEPTH_M))


def test_every_flight_mode_has_one_thrust_rule_of_the_commander():
    assert sorted(THRUST_FROM) == sorted(FLIGHT_MODES)
    assert all(callable(getattr(Commander, method, None)) for method in THRUST_FROM.values())
