"""Real PX4 SITL on this physics: ``sitl run --autopilot px4`` + ``bin/px4`` + a MAVSDK mission.

Runs when ``PX4_BIN`` points at a PX4 v1.16 SITL binary (``build/px4_sitl_default/bin/px4``; PX4 is
on no package registry, it is built from source), skipped otherwise. Exactly the README's steps,
stock PX4 parameters: the simulator is started for instance N (1..9, never the default 0), PX4 with
the line the simulator prints, MAVSDK on udp 14540+N. The flight: health OK, arm, take off, a
3-waypoint mission with return to launch after it, PX4 lands and disarms. Throughout, PX4's battery
(MAVSDK telemetry, from PX4's own BATTERY_STATUS stream) must be this simulator's 3-cell pack.

``PX4_SPEED_FACTOR`` (default 2) sets ``--speed-factor`` and PX4's ``PX4_SIM_SPEED_FACTOR``.
"""

from __future__ import annotations

import math
import os
import random
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from mavlink_util import poll_until, port_free, stop_px4_and_simulator

PX4_BIN = os.environ.get("PX4_BIN", "")
pytestmark = [
    pytest.mark.px4,
    pytest.mark.skipif(
        not (PX4_BIN and os.access(PX4_BIN, os.X_OK)),
        reason="PX4_BIN does not point at a PX4 SITL binary (build/px4_sitl_default/bin/px4)",
    ),
]
SPEED = float(os.environ.get("PX4_SPEED_FACTOR", "2"))


def _pick_instance() -> int:
    """An instance 1..9 whose ports are all free (PX4 maps instances > 9 onto one API port)."""
    for inst in random.sample(range(1, 10), 9):
        tcp = [4560 + inst]
        udp = [14540 + inst, 14580 + inst, 14030 + inst, 14280 + inst, 18570 + inst, 13030 + inst]
        if all(port_free(socket.SOCK_STREAM, p) for p in tcp) and all(
            port_free(socket.SOCK_DGRAM, p) for p in udp
        ):
            return inst
    pytest.skip("no PX4 instance 1..9 with free ports")


def until(fn, cond, timeout_s: float, what: str, every=None):
    """Poll ``fn()`` every 0.1 s until ``cond`` holds; ``every(value)`` is called on each poll."""
    return poll_until(fn, cond, timeout_s, what, every, period=0.1)


@pytest.mark.timeout(900)
def test_px4_flies_a_mavsdk_mission_with_rtl_on_this_physics():
    mavsdk = pytest.importorskip("mavsdk")
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.mission import Mission, MissionError, MissionItem, MissionPlan, MissionResult
    from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry

    # what MAVSDK may make of PX4's MAV_RESULT_TEMPORARILY_REJECTED to the mode change
    TEMPORARILY_REJECTED = (MissionResult.BUSY, MissionResult.DENIED)
    MISSION_NOT_AVAILABLE = "Switching to Mission is currently not available"  # Commander::printRejectMode

    inst = _pick_instance()
    work = Path(tempfile.mkdtemp(prefix="px4sitl-"))
    etc = Path(PX4_BIN).resolve().parent.parent / "etc"
    sim = subprocess.Popen(
        [sys.executable, "-m", "sitl", "run", "--autopilot", "px4", "--instance", str(inst)]
        + ["--speed-factor", f"{SPEED:g}", "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    px4 = None
    out: dict = {}
    batteries: list = []
    try:
        deadline = time.monotonic() + 60
        while port_free(socket.SOCK_STREAM, 4560 + inst):  # the simulator listens once it is compiled
            assert sim.poll() is None, sim.communicate()[1]
            assert time.monotonic() < deadline, "simulator did not listen within 60 s"
            time.sleep(0.2)
        env = dict(os.environ, PX4_SIM_MODEL="none_iris", PX4_PARAM_SIM_BAT_ENABLE="0")
        env["PX4_SIM_SPEED_FACTOR"] = f"{SPEED:g}"
        px4 = subprocess.Popen(
            [PX4_BIN, "-i", str(inst), "-d", str(etc)],
            cwd=work,
            env=env,
            stdout=open(work / "px4.log", "w"),  # noqa: SIM115 (closed with the process)
            stderr=subprocess.STDOUT,
        )
        gcs = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
        sdk = mavsdk.Mavsdk(gcs)
        try:
            connected = sdk.add_any_connection(f"udpin://127.0.0.1:{14540 + inst}")
            assert connected == mavsdk.ConnectionResult.SUCCESS
            system = sdk.first_autopilot(120.0)
            assert system is not None, "MAVSDK found no autopilot on udp 14540+N within 120 s"
            action, mission, telemetry = Action(system), Mission(system), Telemetry(system)

            # every BATTERY_STATUS MAVSDK gets (polling telemetry.battery() would see only the latest)
            telemetry.subscribe_battery(lambda b, _ud: batteries.append(b))
            status_texts: list[str] = []
            telemetry.subscribe_status_text(lambda st, _ud: status_texts.append(st.text))

            def watch(_value) -> None:
                pass

            t0 = time.monotonic()
            until(telemetry.health_all_ok, bool, 180, "health_all_ok", watch)
            out["health_ok_after_s"] = time.monotonic() - t0
            action.set_takeoff_altitude(10.0)
            action.arm()
            until(telemetry.armed, bool, 20, "armed")
            action.takeoff()
            until(telemetry.position, lambda p: p.relative_altitude_m > 9.0, 120 / SPEED + 30, "10 m", watch)
            home = telemetry.home()
            lat, lon = home.latitude_deg, home.longitude_deg
            nan = float("nan")

            def wp(dlat: float, dlon: float) -> MissionItem:
                return MissionItem(
                    latitude_deg=lat + dlat, longitude_deg=lon + dlon, relative_altitude_m=10.0,
                    speed_m_s=5.0, is_fly_through=False, gimbal_pitch_deg=nan, gimbal_yaw_deg=nan,
                    camera_action=MissionItem.CameraAction.NONE, loiter_time_s=nan,
                    camera_photo_interval_s=nan, acceptance_radius_m=1.0, yaw_deg=nan,
                    camera_photo_distance_m=nan, vehicle_action=MissionItem.VehicleAction.NONE,
                )  # fmt: skip

            points = [(2.7e-4, 0.0), (2.7e-4, 4.0e-4), (0.0, 4.0e-4)]  # ~30 m legs
            mission.set_return_to_launch_after_mission(True)
            mission.upload_mission(MissionPlan([wp(*p) for p in points]))
            # PX4 acknowledges the upload (MISSION_ACK) before its navigator has checked the new
            # mission (feasibility -> mission_result.valid) and its commander, at 10 Hz, has cleared
            # auto_mission_missing; until then the switch to Mission is refused (MAV_RESULT_
            # TEMPORARILY_REJECTED: "retrying later should work", and PX4 says "Switching to Mission is
            # currently not available"). PX4 v1.16 sends no other sign that the check is done (the
            # MISSION_CURRENT mission_id is the upload's CRC), and MAVSDK 4.1's start_mission returned
            # success for the refused switch, so: start, watch the flight mode, and ask again only
            # when PX4 said exactly that; anything else fails the test
            refusals = []
            for attempt in range(1, 11):
                said_before = len(status_texts)
                try:
                    mission.start_mission()
                except MissionError as exc:
                    if exc.result not in TEMPORARILY_REJECTED:
                        raise
                try:
                    until(telemetry.flight_mode, lambda m: m == FlightMode.MISSION, 2, "flight mode MISSION")
                    break
                except AssertionError:
                    said = status_texts[said_before:]
                    if attempt == 10 or not any(MISSION_NOT_AVAILABLE in t for t in said):
                        raise AssertionError(f"PX4 did not switch to Mission; it said {said}") from None
                    refusals.append(attempt)
            out["mission_start_refusals"] = refusals
            closest = [math.inf] * len(points)

            def track(_value) -> None:
                watch(_value)
                pos = telemetry.position()
                for k, (dlat, dlon) in enumerate(points):
                    dn = (pos.latitude_deg - lat - dlat) * 111_200.0
                    de = (pos.longitude_deg - lon - dlon) * 111_200.0 * math.cos(math.radians(lat))
                    closest[k] = min(closest[k], math.hypot(dn, de))

            until(telemetry.flight_mode, lambda m: m == FlightMode.RETURN_TO_LAUNCH, 400 / SPEED + 60, "RTL",
                  track)  # fmt: skip
            out["closest_m"] = closest
            on_ground = LandedState.ON_GROUND
            until(telemetry.landed_state, lambda s: s == on_ground, 400 / SPEED + 60, "landed", watch)
            until(telemetry.armed, lambda a: not a, 60, "disarmed after landing", watch)
            pos = telemetry.position()
            dn = (pos.latitude_deg - lat) * 111_200.0
            de = (pos.longitude_deg - lon) * 111_200.0 * math.cos(math.radians(lat))
            out["landed_from_home_m"] = math.hypot(dn, de)
        finally:
            sdk.destroy()
    finally:
        _sim_out, sim_err, px4_log = stop_px4_and_simulator(px4, sim, work)
        print(f"PX4 instance {inst}, speed factor {SPEED:g}; results: {out}")
        print("simulator log:\n" + sim_err[-3000:])
        print("PX4 log (tail):\n" + px4_log[-3000:])
    # PX4 streams the MAVLink battery as id 255 (its battery_status.id - 1, with id 0 as
    # handle_message_battery_status leaves it); until the first BATTERY_STATUS, MAVSDK reports
    # SYS_STATUS's battery fields as id 0 (PX4 has no battery yet: 65535 mV, shown as 65.5 V)
    connected = [b for b in batteries if 0 < b.voltage_v < 60]
    assert {b.id for b in connected} == {255}, {(b.id, b.temperature_degc) for b in connected}
    volts = [b.voltage_v for b in connected]
    assert volts, "PX4 reported no battery"
    # this simulator's 3S pack (12.6 V full, 9 V cut-off), never PX4's own 4-cell simulator (16.8 V)
    assert 9.0 < min(volts) and max(volts) < 12.8, (min(volts), max(volts))
    # PX4's own stream says 25 degC (it read our field as degC: no more -121 degC), and only it:
    # our BATTERY_STATUS goes to a PX4 MAVLink instance without forwarding, so MAVSDK never gets
    # it (forwarded by the payload link, its field read 0.25 degC) (the pack warms in flight)
    temps = {round(b.temperature_degc, 2) for b in connected if math.isfinite(b.temperature_degc)}
    assert temps and all(20.0 <= t <= 60.0 for t in temps), temps
    assert max(out["closest_m"]) < 2.0, out["closest_m"]
    assert out["landed_from_home_m"] < 3.0
    assert "parameters for the MAVLink battery are in place" in sim_err
    assert "MAVLink instance of its own" in sim_err
