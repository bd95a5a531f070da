"""Tuning a controller's gains on a campaign of training draws with Optuna, alike for every
controller: the same budget per dimension, the same draws, the same cost, the same stopping rule.

A spec (:mod:`.tune_spec`) names the training scenarios, the three sets of draws (training,
validation, test: :mod:`.draws`), their factors, the :class:`Cost` and the budget.

Trial ``k`` flies every training draw of every scenario at a point the TPE sampler proposes in
the controller's gain space (its descriptor's, :func:`~auvtrack.get_controller`); its value is
the mean cost over them. The first trial of a new study is the space's start. A trial that
lowers the best training cost is judged on the validation draws; the lowest validation cost so
far is the study's best-so-far curve, which decides when it has converged
(:mod:`.convergence`) and which point it chooses. The test draws (the benchmark's) are never
flown here. The study lives in ``DIR/study.db`` (Optuna's RDB storage): running again with the
same spec continues it (another spec is refused: ``auvtrack.experiments.benchmark.study``).
``DIR/best.toml`` holds the chosen point, its gains, its validation cost against the start's
and against the point it replaces, and the study's convergence;
``auvtrack.experiments.benchmark.load_best`` reads it back.
"""

import math
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from ...blocks import get_controller
from ...plant import load_vehicle
from ..campaign.spec import _toml_value
from ..folders import OutputFolder, write_atomic
from ..scenarios import get_scenario
from .convergence import best_so_far, converged, first_budget, record
from .flights import Pool, split
from .study import STUDY_FOLDER, open_study, spec_digest
from .tune_spec import (
    EXAMPLE_FACTORS,
    TUNE_SPECS,
    TuneSpec,
    example_tune_spec,
    load_tune_spec,
    parse_tune_spec,
)

__all__ = ["TuneSpec", "parse_tune_spec", "load_tune_spec", "tune", "example_tune_spec", "TUNE_SPECS", "open_study",
           "spec_digest", "EXAMPLE_FACTORS", "at_bounds", "TuneWarning"]


class TuneWarning(UserWarning):
    """The tuner's answer is worse, on the validation draws, than the point it replaces."""


def _check_controller(controller):
    if not get_controller(controller).gain_space:
        raise ValueError(f"controller {controller}: has no gain space to tune; register it as an auvtrack Controller "
                         f"with a gain_space and point_gains")


def evaluate(spec, controller, point, seed, draws, pool):
    """Rows of every scenario's draws ``0..draws-1`` (seed ``seed``) at ``point``, flown on ``pool``."""
    tasks = []
    for scenario in spec.scenarios:
        campaign = spec.campaign((controller,), seed, draws, scenario)
        tasks += [(campaign, scenario, controller, point, chunk, spec.cost)
                  for chunk in split(range(draws), pool.workers)]
    return [row for rows in pool.map(tasks) for row in rows]


def _mean_cost(rows):
    return float(np.mean([r["cost"] for r in rows]))


def _say(text):
    print(text, file=sys.stderr, flush=True)


def _as_spec(spec):
    if isinstance(spec, TuneSpec):
        return spec
    if isinstance(spec, dict):
        return parse_tune_spec(spec)
    if isinstance(spec, Path) or (isinstance(spec, str) and spec.endswith(".toml")):
        return load_tune_spec(spec)
    return parse_tune_spec(spec)


def at_bounds(controller, point, share=0.02):
    """The parameters of ``point`` at a bound of the controller's space: ``["bandwidth=high", ...]``.

    A parameter lies at a bound when it is within ``share`` of the space's width from it (on the
    log scale for a log parameter).

    Parameters
    ----------
    controller : str
    point : dict
    share : float, optional
    """
    out = []
    for p in get_controller(controller).gain_space:
        v = point.get(p.name, p.start)
        f = math.log if p.log else float
        width = f(p.high) - f(p.low)
        if f(v) - f(p.low) <= share * width:
            out.append(f"{p.name}=low")
        elif f(p.high) - f(v) <= share * width:
            out.append(f"{p.name}=high")
    return out


def tune(spec, controller, trials=None, out=None, workers=None, progress=True, candidates=1, replaces=None):
    """Tune a controller's gains on the spec's training draws (module docstring).

    Parameters
    ----------
    spec : TuneSpec, dict, TOML text or path to a .toml file
    controller : str
        A name of the registry (:func:`~auvtrack.get_controller`), with a gain space.
    trials : int, optional
        A fixed budget (the study's trials in all; a study in ``out`` that has some continues).
        None: the spec's, ``trials_per_dimension`` per parameter of the space, grown while
        unconverged (``auvtrack.experiments.benchmark.convergence``).
    out : str or Path
        The folder of ``study.db`` and ``best.toml``: new, empty or written by auvtrack
        (:class:`~auvtrack.experiments.folders.OutputFolder`).
    workers : int, optional
        Processes flying the draws (default one per core; 1: this process).
    progress : bool or callable
        Lines of progress (trial, its cost, the best cost, trials/min): to standard error, to
        ``progress(text)``, or none.
    candidates : int
        Besides every trial that lowered the best training cost, this many of the best trials
        by training cost (distinct points) are judged on the validation draws; the lowest
        validation cost is chosen.
    replaces : dict, optional
        The point the answer replaces, judged on the same validation draws; None: the vehicle
        file's point for the controller (what ``tune-defaults --write`` replaces, a baseline's
        ``gains=None``), else the start. A worse answer warns (:class:`TuneWarning`).

    Returns
    -------
    dict
        What ``best.toml`` holds: ``controller``, ``point``, ``cost`` (training), ``trial`` (its
        number in the study), ``candidates``, ``trials``, ``validation_cost``,
        ``start_validation_cost`` (the start of the study: a baseline's rule, the paper's
        controllers' scenario gains), ``replaced_validation_cost`` and ``replaces`` (which point:
        "the vehicle file's" or "the start"), ``worse`` (the answer's validation cost is above
        the replaced point's), ``seeds`` (``{set: seed}``), ``gains_for`` (the scenario whose
        model and gains ``[gains]`` is made for: the spec's first), ``gains``, ``at_bounds``
        (:func:`at_bounds`), ``convergence`` (the first budget and the last, the trial of the
        point, whether the stopping rule was met, the best-so-far curve), ``spec_digest``.

    Raises
    ------
    ValueError
        For a malformed spec or argument, or a folder or study it cannot continue
        (``open_study``); before anything flies.
    """
    spec = _as_spec(spec)
    _check_controller(controller)
    desc = get_controller(controller)
    if trials is not None and (isinstance(trials, bool) or not isinstance(trials, int) or trials < 1):
        raise ValueError(f"trials: a whole number >= 1 (got {trials!r})")
    if isinstance(candidates, bool) or not isinstance(candidates, int) or candidates < 1:
        raise ValueError(f"candidates: a whole number >= 1 (got {candidates!r})")
    if out is None:
        raise ValueError("out: the study's folder")
    sc = get_scenario(spec.scenarios[0])
    nominal = load_vehicle(sc.vehicle).scaled(sc.model_factor)
    file_point = desc.tuned_point(nominal)
    replaced = desc.check_point(replaces if replaces is not None else (file_point or desc.start_point()))
    replaces_what = ("the given point" if replaces is not None else
                     "the vehicle file's point" if file_point is not None else "the start")
    say = _say if progress is True else (progress or (lambda text: None))
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    folder = OutputFolder(out, "tune", what=STUDY_FOLDER)
    study, done = open_study(spec, controller, folder)
    out = folder.root
    space = desc.gain_space
    first = first_budget(spec, len(space)) if trials is None else trials
    cap = max(first, int(first * spec.max_budget_factor)) if trials is None else trials
    if done:
        say(f"tune {controller}: resuming the study in {out / 'study.db'} at trial {done}")
    started = time.perf_counter()
    with Pool(workers) as pool:
        for scenario in spec.scenarios:
            campaign = spec.campaign((controller,), spec.seed, spec.draws, scenario)
            list(pool.load([(campaign, scenario, controller)]))

        def validate(point):
            return _mean_cost(evaluate(spec, controller, point, spec.validation_seed, spec.validation_draws, pool))

        def objective(trial):
            point = {p.name: trial.suggest_float(p.name, p.low, p.high, log=p.log) for p in space}
            rows = evaluate(spec, controller, point, spec.seed, spec.draws, pool)
            value = _mean_cost(rows)
            trial.set_user_attr("success_rate", float(np.mean([r["success"] for r in rows])))
            best = min((t.value for t in _complete(study)), default=math.inf)
            if value < best:                     # a new best by training cost: judged on the validation draws
                trial.set_user_attr("validation_cost", validate(point))
            return value

        def report(study, trial):
            rate = (trial.number + 1 - done) / max((time.perf_counter() - started) / 60, 1e-9)
            held = trial.user_attrs.get("validation_cost")
            say(f"tune {controller}: trial {trial.number + 1}/{budget}  cost {trial.value:.4g}"
                + (f"  validation {held:.4g}" if held is not None else "")
                + f"  best {study.best_value:.4g}  {rate:.1f} trials/min")

        budget = first
        while True:
            curve = _curve(study)
            if converged(curve, spec.patience, spec.min_improvement):
                break
            if len(curve) >= budget:
                if budget >= cap:
                    break
                budget = min(cap, budget + spec.patience)
                say(f"tune {controller}: not converged after {len(curve)} trials; the budget grows to {budget}")
                continue
            study.optimize(objective, n_trials=1, callbacks=[report])
        judged = {t.number: (t.user_attrs["validation_cost"], t) for t in _complete(study)
                  if "validation_cost" in t.user_attrs}
        for t in _best_trials(study, candidates):
            if t.number not in judged:
                judged[t.number] = (validate(desc.check_point(t.params)), t)
        (validation_cost, number), chosen = min((((v, n), t) for n, (v, t) in judged.items()), key=lambda j: j[0])
        best = desc.check_point(chosen.params)
        points = {tuple(sorted(desc.check_point(t.params).items())): v for v, t in judged.values()}
        start_cost = points.get(tuple(sorted(desc.start_point().items())))
        start_cost = validate(desc.start_point()) if start_cost is None else start_cost
        replaced_cost = points.get(tuple(sorted(replaced.items())))
        replaced_cost = validate(replaced) if replaced_cost is None else replaced_cost
    curve = _curve(study)
    result = {"controller": controller, "spec": spec.name, "spec_digest": spec_digest(spec),
              "trials": len(study.trials), "cost": float(chosen.value), "trial": number,
              "candidates": candidates, "validation_cost": float(validation_cost),
              "start_validation_cost": float(start_cost), "replaced_validation_cost": float(replaced_cost),
              "replaces": replaces_what, "worse": bool(validation_cost > replaced_cost),
              "seeds": spec.seeds(), "validation": spec.draws_text("validation"), "point": best,
              "gains_for": spec.scenarios[0], "at_bounds": at_bounds(controller, best),
              "convergence": record(curve, budget, first, number, spec),
              "gains": desc.gains_table(desc.gains_at(best, nominal, sc.gains))}
    _write_best(folder / "best.toml", result)
    conv = result["convergence"]
    say(f"tune {controller}: trial {number + 1} of {conv['trials']} (budget {conv['first_budget']}"
        + (f", grown to {conv['budget']}" if conv["grew"] else "") + ", "
        + ("converged" if conv["converged"] else "NOT converged") + f"): training cost {result['cost']:.4g}; "
        f"validation cost {validation_cost:.4g} (start {start_cost:.4g}, {replaces_what} {replaced_cost:.4g}); "
        f"wrote {out / 'best.toml'}")
    if result["worse"]:
        warnings.warn(f"tune {controller}: the chosen point's validation cost {validation_cost:.4g} is "
                      f"{validation_cost / replaced_cost:.3g} times that of {replaces_what} ({replaced_cost:.4g}) on "
                      f"the same draws: this study found nothing better; keep {replaces_what}, or tune longer "
                      "(more --trials)", TuneWarning, stacklevel=2)
    return result


def _complete(study):
    import optuna

    return [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]


def _curve(study):
    """The best-so-far validation cost after each complete trial, in trial order."""
    return best_so_far([t.user_attrs.get("validation_cost") for t in sorted(_complete(study), key=lambda t: t.number)])


def _best_trials(study, n):
    """The ``n`` complete trials of lowest cost, one per point, best first."""
    done = sorted(_complete(study), key=lambda t: (t.value, t.number))
    picked, seen = [], set()
    for t in done:
        key = tuple(sorted(t.params.items()))
        if key not in seen:
            seen.add(key)
            picked.append(t)
    return picked[:n]


_BEST_KEYS = ("controller", "spec", "spec_digest", "trials", "trial", "candidates", "cost", "validation_cost",
              "start_validation_cost", "replaced_validation_cost", "replaces", "worse", "validation", "gains_for",
              "at_bounds")


def _write_best(path, result):
    lines = ["# auvtrack tune: the chosen point of the study and its gains; auvtrack benchmark --tuned, "
             "or run(..., gains=load_best(THIS))",
             f"# gains_for: [gains] are the point's gains on the model and gains of scenario {result['gains_for']!r} "
             "(the spec's first); [point] is what another scenario's gains are made from"]
    lines += [f"{key} = {_toml_value(result[key])}" for key in _BEST_KEYS]
    for table in ("seeds", "point", "gains", "convergence"):
        lines += ["", f"[{table}]"] + [f"{k} = {_toml_value(v)}" for k, v in result[table].items()]
    write_atomic(path, "\n".join(lines) + "\n")


def validation_summary(result):
    """One line: the validation cost of the chosen gains against the point they replace."""
    r = result
    ratio = r["validation_cost"] / r["replaced_validation_cost"] if r["replaced_validation_cost"] else math.nan
    return (f"{r['controller']}: validation cost {r['validation_cost']:.4g} ({ratio:.2f} x {r['replaces']}'s"
            + (", WORSE: keep it" if r["worse"] else "") + ")")
