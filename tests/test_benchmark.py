"""The controller benchmark: its statistics against known values, the gain spaces and their
bounds, the tuning spec's refusals, paired draws, the tuner's resumable study and best.toml,
and a tiny benchmark whose leaderboard is recomputed from its per-run rows."""

import csv
import dataclasses
import json
import math
import re

import numpy as np
import pytest

from auvtrack.blocks import CONTROLLERS, get_controller
from auvtrack.blocks.control.backstepping import default_backstepping_gains
from auvtrack.blocks.control.computed_torque import default_computed_torque_gains
from auvtrack.blocks.control.pid import default_pid_gains
from auvtrack.blocks.control.smc import default_smc_gains
from auvtrack.blocks.control.super_twisting import default_super_twisting_gains
from auvtrack.experiments.benchmark import (
    Cost,
    bootstrap_interval,
    load_best,
    parse_tune_spec,
    read_best,
    tune,
    wilson_interval,
)
from auvtrack.experiments.benchmark.flights import METRICS, TunableCase, run_metrics
from auvtrack.experiments.benchmark.suite import leaderboard, leaderboard_markdown, suite_specs
from auvtrack.experiments.benchmark.tuning import example_tune_spec
from auvtrack.experiments.campaign import draw_factors
from auvtrack.experiments.runs import Run, build_loop, run
from auvtrack.experiments.scenarios import get_scenario
from auvtrack.plant import load_vehicle

NOMINAL = load_vehicle("odin").scaled(0.8)
DEFAULTS = {"pid": default_pid_gains, "computed_torque": default_computed_torque_gains,
            "backstepping": default_backstepping_gains, "smc": default_smc_gains,
            "super_twisting": default_super_twisting_gains}


# --- statistics ------------------------------------------------------------------------------

@pytest.mark.parametrize("k, n, expected", [(8, 10, (0.4902, 0.9433)), (0, 10, (0.0, 0.2775)),
                                            (10, 10, (0.7225, 1.0)), (50, 100, (0.4038, 0.5962))])
def test_wilson_interval_matches_the_published_values(k, n, expected):
    # the closed form worked by hand (z = 1.959964); at k = 0 the upper end is z^2/(n + z^2)
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(expected[0], abs=1e-4) and hi == pytest.approx(expected[1], abs=1e-4)


def test_wilson_interval_refuses_more_successes_than_trials():
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(11, 10)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_bootstrap_interval_against_known_values():
    assert bootstrap_interval(np.full(30, 2.5)) == (2.5, 2.5)            # no spread: the value itself
    x = np.random.default_rng(3).normal(1.0, 2.0, 1000)
    lo, hi = bootstrap_interval(x, np.mean, resamples=2000, seed=1)
    half = 1.959964 * x.std(ddof=1) / math.sqrt(x.size)                  # the normal theory's interval of the mean
    assert lo == pytest.approx(x.mean() - half, abs=0.15 * half)
    assert hi == pytest.approx(x.mean() + half, abs=0.15 * half)
    assert bootstrap_interval(x, seed=5) == bootstrap_interval(x, seed=5)  # a pure function of its seed


# --- gain spaces -----------------------------------------------------------------------------

def test_every_controller_declares_a_gain_space():
    for controller in CONTROLLERS:
        space = get_controller(controller).gain_space
        assert space, controller
        for p in space:
            assert 0 < p.low <= p.start <= p.high and p.log, (controller, p)


@pytest.mark.parametrize("controller", sorted(DEFAULTS))
def test_the_start_is_the_stated_rule(controller):
    for point in ({}, get_controller(controller).start_point()):
        got, want = get_controller(controller).gains_at(point, NOMINAL), DEFAULTS[controller](NOMINAL)
        for a, b in zip(got, want, strict=True):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("controller", sorted(DEFAULTS))
@pytest.mark.parametrize("vehicle", ["odin", "bluerov2_heavy", "rexrov"])
def test_gains_none_fly_the_vehicle_files_point_or_the_rule(controller, vehicle):
    nominal = load_vehicle(vehicle).scaled(0.8)
    point, c = nominal.controller_gains.get(controller), get_controller(controller)
    assert c.default_point(nominal) == (c.start_point() if point is None else c.check_point(point))
    want = c.gains_at(c.default_point(nominal), nominal)
    for got in (CONTROLLERS[controller](nominal, dt=0.01).parameters["gains"], c.gains_at(None, nominal)):
        for a, b in zip(got, want, strict=True):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("scenario", ["line", "helix", "helix_bluerov2"])
def test_paper_default_point_is_the_scenario_gains(scenario):
    base = get_scenario(scenario).gains
    got = get_controller("anitsmc").gains_at(get_controller("anitsmc").start_point(), NOMINAL, base)
    for f in ("K1", "K2", "K3", "chi", "lam0"):
        np.testing.assert_array_equal(getattr(got, f), getattr(base, f))
    assert (got.sigma, got.q1, got.q2) == (base.sigma, base.q1, base.q2)


@pytest.mark.parametrize("controller", sorted(CONTROLLERS))
def test_every_corner_of_a_space_gives_a_controller(controller):
    space = get_controller(controller).gain_space
    for corner in ({p.name: p.low for p in space}, {p.name: p.high for p in space},
                   {p.name: (p.low if i % 2 else p.high) for i, p in enumerate(space)}):
        CONTROLLERS[controller](NOMINAL, get_controller(controller).gains_at(corner, NOMINAL), dt=0.01)


def test_a_gain_outside_its_bounds_is_refused_naming_it(tmp_path):
    with pytest.raises(ValueError, match=r"pid: gain parameter bandwidth = 10 is outside its bounds \[0.2, 8\]"):
        get_controller("pid").check_point({"bandwidth": 10.0})
    with pytest.raises(ValueError, match="unknown gain parameter.*'Kq'"):
        get_controller("pid").check_point({"Kq": 1.0})
    with pytest.raises(ValueError, match="K3_scale must be a finite number"):
        get_controller("anitsmc").check_point({"K3_scale": float("nan")})
    path = tmp_path / "best.toml"
    path.write_text('controller = "smc"\n[point]\nbandwidth = 1.0\nK_scale = 50.0\n')
    with pytest.raises(ValueError, match=r"best.toml: smc: gain parameter K_scale = 50"):
        read_best(path)
    path.write_text('controller = "lqr"\n[point]\n')
    with pytest.raises(ValueError, match="unknown controller 'lqr'"):
        read_best(path)


def test_paper_space_caps_K2_at_the_condition_of_eqs_64_66():
    g = get_controller("anitsmc").gains_at({"K1_scale": 0.3, "K2_scale": 10.0}, NOMINAL)
    assert np.all(g.K1**2 >= 4 * g.K2 - 1e-15)
    np.testing.assert_allclose(g.K2, np.minimum(10 * np.array([0.01] * 3 + [0.5] * 3), g.K1**2 / 4))


# --- the tuning spec and its refusals ---------------------------------------------------------

@pytest.mark.parametrize("text, field", [
    ('colour = "red"', "colour"),
    ("draws = 0", "draws"),
    ("validation_draws = 1.5", "validation_draws"),
    ("holdout_draws = 2", "holdout_draws"),
    ("patience = 0", "patience"),
    ("min_improvement = 1.0", "min_improvement"),
    ("max_budget_factor = 0.5", "max_budget_factor"),
    ('scenarios = ["lake"]', "scenarios"),
    ('allocation = "magic"', "allocation"),
    ("[cost]\npenalty = -1", "cost.penalty"),
    ("[cost]\nweight = 1", "weight"),
    ("[cost]\nsaturation_share = 2", "saturation_share"),
    ('[factors]\n"model.mass" = {dist = "uniform", low = 1.2, high = 0.8}', "model.mass"),
    ('[factors]\n"model.colour" = {dist = "uniform", low = 1, high = 2}', "model.colour"),
    ("draws = [", "TOML"),
    ("duration = 8.0", "duration"),
])
def test_a_malformed_tune_spec_is_refused_naming_the_field(text, field):
    with pytest.raises(ValueError, match=re.escape(field)):
        parse_tune_spec(text)


def test_the_example_spec_parses_and_an_unknown_controller_is_refused(tmp_path):
    spec = example_tune_spec()
    assert spec.scenarios == ("line", "helix") and len(set(spec.seeds().values())) == 3
    with pytest.raises(ValueError, match="unknown controller 'lqr'"):
        tune(spec, "lqr", 3, tmp_path / "t")
    assert not (tmp_path / "t").exists()         # refused before anything was written


def test_a_benchmark_shorter_than_the_cost_window_is_refused():
    # every run would score the penalty (nothing after 10 s to measure), and the ranking be noise
    from auvtrack.experiments.benchmark.suite import benchmark

    with pytest.raises(ValueError, match="duration 5 s: the cost counts from 10 s on"):
        benchmark(runs=1, duration=5.0, scenarios=("line",), controllers=("pid",), workers=1, progress=False)


def test_auvtrack_tune_is_the_tuner():
    import auvtrack

    assert auvtrack.tune is tune


def test_cli_refuses_a_malformed_spec(tmp_path, capsys):
    from auvtrack.apps.cli import main

    spec = tmp_path / "bad.toml"
    spec.write_text("draws = -3\n")
    assert main(["tune", str(spec), "--controller", "pid", "--trials", "2", "--out", str(tmp_path / "o")]) == 2
    assert "draws" in capsys.readouterr().err


# --- metrics, cost and paired draws ------------------------------------------------------------

def test_run_metrics_against_a_constant_error():
    t = np.arange(0, 20.0 + 1e-9, 0.1)
    eta_d = np.zeros((6, t.size))
    eta = eta_d.copy()
    eta[0] = 0.03                                   # 3 cm off all along
    eta[1, :5] = 1.0                                # ... after 0.5 s with 1 m in y
    u = np.zeros((2, t.size))
    u[0] = np.where(np.arange(t.size) % 2, 1.0, -1.0)          # +-1 N alternating: |du| = 2 N a step
    u[1, t >= 15.0] = 5.0                                        # at its limit from 15 s
    r = Run("x", "pid", "truth", 0.1, t, {"eta": eta, "eta_d": eta_d, "u": u}, np.array([10.0, 5.0]),
            np.array([-10.0, -5.0]), 0.0, {})
    m = run_metrics(r, after_s=10.0, success_band=0.05)
    after = t >= 10.0 - 1e-9
    assert m["pos_rms_m"] == pytest.approx(0.03) and m["pos_max_m"] == pytest.approx(0.03)
    assert m["itae_m_s2"] == pytest.approx(0.03 * t[after].sum() * 0.1)
    assert m["iae_m_s"] == pytest.approx((5 * math.hypot(0.03, 1.0) + (t.size - 5) * 0.03) * 0.1)
    assert m["settle_s"] == pytest.approx(0.5)
    assert m["effort_N2_s"] == pytest.approx((t.size + 25.0 * np.sum(t >= 15.0)) * 0.1)
    assert m["thrust_tv_N_per_s"] == pytest.approx((2.0 * after.sum() + 5.0) / 10.0)
    assert m["sat_share"] == pytest.approx(np.mean(t[after] >= 15.0 - 1e-9))
    cost = Cost(after_s=10.0, thrust_variation_weight=0.5, saturation_share=0.6, penalty=99.0)
    row = {"status": "ok", **m}
    assert cost.of(row) == pytest.approx(m["itae_m_s2"] + 0.5 * m["thrust_tv_N_per_s"])
    assert Cost(saturation_share=0.4).of(row) == Cost().penalty          # at a limit over 40% of the time
    assert cost.of({**row, "status": "diverged"}) == 99.0


def test_a_draw_is_the_same_for_every_controller():
    controllers = ("anitsmc", "pid", "smc")
    specs = suite_specs(("line", "line_current", "helix_bluerov2"), controllers, 3)
    for scenario, spec in specs.items():
        spec = dataclasses.replace(spec, method="fused")           # built, not compiled
        cases = [TunableCase(spec, scenario, c) for c in controllers]
        for draw in range(3):
            runs = [case.run_number(draw) for case in cases]
            assert len(set(runs)) == len(controllers)
            assert {spec.case_of(r)[2] for r in runs} == {draw}
            values = [draw_factors(spec.factors, spec.seed, spec.case_of(r)[2]) for r in runs]
            assert all(v == values[0] for v in values)
            scenarios = [case.scenario_for(v) for case, v in zip(cases, values, strict=False)]
            nominals = [case.nominal_for(v) for case, v in zip(cases, values, strict=False)]
            for sc, nom in zip(scenarios[1:], nominals[1:], strict=False):
                assert sc.eta0 == scenarios[0].eta0 and sc.current == scenarios[0].current
                np.testing.assert_array_equal(nom.model.M, nominals[0].model.M)
                np.testing.assert_array_equal(nom.model.D_lin_matrix, nominals[0].model.D_lin_matrix)
                pairs = zip(sc.disturbance.parameters["sinusoids"], scenarios[0].disturbance.parameters["sinusoids"],
                            strict=False)
                for a, b in pairs:
                    np.testing.assert_array_equal(a, b)
        other = [draw_factors(spec.factors, spec.seed, d) for d in range(3)]
        assert other[0] != other[1]                                 # and draws differ from each other


def test_a_baseline_flies_a_scenario_that_starts_the_controller_from_the_vehicle():
    # helix_bluerov2 starts ANITSMC's integral surface from the vehicle's state; a baseline's
    # states start at zero (this raised KeyError: 'law')
    loop = build_loop("helix_bluerov2", "pid")
    assert loop.x0.shape == (loop.system.nstates,)


def test_leaderboard_of_known_rows():
    rows = []
    costs = {"anitsmc": [5.0, 6.0, 7.0, 8.0], "pid": [4.0, 7.0, 5.0, 10.0]}
    for c, values in costs.items():
        for d, v in enumerate(values):
            rows.append({"scenario": "line", "controller": c, "gains": "default", "draw": d, "cost": v,
                         "status": "ok" if v < 10 else "diverged", "success": v < 7,
                         **{m: float(d + 1) for m in METRICS}})
    board = leaderboard(rows)["line"]
    assert [e["controller"] for e in board] == ["pid", "anitsmc"]      # median 6.0 before 6.5
    pid = board[0]
    assert pid["median_cost"] == 6.0 and pid["successes"] == 2 and pid["diverged"] == 1
    assert pid["success_ci"] == list(wilson_interval(2, 4))
    d = np.array(costs["pid"]) - np.array(costs["anitsmc"])
    assert pid["diff_median"] == float(np.median(d))
    assert pid["diff_ci"] == list(bootstrap_interval(d, np.median, resamples=4000, seed=0))
    assert pid["metrics"]["pos_rms_m"] == [2.0, 3.0]          # finished draws 0..2: values 1, 2, 3
    assert board[1]["diff_median"] is None
    md = leaderboard_markdown({"line": board})
    assert "| 1 | pid | default | 6 | 2/4 |" in md


# --- the tuner and the benchmark, flown ----------------------------------------------------------

TINY_SPEC = """
name = "tiny"
scenarios = ["line"]
draws = 2
validation_draws = 2
duration = 12.0
[cost]
after_s = 5.0
[factors]
"model.mass" = {dist = "uniform", low = 0.8, high = 1.2}
"initial.x" = {dist = "normal", mean = 0.0, std = 0.1}
"""


@pytest.mark.slow
def test_the_study_resumes_and_best_toml_round_trips_into_run(tmp_path):
    import optuna

    out = tmp_path / "pid"
    first = tune(TINY_SPEC, "pid", 2, out, workers=1, progress=False)
    assert first["trials"] == 2
    second = tune(TINY_SPEC, "pid", 4, out, workers=1, progress=False)
    study = optuna.load_study(study_name="tiny:pid", storage=f"sqlite:///{out / 'study.db'}")
    assert [t.number for t in study.trials] == [0, 1, 2, 3] and second["trials"] == 4
    assert study.trials[0].params == get_controller("pid").start_point()               # the stated start
    assert tune(TINY_SPEC, "pid", 4, out, workers=1, progress=False)["trials"] == 4   # nothing left to do
    best = read_best(out)
    assert best["point"] == pytest.approx(study.best_params) and best["cost"] == study.best_value
    gains = load_best(out / "best.toml")
    for a, b in zip(gains, get_controller("pid").gains_at(study.best_params, NOMINAL), strict=False):
        np.testing.assert_array_equal(a, b)
    r1 = run("line", "pid", gains=gains, duration=3.0)
    r2 = run("line", "pid", gains=get_controller("pid").gains_at(study.best_params, NOMINAL), duration=3.0)
    np.testing.assert_array_equal(r1.signals["eta"], r2.signals["eta"])
    assert not np.array_equal(r1.signals["eta"], run("line", "pid", duration=3.0).signals["eta"]) or \
        best["point"] == get_controller("pid").default_point(NOMINAL)


@pytest.mark.slow
def test_the_validation_draws_choose_among_every_new_best_and_the_candidates(tmp_path):
    import optuna

    from auvtrack.experiments.benchmark.flights import Pool
    from auvtrack.experiments.benchmark.tuning import evaluate

    spec = parse_tune_spec(TINY_SPEC)
    result = tune(spec, "smc", 4, tmp_path, workers=1, progress=False, candidates=3)
    study = optuna.load_study(study_name="tiny:smc", storage=f"sqlite:///{tmp_path / 'study.db'}")
    trials = sorted(study.trials, key=lambda t: t.number)
    # every trial that lowered the best training cost was judged on the validation draws, no other
    best = math.inf
    for t in trials:
        assert ("validation_cost" in t.user_attrs) == (t.value < best), t.number
        best = min(best, t.value)
    judged = {t.number for t in trials if "validation_cost" in t.user_attrs}
    judged |= {t.number for t in sorted(trials, key=lambda t: (t.value, t.number))[:3]}
    with Pool(1) as pool:
        held = {n: float(np.mean([r["cost"] for r in evaluate(spec, "smc", trials[n].params, spec.validation_seed,
                                                               spec.validation_draws, pool)])) for n in judged}
    chosen = min(held, key=lambda n: (held[n], n))
    assert result["trial"] == chosen and result["validation_cost"] == held[chosen] and result["candidates"] == 3
    assert result["point"] == pytest.approx(trials[chosen].params)
    assert read_best(tmp_path)["trial"] == chosen
    curve = result["convergence"]["curve"]
    assert len(curve) == 4 and curve[0] == held[0] and curve == sorted(curve, reverse=True)
    with pytest.raises(ValueError, match="candidates: a whole number >= 1"):
        tune(spec, "smc", 4, tmp_path, workers=1, progress=False, candidates=0)


def _wilson_cell(k, n):
    lo, hi = wilson_interval(k, n)
    return f"[{lo:.2f}, {hi:.2f}]"


@pytest.mark.slow
def test_a_tiny_benchmark_writes_a_leaderboard_recomputed_from_its_rows(tmp_path):
    from auvtrack.apps.benchmark import run_benchmark

    assert run_benchmark(tmp_path, runs=3, duration=12.0, scenarios=("line", "helix"),
                         controllers=("anitsmc", "pid"), workers=2) == 0
    with open(tmp_path / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    board = json.loads((tmp_path / "results.json").read_text())["leaderboard"]
    md = (tmp_path / "leaderboard.md").read_text()
    # ANITSMC flies twice, with the scenario's gains and tuned from ODIN's vehicle file
    entries = (("anitsmc", "default"), ("anitsmc", "tuned"), ("pid", "default"))
    assert len(rows) == len(entries) * 2 * 3
    for scenario in ("line", "helix"):
        mine = {(c, g): [r for r in rows if (r["scenario"], r["controller"], r["gains"]) == (scenario, c, g)]
                for c, g in entries}
        for d in range(3):                       # paired: the same factors in a draw for every entry
            first, *others = ([r for r in mine[e] if int(r["draw"]) == d][0] for e in entries)
            assert all(first[k] == o[k] for o in others for k in first if "." in k)
        medians = {e: float(np.median([float(r["cost"]) for r in rs])) for e, rs in mine.items()}
        ranked = sorted(medians, key=lambda e: (medians[e], e))
        assert [(e["controller"], e["gains"]) for e in board[scenario]] == ranked
        for e in board[scenario]:
            key = (e["controller"], e["gains"])
            rs = mine[key]
            k = sum(r["success"] == "True" for r in rs)
            assert e["median_cost"] == pytest.approx(medians[key], rel=1e-12)
            assert e["successes"] == k and e["success_ci"] == pytest.approx(list(wilson_interval(k, 3)))
            for m in METRICS:
                vals = [float(r[m]) for r in rs if r["status"] == "ok"]
                assert e["metrics"][m][0] == pytest.approx(float(np.quantile(vals, 0.5, method="inverted_cdf")))
            if key != ("anitsmc", "tuned"):      # each other entry against ANITSMC's tuned entry
                assert e["vs"] == "tuned"
                ref = {int(r["draw"]): float(r["cost"]) for r in mine[("anitsmc", "tuned")]}
                diff = [float(r["cost"]) - ref[int(r["draw"])] for r in rs]
                assert e["diff_median"] == pytest.approx(float(np.median(diff)))
            rank = ranked.index(key) + 1
            row = (f"| {rank} | {e['controller']} | {e['gains']} | {e['median_cost']:.3g} | {k}/3 "
                   f"| {_wilson_cell(k, 3)} |")
            assert row in md
        for name in (f"{scenario}_cost.png", f"{scenario}_tracking.png"):
            assert (tmp_path / name).stat().st_size > 10_000


def test_the_default_set_flies_each_learned_policy_on_its_own_task_only():
    from auvtrack.blocks.control.registry import LEARNED
    from auvtrack.experiments.benchmark.suite import DEFAULT_ONLY, SUITE, benchmark

    assert set(DEFAULT_ONLY) <= set(LEARNED) and all(set(s) <= set(SUITE) for s in DEFAULT_ONLY.values())
    with pytest.raises(ValueError, match=r"learned_station_bluerov2 flies only \['station_bluerov2_current'\]"):
        benchmark(controllers=("pid", "learned_station_bluerov2"), scenarios=("line",), runs=1, progress=False)
