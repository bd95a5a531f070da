"""A vehicle file's [controller_gains]: the tuner's points, read, flown and written."""

import dataclasses

import numpy as np
import pytest

from auvtrack.apps.tune_defaults import BEGIN, END, controller_gains_toml, write_controller_gains
from auvtrack.blocks import BASELINE_CONTROLLERS, CONTROLLERS, get_controller
from auvtrack.plant import VEHICLE_DIR, load_vehicle
from auvtrack.plant.vehicle import CONTROLLER_GAIN_TABLES

ODIN_TEXT = (VEHICLE_DIR / "odin.toml").read_text()


def _without_block(text):
    if BEGIN not in text:
        return text
    head, rest = text.split(BEGIN, 1)
    return head + rest.split(END, 1)[1]


def _vehicle_with(tmp_path, tables):
    path = tmp_path / "odin_tuned.toml"
    text = _without_block(ODIN_TEXT)
    # a bare key goes before the first table, where TOML keeps it at the top level
    path.write_text(text + "\n" + tables if tables.startswith("[") else tables + text)
    return path


def _same(a, b):
    return all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_the_tables_a_vehicle_file_may_hold_are_the_controllers():
    assert sorted(CONTROLLER_GAIN_TABLES) == sorted(CONTROLLERS)


@pytest.mark.parametrize("vehicle", ["odin", "bluerov2_heavy"])
def test_the_shipped_vehicles_hold_a_complete_tuned_point_for_every_controller(vehicle):
    v = load_vehicle(vehicle)
    assert sorted(v.controller_gains) == sorted(CONTROLLERS)
    for c, point in v.controller_gains.items():
        assert sorted(point) == sorted(p.name for p in get_controller(c).gain_space), c    # every parameter
        assert v.sources[f"controller_gains.{c}"].startswith("tuned: "), c
    for c in BASELINE_CONTROLLERS:                                                  # the defaults are not the rule
        nominal = v.scaled(0.8)
        rule = get_controller(c).gains_at(get_controller(c).start_point(), nominal)
        assert not _same(CONTROLLERS[c](nominal, dt=0.01).parameters["gains"], rule), c


def test_a_default_point_is_read_kept_by_the_model_error_and_flown(tmp_path):
    path = _vehicle_with(tmp_path, '[controller_gains.pid]\nbandwidth = 0.7\nKi_scale = 0.3\nsource = "by hand"\n')
    vehicle = load_vehicle(path)
    assert vehicle.controller_gains == {"pid": {"bandwidth": 0.7, "Ki_scale": 0.3}}
    assert vehicle.sources["controller_gains.pid"] == "by hand"
    for model in (vehicle.scaled(0.8), vehicle.with_model_error(mass=1.1)):
        want = get_controller("pid").gains_at({"bandwidth": 0.7, "Ki_scale": 0.3}, model)
        assert _same(CONTROLLERS["pid"](model, dt=0.01).parameters["gains"], want)
        # the rule at the start is not the point: the table changed the gains
        assert not _same(want, get_controller("pid").gains_at(get_controller("pid").start_point(), model))
    # a controller without a table starts from its rule
    smc = CONTROLLERS["smc"](vehicle, dt=0.01).parameters["gains"]
    assert _same(smc, get_controller("smc").gains_at({}, vehicle))


@pytest.mark.parametrize("tables, match", [
    ('controller_gains = 3\n', r"'controller_gains'.*table"),
    ('[controller_gains]\npid = 1.0\n', r"'controller_gains\.pid'.*table"),
    ('[controller_gains.lqr]\nbandwidth = 1.0\nsource = "x"\n', r"'controller_gains\.lqr'.*unknown controller"),
    ('[controller_gains.pid]\nbandwidth = 1.0\n', r"'controller_gains\.pid\.source'.*missing"),
    ('[controller_gains.pid]\nbandwidth = "fast"\nsource = "x"\n', r"'controller_gains\.pid\.bandwidth'.*finite"),
    ('[controller_gains.pid]\nbandwidth = nan\nsource = "x"\n', r"'controller_gains\.pid\.bandwidth'.*finite"),
])
def test_a_malformed_table_is_refused_naming_its_field(tmp_path, tables, match):
    with pytest.raises(ValueError, match=r"odin_tuned\.toml.*" + match):
        load_vehicle(_vehicle_with(tmp_path, tables))


@pytest.mark.parametrize("table, match", [
    ("bandwidth = 30.0", r"gain parameter bandwidth = 30 is outside its bounds"),
    ("Kq = 1.0", r"unknown gain parameter.*'Kq'"),
])
def test_a_point_outside_the_space_is_refused_when_the_controller_reads_it(tmp_path, table, match):
    vehicle = load_vehicle(_vehicle_with(tmp_path, f'[controller_gains.pid]\n{table}\nsource = "x"\n'))
    with pytest.raises(ValueError, match=r"odin_tuned\.toml: field 'controller_gains\.pid': pid: " + match):
        CONTROLLERS["pid"](vehicle.scaled(0.8))


def _results():
    conv = {"first_budget": 75, "budget": 75, "trials": 3, "best_trial": 2, "converged": False, "grew": False,
            "rule": "the rule", "curve": [2.5, 2.5, 1.5]}
    return {c: {"controller": c, "trials": 3, "trial": 2, "candidates": 2, "spec": "odin-line-helix",
                "validation_cost": 1.5, "start_validation_cost": 2.5, "convergence": conv,
                "validation": "seed 2, 6 draws of each of line, helix",
                "seeds": {"training": 1, "validation": 2, "test": 20261219},
                "point": {p.name: p.low for p in get_controller(c).gain_space}} for c in CONTROLLERS}


def test_the_written_block_replaces_the_last_and_loads_back(tmp_path):
    path = tmp_path / "odin_tuned.toml"
    path.write_text(_without_block(ODIN_TEXT))
    write_controller_gains(path, controller_gains_toml("odin", _results()))
    first = load_vehicle(path)
    assert first.controller_gains == {c: r["point"] for c, r in _results().items()}
    assert "validation cost 1.5 on the validation draws (seed 2, 6 draws of each of line, helix; they chose it, so " \
           "it is biased low) against 2.5 at the start" in first.sources["controller_gains.pid"]
    assert "(the rule at bandwidth 1)" in first.sources["controller_gains.pid"]
    assert "(the scenario's gains)" in first.sources["controller_gains.anitsmc"]
    highs = {c: dict(r, point={p.name: p.high for p in get_controller(c).gain_space}) for c, r in _results().items()}
    write_controller_gains(path, controller_gains_toml("odin", highs))
    text = path.read_text()
    assert text.count(BEGIN) == 1 and text.count(END) == 1
    second = load_vehicle(path)
    assert second.controller_gains == {c: r["point"] for c, r in highs.items()}
    assert dataclasses.replace(second, controller_gains={}).model.M.tolist() == first.model.M.tolist()


@pytest.mark.parametrize("tail, match", [
    (f"\n{BEGIN}\n", "marker lines are not one BEGIN before one END"),
    (f"\n{END}\n{BEGIN}\n", "marker lines are not one BEGIN before one END"),
    ('\n[controller_gains.pid]\nbandwidth = 1.0\nsource = "by hand"\n', "outside the block"),
])
def test_a_file_the_block_cannot_go_into_is_refused_and_kept(tmp_path, tail, match):
    path = tmp_path / "odin_tuned.toml"
    path.write_text(_without_block(ODIN_TEXT) + tail)
    before = path.read_text()
    with pytest.raises(ValueError, match=match):
        write_controller_gains(path, controller_gains_toml("odin", _results()))
    assert path.read_text() == before and list(tmp_path.iterdir()) == [path]


def test_a_block_that_would_not_load_is_not_written(tmp_path):
    path = tmp_path / "odin_tuned.toml"
    path.write_text(_without_block(ODIN_TEXT))
    before = path.read_text()
    results = _results()
    results["pid"] = dict(results["pid"], point={"bandwidth": float("nan")})
    with pytest.raises(ValueError, match=r"would not load, nothing written.*controller_gains\.pid\.bandwidth"):
        write_controller_gains(path, controller_gains_toml("odin", results))
    assert path.read_text() == before and list(tmp_path.iterdir()) == [path]


def test_the_benchmark_flies_the_paper_controllers_tuned_from_each_scenarios_vehicle_file():
    from auvtrack.experiments.benchmark.suite import _tuned_points

    scenarios, controllers = ("line", "helix_bluerov2"), ("anitsmc", "apism", "pid")
    points = _tuned_points({}, scenarios, controllers)
    for s, vehicle in zip(scenarios, ("odin", "bluerov2_heavy"), strict=True):
        v = load_vehicle(vehicle)
        for c in ("anitsmc", "apism"):
            tuned = get_controller(c).tuned_point(v)
            assert points.get((s, c)) == tuned and tuned is not None, (s, c)
        assert (s, "pid") not in points             # a baseline's tuned point is its default entry
    given = {"anitsmc": {"K1_scale": 2.0}}
    assert _tuned_points(given, scenarios, controllers)[("helix_bluerov2", "anitsmc")] == {"K1_scale": 2.0}
    assert get_controller("anitsmc").tuned_point(load_vehicle("rexrov")) is None
