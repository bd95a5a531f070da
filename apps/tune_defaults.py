"""``auvtrack tune-defaults``: choose the baselines' default gains for each vehicle with the tuner.

For each vehicle of :data:`~auvtrack.experiments.benchmark.tuning.TUNE_SPECS` and each controller
(the baselines, whose defaults these are, and the paper's two, whose tuned entry of the benchmark
they are), ``auvtrack tune`` runs the vehicle's tuning spec (``auvtrack tune --example VEHICLE``)
from the controller's stated rule, into ``OUT/VEHICLE/CONTROLLER`` (resumable, as any study),
with the spec's budget (trials per dimension of the space) and stopping rule. The validation
draws choose the point (among every new best by training cost and the :data:`CANDIDATES` best);
the benchmark's test draws, of a third seed, judge it. The chosen points become the vehicle
file's ``[controller_gains.CONTROLLER]`` tables: printed, and with ``write=True`` written into
the shipped vehicle file between two marker lines, replacing the block the last run wrote, and
the studies' record (:data:`RECORD`: each point, its costs, its bounds and its convergence) beside
the benchmark. A point whose validation cost is above that of the point it replaces is not
written: the old point stays, and its source says why.
"""

import json
import os
import sys
from pathlib import Path

from ..blocks import get_controller
from ..blocks.control.registry import SHIPPED
from ..experiments.benchmark.flights import Pool
from ..experiments.benchmark.tuning import TUNE_SPECS, example_tune_spec, tune
from ..experiments.benchmark.tuning_record import RECORD, load_record
from ..experiments.campaign.spec import _toml_value
from ..experiments.folders import OutputFolder, write_atomic
from ..experiments.scenarios import get_scenario
from ..plant import VEHICLE_DIR, load_vehicle

__all__ = ["tune_defaults", "controller_gains_toml", "write_controller_gains", "TRIALS", "CANDIDATES", "BEGIN", "END",
           "RECORD", "WIDENED"]

#: Trials per study of ``auvtrack tune-defaults``: None, each spec's budget (trials per dimension).
TRIALS = None
#: The best trials by training cost that are judged on the validation draws besides every new best.
CANDIDATES = 3
#: The marker lines around the block in a vehicle file.
BEGIN = "# --- [controller_gains]: written by `auvtrack tune-defaults --write`; edit by running it again ---"
END = "# --- end of [controller_gains] ---"
#: Bounds of the gain spaces widened where the earlier studies' points sat on them, by controller
#: (recorded in each table's source).
WIDENED = {
    "anitsmc": "K1_scale's top 3 -> 10, K2_scale's 0.1 .. 10 -> 0.01 .. 30 (still capped at K1^2/4), K3_scale's "
               "bottom 0.2 -> 0.02, sigma_scale's 0.1 -> 0.02, chi_scale's 0.05 -> 0.005",
    "pid": "bandwidth's top 3 -> 8 rad/s, Ki_scale's 5 -> 20",
    "computed_torque": "bandwidth's top 3 -> 8 rad/s, Ki_scale's 5 -> 20",
    "backstepping": "bandwidth's top 3 -> 8 rad/s, Kp_scale's and Kd_scale's 10 -> 30",
    "smc": "bandwidth's top 3 -> 8 rad/s, K_scale's 10 -> 30, phi_scale's bottom 0.1 -> 0.02",
    "super_twisting": "bandwidth's top 3 -> 8 rad/s, perturbation's bottom 0.02 -> 0.002",
}
WIDENED["apism"] = WIDENED["anitsmc"]


def _source(vehicle, r):
    """A table's ``source``: how the point was chosen, and which set of draws each number is of."""
    c = r["convergence"]
    start = "the scenario's gains" if get_controller(r["controller"]).published else "the rule at bandwidth 1"
    budget = f"budget {c['first_budget']}" + (f" grown to {c['budget']}" if c["grew"] else "")
    state = "converged" if c["converged"] else "not converged"
    text = (f"tuned: auvtrack tune-defaults, spec {r['spec']} (auvtrack tune --example {vehicle}), from the start "
            f"({start}); trial {r['trial'] + 1} of {c['trials']} ({budget}, {state}: {c['rule']}); chosen by "
            f"validation cost {r['validation_cost']:.4g} on the validation draws ({r['validation']}; they chose it, "
            f"so it is biased low) against {r['start_validation_cost']:.4g} at the start; trained on seed "
            f"{r['seeds']['training']}; its unbiased cost is the benchmark's, on the test draws (seed "
            f"{r['seeds']['test']})")
    if r["controller"] in WIDENED:
        text += f"; the space widened ({WIDENED[r['controller']]})"
    return text


def controller_gains_toml(vehicle, results):
    """The ``[controller_gains.*]`` tables of ``results`` (what :func:`tune` returned, by controller).

    A result marked ``kept`` (its point worse than the one it replaces) writes the replaced
    point, with its old source and why it stays.

    Parameters
    ----------
    vehicle : str
        The vehicle the results were tuned for (a key of ``TUNE_SPECS``).
    results : dict
        ``{controller: tune(...) result}``.

    Returns
    -------
    str
        The TOML block, marker lines included.
    """
    lines = [BEGIN]
    for controller, r in results.items():
        point, source = (r["kept"]["point"], r["kept"]["source"]) if r.get("kept") else (r["point"],
                                                                                           _source(vehicle, r))
        lines += ["", f"[controller_gains.{controller}]"]
        lines += [f"{name} = {_toml_value(round(value, 6))}" for name, value in point.items()]
        lines.append(f"source = {_toml_value(source)}")
    return "\n".join([*lines, END]) + "\n"


def write_controller_gains(path, block):
    """Put ``block`` (from :func:`controller_gains_toml`) into the vehicle file at ``path``.

    The block between the marker lines is replaced; a file without one gets it at its end. The
    new file is read back as a vehicle before it replaces the old one, atomically.

    Raises
    ------
    ValueError
        Naming the file: for one marker line without the other, or in the wrong order, a
        ``[controller_gains`` table outside the markers (edited by hand), or a result that would
        not load.
    """
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    has_begin, has_end = BEGIN in text, END in text
    if has_begin != has_end or (has_begin and text.index(BEGIN) > text.index(END)):
        raise ValueError(f"{path}: its [controller_gains] marker lines are not one BEGIN before one END; restore "
                         f"them or delete the block")
    head, tail = (text.split(BEGIN, 1)[0], text.split(END, 1)[1].lstrip("\n")) if has_begin else (text, "")
    if "[controller_gains" in head + tail:
        raise ValueError(f"{path}: holds a [controller_gains] table outside the block that auvtrack tune-defaults "
                         f"writes; move it between the marker lines or delete it")
    text = head + block + tail if has_begin else text.rstrip("\n") + "\n\n" + block
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    try:
        load_vehicle(tmp)
    except ValueError as exc:
        tmp.unlink()
        raise ValueError(f"{path}: the new [controller_gains] would not load, nothing written: {exc}") from None
    os.replace(tmp, path)


def _keep_if_worse(vehicle, r):
    """Mark ``r`` kept (``r["kept"]``: the replaced point and its source) when it is worse than the
    vehicle file's point it replaces, on the same validation draws.
    """
    v = load_vehicle(vehicle)
    old = get_controller(r["controller"]).tuned_point(v)
    if old is None or not r["worse"]:
        return r
    why = (f"tuned: kept by auvtrack tune-defaults: a re-tune (spec {r['spec']}, {r['convergence']['trials']} "
           f"trials) chose a point of validation cost {r['validation_cost']:.4g}, above this point's "
           f"{r['replaced_validation_cost']:.4g} on the same draws ({r['validation']}), so this point stays")
    earlier = v.sources.get(f"controller_gains.{r['controller']}", "").split(" | earlier: ")[-1]
    return dict(r, kept={"point": old, "source": f"{why} | earlier: {earlier}"})


def _record_entry(r):
    keys = ("controller", "spec", "point", "trial", "cost", "validation_cost", "start_validation_cost",
            "replaced_validation_cost", "replaces", "worse", "seeds", "validation", "at_bounds", "convergence")
    entry = {k: r[k] for k in keys}
    entry["kept"] = r.get("kept") is not None
    if entry["kept"]:
        entry["point"] = r["kept"]["point"]
    return entry


def tune_defaults(out, trials=TRIALS, vehicles=None, controllers=None, workers=None, write=False):
    """Tune every controller on every vehicle's spec (module docstring); return ``{vehicle: block}``.

    Parameters
    ----------
    out : str or Path
        The folder of the studies, ``OUT/VEHICLE/CONTROLLER``: each new, empty or written by
        auvtrack (:class:`~auvtrack.experiments.folders.OutputFolder`), checked before the first
        trial. ``OUT/tuning.json`` records every study (as :data:`RECORD`).
    trials : int, optional
        Trials per study; None: each spec's budget, grown while unconverged.
    vehicles, controllers : sequence of str, optional
        Default every vehicle of ``TUNE_SPECS`` and every shipped controller (``SHIPPED``).
    workers : int, optional
        Processes flying the draws (default one per core).
    write : bool
        Write the blocks into the shipped vehicle files, and the record into :data:`RECORD`.
    """
    vehicles = sorted(TUNE_SPECS) if vehicles is None else list(vehicles)
    controllers = list(SHIPPED) if controllers is None else list(controllers)
    for c in controllers:
        get_controller(c)                # an unknown one is refused (naming the known ones) before a trial
    if write and sorted(controllers) != sorted(SHIPPED):
        raise ValueError("--write replaces the vehicle file's whole [controller_gains] block: tune every controller "
                         "(leave out --controller)")
    studies = {}                     # every folder claimed now, not after the vehicles before it
    folder = OutputFolder(out, "tune-defaults")
    for vehicle in vehicles:
        inner = OutputFolder(folder / vehicle, "tune-defaults")
        studies.update({(vehicle, c): OutputFolder(inner / c, "tune")
                        for c in controllers})
    specs = {vehicle: example_tune_spec(vehicle) for vehicle in vehicles}
    with Pool(workers or os.cpu_count() or 1) as pool:      # every study's loops compiled at once, in parallel
        list(pool.load([(spec.campaign((c,), spec.seed, spec.draws, s), s, c) for spec in specs.values()
                        for s in spec.scenarios for c in controllers]))
    blocks, records = {}, {}
    for vehicle in vehicles:
        spec = specs[vehicle]
        flown = {load_vehicle(get_scenario(s).vehicle).name for s in spec.scenarios}
        if flown != {load_vehicle(vehicle).name}:             # a spec that tunes on another vehicle
            raise ValueError(f"tuning spec of {vehicle} flies {sorted(flown)}: fix TUNE_SPECS")
        results = {c: _keep_if_worse(vehicle, tune(spec, c, trials, studies[vehicle, c].root, workers=workers,
                                                   candidates=CANDIDATES))
                   for c in controllers}
        records[vehicle] = {c: _record_entry(r) for c, r in results.items()}
        write_atomic(folder / "tuning.json", json.dumps(records, indent=1) + "\n")
        blocks[vehicle] = controller_gains_toml(vehicle, results)
        print(f"# {VEHICLE_DIR / f'{vehicle}.toml'}\n{blocks[vehicle]}", flush=True)
        if write:
            write_controller_gains(VEHICLE_DIR / f"{vehicle}.toml", blocks[vehicle])
            print(f"wrote the [controller_gains] of {vehicle}", file=sys.stderr, flush=True)
    if write:
        published = load_record(RECORD)
        published.update(records)
        RECORD.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(RECORD, json.dumps(published, indent=1) + "\n")
        print(f"wrote {RECORD}", file=sys.stderr, flush=True)
    return blocks
