"""An example user test with the ``sitl`` fixture (copy it into your repository's tests/).

"This mission with a 0.5 kg payload lands with at least 20 % battery": the fixture serves the
default quad over MAVLink on this test's own ports (20 x real time); the test uploads the mission
of ``square.waypoints`` (QGC WPL 110: takeoff to 10 m, a 50 m square, return to launch) with plain
pymavlink, arms, starts it, and waits until the vehicle has landed. Then it stops the simulator and
checks the flight's requirements: state of charge at touchdown at least 20 %, bus never below
10.0 V, no crash. Any MAVSDK script does the same with ``sitl.mavsdk_url``.

``PAYLOAD_KG=10 pytest`` makes it fail on demand: the vehicle cannot lift 10 kg, never takes off,
and the failure says so in one line::

    AssertionError: requirement not met: landing state of charge not measured (required 20.0 %)
    (never took off); ... touchdown speed 0.00 m/s <= allowed 2.00 m/s (battery cut off in flight; ...)
"""

import os
import time
from pathlib import Path

import pytest
from pymavlink import mavutil, mavwp

PAYLOAD_KG = float(os.environ.get("PAYLOAD_KG", "0.5"))
MISSION = Path(__file__).with_name("square.waypoints")
MISSION_TIME_LIMIT_S = 400.0  # [s] of simulated time: the mission takes about 120 s
TAKEOFF_LIMIT_S = 60.0  # [s] of simulated time to leave the ground
MAV_LANDED_STATE_ON_GROUND = 1


def _wait(conn, type_, cond=lambda _m: True, timeout=60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=type_, blocking=True, timeout=0.5)
        if msg is not None and cond(msg):
            return msg
    raise AssertionError(f"no {type_} within {timeout:g} s")


def _command(conn, command, *params):
    conn.mav.command_long_send(conn.target_system, 1, command, 0, *(list(params) + [0.0] * (7 - len(params))))
    ack = _wait(conn, "COMMAND_ACK", lambda a: a.command == command, 20.0)
    assert ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED, f"command {command} refused ({ack.result})"


def _upload_mission(conn, path):
    """The MAVLink mission protocol: MISSION_COUNT, then answer each MISSION_REQUEST(_INT)."""
    wp = mavwp.MAVWPLoader(target_system=conn.target_system, target_component=1)
    wp.load(str(path))
    conn.mav.mission_count_send(conn.target_system, 1, wp.count())
    while True:
        msg = _wait(conn, ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], timeout=20.0)
        if msg.get_type() == "MISSION_ACK":
            assert msg.type == mavutil.mavlink.MAV_MISSION_ACCEPTED, f"mission refused ({msg.type})"
            return
        conn.mav.send(wp.wp(msg.seq))


def _fly_mission(sitl):
    conn = mavutil.mavlink_connection(sitl.pymavlink_url, source_system=255)
    try:
        conn.wait_heartbeat(timeout=90)  # the vehicle sends first, to this test's port
        prearm = mavutil.mavlink.MAV_SYS_STATUS_PREARM_CHECK
        _wait(conn, "SYS_STATUS", lambda s: s.onboard_control_sensors_health & prearm, 90.0)
        _upload_mission(conn, MISSION)
        _command(conn, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        _command(conn, mavutil.mavlink.MAV_CMD_MISSION_START, 0, 0)
        # until it is back on the ground after flying, or the mission's time is up (simulated time)
        flew = False
        while True:
            msg = _wait(conn, ["EXTENDED_SYS_STATE", "SYSTEM_TIME"], timeout=90.0)
            if msg.get_type() == "SYSTEM_TIME":
                t_s = msg.time_boot_ms / 1000.0
                if t_s > MISSION_TIME_LIMIT_S or (not flew and t_s > TAKEOFF_LIMIT_S):
                    return  # the requirements below say what went wrong
                continue
            on_ground = msg.landed_state == MAV_LANDED_STATE_ON_GROUND
            flew = flew or not on_ground
            if flew and on_ground:
                return
    finally:
        conn.close()


@pytest.mark.sitl(scenario="hover", seed=1, speedup=20, payload_kg=PAYLOAD_KG)
def test_mission_with_payload_lands_with_reserve(sitl):
    _fly_mission(sitl)
    result = sitl.stop()  # Ctrl-C the simulator: its log is flushed, its summary read
    result.assert_requirements(landing_soc_pct=20.0, min_voltage_v=10.0)
