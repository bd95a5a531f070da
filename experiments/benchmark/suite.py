"""The benchmark: every controller, with its default and (when given) its tuned gains, on a suite of
scenarios over paired draws, and the leaderboard of their costs.

The baselines' default gains are the tuner's (the vehicle file's ``[controller_gains]``); ANITSMC
and APISM fly the scenario's published gains as their default entry and, where the scenario's
vehicle file holds the tuner's point for them, that point as their tuned entry, so that every
controller is compared tuned alike.

Draw ``d`` of a scenario is the campaign draw ``d`` of :data:`BENCHMARK_FACTORS` under the
scenario's own seed of the benchmark's test set (:func:`~.draws.scenario_seed`; a seed that is a
tuning spec's training or validation seed is refused): every controller meets the same model
error, water and start in it, so each controller's cost is compared with the reference's
(ANITSMC's by default) draw by draw.

An entry is a controller with its gains on a scenario: ``default`` (``gains=None``), ``tuned``
(a tuned point), or ``given`` for a controller without a gain space (a learned policy, a plain
factory), flown as it is and never tuned. A controller may fly only some scenarios (``only``).
"""

import os
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from ...blocks import controller_names, get_controller
from ...plant import load_vehicle
from ..best_gains import read_best
from ..campaign import parse_spec as parse_campaign_spec
from ..scenarios import get_scenario
from .board import REFERENCE, WEIGHTINGS, leaderboard, leaderboard_markdown, rankings, success_text, winners
from .draws import check_disjoint, scenario_seed
from .flights import Cost, Pool
from .tune_spec import EXAMPLE_FACTORS, TEST_SEED, example_tune_spec
from .tune_spec import TUNE_SPECS as _TUNE_SPECS

__all__ = ["SUITE", "DEFAULT_ONLY", "BENCHMARK_FACTORS", "DEFAULT_RUNS", "benchmark", "leaderboard",
           "leaderboard_markdown", "find_tuned", "suite_specs", "WEIGHTINGS", "rankings", "check_test_seed",
           "entry_gains", "refly",
           "REFERENCE", "success_text", "winners"]

#: The suite: the paper's line and helix, the line across a 0.3 m/s cross current, the line with
#: thruster 3 failing at 30 s (fault-aware allocation), the BlueROV2 Heavy's helix with the T200
#: model, and its station keeping in a 0.2 m/s current (the learned station keeper's task).
SUITE = ("line", "helix", "line_current", "line_fault", "helix_bluerov2", "station_bluerov2_current")
#: The controllers the default set flies on some scenarios only: a learned policy, on the task it
#: was trained for (``{controller: scenarios}``; the registry's learned policies).
DEFAULT_ONLY = {"learned_station_bluerov2": ("station_bluerov2_current",)}
#: The allocation of each scenario of the suite (default "naive").
ALLOCATION = {"line_fault": "fault_aware"}
#: The draws' factors (the tuning example's: each model term off by up to 20%, the disturbance
#: 0.5 to 1.5 times the scenario's, the start spread by 0.1 m and 5 deg of yaw).
BENCHMARK_FACTORS = tomllib.loads(EXAMPLE_FACTORS)
#: Draws per scenario of the default suite.
DEFAULT_RUNS = 50
#: The benchmark's seed: the test set's, which no tuning spec trains or validates on.
DEFAULT_SEED = TEST_SEED


def entry_gains(controller):
    """An entry's gains label of a controller flown with ``gains=None``: ``"default"``, or
    ``"given"`` for one without a gain space (flown as it is, never tuned).

    Parameters
    ----------
    controller : str
    """
    return "default" if get_controller(controller).gain_space else "given"


def check_test_seed(seed, tuned_seeds=()):
    """Refuse a benchmark seed that is a tuning's training or validation seed, naming both.

    Parameters
    ----------
    seed : int
        The benchmark's (the test set's).
    tuned_seeds : iterable of (str, dict)
        ``(what, {set: seed})`` of tuned points flown (their ``best.toml``'s ``[seeds]``).
    """
    sources = [(f"tune spec {example_tune_spec(v).name} (auvtrack tune --example {v})", example_tune_spec(v).seeds())
               for v in sorted(_TUNE_SPECS)] + list(tuned_seeds)
    for what, seeds in sources:
        check_disjoint({"test": seed, **{k: v for k, v in seeds.items() if k != "test"}},
                       f"benchmark seed {seed} against {what}")


def suite_specs(scenarios, controllers, runs, seed=DEFAULT_SEED, duration=None, factors=None):
    """The campaign spec of each scenario's paired draws: ``{scenario: CampaignSpec}``."""
    specs = {}
    check_disjoint({"test": seed}, "benchmark", scenarios)
    for scenario in scenarios:
        data = {"name": f"benchmark-{scenario}", "runs": runs * len(controllers), "seed": scenario_seed(seed, scenario),
                "scenarios": [scenario], "controllers": list(controllers),
                "allocation": ALLOCATION.get(scenario, "naive"),
                "factors": BENCHMARK_FACTORS if factors is None else factors}
        if duration is not None:
            data["duration"] = duration
        specs[scenario] = parse_campaign_spec(data)
    return specs


def _tuned_files(folder):
    folder = Path(folder)
    own = [folder / "best.toml"] if (folder / "best.toml").exists() else []
    files = sorted(own) + sorted(folder.glob("*/best.toml"))
    if not files:
        raise ValueError(f"--tuned {folder}: no best.toml there or in its sub-folders (auvtrack tune ... --out "
                         f"{folder}/NAME writes one)")
    found = {}
    for path in files:
        best = read_best(path)
        if best["controller"] in found:
            raise ValueError(f"--tuned {folder}: two best.toml for {best['controller']} "
                             f"({found[best['controller']][1]} "
                             f"and {path})")
        found[best["controller"]] = (best["point"], path, best.get("seeds", {}))
    return found


def find_tuned(folder):
    """The tuned points in a folder: ``{controller: point}`` from its ``best.toml`` and its
    sub-folders' (``ValueError`` when there is none, or two for one controller).

    Parameters
    ----------
    folder : str or Path
        ``DIR`` of ``auvtrack tune --out DIR`` or of ``--out DIR/NAME`` for several.
    """
    return {c: point for c, (point, _, _) in _tuned_files(folder).items()}


def _say(text):
    print(text, file=sys.stderr, flush=True)


def benchmark(tuned=None, runs=DEFAULT_RUNS, scenarios=SUITE, controllers=None, duration=None, seed=DEFAULT_SEED,
              workers=None, cost=None, progress=True, series=True, reference=REFERENCE, only=None):
    """Fly the suite: every controller with its default gains and, for those in ``tuned``, its
    tuned gains, over ``runs`` paired draws per scenario (the test set's).

    Parameters
    ----------
    tuned : dict or str or Path, optional
        ``{controller: point}``, or a folder of ``best.toml`` files (:func:`find_tuned`), flown
        as the controller's tuned entry on every scenario. Without one, ANITSMC and APISM fly the
        point of the scenario's vehicle file's ``[controller_gains]``.
    runs : int
        Draws per scenario.
    scenarios, controllers : sequence of str, optional
        Default :data:`SUITE` and every controller of the registry (:func:`~auvtrack.controller_names`)
        with the learned policies of ``DEFAULT_ONLY``; a user's own by its name or
        ``package.module:factory``. A controller without a gain space is flown as given (its
        entry's gains ``"given"``).
    duration : float, optional
        Run length (s); None: each scenario's.
    seed : int
        The test set's seed; a tuning spec's (or a ``tuned`` study's) training or validation
        seed is refused.
    workers : int, optional
        Processes (default one per core).
    cost : Cost, optional
    progress : bool or callable
    series : bool
        Fly each entry's median draw again for its time series.
    reference : str
        The controller the leaderboard compares the others with, recorded in the settings.
    only : dict, optional
        ``{controller: scenarios}``: a controller that flies only these of ``scenarios`` (a
        policy trained for one vehicle); the others fly every one. A controller of
        ``DEFAULT_ONLY`` not named here flies its own scenarios of ``scenarios``.

    Returns
    -------
    dict
        ``rows`` (one per run: ``scenario``, ``controller``, ``gains`` "default", "tuned" or
        "given", ``draw``, the factors, :data:`METRICS`, ``cost``, ``success``), ``series``
        (``{(scenario, controller, gains): {"draw", "t", "eta", "eta_d"}}``), ``wall_s``,
        ``settings`` (with ``compile_s``, the time until every loop was ready).
    """
    default_set = controllers is None
    controllers = tuple(controller_names()) + tuple(DEFAULT_ONLY) if default_set else tuple(controllers)
    if default_set:                       # a learned policy whose task the run does not fly is left out
        controllers = tuple(c for c in controllers if c not in DEFAULT_ONLY or c in (only or {})
                            or set(DEFAULT_ONLY[c]) & set(scenarios))
    for c in controllers:
        get_controller(c)                 # an unknown name, or a bad package.module:factory, is refused here
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ValueError(f"runs: a whole number >= 1 (got {runs!r})")
    tuned_seeds = []
    if isinstance(tuned, (str, Path)):
        files = _tuned_files(tuned)
        tuned_seeds = [(f"the study of {path}", s) for _, path, s in files.values()]
        tuned = {c: point for c, (point, _, _) in files.items()}
    check_test_seed(seed, tuned_seeds)
    tuned = dict(tuned or {})
    unknown = sorted(set(tuned) - set(controllers))
    if unknown:
        raise ValueError(f"tuned gains for {unknown}, which the benchmark does not fly ({list(controllers)})")
    only = {c: tuple(s) for c, s in (only or {}).items()}
    for c in [c for c in controllers if c in DEFAULT_ONLY and c not in only]:
        flies = tuple(s for s in DEFAULT_ONLY[c] if s in scenarios)
        if not flies:
            raise ValueError(f"{c} flies only {list(DEFAULT_ONLY[c])} (the task it learned), none of "
                             f"{list(scenarios)}; add its scenario, or give it others with only")
        only[c] = flies
    for c, flies in only.items():
        if c not in controllers or not set(flies) <= set(scenarios):
            raise ValueError(f"only: {c} flies {list(flies)}, but the benchmark flies {list(controllers)} on "
                             f"{list(scenarios)}")
    cost = Cost() if cost is None else cost
    if duration is not None and not duration > cost.after_s:
        raise ValueError(f"duration {duration:g} s: the cost counts from {cost.after_s:g} s on; give a longer duration")
    say = _say if progress is True else (progress or (lambda text: None))
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    specs = suite_specs(scenarios, controllers, runs, seed, duration)
    first = specs[scenarios[0]]          # every scenario's spec has the same success band and time
    flown = [(s, c) for s in scenarios for c in controllers if s in only.get(c, scenarios)]
    points = _tuned_points(tuned, scenarios, controllers)
    entries = [(s, c, g) for s, c in flown
               for g in ((entry_gains(c), "tuned") if (s, c) in points else (entry_gains(c),))]
    started = time.perf_counter()
    rows = []
    with Pool(workers) as pool:
        loads = [(specs[s], s, c) for s, c in flown]
        for k, (s, c) in enumerate(pool.load(loads), 1):
            say(f"benchmark: loop {k}/{len(loads)} ready ({s}, {c}), {time.perf_counter() - started:.0f} s")
        compile_s = time.perf_counter() - started
        tasks = [(specs[s], s, c, points[(s, c)] if g == "tuned" else None, range(runs), cost) for s, c, g in entries]
        for k, ((s, c, g), task_rows) in enumerate(zip(entries, pool.map(tasks), strict=True), 1):
            for r in task_rows:
                r["gains"] = g
            rows += task_rows
            wall = time.perf_counter() - started
            median_cost = np.median([r['cost'] for r in task_rows])
            say(f"benchmark: {k}/{len(entries)} {s} {c} ({g}): median cost {median_cost:.4g}"
                f"  [{len(rows)} runs, {wall:.0f} s]")
        traces = {}
        if series:
            medians = [(s, c, g, _median_draw([r for r in rows if (r["scenario"], r["controller"], r["gains"]) ==
                                                (s, c, g)])) for s, c, g in entries]
            tasks = [(specs[s], s, c, points[(s, c)] if g == "tuned" else None, [d], cost, True)
                     for s, c, g, d in medians]
            for (s, c, g, d), (r,) in zip(medians, pool.map(tasks), strict=True):
                if "t" in r:
                    step = max(1, r["t"].size // 2000)
                    traces[(s, c, g)] = {"draw": d, "t": r["t"][::step], "eta": r["eta"][:, ::step],
                                         "eta_d": r["eta_d"][:, ::step]}
    wall = time.perf_counter() - started
    settings = {"runs": runs, "seed": seed, "scenarios": list(scenarios), "controllers": list(controllers),
                "duration": duration, "only": {c: list(s) for c, s in only.items()},
                "tuned": {s: {c: dict(p) for (s2, c), p in points.items() if s2 == s} for s in scenarios},
                "cost": {"after_s": cost.after_s, "thrust_variation_weight": cost.thrust_variation_weight,
                         "saturation_share": cost.saturation_share, "penalty": cost.penalty},
                "factors": BENCHMARK_FACTORS, "workers": workers, "reference": reference,
                "success": {"band_m": first.success_band, "by_s": first.success_by},
                "compile_s": compile_s, "loops": len(loads)}
    say(f"benchmark: {len(rows)} runs in {wall:.0f} s")
    return {"rows": rows, "series": traces, "wall_s": wall, "settings": settings}


def refly(settings, entries, workers=None):
    """Fly some draws of some entries of a benchmark again, as its ``settings`` flew them.

    Parameters
    ----------
    settings : dict
        :func:`benchmark`'s (``results.json``'s, or the published ``settings.json``).
    entries : sequence of (str, str, str, sequence of int)
        ``(scenario, controller, gains, draws)``: each entry (``gains`` "default", "given" or
        "tuned") and the draws to fly.
    workers : int, optional
        Processes (default one per core); the loops compiled once per structure, in parallel.

    Returns
    -------
    list of dict
        The rows, as :func:`benchmark` wrote them, entry by entry.
    """
    cost = Cost(**settings["cost"])
    scenarios = tuple(dict.fromkeys(s for s, _, _, _ in entries))
    specs = suite_specs(scenarios, settings["controllers"], settings["runs"], settings["seed"],
                        settings.get("duration"), settings.get("factors"))
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    rows = []
    with Pool(workers) as pool:
        list(pool.load([(specs[s], s, c) for s, c in dict.fromkeys((s, c) for s, c, _, _ in entries)]))
        tasks = [(specs[s], s, c, settings["tuned"][s][c] if g == "tuned" else None, list(draws), cost)
                 for s, c, g, draws in entries]
        for (_, _, g, _), task_rows in zip(entries, pool.map(tasks), strict=True):
            rows += [dict(r, gains=g) for r in task_rows]
    return rows


def _tuned_points(tuned, scenarios, controllers):
    """``{(scenario, controller): point}`` of the tuned entries: ``tuned``'s on every scenario, and
    for a controller with published gains (ANITSMC, APISM) without one the tuner's point for the
    scenario's vehicle, when its file holds one.
    """
    points = {}
    for s in scenarios:
        vehicle = load_vehicle(get_scenario(s).vehicle)
        for c in controllers:
            desc = get_controller(c)
            desc.default_point(vehicle)          # a bad point of a vehicle file is refused here, before any compile
            point = tuned[c] if c in tuned else (desc.tuned_point(vehicle) if desc.published else None)
            if point is not None:
                points[(s, c)] = point
    return points


def _median_draw(rows):
    """The draw of the lower median cost."""
    order = sorted(rows, key=lambda r: (r["cost"], r["draw"]))
    return order[(len(order) - 1) // 2]["draw"]


