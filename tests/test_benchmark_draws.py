"""The benchmark's three sets of draws (training, validation, test): disjoint by construction,
colliding seeds refused by name, each scenario its own draws; the tuner's budget and stopping
rule against hand-worked curves; and the tuner never replacing a point with a worse one."""

import dataclasses
import math
import warnings

import numpy as np
import pytest

from auvtrack.apps.tune_defaults import _keep_if_worse, controller_gains_toml
from auvtrack.experiments.benchmark import parse_tune_spec, tune
from auvtrack.experiments.benchmark.convergence import best_so_far, converged, first_budget
from auvtrack.experiments.benchmark.draws import check_disjoint, scenario_seed
from auvtrack.experiments.benchmark.suite import SUITE, benchmark, check_test_seed, suite_specs
from auvtrack.experiments.benchmark.tuning import TUNE_SPECS, TuneWarning, at_bounds, example_tune_spec
from auvtrack.experiments.campaign import draw_factors

# --- the three sets ----------------------------------------------------------------------------

@pytest.mark.parametrize("text, match", [
    ("seed = 5\nvalidation_seed = 5", r"the validation seed 5 is the training seed"),
    ("validation_seed = 20261219", r"the test seed 20261219 is the validation seed"),
    ("seed = 7\ntest_seed = 7", r"the test seed 7 is the training seed"),
    ("holdout_seed = 3", r"\['holdout_seed'\] are now \['validation_seed'\]"),
])
def test_a_tune_spec_whose_seeds_collide_is_refused_naming_both(text, match):
    with pytest.raises(ValueError, match=match):
        parse_tune_spec(text)


@pytest.mark.parametrize("vehicle", sorted(TUNE_SPECS))
@pytest.mark.parametrize("which", ["seed", "validation_seed"])
def test_a_benchmark_on_a_tuning_spec_s_training_or_validation_seed_is_refused(vehicle, which):
    seed = getattr(example_tune_spec(vehicle), which)
    name = "training" if which == "seed" else "validation"
    with pytest.raises(ValueError, match=rf"benchmark seed {seed} against tune spec .*: the {name} seed {seed} is the "
                                         r"test seed"):
        benchmark(runs=1, seed=seed, scenarios=("line",), controllers=("pid",), workers=1, progress=False)
    with pytest.raises(ValueError, match=r"against the study of .*best.toml: the validation seed 9 is the test seed"):
        check_test_seed(9, [("the study of x/best.toml", {"training": 8, "validation": 9, "test": 1})])


def test_scenario_seeds_are_injective_and_tags_that_collide_are_refused():
    seeds = {scenario_seed(s, name) for s in (0, 1, 2, 20261219) for name in SUITE + ("helix_bluerov2x",)}
    assert len(seeds) == 4 * (len(SUITE) + 1)
    assert scenario_seed(1, "line") == (1 << 20) + scenario_seed(0, "line")
    with pytest.raises(ValueError, match="a whole number 0"):
        scenario_seed(2**43, "line")
    # crc32("plumless") == crc32("buckeroo"): two names of one tag would fly one stream
    with pytest.raises(ValueError, match="scenarios 'plumless' and 'buckeroo' have one tag"):
        check_disjoint({"test": 1}, "x", ("plumless", "buckeroo"))


def _draws(spec_of_scenario, n):
    """``{factor values as a tuple: (scenario, draw)}`` of draws 0..n-1 of each scenario's spec."""
    out = {}
    for scenario, spec in spec_of_scenario.items():
        for d in range(n):
            values = draw_factors(spec.factors, spec.seed, d)
            out[tuple(sorted(values.items()))] = (scenario, d)
    return out


def test_the_training_validation_and_test_draws_share_no_draw():
    sets = {}
    for vehicle in TUNE_SPECS:
        spec = example_tune_spec(vehicle)
        for name, seed, n in (("training", spec.seed, spec.draws), ("validation", spec.validation_seed,
                                                                     spec.validation_draws)):
            sets[(vehicle, name)] = _draws({s: spec.campaign(("pid",), seed, n, s) for s in spec.scenarios}, n)
            assert len(sets[(vehicle, name)]) == n * len(spec.scenarios)    # each scenario draws its own
    sets[("suite", "test")] = _draws(suite_specs(SUITE, ("pid",), 50), 50)
    assert len(sets[("suite", "test")]) == 50 * len(SUITE)
    everything = [key for draws in sets.values() for key in draws]
    assert len(everything) == len(set(everything))                  # not one draw in two sets
    # the model error of ODIN's first training draw differs between its line and its helix
    spec = example_tune_spec("odin")
    line, helix = (draw_factors(spec.campaign(("pid",), spec.seed, 1, s).factors,
                                spec.campaign(("pid",), spec.seed, 1, s).seed, 0) for s in ("line", "helix"))
    assert line["model.mass"] != helix["model.mass"]


# --- budget and stopping rule ------------------------------------------------------------------

def test_best_so_far_and_the_stopping_rule_on_hand_worked_curves():
    assert best_so_far([5.0, None, 4.0, float("nan"), 6.0]) == [5.0, 5.0, 4.0, 4.0, 4.0]
    assert best_so_far([None, 3.0])[0] == math.inf
    flat = [10.0, 8.0] + [7.95] * 4          # after trial 2, -0.6% in 4 trials: under 1%
    assert converged(flat, patience=4, min_improvement=0.01)
    assert not converged(flat, patience=5, min_improvement=0.01)   # the window reaches back to the 10
    moving = [10.0, 8.0, 8.0, 8.0, 8.0, 7.8]     # -2.5% in the last 4
    assert not converged(moving, patience=4, min_improvement=0.01)
    assert converged(moving, patience=4, min_improvement=0.03)
    spec = example_tune_spec("odin")
    assert first_budget(spec, 3) == 3 * spec.trials_per_dimension and first_budget(spec, 5) == 5 * 25
    assert first_budget(dataclasses.replace(spec, trials_per_dimension=1), 3) == spec.patience + 1


def test_a_point_on_a_bound_is_flagged():
    assert at_bounds("pid", {"bandwidth": 8.0, "Kd_scale": 1.0, "Ki_scale": 0.05}) == ["bandwidth=high",
                                                                                         "Ki_scale=low"]
    assert at_bounds("pid", {"bandwidth": 2.0}) == []


# --- never worse than what it replaces -------------------------------------------------------------

def _result(worse, controller="pid"):
    return {"controller": controller, "spec": "odin-line-helix", "point": {"bandwidth": 1.1}, "trial": 4,
            "cost": 1.0, "validation_cost": 2.0 if worse else 0.5, "start_validation_cost": 3.0,
            "replaced_validation_cost": 1.0, "replaces": "the vehicle file's point", "worse": worse,
            "seeds": {"training": 1, "validation": 2, "test": 20261219},
            "validation": "seed 2, 6 draws of each of line, helix", "at_bounds": [],
            "convergence": {"first_budget": 75, "budget": 75, "trials": 40, "best_trial": 4, "converged": True,
                            "grew": False, "rule": "the rule", "curve": [3.0] * 4 + [0.5] * 36}}


def test_tune_defaults_keeps_the_point_a_worse_re_tune_would_replace():
    from auvtrack.plant import load_vehicle

    old = load_vehicle("odin").controller_gains["pid"]
    kept = _keep_if_worse("odin", _result(worse=True))
    block = controller_gains_toml("odin", {"pid": kept})
    assert kept["kept"]["point"] == {k: v for k, v in old.items()}
    assert "bandwidth = 1.1" not in block and f"bandwidth = {old['bandwidth']!r}" in block
    assert ("tuned: kept by auvtrack tune-defaults: a re-tune (spec odin-line-helix, 40 trials) chose a point of "
            "validation cost 2, above this point's 1") in block
    better = controller_gains_toml("odin", {"pid": _keep_if_worse("odin", _result(worse=False))})
    assert "bandwidth = 1.1" in better
    assert ("chosen by validation cost 0.5 on the validation draws (seed 2, 6 draws of each of line, helix; they "
            "chose it, so it is biased low)") in better and "the test draws (seed 20261219)" in better


TINY = """
name = "tiny-warn"
scenarios = ["line"]
draws = 2
validation_draws = 2
duration = 12.0
[cost]
after_s = 5.0
[factors]
"model.mass" = {dist = "uniform", low = 0.8, high = 1.2}
"""


@pytest.mark.slow
def test_tune_warns_when_its_answer_is_worse_than_what_it_replaces(tmp_path):
    # one trial is the start (the rule at 1 rad/s), worse than the vehicle file's tuned point
    with pytest.warns(TuneWarning, match=r"tune pid: the chosen point's validation cost .* times that of the "
                                         r"vehicle file's point"):
        result = tune(TINY, "pid", 1, tmp_path / "a", workers=1, progress=False)
    assert result["worse"] and result["validation_cost"] > result["replaced_validation_cost"]
    assert result["convergence"]["trials"] == 1 and result["convergence"]["curve"] == [result["validation_cost"]]
    with warnings.catch_warnings():
        warnings.simplefilter("error")                 # replacing the start with the start: not worse
        again = tune(TINY, "pid", 1, tmp_path / "b", workers=1, progress=False,
                     replaces={"bandwidth": 1.0, "Kd_scale": 1.0, "Ki_scale": 1.0})
    assert not again["worse"] and again["replaced_validation_cost"] == again["validation_cost"]
    assert np.isfinite(again["start_validation_cost"])


def test_the_leaderboard_s_tuning_section_and_convergence_figure(tmp_path):
    from auvtrack.apps.benchmark import convergence_figure
    from auvtrack.experiments.benchmark.tuning_record import load_record, tuning_markdown

    record = {"odin": {"pid": dict(_result(False), at_bounds=["bandwidth=high"]),
                       "smc": dict(_result(False, "smc"), kept=True,
                                   convergence=dict(_result(False)["convergence"], grew=True, budget=100))}}
    text = tuning_markdown(record)
    assert "| odin | pid | 5 | 40 (75) | yes | 0.5 (3) | bandwidth=high |" in text
    assert ("| odin | smc | 5 | 40 (100, grown from 75) | yes | 0.5 (3) (re-tune worse: the earlier point kept) "
            "|") in text
    assert "- `bandwidth=high` (pid on odin): 8 rad/s, widened from 3 this round" in text
    assert convergence_figure(record, tmp_path) == "convergence.png"
    assert (tmp_path / "convergence.png").stat().st_size > 10_000
    assert convergence_figure({}, tmp_path / "none") is None and tuning_markdown({}) == ""
    assert load_record(tmp_path / "missing.json") == {}


@pytest.mark.slow
def test_an_entry_without_a_gain_space_flies_as_given_on_the_scenarios_it_is_asked_to():
    # PID's own factory without its descriptor: no space, so flown as given, which is PID's
    # gains=None; asked to fly the line only
    from auvtrack.apps.benchmark_table import published_section
    from auvtrack.blocks import CONTROLLERS, register_controller
    from auvtrack.blocks.control.descriptor import Controller
    from auvtrack.experiments.benchmark import leaderboard

    register_controller(Controller("plain_pid", CONTROLLERS["pid"]), replace=True)
    out = benchmark(runs=2, scenarios=("line", "helix"), controllers=("pid", "plain_pid"), duration=12.0,
                    workers=1, progress=False, series=False, only={"plain_pid": ("line",)})
    rows = out["rows"]
    assert {(r["scenario"], r["controller"], r["gains"]) for r in rows} == {
        ("line", "pid", "default"), ("helix", "pid", "default"), ("line", "plain_pid", "given")}
    # paired: the same draws (a plain factory designs its gains on the draw's model, PID's entry on
    # the scenario's nominal one, so their costs differ)
    pid = {r["draw"]: {k: v for k, v in r.items() if "." in k} for r in rows
           if (r["scenario"], r["controller"]) == ("line", "pid")}
    plain = {r["draw"]: {k: v for k, v in r.items() if "." in k} for r in rows if r["controller"] == "plain_pid"}
    assert plain == pid and all(r["status"] == "ok" for r in rows)
    board = leaderboard(rows, reference="pid")
    assert [e["gains"] for e in board["line"]] == ["default", "given"] or [e["gains"] for e in board["line"]] == [
        "given", "default"]
    text = published_section(rows, dict(out["settings"], wall_s=out["wall_s"]))
    assert "| plain_pid (given) | " in text and text.split("| plain_pid (given) | ")[1].split("\n")[0].endswith("| — |")
    with pytest.raises(ValueError, match=r"only: plain_pid flies \['lake'\]"):
        benchmark(runs=1, scenarios=("line",), controllers=("plain_pid",), only={"plain_pid": ("lake",)})
