"""Native MAVSDK 4.x (PyPI ``mavsdk`` >= 4, the ctypes binding of libmavsdk) against the SITL.

Sync API, as in MAVSDK's ``py/mavsdk/examples``: ``Mavsdk(Configuration...)``,
``add_any_connection("udpin://...")``, ``first_autopilot``, the ``Action`` / ``Mission`` /
``Telemetry`` plugin classes. The vehicle sends first to a non-default port (``udpout``) where
MAVSDK listens; the simulation runs at x8 real time in a background thread of this process.
Flight: health, arm, takeoff, mission upload (3 waypoints) and start while airborne, mission
finished, land, landed and disarmed.
"""

from __future__ import annotations

import math

import pytest

mavsdk = pytest.importorskip("mavsdk")
if not hasattr(mavsdk, "Mavsdk"):  # mavsdk < 4: the gRPC API (tests/test_mavsdk_grpc.py covers it)
    pytest.skip("needs the native mavsdk >= 4", allow_module_level=True)

from mavlink_util import free_udp_port  # noqa: E402
from mavlink_util import poll_until as until  # noqa: E402
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry  # noqa: E402

from sitl.run_loop import ServedVehicle  # noqa: E402

SPEEDUP = 8.0


def waypoint(lat: float, lon: float, alt: float) -> MissionItem:
    nan = float("nan")
    return MissionItem(
        latitude_deg=lat, longitude_deg=lon, relative_altitude_m=alt, speed_m_s=5.0, is_fly_through=True,
        gimbal_pitch_deg=nan, gimbal_yaw_deg=nan, camera_action=MissionItem.CameraAction.NONE,
        loiter_time_s=nan, camera_photo_interval_s=nan, acceptance_radius_m=nan, yaw_deg=nan,
        camera_photo_distance_m=nan, vehicle_action=MissionItem.VehicleAction.NONE,
    )  # fmt: skip


def fly(port: int, vehicle: ServedVehicle) -> dict:
    out: dict = {}
    sdk = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
    try:
        assert sdk.add_any_connection(f"udpin://127.0.0.1:{port}") == mavsdk.ConnectionResult.SUCCESS
        system = sdk.first_autopilot(60.0)
        assert system is not None, "no autopilot discovered within 60 s"
        out["autopilot"] = system.autopilot_type()
        action, mission, telemetry = Action(system), Mission(system), Telemetry(system)
        until(telemetry.health_all_ok, bool, 60, "health_all_ok")
        until(telemetry.health, lambda h: h.is_armable, 60, "is_armable")
        action.set_takeoff_altitude(6.0)
        out["takeoff_alt"] = action.get_takeoff_altitude()

        action.arm()
        until(telemetry.armed, bool, 10, "armed")
        action.takeoff()
        pos = until(telemetry.position, lambda p: p.relative_altitude_m > 5.0, 90, "relative altitude > 5 m")
        out["takeoff_reached"] = pos.relative_altitude_m
        until(telemetry.in_air, bool, 10, "in_air")

        home = telemetry.home()
        lat, lon = home.latitude_deg, home.longitude_deg
        plan = MissionPlan([waypoint(lat + 1e-4, lon, 8.0), waypoint(lat + 1e-4, lon + 1.5e-4, 8.0),
                            waypoint(lat, lon + 1.5e-4, 8.0)])  # fmt: skip
        mission.set_return_to_launch_after_mission(False)
        mission.upload_mission(plan)
        out["uploaded"] = [int(it.command) for it in vehicle.autopilot.mission]
        mission.start_mission()
        until(telemetry.flight_mode, lambda m: m == FlightMode.MISSION, 10, "flight mode MISSION")
        until(mission.is_mission_finished, bool, 120, "mission finished")
        progress = mission.mission_progress()
        out["progress"] = (progress.current, progress.total)
        pos = telemetry.position()
        out["end_offset_deg"] = (pos.latitude_deg - lat, pos.longitude_deg - (lon + 1.5e-4))

        action.land()
        until(telemetry.landed_state, lambda s: s == LandedState.ON_GROUND, 120, "landed")
        until(telemetry.armed, lambda a: not a, 60, "disarmed after landing")
        out["landed_alt"] = telemetry.position().relative_altitude_m
    finally:
        sdk.destroy()
    return out


@pytest.mark.timeout(240)
def test_native_mavsdk_arm_takeoff_mission_land():
    port = free_udp_port()
    with ServedVehicle([f"udpout://127.0.0.1:{port}"], speedup=SPEEDUP) as v:
        out = fly(port, v)
    assert v.error is None, v.error
    assert out["autopilot"] == mavsdk.Autopilot.PX4
    assert out["takeoff_alt"] == pytest.approx(6.0)
    assert out["takeoff_reached"] > 5.0
    assert out["uploaded"] == [16, 178] * 3  # each waypoint with its speed: WP, DO_CHANGE_SPEED
    assert out["progress"] == (3, 3)
    dlat, dlon = out["end_offset_deg"]
    assert math.hypot(dlat, dlon) < 5e-5  # ended near the last waypoint (~5 m)
    assert abs(out["landed_alt"]) < 1.0
    assert not v.autopilot.armed
