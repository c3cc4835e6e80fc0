#!/usr/bin/env python3
"""Take off, hover, land: classic MAVSDK-Python API (gRPC), like MAVSDK-Python's ``takeoff_and_land.py``.

Connect, print the vehicle's status texts, wait for a global position and home, arm, take off to
the vehicle's takeoff altitude (``MIS_TAKEOFF_ALT``; ``--altitude`` sets it first), hover for
``--hover`` seconds of *vehicle* time once there (the upstream example sleeps 10 s of wall time;
waiting on telemetry also works at ``sitl run --speedup N``), land and wait until landed.

    sitl run
    python examples/mavsdk_takeoff_land.py                       # udpin://0.0.0.0:14540
    python examples/mavsdk_takeoff_land.py udpin://0.0.0.0:14541 --grpc-port 50052

Needs ``pip install mavsdk-grpc`` (or ``mavsdk<4``). Exits 0 after the landing, 1 otherwise.
"""

from __future__ import annotations

import argparse
import asyncio
import sys

try:  # mavsdk-grpc >= 4
    from mavsdk_grpc import System
except ImportError:  # mavsdk < 4
    from mavsdk import System


async def print_status_text(drone: System) -> None:
    async for status_text in drone.telemetry.status_text():
        print(f"Status: {status_text.type}: {status_text.text}", flush=True)


async def run(url: str, grpc_port: int, altitude: float | None, hover_s: float) -> None:
    drone = System(port=grpc_port)
    await drone.connect(system_address=url)
    status_text_task = asyncio.ensure_future(print_status_text(drone))

    print("Waiting for drone to connect...", flush=True)
    async for state in drone.core.connection_state():
        if state.is_connected:
            print("-- Connected to drone!", flush=True)
            break

    print("Waiting for drone to have a global position estimate...", flush=True)
    async for health in drone.telemetry.health():
        if health.is_global_position_ok and health.is_home_position_ok:
            print("-- Global position estimate OK", flush=True)
            break

    if altitude is not None:
        await drone.action.set_takeoff_altitude(altitude)
    target = await drone.action.get_takeoff_altitude()

    print("-- Arming", flush=True)
    await drone.action.arm()
    print(f"-- Taking off to {target:.1f} m", flush=True)
    await drone.action.takeoff()

    async for pos in drone.telemetry.position():
        if pos.relative_altitude_m > target - 0.5:
            break
    print(f"-- At {pos.relative_altitude_m:.1f} m, hovering {hover_s:g} s", flush=True)
    t0 = None
    async for t_us in drone.telemetry.unix_epoch_time():  # the vehicle's clock (SYSTEM_TIME, 1 Hz)
        t0 = t_us if t0 is None else t0
        if (t_us - t0) * 1e-6 >= hover_s:
            break

    print("-- Landing", flush=True)
    await drone.action.land()
    async for in_air in drone.telemetry.in_air():
        if not in_air:
            break
    status_text_task.cancel()
    print("-- Landed", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("url", nargs="?", default="udpin://0.0.0.0:14540", help="MAVSDK connection URL")
    ap.add_argument("--grpc-port", type=int, default=50051, help="port of the bundled mavsdk_server")
    ap.add_argument("--altitude", type=float, default=None, help="takeoff altitude [m] (MIS_TAKEOFF_ALT)")
    ap.add_argument("--hover", type=float, default=10.0, help="hover time [s of vehicle time]")
    ap.add_argument("--timeout", type=float, default=600.0, help="give up after this many seconds")
    args = ap.parse_args()
    try:
        asyncio.run(asyncio.wait_for(run(args.url, args.grpc_port, args.altitude, args.hover), args.timeout))
    except asyncio.TimeoutError:  # noqa: UP041  (not the builtin before Python 3.11)
        print(f"-- Timed out after {args.timeout:g} s", file=sys.stderr)
        return 1
    except Exception as exc:  # ActionError ...: say what was refused
        print(f"-- Failed: {exc!r}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
