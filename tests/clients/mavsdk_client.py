"""A ground station through MAVSDK-Python (its C library, in this process): connect to a vehicle,
read its telemetry and parameters, arm, switch to HOLD, disarm; print what it saw as one JSON
line. Run by tests/test_ground_stations.py in a process of its own, with a timeout."""

import json
import sys
import time

from mavsdk.plugins.action import Action
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import Telemetry
from mavsdk_connect import first_autopilot


def main(url):
    seen = {}
    mavsdk, system = first_autopilot(url, seen)
    if system is None:
        return
    telemetry, action, param = Telemetry(system), Action(system), Param(system)
    time.sleep(2.0)                                 # a second of streams, a heartbeat or two
    att, pv, odo = telemetry.attitude_euler(), telemetry.position_velocity_ned(), telemetry.odometry()
    health = telemetry.health()
    seen.update({
        "armed_before": bool(telemetry.armed()), "flight_mode": telemetry.flight_mode().name,
        "attitude": [att.roll_deg, att.pitch_deg, att.yaw_deg],
        "position_ned": [pv.position.north_m, pv.position.east_m, pv.position.down_m],
        "odometry_time_usec": odo.time_usec, "odometry_position": [odo.position_body.x_m, odo.position_body.y_m,
                                                                   odo.position_body.z_m],
        "is_armable": bool(health.is_armable), "is_global_position_ok": bool(health.is_global_position_ok),
        "is_home_position_ok": bool(health.is_home_position_ok),
        "battery_percent": telemetry.battery().remaining_percent,
    })
    params = param.get_all_params()
    seen["params"] = {p.name: p.value for p in params.float_params}
    seen["arm"] = str(action.arm())
    time.sleep(1.2)
    seen["armed_after"] = bool(telemetry.armed())
    seen["hold"] = str(action.hold())
    time.sleep(1.2)
    seen["flight_mode_after_hold"] = telemetry.flight_mode().name
    seen["disarm"] = str(action.disarm())
    time.sleep(1.2)
    seen["armed_end"] = bool(telemetry.armed())
    print(json.dumps(seen))
    sys.stdout.flush()


if __name__ == "__main__":
    main(sys.argv[1])
