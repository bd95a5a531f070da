"""The controller registry: every shipped controller by its descriptor, a user's own by an entry
point or a ``package.module:factory`` spec (refused with a clear error when it is bad), and that
own controller flown through every driver as the shipped ones are: run, tune, benchmark,
campaign, sitl and the onboard autopilot. Also the two defects of the laws' inputs: gains the law
allows to be zero, and attitude errors across the +-pi seam."""

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import auvtrack
from auvtrack.blocks import Controller, PIDGains, controller_names, get_controller, register_controller
from auvtrack.blocks.control import registry
from auvtrack.blocks.control.computed_torque import ComputedTorqueGains
from auvtrack.core.angles import angle_error
from auvtrack.experiments import compute_metrics, run
from auvtrack.experiments.campaign import CampaignSpec, Factor
from auvtrack.experiments.campaign import run as run_campaign
from auvtrack.experiments.scenarios import get_scenario

TUTORIALS = Path(__file__).resolve().parent.parent / "docs" / "tutorials"
SHIPPED = ("anitsmc", "apism", "pid", "computed_torque", "backstepping", "smc", "super_twisting")
SPEC = "pd_controller:PD"          # the tutorial's controller, a module outside the package


@pytest.fixture
def own(monkeypatch):
    """The tutorial's folder on the path (as a user's package would be installed), and a registry
    that forgets what the test looked up."""
    monkeypatch.syspath_prepend(str(TUTORIALS))
    monkeypatch.setattr(registry, "_REGISTERED", {})
    monkeypatch.setattr(registry, "_LOOKED_UP", {})
    return get_controller(SPEC)


# --- the registry ------------------------------------------------------------------------------

def test_every_shipped_controller_is_one_descriptor_beside_its_law():
    assert list(controller_names())[:7] == list(SHIPPED) and list(auvtrack.CONTROLLERS)[:7] == list(SHIPPED)
    for name in SHIPPED:
        c = get_controller(name)
        assert isinstance(c, Controller) and c.name == name and auvtrack.CONTROLLERS[name] is c.factory
        law_module = "anitsmc" if name == "apism" else name          # each beside its law, in a module named for it
        assert c.factory.__module__ == f"auvtrack.blocks.control.{law_module}"
        assert c.gain_space and c.check_point({}) == c.start_point()
        block = c.build(auvtrack.load_vehicle("odin"), dt=0.1)
        assert block.ninputs == 30 and block.noutputs == 6
    assert get_controller("anitsmc").options == ("zero_s",) and get_controller("pid").options == ()
    with pytest.raises(ValueError, match=r"unknown controller 'lqr'; choose one of \['anitsmc', 'apism', 'pid'"):
        get_controller("lqr")
    with pytest.raises(ValueError, match="pid: takes no zero_s"):
        get_controller("pid").build(auvtrack.load_vehicle("odin"), zero_s=True)
    with pytest.raises(ValueError, match="shipped controller"):
        register_controller(get_controller("pid").renamed("pid"))


def test_the_drivers_ask_the_registry_and_not_a_controller_s_family():
    # one gain_space module; no driver names the paper's or the baselines' table, or tests for Gains
    root = TUTORIALS.parent.parent
    assert [str(p.relative_to(root)) for p in root.rglob("gain_space.py") if ".venv" not in p.parts] == [
        "blocks/control/gain_space.py"]
    asking = []
    for folder in ("experiments", "apps", "hil", "sim", "links"):
        for path in sorted((root / folder).rglob("*.py")):
            text = path.read_text(encoding="utf-8")
            asking += [f"{path.relative_to(root)}: {word}" for word in ("PAPER_CONTROLLERS", "BASELINE_",
                                                                          "isinstance(gains, Gains)") if word in text]
    assert not asking, asking


@pytest.mark.parametrize("spec, match", [
    ("pd_controller:", r"expected package.module:factory"),
    ("pd_controller:PD:x", r"expected package.module:factory"),
    ("no_such_module_here:PD", r"cannot import 'no_such_module_here' .*PYTHONPATH"),
    ("pd_controller:NOPE", r"pd_controller has no 'NOPE'"),
    ("pd_controller:PD_SPACE", r"is a tuple, neither an auvtrack Controller nor a factory"),
])
def test_a_bad_spec_is_refused_saying_what_is_wrong(own, spec, match):
    with pytest.raises(ValueError, match=match):
        get_controller(spec)


def test_a_spec_names_a_descriptor_or_a_plain_factory(own):
    assert own.name == SPEC and own.gains_type.__name__ == "PDGains" and [p.name for p in own.gain_space] == [
        "bandwidth", "Kd_scale"]
    plain = get_controller("pd_controller:pd")          # a factory: its own gains, no space to tune
    assert plain.factory.__name__ == "pd" and plain.gain_space == () and plain.gains_at(None, None) is None
    assert SPEC in auvtrack.CONTROLLERS and SPEC not in controller_names()       # a spec names itself: not listed
    register_controller(own.renamed("my_pd"))
    assert "my_pd" in controller_names() and get_controller("my_pd").factory is own.factory


def test_an_entry_point_of_the_group_registers_a_controller(own, tmp_path, monkeypatch):
    dist = tmp_path / "my_controllers-1.0.dist-info"      # what pip install writes for a package
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-controllers\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[{registry.ENTRY_POINT_GROUP}]\nmy_pd = {SPEC}\nbroken = nope_x:y\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "my_pd" in controller_names() and "my_pd" in auvtrack.CONTROLLERS
    c = get_controller("my_pd")
    assert c.name == "my_pd" and c.factory is own.factory
    with pytest.raises(ValueError, match=r"controller 'broken': its entry point 'nope_x:y' does not load"):
        get_controller("broken")


# --- a user's controller through every driver ---------------------------------------------------

def test_a_user_controller_flies_a_scenario_and_is_refused_options_it_lacks(own):
    r = run("line", SPEC, duration=6.0, method="fused")
    assert r.controller == SPEC and r.signals["controller_states"].shape[0] == 0
    assert compute_metrics(r, steady_from=3.0)["pos_rms_ss_m"] < 0.5
    with pytest.raises(ValueError, match="has no sliding manifold to start on"):
        run("line", SPEC, duration=1.0, zero_s=True)
    with pytest.raises(ValueError, match="gains must be PDGains"):
        run("line", SPEC, duration=1.0, gains=PIDGains.of(1.0, 1.0, 1.0, 1.0))


@pytest.mark.slow
def test_a_user_controller_is_tuned_and_benchmarked_on_the_same_draws(own, tmp_path):
    from auvtrack.experiments.benchmark import Cost, benchmark, load_best, read_best, tune

    spec = 'name = "own"\nscenarios = ["line"]\ndraws = 1\nvalidation_draws = 1\nduration = 8.0\n' \
           '[cost]\nafter_s = 4.0\n' \
           '[factors]\n"initial.x" = {dist = "normal", mean = 0.0, std = 0.1}\n'
    result = tune(spec, SPEC, 2, tmp_path / "pd", workers=1, progress=False)
    assert result["controller"] == SPEC and read_best(tmp_path / "pd")["controller"] == SPEC
    gains = load_best(tmp_path / "pd")
    np.testing.assert_array_equal(gains.Kp, own.gains_at(result["point"], auvtrack.load_vehicle("odin").scaled(0.8)).Kp)
    out = benchmark(tuned={SPEC: result["point"]}, runs=2, scenarios=("line",), controllers=("pid", SPEC),
                    duration=8.0, workers=1, progress=False, series=False, cost=Cost(after_s=4.0))
    rows = out["rows"]
    assert {(r["controller"], r["gains"]) for r in rows} == {("pid", "default"), (SPEC, "default"), (SPEC, "tuned")}
    for d in range(2):                       # paired: every entry of a draw meets the same factors
        draw = [r for r in rows if r["draw"] == d]
        assert len({tuple(v for k, v in sorted(r.items()) if "." in k) for r in draw}) == 1


@pytest.mark.slow
def test_a_user_controller_flies_in_a_campaign_as_run_flies_it(own, tmp_path):
    spec = CampaignSpec(runs=2, seed=5, name="own", scenarios=("line",), controllers=(SPEC,), duration=6.0,
                        method="auto", factors=(Factor("model.mass", "uniform", low=0.9, high=1.1),),
                        tuned={SPEC: {"bandwidth": 1.5}})
    table = run_campaign(spec, tmp_path, workers=1, progress=False, keep_series=False)
    assert (table["status"] == "ok").all() and set(table["controller"]) == {SPEC}
    with pytest.raises(ValueError, match=r"field 'controllers': controller spec 'nope_x:y': cannot import"):
        CampaignSpec(runs=1, seed=0, name="bad", scenarios=("line",), controllers=("nope_x:y",))
    with pytest.raises(ValueError, match=r"field 'tuned.pd_controller:PD': .*unknown gain parameter"):
        CampaignSpec(runs=1, seed=0, name="bad", scenarios=("line",), controllers=(SPEC,), tuned={SPEC: {"Kq": 1.0}})


def test_a_user_controller_flies_onboard_as_the_autopilot(own):
    from auvtrack.hil.autopilot import Autopilot, station

    pilot = Autopilot(auvtrack.load_vehicle("odin"), 0.05, SPEC)
    assert pilot.name == SPEC and pilot.controller.parameters["gains"].Kp.shape == (6,)
    rest = np.zeros(6)
    pilot.engage(station(np.array([1.0, 0.0, 0.5, 0.0, 0.0, 0.3]), 0.5), rest, rest, fresh=True)
    thrust, _, _ = pilot.step(0.0, rest, rest)
    assert thrust.shape == (8,) and np.all(np.isfinite(thrust)) and np.abs(thrust).max() > 0
    with pytest.raises(ValueError, match="autopilot: controller spec 'nope_x:y'"):
        Autopilot(auvtrack.load_vehicle("odin"), 0.05, "nope_x:y")


def _cli(*args, cwd, env_path):
    env = {**os.environ, "PYTHONPATH": env_path}
    return subprocess.run([sys.executable, "-m", "auvtrack", *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=600)


def test_the_command_line_takes_a_spec_and_refuses_a_bad_one_clearly(tmp_path):
    bad = _cli("sitl", "--controller", "nope_x:y", cwd=tmp_path, env_path=str(TUTORIALS))
    assert bad.returncode == 2 and "cannot import 'nope_x'" in bad.stderr and "Traceback" not in bad.stderr
    bad = _cli("serve", "--autopilot", "pd_controller:NOPE", cwd=tmp_path, env_path=str(TUTORIALS))
    assert bad.returncode == 2 and "pd_controller has no 'NOPE'" in bad.stderr


@pytest.mark.slow
def test_a_user_controller_flies_sitl_against_the_endpoint(tmp_path):
    done = _cli("sitl", "--controller", SPEC, "--duration", "3", "--out", str(tmp_path), cwd=tmp_path,
                env_path=str(TUTORIALS))
    assert done.returncode == 0, done.stderr[-2000:]
    record = json.loads((tmp_path / "sitl.json").read_text())[-1]
    assert record["controller"] == SPEC and record["complete"]


# --- gains the law allows to be zero -------------------------------------------------------------

def test_a_pd_is_a_pid_with_ki_zero_and_negative_gains_are_still_refused():
    assert np.all(PIDGains.of(Kp=100.0, Ki=0.0, Kd=50.0, z_max=5.0).Ki == 0.0)
    assert np.all(ComputedTorqueGains.of(Kp=1.0, Ki=0.0, Kd=2.0).Ki == 0.0)
    with pytest.raises(ValueError, match="gain Ki must be finite and >= 0"):
        PIDGains.of(Kp=100.0, Ki=-1.0, Kd=50.0, z_max=5.0)
    with pytest.raises(ValueError, match="gain Kp must be finite and positive"):
        PIDGains.of(Kp=0.0, Ki=0.0, Kd=50.0, z_max=5.0)
    g = auvtrack.Gains(chi=0.0, lam0=0.0)         # no adaptation, no robust term: the law is defined
    assert np.all(g.chi == 0.0) and np.all(g.lam0 == 0.0)


# --- the attitude error across the +-pi seam -------------------------------------------------------

def test_the_wrap_is_exact_inside_the_half_turn_and_wraps_outside_it():
    rng = np.random.default_rng(7)
    a, b = rng.uniform(-1.5, 1.5, 500), rng.uniform(-1.5, 1.5, 500)
    assert all(angle_error(x, y) == x - y for x, y in zip(a, b, strict=True))      # the same float
    assert angle_error(math.pi - 0.05, -math.pi + 0.05) == pytest.approx(-0.1)
    assert angle_error(-math.pi + 0.05, math.pi - 0.05) == pytest.approx(0.1)
    assert angle_error(7 * math.pi, 0.0) == pytest.approx(math.pi) and math.isnan(angle_error(math.nan, 0.0))


@pytest.mark.parametrize("controller", SHIPPED)
def test_a_reference_across_the_seam_gives_the_command_of_the_equivalent_angle(controller):
    # a reference yaw of pi - 0.05 seen by a vehicle at -pi + 0.05 is 0.1 rad away, not a turn less 0.1
    nominal = auvtrack.load_vehicle("odin").scaled(0.8)
    block = get_controller(controller).build(nominal, dt=0.01)
    eta = np.array([0.1, -0.2, 1.0, 0.02, -0.03, -math.pi + 0.05])
    nu = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.02])
    ref = np.array([0.0, 0.0, 1.0, 0.0, 0.0, math.pi - 0.05])
    x = np.zeros(block.nstates)
    if controller in ("anitsmc", "apism"):
        x[12:] = block.parameters["gains"].lam0
    u = lambda yaw_d: np.r_[eta, nu, ref[:5], yaw_d, np.zeros(12)]  # noqa: E731
    across = block._out(0.0, x, u(ref[5]))
    near = block._out(0.0, x, u(ref[5] - 2 * math.pi))              # the same heading, on this side
    np.testing.assert_allclose(across, near, rtol=1e-9, atol=1e-6)
    assert abs(across[5]) < 1e4


def test_a_baseline_crossing_the_seam_turns_the_short_way():
    hold = lambda t: (np.array([0.0, 0.0, 1.0, 0.0, 0.0, math.pi - 0.05]), np.zeros(6), np.zeros(6))  # noqa: E731
    start = dataclasses.replace(get_scenario("line"), trajectory=hold, eta0=(0.0, 0.0, 1.0, 0.0, 0.0, -math.pi + 0.05),
                                duration=15.0, disturbance=auvtrack.no_disturbance)
    r = run(start, "pid", method="fused")
    yaw = r.signals["eta"][5]
    assert np.abs(yaw - yaw[0]).max() < 0.5                      # 0.1 rad to go, not 2 pi - 0.1
    assert abs(angle_error(yaw[-1], math.pi - 0.05)) < 0.02
