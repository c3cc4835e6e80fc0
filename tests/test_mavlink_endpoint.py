"""MAVLink endpoint over real UDP sockets with raw pymavlink (non-default ports, speed-up x5).

Garbage and corrupt/truncated packets are counted and dropped; unknown commands are UNSUPPORTED;
commands are ACKed from 1/1 with the sender as target; a mission upload with a missing item ends
in a clean MISSION_ACK; parameters: count/index, byte-wise ints, out-of-range and NaN refused.
"""

from __future__ import annotations

import math
import os
import socket
import struct
import time

import pytest
from mavlink_util import command_long as command
from mavlink_util import free_udp_port as free_port
from mavlink_util import wait_for
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from bridges.mavlink import codec
from bridges.mavlink.links import LinkUrlError, parse_url
from sitl.run_loop import ServedVehicle

GCS_SYS, GCS_COMP = 245, 190
os.environ.setdefault("MAVLINK20", "1")  # mavutil: MAVLink 2 with the common dialect (ESC_* decode)
NAN = float("nan")


@pytest.fixture(scope="module")
def vehicle():
    port = free_port()
    with ServedVehicle([f"udpin://127.0.0.1:{port}"], speedup=5.0) as v:
        v.port = port
        yield v
    assert v.error is None, v.error


@pytest.fixture
def gcs(vehicle):
    m = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{vehicle.port}", source_system=GCS_SYS, source_component=GCS_COMP, dialect="common"
    )
    m.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=20)
    assert hb is not None, "no heartbeat from the vehicle"
    yield m
    m.close()


def test_url_parsing():
    assert str(parse_url("udpout://127.0.0.1:14540")) == "udpout://127.0.0.1:14540"
    assert parse_url("udp://:14540").scheme == "udpin"
    assert parse_url("tcpin://0.0.0.0:5760").port == 5760
    with pytest.raises(LinkUrlError):
        parse_url("serial:///dev/ttyS0:57600")
    with pytest.raises(LinkUrlError):
        parse_url("udpout://0.0.0.0:1")


def test_param_bytewise_round_trip():
    for v, t in (
        (3, codec.MAV_PARAM_TYPE_INT32),
        (-7, codec.MAV_PARAM_TYPE_INT32),
        (200, codec.MAV_PARAM_TYPE_UINT8),
    ):
        assert codec.param_from_wire(codec.param_to_wire(v, t), t) == v
    assert codec.param_to_wire(2.5, codec.MAV_PARAM_TYPE_REAL32) == 2.5
    assert codec.px4_custom_mode(4, 3) == 50593792


def test_heartbeat_identity(gcs):
    hb = wait_for(gcs, "HEARTBEAT", lambda h: h.get_srcComponent() == 1)
    assert hb.get_srcSystem() == 1 and hb.type == mavlink2.MAV_TYPE_QUADROTOR
    assert hb.autopilot == mavlink2.MAV_AUTOPILOT_PX4
    assert hb.base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.get_header().mlen >= 9 and gcs.mavlink20()


def test_garbage_is_counted_and_dropped(vehicle, gcs):
    stats = vehicle.endpoint.stats
    bad0, trunc0 = stats.rx_bad_frames, stats.rx_truncated
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.sendto(b"\x00\x01garbage bytes\xff" * 10, ("127.0.0.1", vehicle.port))
        good = mavlink2.MAVLink_command_long_message(1, 1, 31999, 0, 0, 0, 0, 0, 0, 0, 0)
        link = mavlink2.MAVLink(None, srcSystem=GCS_SYS, srcComponent=GCS_COMP)
        frame = bytearray(good.pack(link))
        sock.sendto(bytes(frame[: len(frame) // 2]), ("127.0.0.1", vehicle.port))  # truncated
        frame[-1] ^= 0xFF  # corrupt CRC
        sock.sendto(bytes(frame), ("127.0.0.1", vehicle.port))
        sock.sendto(struct.pack("<B", 0xFD) + b"\xff" * 300, ("127.0.0.1", vehicle.port))  # bogus length
    finally:
        sock.close()
    ack = command(gcs, mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED  # still alive
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and stats.rx_bad_frames + stats.rx_truncated < bad0 + trunc0 + 3:
        time.sleep(0.05)
    assert stats.rx_bad_frames > bad0
    assert stats.rx_truncated > trunc0
    assert vehicle.error is None


def test_unknown_command_unsupported_with_target(gcs):
    ack = command(gcs, 31999)  # MAV_CMD_USER_5
    assert ack is not None
    assert ack.result == mavlink2.MAV_RESULT_UNSUPPORTED
    assert (ack.get_srcSystem(), ack.get_srcComponent()) == (1, 1)
    assert (ack.target_system, ack.target_component) == (GCS_SYS, GCS_COMP)


def test_autopilot_version_capabilities(gcs):
    ack = command(gcs, mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
    v = wait_for(gcs, "AUTOPILOT_VERSION")
    assert v.capabilities & mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert v.capabilities & mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert v.capabilities & mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2


def test_set_message_interval_and_takeoff_nan_denied_on_ground(gcs):
    ack = command(gcs, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 245, 1e6)
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
    assert wait_for(gcs, "EXTENDED_SYS_STATE") is not None
    ack = command(gcs, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1e6)
    assert ack.result == mavlink2.MAV_RESULT_UNSUPPORTED
    # all-NaN takeoff while disarmed: refused now (DENIED) with a STATUSTEXT reason, never a crash
    ack = command(gcs, mavlink2.MAV_CMD_NAV_TAKEOFF, *[NAN] * 7)
    assert ack.result in (mavlink2.MAV_RESULT_DENIED, mavlink2.MAV_RESULT_TEMPORARILY_REJECTED)
    assert wait_for(gcs, "STATUSTEXT", lambda s: "akeoff" in s.text) is not None


def test_sys_status_health_and_home(gcs):
    bits = codec.SENSOR_GYRO | codec.SENSOR_ACCEL | codec.SENSOR_MAG | codec.SENSOR_GPS
    st = wait_for(gcs, "SYS_STATUS", lambda s: s.onboard_control_sensors_health & bits == bits, 15)
    assert st is not None and st.onboard_control_sensors_present & bits == bits
    ack = command(gcs, mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAVLINK_MSG_ID_HOME_POSITION)
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
    home = wait_for(gcs, "HOME_POSITION")
    assert abs(home.latitude * 1e-7 - 47.397742) < 1e-3
    bat = wait_for(gcs, "BATTERY_STATUS")
    assert bat is not None and 3000 < bat.voltages[0] < 4500 and bat.voltages[3] == 65535


def test_params_list_read_set(gcs):
    gcs.mav.param_request_list_send(1, 1)
    values = {}
    count = None
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline and (count is None or len(values) < count):
        pv = gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if pv is not None:
            count = pv.param_count
            values[pv.param_index] = pv
    assert count is not None and sorted(values) == list(range(count))
    by_name = {v.param_id: v for v in values.values()}
    assert by_name["MIS_TAKEOFF_ALT"].param_type == mavlink2.MAV_PARAM_TYPE_REAL32
    n_cells = by_name["BAT_N_CELLS"]
    assert n_cells.param_type == mavlink2.MAV_PARAM_TYPE_INT32
    assert codec.param_from_wire(n_cells.param_value, 6) == 3  # byte-wise, not a C cast

    gcs.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 7.5, mavlink2.MAV_PARAM_TYPE_REAL32)
    echo = wait_for(gcs, "PARAM_VALUE", lambda p: p.param_id == "MIS_TAKEOFF_ALT")
    assert echo.param_value == 7.5 and echo.param_type == mavlink2.MAV_PARAM_TYPE_REAL32
    for bad in (1e6, NAN):
        gcs.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", bad, mavlink2.MAV_PARAM_TYPE_REAL32)
        err = wait_for(gcs, "PARAM_ERROR", lambda p: p.param_id == "MIS_TAKEOFF_ALT")
        assert err is not None and err.error == 2  # MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
        echo = wait_for(gcs, "PARAM_VALUE", lambda p: p.param_id == "MIS_TAKEOFF_ALT")
        assert echo.param_value == 7.5  # unchanged
    gcs.mav.param_set_send(1, 1, b"BAT_N_CELLS", codec.param_to_wire(4, 6), mavlink2.MAV_PARAM_TYPE_INT32)
    echo = wait_for(gcs, "PARAM_VALUE", lambda p: p.param_id == "BAT_N_CELLS")
    assert codec.param_from_wire(echo.param_value, 6) == 4
    gcs.mav.param_set_send(1, 1, b"BAT_N_CELLS", codec.param_to_wire(3, 6), mavlink2.MAV_PARAM_TYPE_INT32)
    gcs.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
    err = wait_for(gcs, "PARAM_ERROR", lambda p: p.param_id == "NO_SUCH_PARAM")
    assert err is not None and err.error == 1


def _item(seq, lat, lon, alt, cmd=16):
    return mavlink2.MAVLink_mission_item_int_message(
        1, 1, seq, 6, cmd, int(seq == 0), 1, 0, 2, 0, NAN, round(lat * 1e7), round(lon * 1e7), alt, 0
    )


def test_mission_upload_download_and_missing_item(vehicle, gcs):
    lat0, lon0 = 47.397742, 8.545594
    wps = [(lat0 + 1e-4 * k, lon0, 10.0) for k in range(3)]
    # complete upload
    gcs.mav.mission_count_send(1, 1, 3, 0)
    for _ in range(3):
        req = wait_for(gcs, "MISSION_REQUEST_INT")
        assert req is not None
        gcs.mav.send(_item(req.seq, *wps[req.seq]))
    ack = wait_for(gcs, "MISSION_ACK")
    assert ack.type == mavlink2.MAV_MISSION_ACCEPTED and ack.mission_type == 0
    # download
    gcs.mav.mission_request_list_send(1, 1, 0)
    cnt = wait_for(gcs, "MISSION_COUNT")
    assert cnt.count == 3
    gcs.mav.mission_request_int_send(1, 1, 2, 0)
    it = wait_for(gcs, "MISSION_ITEM_INT", lambda i: i.seq == 2)
    assert it.x == round(wps[2][0] * 1e7) and it.frame == 6
    # upload with item 1 never sent: re-requested, then cancelled; the old mission is kept
    gcs.mav.mission_count_send(1, 1, 3, 0)
    req = wait_for(gcs, "MISSION_REQUEST_INT", lambda r: r.seq == 0)
    gcs.mav.send(_item(0, *wps[0]))
    ack = wait_for(gcs, "MISSION_ACK", timeout=20)
    assert ack is not None and ack.type == mavlink2.MAV_MISSION_OPERATION_CANCELLED
    assert len(vehicle.autopilot.mission) == 3
    # geofence: an item that is not a fence vertex/circle is refused properly, not hung
    gcs.mav.mission_count_send(1, 1, 1, 1)
    assert wait_for(gcs, "MISSION_REQUEST_INT", lambda r: r.mission_type == 1) is not None
    gcs.mav.mission_item_int_send(1, 1, 0, 6, 16, 0, 1, 0, 0, 0, 0, 473977420, 85455940, 10.0, 1)
    ack = wait_for(gcs, "MISSION_ACK", lambda a: a.mission_type == 1)
    assert ack.type == mavlink2.MAV_MISSION_UNSUPPORTED
    # unsupported command in an item
    gcs.mav.mission_count_send(1, 1, 1, 0)
    wait_for(gcs, "MISSION_REQUEST_INT")
    gcs.mav.send(_item(0, *wps[0], cmd=31000))
    ack = wait_for(gcs, "MISSION_ACK")
    assert ack.type == mavlink2.MAV_MISSION_UNSUPPORTED
    # set current
    gcs.mav.mission_set_current_send(1, 1, 1)
    assert wait_for(gcs, "MISSION_CURRENT", lambda c: c.seq == 1 and c.total == 3) is not None


def test_arm_takeoff_mavproxy_style_then_inject_motor_failure(vehicle, gcs):
    bits = codec.SENSOR_PREARM
    assert wait_for(gcs, "SYS_STATUS", lambda s: s.onboard_control_sensors_health & bits, 20) is not None
    ack = command(gcs, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
    ack = command(gcs, mavlink2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0)  # MAVProxy: p7 relative
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
    hb = wait_for(
        gcs, "HEARTBEAT", lambda h: h.base_mode & 128 and h.custom_mode == codec.px4_custom_mode(4, 2)
    )
    assert hb is not None
    pos = wait_for(gcs, "GLOBAL_POSITION_INT", lambda p: p.relative_alt > 3000, 40)
    assert pos is not None
    esc = wait_for(gcs, "ESC_STATUS")
    assert esc is not None and min(esc.rpm) > 1000 and min(esc.current) > 0.5
    ack = command(gcs, mavlink2.MAV_CMD_INJECT_FAILURE, 101, 1, 2)
    assert ack.result == mavlink2.MAV_RESULT_DENIED  # PX4: only with SYS_FAILURE_EN 1
    assert vehicle.sim.motor_failed == [False] * 4
    gcs.mav.param_set_send(1, 1, b"SYS_FAILURE_EN", codec.param_to_wire(1, 6), 6)
    assert wait_for(gcs, "PARAM_VALUE", lambda m: m.param_id == "SYS_FAILURE_EN") is not None
    ack = command(gcs, mavlink2.MAV_CMD_INJECT_FAILURE, 101, 1, 2)
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
    assert vehicle.sim.motor_failed == [False, True, False, False]
    info = wait_for(gcs, "ESC_INFO", lambda i: i.failure_flags[1] != 0)
    assert info is not None
    assert not math.isnan(vehicle.sim.truth().position_ned_m[2])
