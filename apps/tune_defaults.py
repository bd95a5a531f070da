"""``auvtrack tune-defaults``: choose the baselines' default gains for each vehicle with the tuner.

For each vehicle of :data:`~auvtrack.experiments.benchmark.tuning.TUNE_SPECS` and each controller
(the baselines, whose defaults these are, and the paper's two, whose tuned entry of the benchmark
they are),
``auvtrack tune`` runs the vehicle's tuning spec (``auvtrack tune --example VEHICLE``) from the
controller's stated rule, into ``OUT/VEHICLE/CONTROLLER`` (resumable, as any study). Of the
:data:`CANDIDATES` best trials by training cost, the one of lowest held-out cost is chosen (a
point only the training draws found stable is not), so the benchmark's own draws, from another
seed, are the ones that judge it. The chosen
points become the vehicle file's ``[controller_gains.CONTROLLER]`` tables: printed, and with
``write=True`` written into the shipped vehicle file between two marker lines, replacing the
block the last run wrote.
"""

import sys
from pathlib import Path

from ..blocks import CONTROLLERS, PAPER_CONTROLLERS
from ..experiments.benchmark.tuning import TUNE_SPECS, example_tune_spec, tune
from ..experiments.campaign.spec import _toml_value
from ..plant import VEHICLE_DIR

__all__ = ["tune_defaults", "controller_gains_toml", "write_controller_gains", "TRIALS", "CANDIDATES", "BEGIN", "END"]

#: Trials per study of ``auvtrack tune-defaults`` (each controller on each vehicle gets as many).
TRIALS = 80
#: The best trials of a study that are judged on the held-out draws.
CANDIDATES = 10
#: The marker lines around the block in a vehicle file.
BEGIN = "# --- [controller_gains]: written by `auvtrack tune-defaults --write`; edit by running it again ---"
END = "# --- end of [controller_gains] ---"


def controller_gains_toml(vehicle, results):
    """The ``[controller_gains.*]`` tables of ``results`` (what :func:`tune` returned, by controller).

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
        start = "the scenario's gains" if controller in PAPER_CONTROLLERS else "the rule at bandwidth 1"
        source = (f"tuned: auvtrack tune-defaults, trial {r['trial']} of {r['trials']} of auvtrack tune --example "
                  f"{vehicle} (spec {r['spec']}) from the start ({start}), the lowest held-out cost of the "
                  f"{r['candidates']} best by training cost: held-out cost {r['holdout_cost']:.4g} against "
                  f"{r['start_holdout_cost']:.4g} at the start")
        lines += ["", f"[controller_gains.{controller}]"]
        lines += [f"{name} = {_toml_value(round(value, 6))}" for name, value in r["point"].items()]
        lines.append(f"source = {_toml_value(source)}")
    return "\n".join([*lines, END]) + "\n"


def write_controller_gains(path, block):
    """Put ``block`` (from :func:`controller_gains_toml`) into the vehicle file at ``path``.

    The block between the marker lines is replaced; a file without one gets it at its end.

    Raises
    ------
    ValueError
        A file with one marker line and not the other (edited by hand): naming the file.
    """
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    has_begin, has_end = BEGIN in text, END in text
    if has_begin != has_end:
        raise ValueError(f"{path}: has one of the [controller_gains] marker lines and not the other; restore "
                         f"both or delete the block")
    if has_begin:
        head, rest = text.split(BEGIN, 1)
        tail = rest.split(END, 1)[1].lstrip("\n")
        text = head + block + tail
    else:
        text = text.rstrip("\n") + "\n\n" + block
    path.write_text(text, encoding="utf-8")


def tune_defaults(out, trials=TRIALS, vehicles=None, controllers=None, workers=None, write=False):
    """Tune every controller on every vehicle's spec (module docstring); return ``{vehicle: block}``.

    Parameters
    ----------
    out : str or Path
        The folder of the studies, ``OUT/VEHICLE/CONTROLLER``.
    trials : int
        Trials per study.
    vehicles, controllers : sequence of str, optional
        Default every vehicle of ``TUNE_SPECS`` and every controller of ``CONTROLLERS``.
    workers : int, optional
        Processes flying the draws (default one per core).
    write : bool
        Write the blocks into the shipped vehicle files.
    """
    vehicles = sorted(TUNE_SPECS) if vehicles is None else list(vehicles)
    controllers = list(CONTROLLERS) if controllers is None else list(controllers)
    for c in controllers:
        if c not in CONTROLLERS:
            raise ValueError(f"--controller {c}: unknown; choose among {list(CONTROLLERS)}")
    if write and sorted(controllers) != sorted(CONTROLLERS):
        raise ValueError("--write replaces the vehicle file's whole [controller_gains] block: tune every controller "
                         "(leave out --controller)")
    blocks = {}
    for vehicle in vehicles:
        spec = example_tune_spec(vehicle)
        results = {c: tune(spec, c, trials, Path(out) / vehicle / c, workers=workers, candidates=CANDIDATES)
                   for c in controllers}
        blocks[vehicle] = controller_gains_toml(vehicle, results)
        print(f"# {VEHICLE_DIR / f'{vehicle}.toml'}\n{blocks[vehicle]}", flush=True)
        if write:
            write_controller_gains(VEHICLE_DIR / f"{vehicle}.toml", blocks[vehicle])
            print(f"wrote the [controller_gains] of {vehicle}", file=sys.stderr, flush=True)
    return blocks
