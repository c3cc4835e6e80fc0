#!/usr/bin/env python3
"""A 3-waypoint mission with return to launch, classic MAVSDK-Python API (gRPC, ``mavsdk_server``).

Written like MAVSDK-Python's ``examples/mission.py``: connect, watch the mission progress, upload
three waypoints (25 m, 10 m/s, fly-through) with return-to-launch after the mission, wait for a
global position and home, arm, start the mission, and return once the vehicle has landed.

    sitl run                              # in one terminal: the simulated quad, sending to 14540
    python examples/mavsdk_mission.py     # in another (default udpin://0.0.0.0:14540)
    python examples/mavsdk_mission.py udpin://0.0.0.0:14541 --grpc-port 50052   # sitl run --instance 1

The package: ``pip install mavsdk-grpc`` (imported as ``mavsdk_grpc``; from 4.0 the ``mavsdk`` name
is the native binding, see ``mavsdk_native_mission.py``), or ``mavsdk<4`` (the same API as
``mavsdk``). Exits 0 after the landing, 1 on a timeout or a refused command.
"""

from __future__ import annotations

import argparse
import asyncio
import sys

try:  # mavsdk-grpc >= 4
    from mavsdk_grpc import System
    from mavsdk_grpc.mission import MissionItem, MissionPlan
except ImportError:  # mavsdk < 4: the same API under its old name
    from mavsdk import System
    from mavsdk.mission import MissionItem, MissionPlan

WAYPOINTS = [  # the upstream example's, around PX4's default home (Zurich)
    (47.398039859999997, 8.5455725400000002),
    (47.398036222362471, 8.5450146439425509),
    (47.397825620791885, 8.5450092830163271),
]


def mission_item(lat: float, lon: float) -> MissionItem:
    nan = float("nan")
    return MissionItem(lat, lon, 25, 10, True, nan, nan, MissionItem.CameraAction.NONE,
                       nan, nan, nan, nan, nan, MissionItem.VehicleAction.NONE)  # fmt: skip


async def print_mission_progress(drone: System) -> None:
    async for mission_progress in drone.mission.mission_progress():
        print(f"Mission progress: {mission_progress.current}/{mission_progress.total}", flush=True)


async def observe_is_in_air(drone: System) -> None:
    """Returns after the landing."""
    was_in_air = False
    async for is_in_air in drone.telemetry.in_air():
        if is_in_air:
            was_in_air = True
        if was_in_air and not is_in_air:
            return


async def run(url: str, grpc_port: int) -> None:
    drone = System(port=grpc_port)
    await drone.connect(system_address=url)

    print("Waiting for drone to connect...", flush=True)
    async for state in drone.core.connection_state():
        if state.is_connected:
            print("-- Connected to drone!", flush=True)
            break

    progress = asyncio.ensure_future(print_mission_progress(drone))
    landed = asyncio.ensure_future(observe_is_in_air(drone))

    mission_plan = MissionPlan([mission_item(lat, lon) for lat, lon in WAYPOINTS])
    await drone.mission.set_return_to_launch_after_mission(True)
    print("-- Uploading mission", flush=True)
    await drone.mission.upload_mission(mission_plan)

    print("Waiting for drone to have a global position estimate...", flush=True)
    async for health in drone.telemetry.health():
        if health.is_global_position_ok and health.is_home_position_ok:
            print("-- Global position estimate OK", flush=True)
            break

    print("-- Arming", flush=True)
    await drone.action.arm()
    print("-- Starting mission", flush=True)
    await drone.mission.start_mission()

    await landed
    progress.cancel()
    print("-- Landed", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("url", nargs="?", default="udpin://0.0.0.0:14540", help="MAVSDK connection URL")
    ap.add_argument("--grpc-port", type=int, default=50051, help="port of the bundled mavsdk_server")
    ap.add_argument("--timeout", type=float, default=600.0, help="give up after this many seconds")
    args = ap.parse_args()
    try:
        asyncio.run(asyncio.wait_for(run(args.url, args.grpc_port), args.timeout))
    except asyncio.TimeoutError:  # noqa: UP041  (not the builtin before Python 3.11)
        print(f"-- Timed out after {args.timeout:g} s", file=sys.stderr)
        return 1
    except Exception as exc:  # ActionError, MissionError, ...: say what was refused
        print(f"-- Failed: {exc!r}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
