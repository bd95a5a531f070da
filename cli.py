"""The ``auvtrack`` command line. Each subcommand is a thin wrapper over the library."""

import argparse
import sys

__all__ = ["main"]


def _cmd_simulate(args):
    from .simulate import open_loop_demo

    open_loop_demo(args.vehicle, out=args.out, duration=args.duration)
    return 0


def build_parser():
    parser = argparse.ArgumentParser(prog="auvtrack", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("simulate", help="open-loop response of a vehicle to a constant commanded "
                                        "wrench, through allocator, thrusters and plant")
    p.add_argument("--vehicle", default="odin", help="vehicle name or TOML path (default odin)")
    p.add_argument("--duration", type=float, default=20.0, help="simulated time (s)")
    p.add_argument("--out", default="results", help="output folder (default results/)")
    p.set_defaults(func=_cmd_simulate)
    return parser


def main(argv=None):
    """Run the command line; returns the exit status (never calls ``sys.exit`` itself)."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError) as exc:
        print(f"auvtrack {args.command}: error: {exc}", file=sys.stderr)
        return 2
