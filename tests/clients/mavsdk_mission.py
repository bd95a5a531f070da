"""A mission through MAVSDK-Python's Mission plugin: upload four waypoints at 1-5 m depth,
download them, arm, start the mission and follow its progress to the end; print what it saw as
one JSON line. Run by tests/test_ground_stations.py in a process of its own, with a timeout.

Arguments: the connection URL, then the waypoints as LAT,LON,DEPTH triples.
"""

import json
import math
import sys
import time

from mavsdk.plugins.action import Action
from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan
from mavsdk.plugins.telemetry import Telemetry
from mavsdk_connect import first_autopilot


def item(lat, lon, depth):
    nan = math.nan
    return MissionItem(latitude_deg=lat, longitude_deg=lon, relative_altitude_m=-depth, speed_m_s=nan,
                       is_fly_through=False, gimbal_pitch_deg=nan, gimbal_yaw_deg=nan,
                       camera_action=MissionItem.CameraAction.NONE, loiter_time_s=nan, camera_photo_interval_s=nan,
                       acceptance_radius_m=0.3, yaw_deg=nan, camera_photo_distance_m=nan,
                       vehicle_action=MissionItem.VehicleAction.NONE)


def _row(i):
    return [i.latitude_deg, i.longitude_deg, i.relative_altitude_m, i.acceptance_radius_m]


def main(url, points, limit_s=150.0):
    seen = {}
    mavsdk, system = first_autopilot(url, seen)
    if system is None:
        return
    mission, action, telemetry = Mission(system), Action(system), Telemetry(system)
    time.sleep(1.5)
    plan = MissionPlan(mission_items=[item(*p) for p in points])
    seen["upload"] = str(mission.upload_mission(plan))
    got = mission.download_mission()
    seen["uploaded"] = [_row(i) for i in plan.mission_items]
    seen["downloaded"] = [_row(i) for i in got.mission_items] if hasattr(got, "mission_items") else str(got)
    seen["arm"] = str(action.arm())
    seen["start"] = str(mission.start_mission())
    time.sleep(1.0)
    seen["flight_mode"] = telemetry.flight_mode().name
    progress, start = [], time.monotonic()
    while time.monotonic() - start < limit_s:
        p = mission.mission_progress()
        progress.append([p.current, p.total])
        if p.total and p.current >= p.total:
            break
        time.sleep(0.5)
    seen["progress"] = progress[-1] if progress else None
    seen["finished"] = bool(mission.is_mission_finished())
    seen["disarm"] = str(action.disarm())
    print(json.dumps(seen))
    sys.stdout.flush()


if __name__ == "__main__":
    main(sys.argv[1], [tuple(float(v) for v in a.split(",")) for a in sys.argv[2:]])
