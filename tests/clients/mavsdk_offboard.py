"""Offboard through MAVSDK-Python's Offboard plugin: arm, stream a position setpoint
(``set_position_ned``), start offboard, wait until the vehicle reports itself within 0.2 m of
it, watch it hold there, stop offboard and disarm; print what it saw as one JSON line. Run by
tests/test_ground_stations.py in a process of its own, with a timeout.

Arguments: the connection URL, then the setpoint as NORTH,EAST,DOWN,YAW_DEG.
"""

import json
import math
import sys
import time

from mavsdk.plugins.action import Action
from mavsdk.plugins.offboard import Offboard, PositionNedYaw
from mavsdk.plugins.telemetry import Telemetry
from mavsdk_connect import first_autopilot


def main(url, north, east, down, yaw_deg, limit_s=90.0, hold_s=5.0):
    seen = {}
    mavsdk, system = first_autopilot(url, seen)
    if system is None:
        return
    offboard, action, telemetry = Offboard(system), Action(system), Telemetry(system)
    time.sleep(1.5)
    seen["arm"] = str(action.arm())
    offboard.set_position_ned(PositionNedYaw(north, east, down, yaw_deg))      # streamed at 20 Hz from now on
    seen["start"] = str(offboard.start())
    seen["flight_mode"] = telemetry.flight_mode().name

    def distance():
        p = telemetry.position_velocity_ned().position
        return math.dist((p.north_m, p.east_m, p.down_m), (north, east, down)), [p.north_m, p.east_m, p.down_m]

    start, settled = time.monotonic(), None
    while time.monotonic() - start < limit_s:
        d, _ = distance()
        if d < 0.2:
            settled = time.monotonic() - start
            break
        time.sleep(0.2)
    seen["settled_after_s"] = settled
    worst = 0.0
    end = time.monotonic() + hold_s
    while settled is not None and time.monotonic() < end:          # it stays there
        worst = max(worst, distance()[0])
        time.sleep(0.2)
    seen["worst_while_holding_m"] = worst
    seen["reported"] = distance()[1]
    seen["stop"] = str(offboard.stop())
    seen["disarm"] = str(action.disarm())
    print(json.dumps(seen))
    sys.stdout.flush()


if __name__ == "__main__":
    main(sys.argv[1], *(float(v) for v in sys.argv[2].split(",")))
