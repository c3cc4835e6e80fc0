"""The served vehicle in real time (x1): wall-clock heartbeat, sim time tracking wall time, and a
takeoff commanded with pymavlink (issue 4 item 8; the other client tests run at speed-up)."""

from __future__ import annotations

import time

from mavlink_util import command_long, free_udp_port, wait_for
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from sitl.run_loop import ServedVehicle


def test_real_time_heartbeat_clock_and_takeoff():
    port = free_udp_port()
    with ServedVehicle([f"udpin://127.0.0.1:{port}"], speedup=1.0) as v:
        m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=245, source_component=190)
        try:
            m.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            first = wait_for(m, "HEARTBEAT", lambda h: h.get_srcComponent() == 1)
            assert first is not None
            # heartbeats at 1 Hz of wall time; sim time (ATTITUDE time_boot_ms) advances with wall time
            t0 = time.monotonic()
            a0 = wait_for(m, "ATTITUDE")
            beats = 0
            while time.monotonic() - t0 < 3.0:
                hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
                if hb is not None and hb.get_srcComponent() == 1:
                    beats += 1
            a1 = wait_for(m, "ATTITUDE")
            wall_ms = (time.monotonic() - t0) * 1e3
            assert 2 <= beats <= 4
            sim_ms = a1.time_boot_ms - a0.time_boot_ms
            assert 0.7 * wall_ms < sim_ms < 1.1 * wall_ms  # real time (a loaded machine may lag a bit)
            # a takeoff to 2 m (MAVProxy style: p7 relative) climbs in a few seconds of wall time
            bits = mavlink2.MAV_SYS_STATUS_PREARM_CHECK
            assert wait_for(m, "SYS_STATUS", lambda s: s.onboard_control_sensors_health & bits) is not None
            ack = command_long(m, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED
            ack = command_long(m, mavlink2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0)
            assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED
            pos = wait_for(m, "GLOBAL_POSITION_INT", lambda p: p.relative_alt > 1500, timeout=30)
            assert pos is not None, "no climb to 1.5 m within 30 s of real time"
        finally:
            m.close()
    assert v.error is None, v.error
