#!/usr/bin/env python3
"""The same 3-waypoint mission with return to launch, native MAVSDK 4.x Python API (``pip install mavsdk``).

Written like MAVSDK's ``py/mavsdk/examples/mission.py`` (the synchronous API: no gRPC, no server
process): connect, wait for the autopilot and its health, upload three waypoints (25 m, 10 m/s,
fly-through) with return-to-launch after the mission, arm, start, and return once the vehicle has
landed and disarmed.

    sitl run
    python examples/mavsdk_native_mission.py                      # udpin://0.0.0.0:14540
    python examples/mavsdk_native_mission.py udpin://0.0.0.0:14541   # sitl run --instance 1

Exits 0 after the landing, 1 on a timeout or a refused command.
"""

from __future__ import annotations

import argparse
import sys
import time

from mavsdk import ComponentType, Configuration, Mavsdk, MavsdkError
from mavsdk.plugins.action import Action
from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan
from mavsdk.plugins.telemetry import Telemetry

WAYPOINTS = [  # as in mavsdk_mission.py
    (47.398039859999997, 8.5455725400000002),
    (47.398036222362471, 8.5450146439425509),
    (47.397825620791885, 8.5450092830163271),
]


def make_mission_item(lat: float, lon: float) -> MissionItem:
    nan = float("nan")
    item = MissionItem()
    item.latitude_deg = lat
    item.longitude_deg = lon
    item.relative_altitude_m = 25.0
    item.speed_m_s = 10.0
    item.is_fly_through = True
    item.gimbal_pitch_deg = nan
    item.gimbal_yaw_deg = nan
    item.camera_action = MissionItem.CameraAction.NONE
    item.loiter_time_s = nan
    item.camera_photo_interval_s = nan
    item.acceptance_radius_m = nan
    item.yaw_deg = nan
    item.camera_photo_distance_m = nan
    item.vehicle_action = MissionItem.VehicleAction.NONE
    return item


def wait_until(what: str, condition, deadline: float) -> None:
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out waiting for {what}")
        time.sleep(0.1)


def fly(url: str, deadline: float) -> None:
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        mavsdk.add_any_connection(url)
        print("Waiting for system...", flush=True)
        drone = mavsdk.first_autopilot(max(1.0, deadline - time.monotonic()))
        if drone is None:
            raise TimeoutError("no autopilot found")
        print("Found autopilot system!", flush=True)

        action = Action(drone)
        mission = Mission(drone)
        telemetry = Telemetry(drone)

        def mission_progress_callback(progress, user_data=None):
            print(f"Mission progress: {progress.current}/{progress.total}", flush=True)

        mission.subscribe_mission_progress(mission_progress_callback)

        print("Waiting for system to be ready", flush=True)
        wait_until("health", telemetry.health_all_ok, deadline)
        print("System ready", flush=True)

        print("Uploading mission...", flush=True)
        mission.set_return_to_launch_after_mission(True)
        mission.upload_mission(MissionPlan([make_mission_item(lat, lon) for lat, lon in WAYPOINTS]))

        print("Arming...", flush=True)
        action.arm()
        print("Starting mission...", flush=True)
        mission.start_mission()

        wait_until("take-off", telemetry.in_air, deadline)
        wait_until("the landing", lambda: not telemetry.in_air(), deadline)
        wait_until("disarm", lambda: not telemetry.armed(), deadline)
        print("Landed and disarmed, exiting.", flush=True)
    finally:
        mavsdk.destroy()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("url", nargs="?", default="udpin://0.0.0.0:14540", help="MAVSDK connection URL")
    ap.add_argument("--timeout", type=float, default=600.0, help="give up after this many seconds")
    args = ap.parse_args()
    try:
        fly(args.url, time.monotonic() + args.timeout)
    except (TimeoutError, MavsdkError) as exc:
        print(f"Failed: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
