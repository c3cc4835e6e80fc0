"""Issue 11: no packet kills the vehicle or flies it somewhere impossible (checks at the MAVLink edge).

Each test is one finding of the fuzzer or of the hand-made packets of the issue, as a real frame
(packed by a pymavlink "ground station", parsed back with its header). The handler-level tests use
the recording fake autopilot of ``test_mavlink_handlers`` so they check that an impossible value
never reaches the autopilot's command API; the served tests fly the real vehicle.
"""

from __future__ import annotations

import math
import time

import pytest
from mavlink_util import free_udp_port, reading_until, wait_for
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2
from test_mavlink_handlers import GCS_COMP, GCS_SYS, HOME, Harness, of_type

from bridges.mavlink import codec, limits
from bridges.mavlink import mission_protocol as mp

NAN, INF = float("nan"), float("inf")
DENIED, ACCEPTED = 2, 0
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


def _text(out: list) -> str:
    """The STATUSTEXTs of ``out`` joined (long ones arrive in 50-character chunks)."""
    return "".join(s.text for s in of_type(out, "STATUSTEXT"))


@pytest.fixture
def h():
    return Harness()


def _cmd_int(h: Harness, cmd: int, x: int, y: int, z: float, *p: float, frame: int = 0):
    p = list(p) + [0.0] * (4 - len(p))
    out = h.handle(mavlink2.MAVLink_command_int_message(1, 1, frame, cmd, 0, 0, *p, x, y, z))
    (ack,) = of_type(out, "COMMAND_ACK")
    return ack, out


# --- DO_SET_HOME: the packet that killed the process ------------------------------------------
@pytest.mark.parametrize(
    "lat, lon, alt",
    [(300.0, 8.5, 488.0), (47.4, 8.5, 1e7), (47.4, 8.5, 1e30), (47.4, 400.0, 488.0), (47.4, 8.5, INF)],
)
def test_set_home_impossible_position_denied_in_words(h, lat, lon, alt):
    ack, out = h.command(mavlink2.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, lat, lon, alt)
    assert ack.result == DENIED and not h.ap.called("set_home")
    (st,) = of_type(out, "STATUSTEXT")
    assert "latitude" in st.text or "longitude" in st.text or "altitude" in st.text or "number" in st.text
    assert "error" not in st.text.lower()


def test_set_home_int_200_deg_and_int32_extremes_denied(h):
    for x in (2_000_000_000, INT32_MIN):
        ack, _ = _cmd_int(h, mavlink2.MAV_CMD_DO_SET_HOME, x, 85_000_000, 488.0)
        assert ack.result == DENIED
    assert not h.ap.called("set_home")
    ack, _ = h.command(mavlink2.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, HOME[0] + 0.001, HOME[1], HOME[2])
    assert ack.result == ACCEPTED and h.ap.called("set_home")  # a real one still works


def test_home_position_that_cannot_be_packed_is_counted_not_fatal(h, caplog):
    h.ap.status.home = (300.0, 8.5, 1e30)  # as if the autopilot held it: packing raises struct.error
    h.ep.on_tick(1_000_000)
    assert h.ep.send_now("HOME_POSITION") is True  # built; packing failed quietly
    assert h.ep.stats.faults.get("pack HOME_POSITION", 0) >= 1
    assert "struct" in caplog.text or "error" in caplog.text.lower()
    h.ep.on_tick(2_000_000)  # the tick goes on, the other streams still go out
    assert of_type(h.sent(), "ATTITUDE")


# --- targets flown toward -------------------------------------------------------------------
@pytest.mark.parametrize("lat", [3e38, 1e30, -91.0])
def test_reposition_impossible_latitude_denied(h, lat):
    ack, out = h.command(mavlink2.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, lat, 8.5, 500.0)
    assert ack.result == DENIED and not h.ap.called("reposition") and of_type(out, "STATUSTEXT")


@pytest.mark.parametrize("x", [INT32_MIN, 2_000_000_000, -2_000_000_000])
def test_reposition_int_extreme_x_denied(h, x):
    ack, _ = _cmd_int(h, mavlink2.MAV_CMD_DO_REPOSITION, x, 85_000_000, 500.0, -1, 1, 0, NAN)
    assert ack.result == DENIED and not h.ap.called("reposition")


def test_reposition_beyond_reach_denied_and_near_accepted(h):
    ack, out = h.command(mavlink2.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, HOME[0] + 1.0, HOME[1], 500.0)
    assert ack.result == DENIED and "reach" in _text(out)  # 111 km north
    ack, _ = h.command(mavlink2.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, HOME[0] + 0.001, HOME[1], 500.0)
    assert ack.result == ACCEPTED and h.ap.called("reposition")


def test_reposition_geofence_when_set(h):
    h.ap.params.set("GF_MAX_HOR_DIST", 50.0)
    ack, out = h.command(mavlink2.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, HOME[0] + 0.001, HOME[1], 500.0)
    assert ack.result == DENIED and "GF_MAX_HOR_DIST" in _text(out)
    h.ap.params.set("GF_MAX_VER_DIST", 20.0)
    ack, out = h.command(mavlink2.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, NAN, NAN, HOME[2] + 30.0)
    assert ack.result == DENIED and "GF_MAX_VER_DIST" in _text(out)


def test_orbit_centre_1e30_denied(h):
    ack, _ = h.command(mavlink2.MAV_CMD_DO_ORBIT, 5, 2, 0, 0, 1e30, 1e30, 500.0)
    assert ack.result == DENIED and not h.ap.called("orbit")
    ack, _ = h.command(mavlink2.MAV_CMD_DO_ORBIT, INF, 2, 0, 0, 0, 0, 0)
    assert ack.result == DENIED and not h.ap.called("orbit")


def test_takeoff_altitude_inf_denied_not_default(h):
    ack, out = h.command(mavlink2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, INF)
    assert ack.result == DENIED and not h.ap.called("takeoff")
    assert "altitude" in _text(out)
    ack, _ = h.command(mavlink2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 1e30)
    assert ack.result == DENIED and not h.ap.called("takeoff")


def test_get_message_interval_1e30_refused_in_words(h):
    ack, out = h.command(mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL, 1e30)
    assert ack.result == DENIED
    text = _text(out)
    assert "integer" in text and "format" not in text  # not "ushort format requires ..."
    ack, _ = h.command(mavlink2.MAV_CMD_REQUEST_MESSAGE, 1e30)
    assert ack.result == DENIED
    ack, _ = h.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 1e30)
    assert ack.result == DENIED


def test_one_of_lat_lon_given_is_denied(h):
    ack, _ = h.command(mavlink2.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, NAN, 8.5, 500.0)
    assert ack.result == DENIED and not h.ap.called("reposition")


# --- parameters -------------------------------------------------------------------------------
def test_param_set_non_ascii_id_gets_param_error(h):
    raw = mavlink2.MAVLink_param_set_message(1, 1, b"MIS_\xc3\xa9", 1.0, 9)
    out = h.handle(raw)
    (err,) = of_type(out, "PARAM_ERROR")
    assert err.error == 1  # MAV_PARAM_ERROR_DOES_NOT_EXIST
    assert "codec" not in " ".join(s.text for s in of_type(out, "STATUSTEXT"))


def test_param_set_nan_refused_value_unchanged(h):
    before = h.ap.params.get("MIS_TAKEOFF_ALT")
    out = h.handle(mavlink2.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", NAN, 9))
    assert of_type(out, "PARAM_ERROR") and h.ap.params.get("MIS_TAKEOFF_ALT") == before


def test_param_request_list_repeated_restarts_not_amplifies(h):
    n = h.ap.params.names().__len__()
    for _ in range(50):  # a flood of list requests from one peer
        h.handle(mavlink2.MAVLink_param_request_list_message(1, 1))
    for _ in range(20):
        h.ep._send_param_lists()
    values = of_type(h.sent(), "PARAM_VALUE")
    assert len(values) == n  # one list, not 50 x n
    assert all(peer == h.origin.peer for peer, _ in h.link.datagrams)  # to the requester only


# --- missions ---------------------------------------------------------------------------------
def _upload(h: Harness, items: list, texts: list | None = None) -> list:
    h.handle(mavlink2.MAVLink_mission_count_message(1, 1, len(items), 0))
    out = []
    for it in items:
        out = h.handle(it)
        if of_type(out, "MISSION_ACK"):
            break
    if texts is not None:
        texts.extend(s.text for s in of_type(out, "STATUSTEXT"))
    return of_type(out, "MISSION_ACK")


def _item(seq: int, cmd: int, lat: float, lon: float, alt: float, frame: int = 3, legacy: bool = False):
    if legacy:
        return mavlink2.MAVLink_mission_item_message(
            1, 1, seq, frame, cmd, 0, 1, 0, 0, 0, NAN, lat, lon, alt, 0
        )
    return mavlink2.MAVLink_mission_item_int_message(
        1, 1, seq, frame, cmd, 0, 1, 0, 0, 0, NAN, round(lat * 1e7), round(lon * 1e7), alt, 0
    )


def test_legacy_mission_item_nan_latitude_refused_not_zero(h):
    (ack,) = _upload(h, [_item(0, 16, NAN, HOME[1], 10.0, legacy=True)])
    assert ack.type == mp.MAV_MISSION_INVALID_PARAM5_X and h.ap.mission == []


def test_mission_land_at_214_deg_refused(h):
    items = [_item(0, 16, HOME[0] + 0.001, HOME[1], 10.0), _item(1, 21, 0, 0, 0)]
    items[1] = mavlink2.MAVLink_mission_item_int_message(
        1, 1, 1, 3, 21, 0, 1, 0, 0, 0, NAN, 2_140_000_000, 85_000_000, 0, 0
    )
    (ack,) = _upload(h, items)
    assert ack.type == mp.MAV_MISSION_INVALID_PARAM5_X and h.ap.mission == []


def test_mission_first_waypoint_beyond_mis_dist_1wp_refused(h):
    h.ap.params.set("MIS_DIST_1WP", 900.0)
    texts: list = []
    (ack,) = _upload(h, [_item(0, 16, HOME[0] + 0.01, HOME[1], 10.0)], texts)  # 1.1 km
    assert ack.type == mp.MAV_MISSION_INVALID_PARAM5_X and h.ap.mission == []
    assert any("First waypoint too far away" in t for t in texts), texts
    (ack,) = _upload(
        h, [_item(0, 16, HOME[0] + 0.001, HOME[1], 10.0), _item(1, 16, HOME[0] + 0.01, HOME[1], 10.0)]
    )
    assert ack.type == mp.MAV_MISSION_ACCEPTED  # only the first one is limited (PX4)


def test_mission_altitude_inf_and_unreachable_height_refused(h):
    (ack,) = _upload(h, [_item(0, 16, HOME[0] + 0.001, HOME[1], INF)])
    assert ack.type == mp.MAV_MISSION_INVALID_PARAM7
    (ack,) = _upload(h, [_item(0, 16, HOME[0] + 0.001, HOME[1], 1e7)])
    assert ack.type == mp.MAV_MISSION_INVALID_PARAM7 and h.ap.mission == []


def test_mission_infinite_param_refused(h):
    it = mavlink2.MAVLink_mission_item_int_message(
        1, 1, 0, 3, 16, 0, 1, INF, 0, 0, NAN, 473987420, 85455940, 10.0, 0
    )
    (ack,) = _upload(h, [it])
    assert ack.type == mp.MAV_MISSION_INVALID_PARAM1


# --- offboard ---------------------------------------------------------------------------------
def _local(mask: int, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), yaw: float = 0.0):
    return mavlink2.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, 1, mask, *pos, *vel, 0, 0, 0, yaw, 0
    )


@pytest.mark.parametrize(
    "mask, pos, vel",
    [
        (2503, (0, 0, 0), (INF, 0, 0)),  # velocity set-point vx = inf
        (2503, (0, 0, 0), (NAN, 0, 0)),
        (2552, (INF, 0, -10), (0, 0, 0)),  # position x = inf
        (2552, (1e30, 0, -10), (0, 0, 0)),
        (2503, (0, 0, 0), (1e4, 0, 0)),  # 10 km/s
    ],
)
def test_offboard_non_finite_or_impossible_setpoint_ignored_with_warning(h, mask, pos, vel):
    out = h.handle(_local(mask, pos, vel))
    assert not h.ap.called("offboard_velocity_ned") and not h.ap.called("offboard_position_ned")
    assert "holding the last one" in _text(out)
    h.handle(_local(mask, pos, vel))  # again: counted, no second STATUSTEXT within 5 s
    assert h.ep.stats.counters["refused_offboard"] == 2
    assert not of_type(h.sent(), "STATUSTEXT")


def test_offboard_attitude_nan_thrust_ignored(h):
    m = mavlink2.MAVLink_set_attitude_target_message(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, NAN)
    out = h.handle(m)
    assert not h.ap.called("offboard_attitude") and of_type(out, "STATUSTEXT")


def test_offboard_global_int_out_of_range_ignored(h):
    m = mavlink2.MAVLink_set_position_target_global_int_message(
        0, 1, 1, 6, 3576, 2_000_000_000, 85_000_000, 10.0, 0, 0, 0, 0, 0, 0, 0, 0
    )
    h.handle(m)
    assert not h.ap.called("offboard_position_ned")


def test_limits_helpers():
    assert limits.check_lat_lon(47.0, 8.0) is None
    assert "latitude" in limits.check_lat_lon(91.0, 8.0)
    assert limits.horizontal_distance_m(0, 0, 1, 0) == pytest.approx(111_195, rel=1e-3)
    assert limits.check_int_param(3.0, 0, 5, "x") == (3, None)
    assert limits.check_int_param(3.5, 0, 5, "x")[0] is None
    assert codec.param_id_bytes("\ufffdABC" * 10) == (b"?ABC" * 4)


# --- a served, flying vehicle -------------------------------------------------------------------
def _ack(m, cmd, timeout=5.0):
    return wait_for(m, "COMMAND_ACK", lambda a: a.command == cmd, timeout)


@pytest.mark.timeout(120)
def test_served_vehicle_survives_the_issue_packets_and_keeps_holding():
    """Arm, take off to 10 m, OFFBOARD; then the packets of issue 11. The vehicle keeps flying at 10 m."""
    from sitl.run_loop import ServedVehicle
    from sitl.warm_up import wait_for_compiled_ticks

    port = free_udp_port()
    with ServedVehicle([f"udpin://127.0.0.1:{port}"], speedup=5.0) as v:
        # this test is about hostile packets, not a cold start: on an empty cache under pytest-xdist the
        # background compile of control_ticks shares this process's GIL (and the other core a worker's
        # compile) and once delayed an ack past 5 s (CI at f08e9dc); the first-run answer time has its
        # own test (test_served_run)
        assert wait_for_compiled_ticks(120.0)
        m = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=GCS_SYS, source_component=GCS_COMP, dialect="common"
        )
        try:
            m.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            assert wait_for(m, "HEARTBEAT", timeout=20) is not None
            reading_until(m, lambda: v.autopilot.status.gps_fix_type >= 3, 30)
            m.mav.command_long_send(1, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            assert _ack(m, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM).result == ACCEPTED
            m.mav.command_long_send(1, 1, mavlink2.MAV_CMD_NAV_TAKEOFF, 0, NAN, 0, 0, NAN, NAN, NAN, 10.0)
            assert _ack(m, mavlink2.MAV_CMD_NAV_TAKEOFF).result == ACCEPTED
            reading_until(m, lambda: -v.sim.truth().position_ned_m[2] >= 9.5, 30)
            # offboard at the current position (a stream, as MAVSDK does), then vx = inf
            mask = 2552
            for _ in range(10):
                m.mav.set_position_target_local_ned_send(0, 1, 1, 1, mask, 0, 0, -10, 0, 0, 0, 0, 0, 0, 0, 0)
                time.sleep(0.02)
            m.mav.command_long_send(1, 1, mavlink2.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
            assert _ack(m, mavlink2.MAV_CMD_DO_SET_MODE).result == ACCEPTED
            t_end = time.monotonic() + 2.0
            refused = False  # read while sending: the streams must not fill the socket (reading_until)
            while time.monotonic() < t_end:
                m.mav.set_position_target_local_ned_send(0, 1, 1, 1, 2503, 0, 0, 0, INF, 0, 0, 0, 0, 0, 0, 0)
                m.mav.set_position_target_local_ned_send(
                    0, 1, 1, 1, mask, INF, 0, -10, 0, 0, 0, 0, 0, 0, 0, 0
                )
                m.mav.set_position_target_local_ned_send(0, 1, 1, 1, mask, 0, 0, -10, 0, 0, 0, 0, 0, 0, 0, 0)
                text = m.recv_match(type="STATUSTEXT", blocking=True, timeout=0.02)
                refused = refused or (text is not None and "holding the last one" in text.text)
            refused = refused or wait_for(m, "STATUSTEXT", lambda s: "holding the last one" in s.text, 5)
            assert refused
            # DO_SET_HOME lat 300 (COMMAND_LONG and INT): DENIED, the process lives on
            m.mav.command_long_send(1, 1, mavlink2.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 0, 300, 8.5, 488)
            assert _ack(m, mavlink2.MAV_CMD_DO_SET_HOME).result == DENIED
            m.mav.command_int_send(
                1, 1, 0, mavlink2.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 0, 0, 2_000_000_000, 0, 488
            )
            assert _ack(m, mavlink2.MAV_CMD_DO_SET_HOME).result == DENIED
            assert wait_for(m, "HOME_POSITION", timeout=10) is not None  # HOME_POSITION packs fine
            alt = -v.sim.truth().position_ned_m[2]
            hb = wait_for(m, "HEARTBEAT", lambda h: h.get_srcComponent() == 1, 5)
            assert hb is not None and hb.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
            assert abs(alt - 10.0) < 1.0, alt  # still holding 10 m: nothing made it fall
            assert all(math.isfinite(c) for c in v.sim.truth().position_ned_m)
            assert v.endpoint.stats.handler_errors == 0, v.endpoint.stats.faults
        finally:
            m.close()
    assert v.error is None


def test_autopilot_refuses_non_finite_offboard_setpoints_and_keeps_the_last_good_one():
    """The last line behind the edge: the autopilot's own offboard API (scripts call it directly)."""
    from sitl.autopilot.offboard import Offboard

    ob = Offboard()
    assert ob.velocity_ned(1000, 1.0, 0.0, 0.0, NAN) == ""
    assert "not finite" in ob.velocity_ned(2000, INF, 0.0, 0.0, NAN)
    assert "not finite" in ob.position_ned(2000, 0.0, NAN, -10.0, NAN)
    assert ob.kind == "velocity" and list(ob.vel) == [1.0, 0.0, 0.0] and ob.time_us == 1000
    assert ob.attitude(3000, [INF, 0, 0, 0], 0.5) != ""  # |q| = inf would normalise to NaN


def test_px4_bridge_parser_fuzzed_never_raises_and_keeps_every_valid_frame():
    """The PX4 link's splitter and actuator decoder under random bytes, bit flips and extreme values:
    no exception, every valid frame found, the buffer bounded; NaN motor commands become no thrust
    (PX4's NaN = disarmed output) in the physics, never a NaN state."""
    import random

    from bridges.mavlink.codec import actuator_controls_from_payload, new_link
    from bridges.px4.frames import MAX_FRAME_LEN, FrameSplitter
    from sitl.simulation import throttle_command

    rng = random.Random(5)
    link = new_link(1, 1)
    sp = FrameSplitter()
    sent = got = 0
    extremes = (NAN, INF, -INF, 1e30, -1.0, 2.0)
    for k in range(3000):
        r = rng.random()
        if r < 0.4:
            controls = [rng.choice(extremes) if rng.random() < 0.5 else rng.random() for _ in range(16)]
            msg = mavlink2.MAVLink_hil_actuator_controls_message(k, controls, rng.randrange(256), 1)
            sp.feed(msg.pack(link))
            sent += 1
        elif r < 0.7:
            sp.feed(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 80))))
        else:
            f = bytearray(mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(link))
            f[rng.randrange(len(f))] ^= 1 << rng.randrange(8)
            sp.feed(bytes(f))
        while (fr := sp.next_frame()) is not None:
            if fr.msgid == mavlink2.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS:
                got += 1
                cmd = actuator_controls_from_payload(fr.payload)
                assert all(0.0 <= throttle_command(float(c), False) <= 1.0 for c in cmd.controls[:4])
        assert sp.pending() <= 4 * MAX_FRAME_LEN
    assert got >= sent * 0.95  # random bytes may swallow a frame's start, never many


def test_get_message_interval_answer_goes_to_the_requester_only(h):
    n0 = len(h.link.datagrams)
    ack, out = h.command(mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL, 30)  # ATTITUDE
    assert ack.result == ACCEPTED
    (mi,) = of_type(out, "MESSAGE_INTERVAL")
    assert mi.message_id == 30
    dec = codec.new_link(0, 0)
    peers = [p for p, d in h.link.datagrams[n0:] if of_type(dec.parse_buffer(d) or [], "MESSAGE_INTERVAL")]
    assert peers == [h.origin.peer]  # to the requester, not broadcast
