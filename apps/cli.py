"""The ``auvtrack`` command line. Each subcommand is a thin wrapper over the library."""

import argparse
import math
import sys

from ..blocks import CONTROLLERS
from ..experiments import SCENARIOS
from ..experiments.campaign import EXECUTORS
from ..hil.flat_earth import DEFAULT_ORIGIN, parse_origin
from ..hil.serve import serve
from ..links import LinkError, parse_address
from ..plant.disturbances import DISTURBANCES
from .bench import bench
from .benchmark import DEFAULT_RUNS, SUITE, run_benchmark
from .campaign import campaign
from .open_loop import open_loop_demo
from .reproduce import reproduce
from .sitl import sitl
from .tune import run_tune                 # optuna is imported when a tuning starts
from .warm import WARM_GROUPS, warm

__all__ = ["main", "build_parser"]

#: The modes of a vehicle endpoint and of the link (hil.endpoint, links.link).
MODES = ("lockstep", "realtime")


def _cmd_simulate(args):
    open_loop_demo(args.vehicle, out=args.out, duration=args.duration)
    return 0


def _cmd_reproduce(args):
    reproduce(out=args.out, extras=not args.paper_only, noisy=args.noisy, workers=args.workers)
    return 0


def _cmd_bench(args):
    bench(duration=args.duration, repeats=args.repeats, continuous_duration=args.continuous_duration,
          json_path=args.json, profile=args.profile, sitl=not args.no_sitl,
          campaign_runs=args.campaign_runs)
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
    try:
        parse_address(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _out_address(text):
    """``udp:HOST:PORT`` (or ``udpout:``, or ``HOST:PORT``) of a listening ground station."""
    body = text.split(":", 1)[1] if text.startswith(("udp:", "udpout:")) else text
    try:
        return parse_address(f"udpout:{body}")
    except ValueError:
        raise argparse.ArgumentTypeError(f"give udp:HOST:PORT with a port in 1..65535 (got {text})") from None


def _origin(text):
    try:
        return parse_origin(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _cmd_campaign(args):
    return campaign(args.spec, args.out, workers=args.workers, scheduler=args.scheduler, example=args.example,
                    executor=args.executor)


def _cmd_tune(args):
    return run_tune(args.spec, args.controller, args.trials, args.out, workers=args.workers, example=args.example)


def _cmd_benchmark(args):
    return run_benchmark(args.out, tuned=args.tuned, runs=args.runs, workers=args.workers, duration=args.duration,
                         scenarios=args.scenario or None, controllers=args.controller or None)


def _cmd_serve(args):
    return serve(args.vehicle, mode=args.mode, bind=args.bind, port=args.port, dt=args.dt, eta0=args.eta0,
                 disturbance=args.disturbance, signing_key_file=args.signing_key, publish_hz=args.publish_rate,
                 command_timeout=args.command_timeout, session_timeout=args.session_timeout, outs=args.out,
                 origin=args.origin, surface=args.surface)


def _cmd_sitl(args):
    sitl(args.scenario, args.controller, address=args.address, out=args.out, duration=args.duration,
         signing_key_file=args.signing_key, mode=args.mode)
    return 0


def _cmd_warm(args):
    seconds = warm(args.groups or None, processes=args.processes,
                   progress=lambda group, s: print(f"warm: {group} in {s:.1f} s", flush=True))
    if not seconds:
        print("warm: numba's JIT is off; nothing to compile")
    return 0


def build_parser():
    parser = argparse.ArgumentParser(prog="auvtrack", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("simulate", help="open-loop response of a vehicle to a constant commanded "
                                        "wrench, through allocator, thrusters and plant")
    p.add_argument("--vehicle", default="odin", help="vehicle name or TOML path (default odin)")
    p.add_argument("--duration", type=_duration, default=20.0, help="simulated time (s)")
    p.add_argument("--out", default="results", help="output folder (default results/)")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("reproduce", help="the paper's Section 5 experiments: figures, time series, "
                                         "metrics.json and claims.md")
    p.add_argument("--out", default="results", help="output folder (default results/)")
    p.add_argument("--paper-only", action="store_true",
                   help="only the paper's four runs, not the sensitivity and option runs")
    p.add_argument("--noisy", action="store_true",
                   help="also close the loop through noisy sensors: raw and through the estimator")
    p.add_argument("--workers", type=_whole(1, 64), default=2, help="parallel processes (default 2)")
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("bench", help="benchmark the simulation paths side by side (not a test)")
    p.add_argument("--json", help="write the figures to this JSON file")
    p.add_argument("--duration", type=_duration, default=100.0, help="simulated seconds (default 100)")
    p.add_argument("--repeats", type=_whole(1, 1000), default=5, help="timed runs per path (default 5)")
    p.add_argument("--continuous-duration", type=_duration, default=20.0,
                   help="simulated seconds of the continuous path (default 20)")
    p.add_argument("--profile", action="store_true", help="print where the fused path spends its time")
    p.add_argument("--no-sitl", action="store_true", help="leave out the SITL loop over loopback UDP")
    p.add_argument("--campaign-runs", type=_whole(0, 100_000), default=1000,
                   help="runs of the campaign rows (default 1000; 0 leaves them out)")
    p.set_defaults(func=_cmd_bench)

    p = sub.add_parser("campaign", help="a Monte Carlo campaign: many seeded runs on Dask, rows as Parquet, "
                                        "summary.md and figures")
    p.add_argument("spec", nargs="?", help="the campaign's TOML file (auvtrack campaign --example > spec.toml)")
    p.add_argument("--out", help="results folder; the same spec and folder again resumes")
    p.add_argument("--workers", type=_whole(1, 1024), default=None,
                   help="worker processes (default one per core; 1: in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="an existing Dask scheduler, tcp://HOST:8786 (default $DASK_SCHEDULER_ADDRESS, else a "
                        "LocalCluster here)")
    p.add_argument("--executor", choices=EXECUTORS, default="dask",
                   help="dask (default), processes (concurrent.futures) or inprocess")
    p.add_argument("--example", action="store_true", help="print the example spec (TOML) and exit")
    p.set_defaults(func=_cmd_campaign)

    p = sub.add_parser("tune", help="tune a controller's gains on a campaign of training draws (Optuna TPE, "
                                    "resumable study in OUT/study.db, best gains in OUT/best.toml)")
    p.add_argument("spec", nargs="?", help="the tuning spec (auvtrack tune --example > tune.toml)")
    p.add_argument("--controller", choices=sorted(CONTROLLERS), help="the controller to tune")
    p.add_argument("--trials", type=_whole(1, 100_000), default=30, help="trials of the study in all (default 30)")
    p.add_argument("--out", help="the study's folder; the same folder again continues the study")
    p.add_argument("--workers", type=_whole(1, 1024), default=None, help="processes (default one per core)")
    p.add_argument("--example", action="store_true", help="print the example spec (TOML) and exit")
    p.set_defaults(func=_cmd_tune)

    p = sub.add_parser("benchmark", help="every controller, default and tuned gains, on the suite over paired draws: "
                                         "leaderboard.md, results.json/csv, figures")
    p.add_argument("--tuned", metavar="DIR", help="a folder of best.toml files (auvtrack tune --out DIR/NAME)")
    p.add_argument("--out", required=True, help="results folder")
    p.add_argument("--runs", type=_whole(1, 100_000), default=DEFAULT_RUNS,
                   help=f"paired draws per scenario (default {DEFAULT_RUNS})")
    p.add_argument("--duration", type=_duration, default=None, help="simulated seconds (default: each scenario's)")
    p.add_argument("--scenario", action="append", choices=SUITE, help="only these of the suite (repeatable)")
    p.add_argument("--controller", action="append", choices=sorted(CONTROLLERS), help="only these (repeatable)")
    p.add_argument("--workers", type=_whole(1, 1024), default=None, help="processes (default one per core)")
    p.set_defaults(func=_cmd_benchmark)

    p = sub.add_parser("serve", help="a simulated vehicle endpoint speaking MAVLink 2 over UDP")
    p.add_argument("--vehicle", default="odin", help="vehicle name or TOML path (default odin)")
    p.add_argument("--mode", choices=MODES, default="lockstep")
    p.add_argument("--bind", default="127.0.0.1")
    p.add_argument("--port", type=_whole(0, 65535), default=14560, help="UDP port (0: a free one, printed)")
    p.add_argument("--dt", type=_step, default=0.01, help="physics step (s, default 0.01)")
    p.add_argument("--eta0", type=_floats6, default=[0.0] * 6, help="x,y,z,phi,theta,psi (m, rad)")
    p.add_argument("--disturbance", choices=sorted(DISTURBANCES), default="paper")
    p.add_argument("--signing-key", help="file with the MAVLink 2 signing key: every frame must be signed with it")
    p.add_argument("--publish-rate", type=_number(0, 1000, " Hz"), default=None,
                   help="real time: the controller's ODOMETRY rate (Hz, default the physics rate 1/dt)")
    p.add_argument("--command-timeout", type=_number(0, 60, " s"), default=0.5,
                   help="real time: zero thrust after this long without a command (s, default 0.5)")
    p.add_argument("--session-timeout", type=_number(0, 3600, " s"), default=5.0,
                   help="end a session whose peer has been silent this long (s, default 5)")
    p.add_argument("--out", type=_out_address, action="append", default=[], metavar="udp:HOST:PORT",
                   help="also stream telemetry to a listening ground station (repeatable; QGroundControl "
                        "listens on udp:127.0.0.1:14550)")
    p.add_argument("--origin", type=_origin, default=DEFAULT_ORIGIN, metavar="LAT,LON[,ALT]",
                   help="latitude, longitude (deg) and altitude (m) of the NED origin (default Honolulu Harbor)")
    p.add_argument("--surface", action=argparse.BooleanOptionalAction, default=True,
                   help="buoyancy fades above z = 0 (default); --no-surface: the paper's deep water")
    p.set_defaults(func=_cmd_serve)

    p = sub.add_parser("sitl", help="a scenario's controller here, the vehicle behind MAVLink (lockstep or real time)")
    p.add_argument("--scenario", choices=sorted(SCENARIOS), default="line")
    p.add_argument("--controller", choices=sorted(CONTROLLERS), default="anitsmc")
    p.add_argument("--address", type=_address, help="udpout:HOST:PORT of a running endpoint (default: start one)")
    p.add_argument("--duration", type=_duration, default=None, help="simulated seconds (default: the scenario's)")
    p.add_argument("--signing-key", help="file with the MAVLink 2 signing key (the endpoint must have the same)")
    p.add_argument("--mode", choices=MODES, default="lockstep",
                   help="lockstep (default: as fast as the loop goes) or realtime (on the wall clock)")
    p.add_argument("--out", default="results", help="output folder (default results/)")
    p.set_defaults(func=_cmd_sitl)

    p = sub.add_parser("warm", help="compile the kernels into numba's cache now, in parallel, rather than at "
                                    "the first run of each process")
    p.add_argument("groups", nargs="*", metavar="GROUP",
                   help=f"which kernels (default all): {', '.join(WARM_GROUPS)}")
    p.add_argument("--processes", type=_whole(1, 64), default=None, help="at once (default one per core)")
    p.set_defaults(func=_cmd_warm)
    return parser


def main(argv=None):
    """Run the command line; returns the exit status (never calls ``sys.exit`` itself)."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except LinkError as exc:        # the run began; what was measured is written, marked incomplete
        print(f"auvtrack {args.command}: link lost: {exc}", file=sys.stderr)
        return 1
    except (ValueError, OSError) as exc:
        print(f"auvtrack {args.command}: error: {exc}", file=sys.stderr)
        return 2
