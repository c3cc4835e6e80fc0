"""Failure injection as PX4 v1.16 does it (SYS_FAILURE_EN, MAV_CMD_INJECT_FAILURE) with the consequence
in the autopilot: the motor failure detector (sitl/autopilot/failure_detector.py) and COM_ACT_FAIL_ACT.

A pymavlink ground station does what MAVSDK's failure_injection.py example does: SYS_FAILURE_EN 1,
take off, inject motor 1 off (FAILURE_UNIT_SYSTEM_MOTOR 101, FAILURE_TYPE_OFF 1, instance 1).
"""

from __future__ import annotations

import math
import os

from mavlink_util import command_long, free_udp_port, wait_for

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from bridges.mavlink import codec  # noqa: E402
from sitl.autopilot.failure_detector import FailureDetector  # noqa: E402
from sitl.autopilot.params import ParameterStore  # noqa: E402
from sitl.autopilot.state import FlightState  # noqa: E402
from sitl.run_loop import ServedVehicle  # noqa: E402


def _set_int(conn, name: str, value: int) -> None:
    conn.mav.param_set_send(1, 1, name.encode(), codec.param_to_wire(value, 6), 6)
    echo = wait_for(conn, "PARAM_VALUE", lambda m: m.param_id == name, 10)
    assert echo is not None and round(codec.param_from_wire(echo.param_value, 6)) == value


def test_motor_off_is_denied_until_sys_failure_en_then_detected_and_terminated():
    port = free_udp_port()
    with ServedVehicle([f"udpout://127.0.0.1:{port}"], speedup=4) as v:
        conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=245,
                                          source_component=190, dialect="common")  # fmt: skip
        assert wait_for(conn, "HEARTBEAT", lambda m: m.get_srcSystem() == 1, 20) is not None
        denied = command_long(conn, 420, 101, 1, 1)
        assert denied is not None and denied.result == 2  # SYS_FAILURE_EN 0 (default): DENIED
        _set_int(conn, "SYS_FAILURE_EN", 1)
        _set_int(conn, "COM_ACT_FAIL_ACT", 4)  # terminate on a detected motor failure
        assert command_long(conn, 400, 1).result == 0
        assert command_long(conn, 22, 0, 0, 0, math.nan, math.nan, math.nan, 10.0).result == 0
        assert wait_for(conn, "GLOBAL_POSITION_INT", lambda m: m.relative_alt > 9000, 60) is not None
        assert command_long(conn, 420, 101, 1, 1).result == 0
        detected = wait_for(conn, "STATUSTEXT", lambda m: "Motor failure detected: motor 1" in m.text, 10)
        disarmed = wait_for(conn, "HEARTBEAT", lambda m: m.get_srcSystem() == 1 and not m.base_mode & 128, 10)
        failed = list(v.sim.motor_failed)
    assert v.error is None
    assert failed == [True, False, False, False]
    assert detected is not None
    assert disarmed is not None  # COM_ACT_FAIL_ACT 4: flight termination (motors off)
    assert v.autopilot.failsafe["motor_failure"]


def test_motor_failure_with_the_default_action_only_warns():
    class _Est:
        projection = None

    st = FlightState(ParameterStore(), _Est())
    st.armed = True
    fd = FailureDetector(st)
    new: list[int] = []
    for t_ms in range(0, 300, 20):  # motor 2 stops drawing current at 0.5 throttle
        st.time_us = t_ms * 1000
        new = fd.update([5.0, 5.0 if t_ms < 100 else 0.0, 5.0, 5.0], [0.5] * 4)
        if new:
            break
    assert new == [1] and 200_000 < st.time_us <= 240_000  # after FD_ACT_MOT_TOUT 100 ms
    mode, terminate = fd.reaction(new, flying=True)
    assert (mode, terminate) == (None, False)  # COM_ACT_FAIL_ACT 0: warning only (PX4's default)
    assert any("Motor failure detected: motor 2" in text for _s, text in st.events)
