"""The ``auvtrack`` command line. Each subcommand is a thin wrapper over the library.

The command line imports the library's layers only in the command (or the argument check)
that needs them, so that ``auvtrack --help`` and every subcommand's ``--help`` answer at once,
without importing python-control, SciPy, numba or pymavlink. The names it offers as choices
(scenarios, controllers, ...) are therefore listed here; ``tests/test_cli.py`` checks them
against the library's own tables.
"""

import argparse
import math
import os
import re
import signal
import sys
import threading
from pathlib import Path

__all__ = ["main", "build_parser"]

#: The modes of a vehicle endpoint and of the link (hil.endpoint, links.link).
MODES = ("lockstep", "realtime")
#: The paper's scenarios (experiments.SCENARIOS).
SCENARIOS = ("helix", "line")
#: The link's protocols (experiments.runs.LINK_PROTOCOLS) and the ArduSub profile's commands
#: (links.ardusub.COMMANDS).
LINK_PROTOCOLS = ("auvtrack", "ardusub")
LINK_COMMANDS = ("wrench", "thrusters")
#: The shipped controllers (blocks.control.registry.SHIPPED); a user's own is a
#: package.module:factory or an entry point's name, resolved by the registry.
CONTROLLERS = ("anitsmc", "apism", "backstepping", "computed_torque", "pid", "smc", "super_twisting")
#: The controller benchmark's scenarios (experiments.benchmark.SUITE) and its paired draws per
#: scenario (experiments.benchmark.DEFAULT_RUNS).
BENCHMARK_SUITE = ("line", "helix", "line_current", "line_fault", "helix_bluerov2", "station_bluerov2_current")
BENCHMARK_RUNS = 50
#: The vehicles with a tuning spec for their default gains (experiments.benchmark.TUNE_SPECS).
TUNE_VEHICLES = ("bluerov2_heavy", "odin")
#: Trials per study of tune-defaults (apps.tune_defaults.TRIALS).
TUNE_DEFAULTS_TRIALS = None
#: How a campaign runs its cases (experiments.campaign.EXECUTORS).
EXECUTORS = ("dask", "processes", "inprocess")
#: The vehicle endpoint's disturbances (plant.disturbances.DISTURBANCES).
DISTURBANCES = ("none", "paper", "tenth")
#: The ArduSub frames of serve --protocol ardupilot-json (plant.ardupilot.FRAMES).
FRAMES = ("vectored_6dof",)
#: The groups of kernels ``auvtrack warm`` compiles (apps.warm.WARM_GROUPS).
WARM_GROUPS = ("loop", "plant", "allocation", "endpoint", "navigation")
#: The NED origin of the vehicle endpoint's global position (hil.flat_earth.DEFAULT_ORIGIN):
#: latitude, longitude (deg), altitude (m), Honolulu Harbor.
DEFAULT_ORIGIN = (21.3069, -157.8670, 0.0)
#: The shipped vehicles (plant.vehicle.vehicle_names), read from the vehicle folder itself.
SHIPPED_VEHICLES = tuple(sorted(p.stem for p in (Path(__file__).resolve().parents[1] / "plant" / "vehicles")
                                .glob("*.toml")))
_VEHICLE_HELP = f"a shipped vehicle ({', '.join(SHIPPED_VEHICLES)}) or the path of a vehicle file (.toml)"

DESCRIPTION = """\
AUV trajectory-tracking control as python-control block diagrams: the ANITSMC and APISM
controllers, thruster allocation, 6-DOF vehicle models and MAVLink software-in-the-loop.
Each command is a thin wrapper over the Python library; "auvtrack COMMAND --help" describes
one. Results go to a folder (--out, default results/), and every command says what it wrote."""

DESCRIPTIONS = {
    "simulate": """\
The open-loop response of a vehicle to a constant commanded wrench, through the thrust
allocator, the thrusters and the sampled plant, with no disturbance. Writes open_loop.csv
(time, eta, nu), open_loop.png and open_loop.json (the final state) into --out.""",
    "reproduce": """\
The seed paper's Section 5: the straight line and the helix, each with ANITSMC and APISM;
unless --paper-only also the sensitivity runs (a 1 kHz and a continuous-time loop, the
reaching-phase and adaptation options, a thin boundary layer) and the runs beyond the paper
(a cross current, a thruster failing, the BlueROV2 Heavy). Writes figures (PNG), each run's
time series (runs/*.npz), metrics.json and claims.md (which of the paper's claims hold)
into --out. The first run in a fresh environment also compiles numba's kernels into its
cache, which takes minutes of CPU; later runs load them.""",
    "bench": """\
Times the simulation paths side by side on the paper's line (the python-control diagram,
the fused Python loop, the compiled loop, solve_ivp, SITL over loopback UDP, campaign rows,
every controller's compiled loop and a tuning trial) and prints medians, ratios and targets.
A benchmark, not a test: run it on an idle machine.""",
    "campaign": """\
A Monte Carlo campaign: many seeded runs of a scenario with factors drawn from
distributions (the TOML spec; --example prints one), on Dask workers. Writes each run's
row (Parquet), summary.md and figures into --out; the same spec and folder again resumes
a campaign that was stopped.""",
    "tune": """\
Tunes one controller's gains with Optuna's seeded TPE sampler: each trial flies the spec's
training draws (--example prints a spec) and scores the cost the spec states; the study
lives in OUT/study.db (the same --out again continues it to --trials), the best gains in
OUT/best.toml, judged on held-out draws against the defaults.""",
    "tune-defaults": """\
Chooses the tuner's gains per vehicle: for each vehicle with a tuning spec (auvtrack tune
--example VEHICLE prints it) and each controller, runs auvtrack tune from the controller's
start into OUT/VEHICLE/CONTROLLER, and prints the chosen points as the vehicle file's
[controller_gains] tables (--write puts them into the shipped vehicle files). They are the
baselines' default gains, and the benchmark's tuned entries of ANITSMC and APISM.""",
    "benchmark": """\
Flies every controller, with its default gains and (--tuned) the gains of auvtrack tune, on
the benchmark's suite of scenarios over paired draws (the same model error, water and start
for every controller in a draw). Writes leaderboard.md (ranked by median cost, with Wilson
and bootstrap 95% intervals), results.json, results.csv and figures into --out.""",
    "serve": """\
A simulated vehicle endpoint speaking MAVLink 2 over UDP, until Ctrl-C: the vehicle that
"auvtrack sitl" or a ground station (QGroundControl, MAVProxy, MAVSDK) flies. In lockstep
the vehicle advances one physics step per actuator command; in realtime it runs on the wall
clock and zeroes its thrust when commands stop. Prints "listening on HOST:PORT" first and a
JSON summary when stopped.""",
    "sitl": """\
A scenario's controller in this process, the vehicle behind MAVLink: against a running
endpoint (--address), or one started for the run. Writes the run's record (metrics, link
and endpoint counters) into --out.""",
    "track": """\
Draws a mission's track from a ground station's telemetry log (MAVProxy's, QGroundControl's or
pymavlink's .tlog): the reported position in plan view and depth against time, the mission's
waypoints and each MISSION_ITEM_REACHED; OUT/track.png and OUT/track.csv.""",
    "warm": """\
Compiles the kernels into numba's on-disk cache now, one group per process in parallel,
instead of at the first run of each process. Afterwards every process loads them from the
cache in a fraction of a second.""",
}


class _Parser(argparse.ArgumentParser):
    """argparse, except that a negative number or a comma-separated list of numbers is a value,
    never taken for an option: ``--eta0 -1,0,5,0,0,0`` and ``--origin -33.86,151.21`` work as
    written (argparse alone accepts only a single negative number so, and no option here is one).
    """

    def _parse_optional(self, arg_string):
        if _NEGATIVE_NUMBERS.match(arg_string):
            return None                                   # a positional string: the value of the option before it
        return super()._parse_optional(arg_string)


_NEGATIVE_NUMBERS = re.compile(r"^-(\d|\.\d|inf|nan)[^=\s]*$", re.IGNORECASE)


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Descriptions as written (plain text, paragraphs kept), and each option's default after
    its help, unless the help already names it or the option is a flag.
    """

    def _get_help_string(self, action):
        help = action.help or ""
        if ("default" in help or action.default in (None, False, argparse.SUPPRESS)
                or not (action.option_strings or action.nargs in (argparse.OPTIONAL, argparse.ZERO_OR_MORE))):
            return help
        default = action.default
        if isinstance(default, (list, tuple)):
            shown = ",".join(f"{v:g}" if isinstance(v, float) else str(v) for v in default) or "none"
        else:
            shown = "%(default)s"
        return f"{help} (default: {shown})"


# The commands import the layers they run when they run (see the module's docstring), and
# hand them this moment's sys.stdout and sys.stderr (a default argument holds the streams of
# the moment its module was imported).
def _cmd_simulate(args):
    from .open_loop import OPEN_LOOP_FILES, open_loop_demo

    open_loop_demo(args.vehicle, out=args.out, duration=args.duration)
    print(f"auvtrack simulate: wrote {', '.join(os.path.join(args.out, name) for name in OPEN_LOOP_FILES)}")
    return 0


def _cmd_reproduce(args):
    from .reproduce import reproduce

    reproduce(out=args.out, extras=not args.paper_only, noisy=args.noisy, workers=args.workers, stream=sys.stderr)
    return 0


def _cmd_bench(args):
    from .bench import bench

    envs = None
    if not args.no_envs:
        try:
            from .env_bench import env_bench as envs
        except ImportError:                   # Gymnasium (the envs extra) is not installed
            print("auvtrack bench: the environment rows need pip install 'auvtrack[envs]'; leaving them out")
    bench(duration=args.duration, repeats=args.repeats, continuous_duration=args.continuous_duration,
          json_path=args.json, profile=args.profile, sitl=not args.no_sitl,
          campaign_runs=args.campaign_runs, controllers=not args.no_controllers, envs=envs,
          stream=sys.stdout)
    if args.json:
        print(f"auvtrack bench: wrote {args.json}")
    return 0


def _whole(lo, hi):
    """An argparse type: a whole number in ``[lo, hi]``."""
    def convert(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number in {lo}..{hi} (got {text})") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be a whole number in {lo}..{hi} (got {text})")
        return value
    return convert


def _number(lo, hi, unit="", closed=False):
    """An argparse type: a finite number in ``(lo, hi]``, or ``[lo, hi]`` if ``closed``."""
    def convert(text):
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and (lo <= value if closed else lo < value) and value <= hi):
            raise argparse.ArgumentTypeError(f"must be a finite number {'>=' if closed else '>'} {lo:g} and "
                                             f"<= {hi:g}{unit} (got {text})")
        return value
    return convert


#: Simulated time (s): beyond 1e4 s (a million steps at 100 Hz) the time series would not fit memory.
_duration = _number(0, 1e4, " s")
#: A physics or sample step (s): below 10 us a run of seconds is billions of steps.
_step = _number(1e-5, 1.0, " s", closed=True)


def _floats6(text):
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) != 6 or not all(map(math.isfinite, vals)):
        raise argparse.ArgumentTypeError(f"give 6 comma-separated finite numbers: x,y,z,phi,theta,psi (got {text})")
    return vals


def _address(text):
    from ..links import parse_address

    try:
        parse_address(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _out_address(text):
    """``udp:HOST:PORT`` (or ``udpout:``, or ``HOST:PORT``) of a listening ground station."""
    from ..links import parse_address

    body = text.split(":", 1)[1] if text.startswith(("udp:", "udpout:")) else text
    try:
        return parse_address(f"udpout:{body}")
    except ValueError:
        raise argparse.ArgumentTypeError(f"give udp:HOST:PORT with a port in 1..65535 (got {text})") from None


def _origin(text):
    from ..hil.flat_earth import parse_origin

    try:
        return parse_origin(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _vehicle(text):
    """A shipped vehicle's name, or the path of a vehicle file (checked when it is loaded)."""
    from ..plant.vehicle import vehicle_names

    if "/" in text or "\\" in text or text.endswith(".toml") or os.path.exists(text):
        return text
    names = vehicle_names()
    if text not in names:
        raise argparse.ArgumentTypeError(f"unknown vehicle {text!r}: the shipped vehicles are {', '.join(names)}; "
                                         "or give the path of a vehicle file (.toml)")
    return text


def _controller(text):
    """A controller's name: shipped, an installed entry point's, or ``package.module:factory``
    (imported and checked here, so that a bad one is an argument error).
    """
    if text in CONTROLLERS:
        return text
    from ..blocks.control.registry import get_controller

    try:
        get_controller(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


#: What every --controller option's help says of a user's own controller.
_OWN_CONTROLLER = ("or your own: package.module:factory, or the name of an auvtrack.controllers entry point")


def _cmd_campaign(args):
    # as make: a finished campaign whose report is drawn is known from its folder's record alone,
    # before anything that flies one (python-control, numba, Dask) is imported
    from ..experiments.campaign.uptodate import finished

    done = finished(args.spec, args.out) if args.spec and args.out and not args.example else None
    if done is not None and (done.out / "summary.md").is_file():
        print(done.report())
        return 0
    from .campaign import campaign

    return campaign(args.spec, args.out, workers=args.workers, scheduler=args.scheduler, example=args.example,
                    executor=args.executor)


def _cmd_tune(args):
    from .tune import run_tune  # optuna is imported when a tuning starts

    return run_tune(args.spec, args.controller, args.trials, args.out, workers=args.workers, example=args.example,
                    candidates=args.candidates)


def _cmd_tune_defaults(args):
    from .tune_defaults import tune_defaults  # optuna is imported when a tuning starts

    tune_defaults(args.out, trials=args.trials, vehicles=args.vehicle, controllers=args.controller,
                  workers=args.workers, write=args.write)
    return 0


def _cmd_benchmark(args):
    from .benchmark import run_benchmark

    return run_benchmark(args.out, tuned=args.tuned, runs=args.runs, workers=args.workers, duration=args.duration,
                         scenarios=args.scenario or None, controllers=args.controller or None,
                         only=_only_table(args.only))


def _only_table(pairs):
    """``{controller: scenarios}`` of the repeated ``--only`` (a controller named twice is refused)."""
    table = {}
    for name, flies in pairs or []:
        if name in table:
            raise ValueError(f"--only {name}=...: given twice; name all its scenarios in one --only")
        table[name] = flies
    return table or None


def _benchmark_scenario(text):
    """A scenario of the suite, or any other the library knows (checked here, an argument error if not)."""
    if text in BENCHMARK_SUITE:
        return text
    from ..experiments.scenarios import get_scenario

    try:
        get_scenario(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{exc}; the suite is {', '.join(BENCHMARK_SUITE)}") from None
    return text


def _only(text):
    """``CONTROLLER=SCENARIO[,SCENARIO...]`` of ``benchmark --only``."""
    name, sep, scenarios = text.partition("=")
    if not sep or not name or not scenarios:
        raise argparse.ArgumentTypeError(f"{text!r}: give CONTROLLER=SCENARIO[,SCENARIO...]")
    flies = tuple(_benchmark_scenario(s) for s in scenarios.split(",") if s)
    if not flies:
        raise argparse.ArgumentTypeError(f"{text!r}: name at least one scenario after '='")
    return _controller(name), flies


def _cmd_serve(args):
    from ..hil.serve import serve  # it loads the vehicle and refuses what it cannot serve, before it listens

    if args.protocol == "ardupilot-json":
        return _serve_ardupilot_json(args)
    json_only = [name for name, given in (("--current", args.current is not None), ("--fault", bool(args.fault)),
                                          ("--frame", args.frame is not None)) if given]
    if json_only:                              # refused, not ignored: the MAVLink endpoint has no such water yet
        raise ValueError(f"{', '.join(json_only)}: options of --protocol ardupilot-json only; the MAVLink endpoint "
                         "flies still water with no thruster fault (`auvtrack campaign` flies currents and "
                         "faults)")
    return serve(args.vehicle, mode=args.mode, bind=args.bind, port=14560 if args.port is None else args.port,
                 dt=args.dt, eta0=args.eta0, disturbance=args.disturbance,
                 signing_key_file=args.signing_key, publish_hz=args.publish_rate,
                 command_timeout=args.command_timeout, session_timeout=args.session_timeout, outs=args.out,
                 origin=args.origin, surface=args.surface, autopilot=args.autopilot,
                 gains=_autopilot_gains(args), navigation=args.navigation, seabed=args.seabed,
                 model_scale=args.model_scale, mode_numbers=args.mode_numbers, firmware=args.firmware,
                 out=sys.stdout, err=sys.stderr)


def _serve_ardupilot_json(args):
    """``serve --protocol ardupilot-json``: the vehicle as ArduPilot SITL's JSON physics."""
    from ..hil.ardupilot_json import DEFAULT_PORT, serve_ardupilot_json
    from ..hil.water import parse_current, parse_fault
    from ..plant import disturbances, load_vehicle

    mavlink_only = {"--mode realtime": args.mode == "realtime", "--autopilot": args.autopilot is not None,
                    "--gains": args.gains is not None, "--navigation": args.navigation is not None,
                    "--signing-key": args.signing_key is not None, "--out": bool(args.out),
                    "--publish-rate": args.publish_rate is not None, "--model-scale": args.model_scale != 1.0,
                    "--mode-numbers": args.mode_numbers != "px4", "--firmware": args.firmware != "px4"}
    given = [name for name, set_ in mavlink_only.items() if set_]
    if given:
        raise ValueError(f"{', '.join(given)}: MAVLink endpoint options; with --protocol ardupilot-json ArduSub is "
                         "the autopilot and speaks MAVLink itself (its time is ArduPilot's frames)")
    vehicle = load_vehicle(args.vehicle)
    return serve_ardupilot_json(vehicle, bind=args.bind,
                                port=DEFAULT_PORT if args.port is None else args.port, eta0=args.eta0,
                                disturbance=disturbances.DISTURBANCES[args.disturbance or "none"], surface=args.surface,
                                seabed=args.seabed, frame=args.frame,
                                current=None if args.current is None else parse_current(args.current),
                                faults=[parse_fault(text, vehicle.n_thrusters) for text in args.fault],
                                out=sys.stdout, err=sys.stderr)


def _autopilot_gains(args):
    """The autopilot's gains from --gains (a best.toml of auvtrack tune), on the served vehicle's model."""
    if args.gains is None:
        return None
    if args.autopilot is None:
        raise ValueError("--gains needs --autopilot CONTROLLER (the gains are the autopilot's)")
    from ..blocks.control.registry import get_controller
    from ..experiments.best_gains import read_best
    from ..plant import load_vehicle

    best = read_best(args.gains)
    if best["controller"] != args.autopilot:
        raise ValueError(f"--gains {args.gains}: tuned for {best['controller']}, not the autopilot's "
                         f"{args.autopilot}; give --autopilot {best['controller']} or another file")
    return get_controller(args.autopilot).gains_at(best["point"], load_vehicle(args.vehicle))


def _cmd_sitl(args):
    from .sitl import sitl

    record = sitl(args.scenario, args.controller, address=args.address, out=args.out, duration=args.duration,
                  signing_key_file=args.signing_key, mode=args.mode, json_path=args.json, stream=sys.stderr,
                  gains_file=args.gains, vehicle=args.vehicle, protocol=args.vehicle_protocol,
                  command=args.link_command)
    return 0 if record["complete"] else 1


def _cmd_track(args):
    from .mission_track import MAX_POSITION_M, write_track

    track = write_track(args.tlog, args.out)
    skipped = (f" ({track['skipped']} left out: not finite, or beyond {MAX_POSITION_M:g} m)" if track["skipped"]
               else "")
    print(f"track: {len(track['t'])} positions, {len(track['waypoints'])} waypoints, "
          f"{len(track['reached'])} reached{skipped}; {Path(args.out) / 'track.png'}")
    return 0


def _cmd_warm(args):
    from .warm import warm

    seconds = warm(args.groups or None, processes=args.processes,
                   progress=lambda group, s: print(f"warm: {group} in {s:.1f} s", flush=True))
    if not seconds:
        print("warm: numba's JIT is off; nothing to compile")
    return 0


def build_parser():
    """The ``auvtrack`` argument parser, with a subparser per command.

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = _Parser(prog="auvtrack", description=DESCRIPTION, formatter_class=_Formatter)
    version = sys.modules[__name__.split(".")[0]].__version__     # the package's, from its metadata
    parser.add_argument("--version", action="version", version=f"auvtrack {version}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name, help):
        return sub.add_parser(name, help=help, description=DESCRIPTIONS[name], formatter_class=_Formatter)

    p = command("simulate", help="open-loop response of a vehicle to a constant commanded wrench, through "
                                 "allocator, thrusters and plant")
    p.add_argument("--vehicle", type=_vehicle, default="odin",
                   help=_VEHICLE_HELP)
    p.add_argument("--duration", type=_duration, default=20.0, help="simulated time (s)")
    p.add_argument("--out", default="results", help="output folder (created)")
    p.set_defaults(func=_cmd_simulate)

    p = command("reproduce", help="the paper's Section 5 experiments: figures, time series, metrics.json and "
                                  "claims.md")
    p.add_argument("--out", default="results", help="output folder (created)")
    p.add_argument("--paper-only", action="store_true",
                   help="only the paper's four runs, not the sensitivity and option runs")
    p.add_argument("--noisy", action="store_true",
                   help="also close the loop through noisy sensors: raw and through the estimator")
    p.add_argument("--workers", type=_whole(1, 64), default=2, help="parallel processes")
    p.set_defaults(func=_cmd_reproduce)

    p = command("bench", help="benchmark the simulation paths side by side (not a test)")
    p.add_argument("--json", metavar="PATH", help="also write the figures to this JSON file (default: none)")
    p.add_argument("--duration", type=_duration, default=100.0, help="simulated seconds")
    p.add_argument("--repeats", type=_whole(1, 1000), default=5, help="timed runs per path")
    p.add_argument("--continuous-duration", type=_duration, default=20.0,
                   help="simulated seconds of the continuous path")
    p.add_argument("--profile", action="store_true", help="print where the fused path spends its time")
    p.add_argument("--no-sitl", action="store_true",
                   help="leave out the SITL loop over loopback UDP and the onboard autopilot's rows")
    p.add_argument("--campaign-runs", type=_whole(0, 100_000), default=1000,
                   help="runs of the campaign rows (0 leaves them out)")
    p.add_argument("--no-controllers", action="store_true",
                   help="leave out the controller rows (each controller's loop, a tuning trial)")
    p.add_argument("--no-envs", action="store_true", help="leave out the Gymnasium environments' rows")
    p.set_defaults(func=_cmd_bench)

    p = command("campaign", help="a Monte Carlo campaign: many seeded runs on Dask, rows as Parquet, "
                                 "summary.md and figures")
    p.add_argument("spec", nargs="?", help="the campaign's TOML file (auvtrack campaign --example > spec.toml)")
    p.add_argument("--out", help="results folder, required unless --example (no default); the same spec and "
                                 "folder again resumes")
    p.add_argument("--workers", type=_whole(1, 1024), default=None,
                   help="worker processes (default one per core; 1: in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="an existing Dask scheduler, tcp://HOST:8786 (default $DASK_SCHEDULER_ADDRESS, else a "
                        "LocalCluster here)")
    p.add_argument("--executor", choices=EXECUTORS, default="dask",
                   help="dask (default), processes (concurrent.futures) or inprocess")
    p.add_argument("--example", action="store_true", help="print the example spec (TOML) and exit")
    p.set_defaults(func=_cmd_campaign)

    p = command("tune", help="tune a controller's gains on a campaign of training draws (Optuna TPE, "
                             "resumable study in OUT/study.db, best gains in OUT/best.toml)")
    p.add_argument("spec", nargs="?", help="the tuning spec (auvtrack tune --example > tune.toml)")
    p.add_argument("--controller", type=_controller, metavar="CONTROLLER",
                   help=f"the controller to tune ({', '.join(sorted(CONTROLLERS))}, {_OWN_CONTROLLER}; required "
                        "unless --example; no default)")
    p.add_argument("--trials", type=_whole(1, 100_000), default=None,
                   help="trials of the study in all (default: the spec's budget, trials_per_dimension per gain "
                        "parameter, grown while unconverged)")
    p.add_argument("--out", help="the study's folder; the same folder again continues the study (required unless "
                                 "--example; no default)")
    p.add_argument("--workers", type=_whole(1, 1024), default=None, help="processes (default one per core)")
    p.add_argument("--candidates", type=_whole(1, 1000), default=1,
                   help="judge this many of the best trials on the validation draws too, besides each new best, "
                        "and keep the lowest (default 1)")
    p.add_argument("--example", nargs="?", const="odin", default=None, metavar="VEHICLE",
                   choices=sorted(TUNE_VEHICLES),
                   help="print the tuning spec that chose VEHICLE's default gains (default odin) and exit")
    p.set_defaults(func=_cmd_tune)

    p = command("tune-defaults", help="the tuner's gains per vehicle (the baselines' defaults): auvtrack tune on "
                                      "each vehicle's spec, every controller alike")
    p.add_argument("--out", required=True,
                   help="the studies' folder, OUT/VEHICLE/CONTROLLER (resumable; required, no default)")
    p.add_argument("--trials", type=_whole(1, 100_000), default=TUNE_DEFAULTS_TRIALS,
                   help="trials per study (default: each spec's budget, trials_per_dimension per gain parameter, "
                        "grown while unconverged)")
    p.add_argument("--vehicle", action="append", choices=sorted(TUNE_VEHICLES),
                   help="a vehicle to tune for (repeat; default every one)")
    p.add_argument("--controller", action="append", type=_controller, metavar="CONTROLLER",
                   help=f"a controller to tune ({', '.join(sorted(CONTROLLERS))}, {_OWN_CONTROLLER}; repeat; "
                        "default every shipped one)")
    p.add_argument("--workers", type=_whole(1, 1024), default=None, help="processes (default one per core)")
    p.add_argument("--write", action="store_true",
                   help="write the points into the shipped vehicle files' [controller_gains]")
    p.set_defaults(func=_cmd_tune_defaults)

    p = command("benchmark", help="every controller, default and tuned gains, on the suite over paired draws: "
                                  "leaderboard.md, results.json/csv, figures")
    p.add_argument("--tuned", metavar="DIR",
                   help="a folder of best.toml files (auvtrack tune --out DIR/NAME), flown as the tuned entries "
                        "(default: ANITSMC's and APISM's from the vehicle files)")
    p.add_argument("--out", required=True, help="results folder (required; no default)")
    p.add_argument("--runs", type=_whole(1, 100_000), default=BENCHMARK_RUNS,
                   help="paired draws per scenario")
    p.add_argument("--duration", type=_duration, default=None, help="simulated seconds (default: each scenario's)")
    p.add_argument("--scenario", action="append", type=_benchmark_scenario, metavar="SCENARIO",
                   help="only these (repeatable; any scenario the library knows, e.g. one a learned policy was "
                        "trained on; default: the suite, " + ", ".join(BENCHMARK_SUITE) + ")")
    p.add_argument("--controller", action="append", type=_controller, metavar="CONTROLLER",
                   help=f"only these ({', '.join(sorted(CONTROLLERS))}, {_OWN_CONTROLLER}; repeatable; default: "
                        "every one of the registry)")
    p.add_argument("--only", action="append", type=_only, metavar="CONTROLLER=SCENARIO[,...]",
                   help="fly CONTROLLER on these scenarios only (a policy trained for one vehicle; repeatable; "
                        "default: every controller on every scenario)")
    p.add_argument("--workers", type=_whole(1, 1024), default=None, help="processes (default one per core)")
    p.set_defaults(func=_cmd_benchmark)

    p = command("serve", help="a simulated vehicle endpoint speaking MAVLink 2 over UDP")
    p.add_argument("--vehicle", type=_vehicle, default="odin",
                   help=_VEHICLE_HELP)
    p.add_argument("--mode", choices=MODES, default="lockstep",
                   help="lockstep: one physics step per actuator command, as fast as the controller goes; "
                        "realtime: the physics on the wall clock")
    p.add_argument("--bind", default="127.0.0.1", metavar="HOST",
                   help="the address to listen on: 127.0.0.1 this machine only, 0.0.0.0 every interface")
    p.add_argument("--port", type=_whole(0, 65535), default=None,
                   help="UDP port to listen on (0: a free one, printed) (default: 14560), 9002 with --protocol "
                        "ardupilot-json")
    p.add_argument("--dt", type=_step, default=0.01, help="physics step (s)")
    p.add_argument("--eta0", type=_floats6, default=[0.0] * 6, metavar="X,Y,Z,PHI,THETA,PSI",
                   help="initial position (m, NED) and attitude (rad)")
    p.add_argument("--disturbance", choices=sorted(DISTURBANCES), default="none",
                   help="the wrench on the vehicle: none, calm water (a vehicle at rest stays at rest); paper, the "
                        "paper's Section 5 sinusoids (N, N m); tenth, a tenth of them (for a vehicle the "
                        "BlueROV2's size)")
    p.add_argument("--signing-key", metavar="FILE",
                   help="file with the MAVLink 2 signing key: every frame must be signed with it (default: unsigned)")
    p.add_argument("--publish-rate", type=_number(0, 1000, " Hz"), default=None,
                   help="real time: the controller's ODOMETRY rate (Hz, default the physics rate 1/dt)")
    p.add_argument("--command-timeout", type=_number(0, 60, " s"), default=0.5,
                   help="real time: zero thrust after this long without a command (s)")
    p.add_argument("--session-timeout", type=_number(0, 3600, " s"), default=5.0,
                   help="end a session whose peer has been silent this long (s)")
    p.add_argument("--out", type=_out_address, action="append", default=[], metavar="udp:HOST:PORT",
                   help="also stream telemetry to a listening ground station (repeatable; QGroundControl "
                        "listens on udp:127.0.0.1:14550; default: none)")
    p.add_argument("--origin", type=_origin, default=DEFAULT_ORIGIN, metavar="LAT,LON[,ALT]",
                   help="latitude, longitude (deg) and altitude (m) of the NED origin (default Honolulu Harbor, "
                        f"{','.join(f'{v:g}' for v in DEFAULT_ORIGIN)})")
    p.add_argument("--surface", action=argparse.BooleanOptionalAction, default=True,
                   help="buoyancy fades above z = 0 (default); --no-surface: the paper's deep water")
    p.add_argument("--autopilot", type=_controller, default=None, metavar="CONTROLLER",
                   help="fly AUTO (missions), HOLD (station keeping), RTL, ALT_HOLD and offboard setpoints "
                        f"onboard with this controller ({', '.join(sorted(CONTROLLERS))}, {_OWN_CONTROLLER}; needs "
                        "--mode realtime; default: no autopilot)")
    p.add_argument("--gains", metavar="FILE", default=None,
                   help="the autopilot's gains: a best.toml of auvtrack tune (default: the controller's own)")
    p.add_argument("--model-scale", type=_number(0, 10, ""), default=1.0, metavar="FACTOR",
                   help="the autopilot's model of the vehicle, its mass-like and force-like terms times FACTOR "
                        "(the scenarios' model error: 0.8 for the paper's; default 1, the exact model)")
    p.add_argument("--navigation", choices=("ins", "truth"), default=None,
                   help="what the autopilot flies on and the vehicle reports: ins, the DVL-aided inertial filter "
                        "on its simulated sensors (the default with --autopilot); truth, the simulated state "
                        "(the default without)")
    p.add_argument("--seabed", type=_number(0, 11000, " m"), default=100.0, metavar="DEPTH",
                   help="depth of the flat seabed (m), for the downward DISTANCE_SENSOR (default 100)")
    p.add_argument("--current", metavar="SPEED,DIRECTION_DEG", default=None,
                   help="ardupilot-json: a constant ocean current, m/s towards deg from north (90: east), as a "
                        "scenario's current = (speed, direction_deg) and a campaign's current.speed, "
                        "current.direction_deg (default: still water)")
    p.add_argument("--fault", metavar="thruster=J,at=T,kind=KIND", action="append", default=[],
                   help="ardupilot-json: thruster J (1..n, the vehicle file's order) fails from T s of physics time "
                        "on; KIND failed, weakened (add gain=G, 0..1), stuck (add value=N) or reversed. The keys "
                        "of a campaign's fault.* and a scenario's faults, named so that none can be mistaken for "
                        "another (repeatable; default: none)")
    p.add_argument("--protocol", choices=("mavlink", "ardupilot-json"), default="mavlink",
                   help="mavlink: the vehicle and its autopilot over MAVLink 2; ardupilot-json: the physics of "
                        "ArduPilot SITL (sim_vehicle.py -v ArduSub -f vectored_6dof --model JSON), UDP port 9002")
    p.add_argument("--frame", choices=FRAMES, default=None,
                   help="ardupilot-json: the ArduSub frame (FRAME_CONFIG) SITL runs; must be the vehicle file's "
                        "[ardupilot] frame (default: the file's)")
    p.add_argument("--mode-numbers", choices=("px4", "ardusub"), default="px4",
                   help="how DO_SET_MODE 3 and 4 without a sub mode are read: px4, its POSCTL and AUTO "
                        "(refused, said why; MAVSDK, QGroundControl); ardusub, its AUTO and GUIDED (MAVProxy's "
                        "mode command)")
    p.add_argument("--firmware", choices=("px4", "ardusub"), default="px4",
                   help="what the vehicle presents itself as: px4, auvtrack's endpoint (PX4's mode layout, "
                        "HIL_ACTUATOR_CONTROLS); ardusub, ArduSub (its HEARTBEAT, modes, parameters, "
                        "RC_CHANNELS_OVERRIDE mixed by the vehicle's [ardupilot] frame; only ArduSub's messages)")
    p.set_defaults(func=_cmd_serve)

    p = command("sitl", help="a scenario's controller here, the vehicle behind MAVLink (lockstep or real time)")
    p.add_argument("--scenario", choices=sorted(SCENARIOS), default="line", help="the paper's reference trajectory")
    p.add_argument("--controller", type=_controller, default="anitsmc", metavar="CONTROLLER",
                   help=f"the control law ({', '.join(sorted(CONTROLLERS))}, {_OWN_CONTROLLER})")
    p.add_argument("--gains", metavar="FILE", default=None,
                   help="the best.toml of auvtrack tune for this controller (default: its default gains)")
    p.add_argument("--address", type=_address, help="udpout:HOST:PORT of a running endpoint (default: start one)")
    p.add_argument("--duration", type=_duration, default=None, help="simulated seconds (default: the scenario's)")
    p.add_argument("--signing-key", help="file with the MAVLink 2 signing key (the endpoint must have the same; "
                                         "default: unsigned)")
    p.add_argument("--mode", choices=MODES, default="lockstep",
                   help="lockstep (default: as fast as the loop goes) or realtime (on the wall clock)")
    p.add_argument("--out", default="results", help="output folder of sitl.json (default results/)")
    p.add_argument("--json", metavar="FILE", default=None,
                   help="append the run's record to FILE (a JSON list of records; default: OUT/sitl.json)")
    p.add_argument("--vehicle", type=_vehicle, default=None,
                   help="the vehicle flown (a shipped name or a file; default: the scenario's, ODIN for the "
                        "paper's); its own version of the scenario if it has one (bluerov2_heavy: helix_bluerov2)")
    p.add_argument("--vehicle-protocol", choices=LINK_PROTOCOLS, default="auvtrack",
                   help="the link's messages: auvtrack's own, or ArduSub's (RC_CHANNELS_OVERRIDE in MANUAL; "
                        "the endpoint started here then runs --firmware ardusub)")
    p.add_argument("--command", dest="link_command", choices=LINK_COMMANDS, default="wrench",
                   help="--vehicle-protocol ardusub: the controller's wrench as ArduSub's pilot axes, or the "
                        "allocator's thrust as passthrough PWM per thruster")
    p.set_defaults(func=_cmd_sitl)

    p = command("track", help="a mission's track from a telemetry log (.tlog): figure and CSV")
    p.add_argument("tlog", metavar="TLOG", help="the log (MAVProxy's --logfile, QGroundControl's telemetry log)")
    p.add_argument("--out", default="results/track", help="output folder (created)")
    p.set_defaults(func=_cmd_track)

    p = command("warm", help="compile the kernels into numba's cache now, in parallel, rather than at the first "
                             "run of each process")
    p.add_argument("groups", nargs="*", metavar="GROUP",
                   help=f"which kernels (default all): {', '.join(WARM_GROUPS)}")
    p.add_argument("--processes", type=_whole(1, 64), default=None, help="at once (default one per core)")
    p.set_defaults(func=_cmd_warm)
    return parser


def main(argv=None):
    """Run the command line; returns the exit status (never calls ``sys.exit`` itself).

    A command that was interrupted (Ctrl-C) returns 130; from then on the process is ending, so
    a further Ctrl-C is ignored rather than raised into its shutdown.
    """
    args = build_parser().parse_args(argv)
    try:
        status = _run(args)
    except KeyboardInterrupt:
        print(f"auvtrack {args.command}: interrupted", file=sys.stderr)
        status = 130
    if status == 130 and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return status


def _run(args):
    try:
        return args.func(args)
    except (ValueError, OSError, RuntimeError) as exc:
        links = sys.modules.get(__name__.rsplit(".", 2)[0] + ".links")    # imported if a link could be lost
        if links is not None and isinstance(exc, links.LinkError):
            # the run began; what was measured is written, marked incomplete
            print(f"auvtrack {args.command}: link lost: {exc}", file=sys.stderr)
            return 1
        if isinstance(exc, RuntimeError):
            raise
        print(f"auvtrack {args.command}: error: {exc}", file=sys.stderr)
        return 2
