"""The shipped learned policy as a controller of the registry: its file, the benchmark's scenario
flown as the environment flies it, and the drivers that fly controllers by name (campaigns,
``sitl`` over MAVLink, the onboard autopilot)."""

import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip("gymnasium")

import auvtrack  # noqa: E402
from auvtrack.apps.cli import build_parser  # noqa: E402
from auvtrack.blocks.control.registry import LEARNED  # noqa: E402
from auvtrack.envs import TASKS, AuvTrackEnv, AuvTrackVectorEnv  # noqa: E402
from auvtrack.envs.learned import (  # noqa: E402
    HELD_OUT_SEEDS,
    STATION_FILE,
    STATION_TRAINING,
    read_policy,
    train_policy,
    write_policy,
)
from auvtrack.envs.search import evaluate  # noqa: E402
from auvtrack.experiments import build_loop, get_scenario, run  # noqa: E402
from auvtrack.experiments.campaign import CampaignSpec, Factor  # noqa: E402
from auvtrack.experiments.campaign import run as run_campaign  # noqa: E402
from auvtrack.experiments.scenarios import STATION_DRAWS  # noqa: E402
from auvtrack.hil.autopilot import Autopilot, station  # noqa: E402
from auvtrack.hil.endpoint import VehicleEndpoint  # noqa: E402
from auvtrack.plant.disturbances import tenth_paper_disturbance  # noqa: E402
from auvtrack.plant.plant_block import plant_step  # noqa: E402

NAME = "learned_station_bluerov2"
SCENARIO = "station_bluerov2_current"


def test_the_policy_file_reads_and_says_where_it_came_from():
    policy, flies, provenance = read_policy(STATION_FILE)
    assert flies == {"vehicle": "bluerov2_heavy", "dt": 0.01, "thruster_dynamics": True}
    assert policy.W.shape == (6, 33) and np.all(policy.std > 0)
    assert provenance["task"] == "auvtrack/BlueROV2Heavy-StationKeeping-v0" and provenance["action"] == "wrench"
    for key in ("iterations", "directions", "top", "step", "noise", "seed"):
        assert provenance[key] == STATION_TRAINING[key], key
    assert provenance["held_out_seeds"] == list(HELD_OUT_SEEDS)
    # the learned policy beats commanding nothing on the held-out draws by more than half its cost
    assert provenance["held_out_median_return"] > 0.5 * provenance["zero_policy_median_return"]


def test_the_files_held_out_return_is_what_the_policy_flies_now():
    policy, _, provenance = read_policy(STATION_FILE)
    task = STATION_TRAINING["vehicle"], STATION_TRAINING["task"]
    venv = AuvTrackVectorEnv(len(HELD_OUT_SEEDS), *task, action="wrench")
    returns = evaluate(policy, venv, HELD_OUT_SEEDS)
    assert np.median(returns) == pytest.approx(provenance["held_out_median_return"], rel=1e-9)


def test_a_policy_file_round_trips_exactly_and_a_bad_one_is_named(tmp_path):
    policy, flies, provenance = read_policy(STATION_FILE)
    path = tmp_path / "copy.toml"
    write_policy(path, policy, provenance, **flies)
    again, flies2, provenance2 = read_policy(path)
    assert all(np.array_equal(getattr(again, k), getattr(policy, k)) for k in ("W", "b", "mean", "std"))
    assert (flies2, provenance2) == (flies, provenance)
    path.write_text(path.read_text().replace("thruster_dynamics = true\n", ""))
    with pytest.raises(ValueError, match=r"copy.toml: not a policy file .*thruster_dynamics"):
        read_policy(path)
    write_policy(path, dataclasses.replace(policy, std=-policy.std), provenance, **flies)
    with pytest.raises(ValueError, match="policy.std"):
        read_policy(path)


def test_the_registry_knows_it_by_name_without_listing_it_or_a_gain_space():
    c = auvtrack.get_controller(NAME)
    assert c.name == NAME and NAME in LEARNED and not c.gain_space and c.point_gains is None
    assert NAME not in auvtrack.controller_names()        # the benchmark's default set: every listed one
    rov = auvtrack.load_vehicle("bluerov2_heavy")
    assert c.gains_at(None, rov) is None
    block = c.build(rov.scaled(0.8), dt=0.01)
    assert block.input_labels == auvtrack.get_controller("pid").build(rov, dt=0.01).input_labels
    assert block.output_labels == [f"tau_c[{i}]" for i in range(6)]
    with pytest.raises(ValueError, match="trained on the bluerov2_heavy"):
        c.build(auvtrack.load_vehicle("odin"), dt=0.01)
    with pytest.raises(ValueError, match="acts every 0.01 s"):
        c.build(rov, dt=0.02)
    with pytest.raises(ValueError, match="has no gains"):
        c.build(rov, object(), dt=0.01)
    with pytest.raises(ValueError, match="shipped controller"):
        auvtrack.register_controller(dataclasses.replace(c))
    assert build_parser().parse_args(["serve", "--vehicle", "bluerov2_heavy", "--autopilot", NAME]).autopilot == NAME


def _fixed(**values):
    return {k: {"dist": "fixed", "value": v} for k, v in values.items()}


def test_the_benchmarks_scenario_is_the_training_task_and_the_loop_flies_the_policy_as_the_env_does():
    start = {"initial.x": 0.4, "initial.y": -0.3, "initial.z": 0.1, "initial.yaw": 12.0}
    water = {"current.speed": 0.25, "current.direction_deg": 200.0}
    task = TASKS["bluerov2_heavy", "StationKeeping"]
    sc = get_scenario(SCENARIO)
    assert (sc.Ts, sc.substeps, sc.duration, sc.thruster_dynamics) == (task.dt, task.substeps, task.duration, True)
    assert sc.disturbance is tenth_paper_disturbance and task.disturbance_scale == 0.1
    assert np.array_equal(sc.trajectory(7.0), [[0, 0, 2, 0, 0, 0], [0] * 6, [0] * 6])     # the task's station
    assert {k: task.factors[k] for k in STATION_DRAWS} == STATION_DRAWS                   # the task's draws
    # the environment with this start and water, the learned policy acting (summed as its kernel sums) ...
    env = AuvTrackEnv(spec_task=task.replace(factors=_fixed(**start, **water)), action="wrench")
    policy, _, _ = read_policy(STATION_FILE)
    obs, _ = env.reset(seed=0)
    states = [env.sim.batch.x[0].copy()]
    for _ in range(100):
        obs, *_ = env.step(_kernel_action(policy, obs))
        states.append(env.sim.batch.x[0].copy())
    # ... and the scenario's loop (what the benchmark and campaigns fly) with the controller by name
    eta0 = np.add(sc.eta0, [start["initial.x"], start["initial.y"], start["initial.z"], 0, 0,
                            math.radians(start["initial.yaw"])])
    flown = dataclasses.replace(sc, eta0=tuple(eta0), current=(water["current.speed"], water["current.direction_deg"]))
    built = build_loop(flown, NAME)
    res = auvtrack.simulate(built.system, np.arange(101) * sc.Ts, 0, built.x0, method="fused")
    x = np.asarray(res.outputs[:12]).T
    # over 1 s: the learned loop is sensitive (its thrust saturates, the T200's dead band switches),
    # so rounding grows beyond this horizon (about 1.1 s here) and a longer comparison is not exact
    assert np.abs(x - np.array(states)).max() < 1e-9
    assert np.abs(x[-1] - x[0]).max() > 0.1                        # it moved: the comparison has teeth


def _kernel_action(policy, obs):
    # the policy block's arithmetic, in its order (LinearPolicy.__call__ sums as numpy's matmul does)
    a = np.empty(policy.b.size)
    for i in range(a.size):
        acc = policy.b[i]
        for j in range(obs.size):
            acc += policy.W[i, j] * ((obs[j] - policy.mean[j]) / policy.std[j])
        a[i] = min(max(acc, -1.0), 1.0)
    return a


def test_a_campaign_flies_it_by_name_beside_a_baseline(tmp_path):
    spec = CampaignSpec(runs=4, seed=3, name="learned", scenarios=(SCENARIO,), controllers=(NAME, "pid"),
                        duration=12.0, method="fused",
                        factors=tuple(Factor(k, v["dist"], {p: x for p, x in v.items() if p != "dist"})
                                      for k, v in STATION_DRAWS.items()))
    table = run_campaign(spec, tmp_path, workers=1, progress=False, keep_series=False)
    assert (table["status"] == "ok").all() and set(table["controller"]) == {NAME, "pid"}
    mine, theirs = (table[table["controller"] == c].set_index("draw") for c in (NAME, "pid"))
    assert len(mine) == 2 and np.all(np.isfinite(mine["thrust_tv_per_s"]))
    for factor in STATION_DRAWS:                                  # paired draws: both met the same water
        assert np.array_equal(mine[factor], theirs.loc[mine.index, factor]), factor
    assert mine["current.speed"].between(0.0, 0.3).all() and mine["current.speed"].nunique() == 2


def test_sitl_flies_it_over_mavlink_as_the_in_process_run_does(endpoint, tmp_path):
    # the endpoint's water has no current and its thrusters no T200 model (it applies the thrust the
    # link sends: with the model here the two differ for any controller): the scenario without both
    still = dataclasses.replace(get_scenario(SCENARIO), current=None, thruster_dynamics=False,
                                eta0=(0.3, -0.2, 2.2, 0.0, 0.0, 0.1))
    here = run(still, NAME, duration=3.0, method="fused")
    ep = endpoint(vehicle="bluerov2_heavy", dt=still.Ts, eta0=still.eta0, substeps=still.substeps,
                  disturbance=tenth_paper_disturbance)
    there = run(still, NAME, duration=3.0, link_address=ep.address)
    for sig in ("eta", "nu"):
        assert np.abs(there.signals[sig] - here.signals[sig]).max() < 1e-4, sig     # the float32 wire
    assert np.abs(here.signals["eta"][:, -1] - here.signals["eta"][:, 0]).max() > 0.05   # it moved


def test_the_onboard_autopilot_flies_it_as_serve_autopilot_does():
    rov, dt = auvtrack.load_vehicle("bluerov2_heavy"), 0.01
    pilot = Autopilot(rov, dt, NAME)
    shipped, _, _ = read_policy(STATION_FILE)
    assert pilot.name == NAME and np.array_equal(pilot.controller.parameters["policy"].W, shipped.W)
    endpoint = VehicleEndpoint(rov, dt, mode="realtime", autopilot=pilot)     # what serve --autopilot builds
    endpoint.close()
    x = np.r_[0.5, -0.4, 2.3, 0.0, 0.0, 0.2, np.zeros(6)]
    pilot.engage(station(np.array([0.0, 0.0, 2.0, 0.0, 0.0, 0.0]), 0.1), x[:6], x[6:], fresh=True)
    error = [np.linalg.norm(x[:3] - [0.0, 0.0, 2.0])]
    for k in range(200):
        thrust, _, _ = pilot.step(k * dt, x[:6], x[6:])
        assert np.all(np.isfinite(thrust)) and np.all(thrust <= rov.u_max + 1e-9) and np.all(thrust >= rov.u_min - 1e-9)
        x = plant_step(rov.model, x, rov.B @ thrust, np.zeros(6), dt, 2)
        error.append(np.linalg.norm(x[:3] - [0.0, 0.0, 2.0]))
    assert error[-1] < error[0] - 0.05                             # towards the station in its first 2 s


@pytest.mark.slow
def test_training_again_at_the_stated_budget_gives_the_shipped_policy_bit_for_bit():
    settings = dict(STATION_TRAINING)
    shipped, _, provenance = read_policy(STATION_FILE)
    policy, again = train_policy(settings.pop("vehicle"), settings.pop("task"), **settings)
    assert all(np.array_equal(getattr(policy, k), getattr(shipped, k)) for k in ("W", "b", "mean", "std"))
    assert again["held_out_median_return"] == provenance["held_out_median_return"]
