"""The onboard rows of ``auvtrack bench``: the vehicle endpoint's physics step with the onboard
autopilot (guidance, ANITSMC, allocation) and its navigation, stepped as fast as it goes, with
the navigation on the truth and on the INS (sensors, IMU and inertial filter every step).

The vehicle is armed and keeps station in HOLD against the paper's disturbance (every step
runs the whole autopilot, as in a mission), at the paper's 0.01 s. Target: 2,000 steps/s with
the INS, twenty times the real-time rate, so a real-time vehicle has room to spare and a
campaign of missions runs fast.
"""

import statistics
import sys
import time

from ..hil.autopilot import Autopilot
from ..hil.endpoint import VehicleEndpoint
from ..links.frames import pack
from ..links.messages import mavlink, new_mavlink
from ..plant import load_vehicle

__all__ = ["onboard_bench", "STEPS_TARGET"]

#: Steps per second of the physics step with the autopilot and the INS, at least.
STEPS_TARGET = 2000.0
_DT = 0.01


def _armed_in_hold(navigation):
    odin = load_vehicle("odin")
    ep = VehicleEndpoint(odin, _DT, eta0=(0.5, 1.1, 1.0, 0.0, 0.0, 0.5), mode="realtime",
                         autopilot=Autopilot(odin, _DT, "anitsmc"), navigation=navigation)
    gcs, now = new_mavlink(255, 190), time.monotonic()
    peer = ("127.0.0.1", 1)                      # nothing is sent to it: the endpoint only answers
    for msg in (gcs.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0),
                gcs.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0,
                                        mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3, 0, 0, 0, 0)):
        ep.handle(pack(gcs, msg), peer, now)
    if not (ep.armed and ep.flight_mode == "HOLD"):
        raise RuntimeError(f"onboard bench: the vehicle did not arm into HOLD ({ep.summary()})")
    return ep


def onboard_bench(duration=100.0, repeats=5, stream=sys.stdout):
    """Time ``duration`` s of vehicle time, ``repeats`` times after a warm-up, per navigation;
    print the rows and return them (steps/s, median).
    """
    steps = round(duration / _DT)
    rows = {}
    for navigation in ("truth", "ins"):
        print(f"  running onboard_{navigation} ...", file=stream, flush=True)
        walls = []
        for _ in range(repeats + 1):
            ep = _armed_in_hold(navigation)
            try:
                start = time.perf_counter()
                for _ in range(steps):
                    ep.physics_step(time.monotonic())
                walls.append(time.perf_counter() - start)
                if not ep.armed or ep.errors:
                    raise RuntimeError(f"onboard bench: the run did not stay armed and clean ({ep.summary()})")
            finally:
                ep.close()
        med = statistics.median(walls[1:])                    # the first is the warm-up
        rows[f"onboard_{navigation}"] = {"median_wall_s": med, "walls_s": walls[1:], "steps_per_s": steps / med}
    print(f"\nthe endpoint's physics step with the onboard autopilot (ANITSMC, HOLD, ODIN at {_DT:g} s), "
          "as fast as it goes:", file=stream)
    print("| navigation | steps/s | real-time factor | target |", file=stream)
    print("|---|---|---|---|", file=stream)
    for name, r in rows.items():
        target = f">= {STEPS_TARGET:,.0f} steps/s: {'met' if r['steps_per_s'] >= STEPS_TARGET else 'NOT met'}" \
            if name == "onboard_ins" else "-"
        print(f"| {name.split('_')[1]} | {r['steps_per_s']:,.0f} | {r['steps_per_s'] * _DT:.1f}x | {target} |",
              file=stream)
    return rows
