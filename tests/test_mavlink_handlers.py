"""MAVLink handlers without sockets (STYLE §12, MAVSDK ``mavlink_message_handler_test.cpp``).

Synthetic pymavlink messages, packed by a "ground station" (245/190) and parsed back so they carry
real headers, go through ``handlers.HANDLERS`` / ``commands.COMMANDS`` of an endpoint that is never
started (no socket is opened). The autopilot is a recording fake, so each test checks exactly what
the endpoint asks of the autopilot and what it answers on the wire (decoded from the bytes a fake
link received). Parameters use the autopilot's real ParameterStore.
"""

from __future__ import annotations

import math
import struct
from types import SimpleNamespace
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from bridges.mavlink import codec, commands, handlers
from bridges.mavlink import mission_protocol as mp
from bridges.mavlink.endpoint import MavlinkEndpoint, Origin
from sitl.autopilot.params import ParameterStore
from sitl.autopilot.types import MISSION_COMMANDS, CommandResult, Estimate, MissionItem

NAN = float("nan")
GCS_SYS, GCS_COMP = 245, 190
HOME = (47.397742, 8.545594, 488.0)
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
API = (
    "arm", "disarm", "takeoff", "land", "return_to_launch", "hold", "set_mode", "reposition",
    "change_speed", "orbit", "start_mission", "set_home", "offboard_position_ned",
    "offboard_velocity_ned", "offboard_attitude",
)  # fmt: skip


class FakeAutopilot:
    """Records every command-API call; ``results[name]`` is what that call returns (default ACCEPTED)."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple, dict]] = []
        self.results: dict[str, Any] = {}
        self.params = ParameterStore()
        self.mission: list[MissionItem] = []
        yaw = math.radians(90.0)  # heading east
        est = Estimate(
            valid=True, position_ned_m=(0.0, 0.0, -10.0), velocity_ned_m_s=(0.0, 0.0, 0.0),
            lat_deg=HOME[0], lon_deg=HOME[1], alt_amsl_m=HOME[2] + 10.0,
            quaternion_wxyz=(math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)),
        )  # fmt: skip
        self.status = SimpleNamespace(
            armed=True, main_mode=4, sub_mode=3, system_status=4, estimate=est, home=HOME, landed_state=2,
            mission_seq=0, mission_total=0, mission_state=0, battery_warning=0, gps_fix_type=3,
            thrust_setpoint=0.5, battery_remaining_pct=80.0, mode_name="HOLD",
        )  # fmt: skip

    def __getattr__(self, name: str) -> Any:
        if name not in API:
            raise AttributeError(name)

        def call(*args: Any, **kwargs: Any) -> Any:
            self.calls.append((name, args, kwargs))
            r = self.results.get(name)
            if isinstance(r, Exception):
                raise r
            return r

        return call

    def called(self, name: str) -> list[tuple[tuple, dict]]:
        return [(a, k) for n, a, k in self.calls if n == name]

    def set_mission(self, items: list[MissionItem]) -> Any:
        r = self.results.get("set_mission")
        if r is None or r.result == ACCEPTED:
            self.mission = list(items)
            self.status.mission_total = len(items)
        return r

    def set_mission_current(self, seq: int) -> Any:
        if not 0 <= seq < len(self.mission):
            return CommandResult(DENIED, f"no mission item {seq}")
        self.status.mission_seq = seq
        return None

    def pop_events(self) -> list:
        return []

    def pop_mission_reached(self) -> list:
        return []

    def projection(self) -> None:
        return None


class FakeLink:
    """A link that keeps what is sent (each ``send`` is one datagram)."""

    stream_oriented = False

    def __init__(self) -> None:
        self.datagrams: list[tuple[Any, bytes]] = []

    def send(self, data: bytes, peer: Any = None) -> None:
        self.datagrams.append((peer, data))

    def sockets(self) -> list:
        return []


class Harness:
    def __init__(self) -> None:
        self.ap = FakeAutopilot()
        self.ep = MavlinkEndpoint(self.ap, urls=[], make_mission_item=MissionItem,
                                  supported_mission_commands=MISSION_COMMANDS)  # fmt: skip
        self.link = FakeLink()
        self.ep.links.append(self.link)  # broadcasts (STATUSTEXT, HEARTBEAT) are captured too
        self.origin = Origin(self.link, ("127.0.0.1", 50000), GCS_SYS, GCS_COMP)
        self._gcs = codec.new_link(GCS_SYS, GCS_COMP)
        self._decoder = codec.new_link(0, 0)
        self._seen = 0

    def wire(self, msg: Any) -> Any:
        """``msg`` as it arrives: packed by the ground station and parsed (with header)."""
        out = self._decoder.parse_buffer(msg.pack(self._gcs))
        assert out and len(out) == 1
        return out[0]

    def handle(self, msg: Any) -> list[Any]:
        """Dispatch through the handler table; return the decoded messages sent in reply."""
        m = self.wire(msg)
        handlers.HANDLERS[m.get_type()](self.ep, self.origin, m)
        return self.sent()

    def sent(self) -> list[Any]:
        out = []
        for _peer, data in self.link.datagrams[self._seen :]:
            out.extend(self._decoder.parse_buffer(data) or [])
        self._seen = len(self.link.datagrams)
        return out

    def command(self, cmd: int, *params: float) -> tuple[Any, list[Any]]:
        p = list(params) + [0.0] * (7 - len(params))
        out = self.handle(mavlink2.MAVLink_command_long_message(1, 1, cmd, 0, *p))
        acks = [m for m in out if m.get_type() == "COMMAND_ACK"]
        assert len(acks) == 1, out
        return acks[0], out


def of_type(msgs: list[Any], name: str) -> list[Any]:
    return [m for m in msgs if m.get_type() == name]


@pytest.fixture
def h() -> Harness:
    return Harness()


# --- commands --------------------------------------------------------------------------------
def test_ack_comes_from_1_1_addressed_to_the_sender(h):
    ack, _ = h.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == ACCEPTED and ack.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
    assert (ack.get_srcSystem(), ack.get_srcComponent()) == (1, 1)
    assert (ack.target_system, ack.target_component) == (GCS_SYS, GCS_COMP)
    assert h.ap.called("arm") == [((), {"force": False})]


def test_arm_disarm_force_magic_and_bad_param1(h):
    h.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1, 2989)  # MAVProxy "arm throttle force"
    h.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)  # MAVSDK kill
    assert h.ap.called("arm") == [((), {"force": True})]
    assert h.ap.called("disarm") == [((), {"force": True})]
    ack, out = h.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, NAN)
    assert ack.result == DENIED and of_type(out, "STATUSTEXT")


def test_refusal_reason_becomes_statustext(h):
    h.ap.results["arm"] = CommandResult(DENIED, "arming refused: no GPS fix")
    ack, out = h.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == DENIED
    assert [s.text for s in of_type(out, "STATUSTEXT")] == ["arming refused: no GPS fix"]


@pytest.mark.parametrize(
    ("params", "expected"),
    [
        ([NAN] * 7, None),  # MAVSDK (PX4 mode): all NaN -> MIS_TAKEOFF_ALT
        ([0, 0, 0, 0, 0, 0, 10.0], 10.0),  # MAVProxy "takeoff 10": p7 relative
        ([-1, 0, 0, NAN, NAN, NAN, HOME[2] + 12.0], 12.0),  # QGC: p7 AMSL
    ],
)
def test_takeoff_altitude_conventions(h, params, expected):
    ack, _ = h.command(mavlink2.MAV_CMD_NAV_TAKEOFF, *params)
    assert ack.result == ACCEPTED
    (args, _kw), = h.ap.called("takeoff")  # fmt: skip
    assert args[0] == pytest.approx(expected) if expected is not None else args[0] is None


def test_takeoff_below_home_denied_and_command_int_relative_frame(h):
    ack, out = h.command(mavlink2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, -5.0)
    assert ack.result == DENIED and of_type(out, "STATUSTEXT") and not h.ap.called("takeoff")
    msg = mavlink2.MAVLink_command_int_message(1, 1, 6, mavlink2.MAV_CMD_NAV_TAKEOFF, 0, 0,
                                               NAN, NAN, NAN, NAN, 0, 0, 7.0)  # fmt: skip
    out = h.handle(msg)
    assert of_type(out, "COMMAND_ACK")[0].result == ACCEPTED
    assert h.ap.called("takeoff")[0][0] == (7.0,)


def test_do_set_mode_px4_main_sub(h):
    ack, _ = h.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, 4, 3)  # MAVProxy "long DO_SET_MODE 1 4 3"
    assert ack.result == ACCEPTED
    h.command(mavlink2.MAV_CMD_DO_SET_MODE, 129, 4, 4, NAN, NAN, NAN, NAN)  # MAVSDK start_mission
    h.command(mavlink2.MAV_CMD_DO_SET_MODE, 129, 6, NAN, NAN, NAN, NAN, NAN)  # sub NaN -> 0
    assert [a for a, _ in h.ap.called("set_mode")] == [(4, 3), (4, 4), (6, 0)]
    ack, _ = h.command(mavlink2.MAV_CMD_DO_SET_MODE, 0, 5)  # ArduPilot-style base mode only
    assert ack.result == UNSUPPORTED and len(h.ap.called("set_mode")) == 3


def test_mode_change_sends_a_heartbeat_at_once(h):
    h.ep.status_changed()
    h.sent()
    h.ap.status.main_mode, h.ap.status.sub_mode = 4, 4
    _ack, out = h.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, 4, 4)
    hb = of_type(out, "HEARTBEAT")
    assert hb and hb[0].custom_mode == codec.px4_custom_mode(4, 4)
    assert hb[0].base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb[0].base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED


def test_set_mode_message_from_qgc_has_no_ack(h):
    out = h.handle(mavlink2.MAVLink_set_mode_message(1, 1, codec.px4_custom_mode(4, 5)))
    assert h.ap.called("set_mode") == [((4, 5), {})]
    assert not of_type(out, "COMMAND_ACK")
    out = h.handle(mavlink2.MAVLink_set_mode_message(1, 0, 6))  # no custom mode: refused, said why
    assert len(h.ap.called("set_mode")) == 1 and of_type(out, "STATUSTEXT")


def test_unknown_command_unsupported_and_failing_handler_failed(h, caplog):
    ack, _ = h.command(31999)
    assert ack.result == UNSUPPORTED
    h.ap.results["land"] = RuntimeError("boom")
    ack, out = h.command(mavlink2.MAV_CMD_NAV_LAND, 0, 0, 0, NAN)
    text = of_type(out, "STATUSTEXT")[0].text
    assert ack.result == FAILED and "boom" not in text and "internal error" in text  # words for people
    assert h.ep.stats.handler_errors == 1 and h.ep.stats.faults == {"command 21": 1}
    assert "boom" in caplog.text and "command=21" in caplog.text  # the log names the cause, once
    h.command(mavlink2.MAV_CMD_NAV_LAND, 0, 0, 0, NAN)
    assert h.ep.stats.faults == {"command 21": 2} and caplog.text.count("RuntimeError: boom (") == 1


def test_request_message_autopilot_version_after_the_ack(h):
    ack, out = h.command(mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == ACCEPTED
    names = [m.get_type() for m in out]
    assert names.index("COMMAND_ACK") < names.index("AUTOPILOT_VERSION")
    caps = of_type(out, "AUTOPILOT_VERSION")[0].capabilities
    for bit in ("MISSION_INT", "COMMAND_INT", "MAVLINK2", "PARAM_ENCODE_BYTEWISE"):
        assert caps & getattr(mavlink2, f"MAV_PROTOCOL_CAPABILITY_{bit}"), bit
    ack, _ = h.command(mavlink2.MAV_CMD_REQUEST_MESSAGE, 9999)
    assert ack.result == UNSUPPORTED
    ack, out = h.command(mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
    assert ack.result == ACCEPTED and of_type(out, "AUTOPILOT_VERSION")


def test_set_message_interval(h):
    ack, _ = h.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 245, 1e6)
    assert ack.result == ACCEPTED
    ack, _ = h.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 245, NAN)
    assert ack.result == DENIED
    ack, _ = h.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 1e5)  # HEARTBEAT stays at 1 Hz
    assert ack.result == DENIED


def test_goto_location_command_int_amsl_and_relative(h):
    lat, lon = 47.3980, 8.5460
    msg = mavlink2.MAVLink_command_int_message(1, 1, 5, mavlink2.MAV_CMD_DO_REPOSITION, 0, 0, NAN, 1, NAN,
                                               0.5, round(lat * 1e7), round(lon * 1e7), 520.0)  # fmt: skip
    assert of_type(h.handle(msg), "COMMAND_ACK")[0].result == ACCEPTED
    (args, _kw), = h.ap.called("reposition")  # fmt: skip
    assert args[0] == pytest.approx(lat) and args[1] == pytest.approx(lon)
    assert args[2] == pytest.approx(520.0) and args[3] == pytest.approx(0.5)
    assert not h.ap.called("change_speed")  # p1 NaN: speed unchanged
    msg = mavlink2.MAVLink_command_int_message(1, 1, 6, mavlink2.MAV_CMD_DO_REPOSITION, 0, 0, 3.0, 1, NAN,
                                               NAN, round(lat * 1e7), round(lon * 1e7), 20.0)  # fmt: skip
    h.handle(msg)
    args = h.ap.called("reposition")[1][0]
    assert args[2] == pytest.approx(HOME[2] + 20.0) and args[3] is None
    assert h.ap.called("change_speed") == [((3.0,), {})]


def test_reposition_without_position_keeps_the_current_one(h):
    h.command(mavlink2.MAV_CMD_DO_REPOSITION, NAN, 1, NAN, NAN, NAN, NAN, NAN)
    (args, _kw), = h.ap.called("reposition")  # fmt: skip
    assert args[:3] == pytest.approx((HOME[0], HOME[1], HOME[2] + 10.0))


def test_command_for_another_system_or_component_is_ignored(h):
    for ts, tc in ((2, 1), (1, 154)):
        m = h.wire(mavlink2.MAVLink_command_long_message(ts, tc, mavlink2.MAV_CMD_NAV_LAND, 0, *[0.0] * 7))
        h.ep._dispatch(h.origin, m)
    assert not h.sent() and not h.ap.called("land")
    assert h.ep.stats.rx_ignored == 2
    m = h.wire(mavlink2.MAVLink_command_long_message(0, 0, mavlink2.MAV_CMD_NAV_LAND, 0, *[0.0] * 7))
    h.ep._dispatch(h.origin, m)  # broadcast target 0/0: for us
    assert h.ap.called("land")


def test_command_table_directly_with_nan_params():
    ctx = Harness().ep
    c = commands.Command(mavlink2.MAV_CMD_DO_CHANGE_SPEED, 1, NAN, -1, 0, NAN, NAN, NAN, NAN, -1, 245, 190)
    assert commands.COMMANDS[c.command](ctx, c) == (ACCEPTED, "")  # NaN speed = no change
    assert not ctx.ap.called("change_speed")
    c.p2 = 4.0
    commands.COMMANDS[c.command](ctx, c)
    assert ctx.ap.called("change_speed") == [((4.0,), {})]
    c = commands.Command(mavlink2.MAV_CMD_MISSION_START, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, -1, 255, 230)
    commands.COMMANDS[c.command](ctx, c)
    assert ctx.ap.called("start_mission") == [((0,), {})]


def test_command_long_lat_lon_zero_means_not_given():
    msg = mavlink2.MAVLink_command_long_message(1, 1, mavlink2.MAV_CMD_DO_ORBIT, 0, 5, 2, 0, 0, 0, 0, 30)
    c = commands.from_command_long(msg)
    assert math.isnan(c.lat_deg) and math.isnan(c.lon_deg) and c.alt_m == 30.0


# --- parameters ------------------------------------------------------------------------------
def test_param_request_list_count_index_and_bytewise_ints(h):
    h.handle(mavlink2.MAVLink_param_request_list_message(1, 1))
    for _ in range(10):
        h.ep._send_param_lists()  # paced: PARAM_LIST_PER_TICK per tick, to the requester
    out = of_type(h.sent(), "PARAM_VALUE")
    assert all(peer == h.origin.peer for peer, _ in h.link.datagrams)
    n = len(h.ap.params.names())
    assert len(out) == n and {p.param_count for p in out} == {n}
    assert sorted(p.param_index for p in out) == list(range(n))
    cells = next(p for p in out if p.param_id == "BAT_N_CELLS")
    assert cells.param_type == mavlink2.MAV_PARAM_TYPE_INT32
    assert struct.unpack("<i", struct.pack("<f", cells.param_value))[0] == h.ap.params.get("BAT_N_CELLS")


def test_param_read_by_name_and_index_and_unknown(h):
    (pv,) = h.handle(mavlink2.MAVLink_param_request_read_message(1, 1, b"MIS_TAKEOFF_ALT", -1))
    assert pv.param_type == mavlink2.MAV_PARAM_TYPE_REAL32 and pv.param_value == pytest.approx(2.5)
    (pv0,) = h.handle(mavlink2.MAVLink_param_request_read_message(1, 1, b"", 0))
    assert pv0.param_index == 0 and pv0.param_id == list(h.ap.params.names())[0]
    out = h.handle(mavlink2.MAVLink_param_request_read_message(1, 1, b"NO_SUCH", -1))
    assert of_type(out, "PARAM_ERROR")[0].error == 1 and not of_type(out, "PARAM_VALUE")


def test_param_set_echo_and_refusals(h):
    (pv,) = h.handle(mavlink2.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 6.0, 9))
    assert pv.param_id == "MIS_TAKEOFF_ALT" and pv.param_value == 6.0 and pv.param_type == 9
    assert h.ap.params.get("MIS_TAKEOFF_ALT") == 6.0
    for value, ptype, code in ((1e6, 9, 2), (NAN, 9, 2), (6.0, 6, 5)):  # range, NaN, type mismatch
        out = h.handle(mavlink2.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", value, ptype))
        assert [m.get_type() for m in out][:3] == ["PARAM_ERROR", "PARAM_VALUE", "STATUSTEXT"]
        assert out[0].error == code and out[1].param_value == 6.0
    wire3 = struct.unpack("<f", struct.pack("<i", 4))[0]
    (pv,) = h.handle(mavlink2.MAVLink_param_set_message(1, 1, b"BAT_N_CELLS", wire3, 6))
    assert h.ap.params.get("BAT_N_CELLS") == 4 and pv.param_value == wire3
    out = h.handle(mavlink2.MAVLink_param_set_message(1, 1, b"NOPE", 1.0, 9))
    assert of_type(out, "PARAM_ERROR")[0].error == 1


# --- mission protocol ------------------------------------------------------------------------
def item(seq: int, lat: float = HOME[0] + 1e-4, lon: float = HOME[1], alt: float = 10.0, cmd: int = 16,
         frame: int = 3) -> Any:  # fmt: skip
    """A MISSION_ITEM_INT as MAVSDK 4.1.0 sends it (frame 3, hold 0, acceptance 2 m, yaw NaN)."""
    x, y = round(lat * 1e7), round(lon * 1e7)
    return mavlink2.MAVLink_mission_item_int_message(1, 1, seq, frame, cmd, int(seq == 0), 1, 0, 2, 0, NAN,
                                                     x, y, alt, 0)  # fmt: skip


def test_mission_upload_in_order_with_frame_3(h):
    (req,) = h.handle(mavlink2.MAVLink_mission_count_message(1, 1, 3, 0))
    for k in range(3):
        assert req.get_type() == "MISSION_REQUEST_INT" and req.seq == k
        assert (req.target_system, req.target_component) == (GCS_SYS, GCS_COMP)
        (req,) = h.handle(item(k, lat=HOME[0] + 1e-4 * (k + 1)))
    assert req.get_type() == "MISSION_ACK" and req.type == mp.MAV_MISSION_ACCEPTED and req.mission_type == 0
    assert [it.frame for it in h.ap.mission] == [6, 6, 6]  # MAVSDK 4.1.0's frame 3 normalised
    assert [it.current for it in h.ap.mission] == [1, 0, 0]
    assert round(h.ap.mission[2].x) == round((HOME[0] + 3e-4) * 1e7)


def test_mission_out_of_order_item_is_re_requested(h):
    h.handle(mavlink2.MAVLink_mission_count_message(1, 1, 2, 0))
    (req,) = h.handle(item(1))
    assert req.get_type() == "MISSION_REQUEST_INT" and req.seq == 0
    (req,) = h.handle(item(0))
    assert req.seq == 1


def test_mission_missing_item_retries_then_cancels_and_keeps_the_old_mission(h):
    h.ap.mission = [MissionItem(0, 16)]
    m = h.wire(mavlink2.MAVLink_mission_count_message(1, 1, 2, 0))
    h.ep.missions.on_count(h.origin, m, 100.0)
    h.ep.missions.on_item(h.origin, h.wire(item(0)), 100.1)
    h.sent()
    t = 100.1
    for k in range(mp.ITEM_RETRIES):
        h.ep.missions.poll(t + 0.1)  # before the timeout: nothing
        assert not h.sent()
        t += mp.ITEM_TIMEOUT_S + 0.01
        h.ep.missions.poll(t)
        (req,) = h.sent()
        assert req.get_type() == "MISSION_REQUEST_INT" and req.seq == 1, k
    h.ep.missions.poll(t + mp.ITEM_TIMEOUT_S + 0.01)
    out = h.sent()
    ack = of_type(out, "MISSION_ACK")[0]
    assert ack.type == mp.MAV_MISSION_OPERATION_CANCELLED and of_type(out, "STATUSTEXT")
    assert len(h.ap.mission) == 1 and h.ep.missions.cancelled == 1
    h.ep.missions.on_item(h.origin, h.wire(item(1)), t + 1)  # a late item after the cancel: ignored
    assert not h.sent()


@pytest.mark.parametrize(
    ("kwargs", "code"),
    [
        ({"frame": 1}, mp.MAV_MISSION_UNSUPPORTED_FRAME),
        ({"cmd": 31000}, mp.MAV_MISSION_UNSUPPORTED),
        ({"lat": 0.0, "lon": 0.0}, mp.MAV_MISSION_INVALID_PARAM5_X),
        ({"alt": NAN}, mp.MAV_MISSION_INVALID_PARAM7),
    ],
)
def test_mission_bad_item_error_codes(h, kwargs, code):
    h.handle(mavlink2.MAVLink_mission_count_message(1, 1, 1, 0))
    out = h.handle(item(0, **kwargs))
    assert of_type(out, "MISSION_ACK")[0].type == code and of_type(out, "STATUSTEXT")
    assert h.ap.mission == [] and h.ep.missions.upload is None


def test_mission_refused_by_autopilot_too_many_and_fence_rally(h):
    h.ap.results["set_mission"] = CommandResult(DENIED, "too far from home")
    h.handle(mavlink2.MAVLink_mission_count_message(1, 1, 1, 0))
    out = h.handle(item(0))
    assert of_type(out, "MISSION_ACK")[0].type == mp.MAV_MISSION_DENIED
    assert "too far from home" in of_type(out, "STATUSTEXT")[0].text
    (ack, _st) = h.handle(mavlink2.MAVLink_mission_count_message(1, 1, mp.MAX_ITEMS + 1, 0))[::-1]
    assert ack.type == mp.MAV_MISSION_NO_SPACE
    for mtype in (mp.MAV_MISSION_TYPE_FENCE, mp.MAV_MISSION_TYPE_RALLY):
        ack = of_type(h.handle(mavlink2.MAVLink_mission_count_message(1, 1, 2, mtype)), "MISSION_ACK")[0]
        assert ack.type == mp.MAV_MISSION_UNSUPPORTED and ack.mission_type == mtype
        ack = of_type(h.handle(mavlink2.MAVLink_mission_count_message(1, 1, 0, mtype)), "MISSION_ACK")[0]
        assert ack.type == mp.MAV_MISSION_ACCEPTED


def test_mission_download_clear_and_set_current(h):
    h.ap.mission = [MissionItem(k, 16, 6, 0, 2, 0, NAN, 473977420 + k * 1000, 85455940, 10.0)
                    for k in range(2)]  # fmt: skip
    h.ap.status.mission_total = 2
    (cnt,) = h.handle(mavlink2.MAVLink_mission_request_list_message(1, 1, 0))
    assert cnt.get_type() == "MISSION_COUNT" and cnt.count == 2 and cnt.mission_type == 0
    (it,) = h.handle(mavlink2.MAVLink_mission_request_int_message(1, 1, 1, 0))
    assert it.get_type() == "MISSION_ITEM_INT" and it.seq == 1 and it.x == 473978420 and it.frame == 6
    (ack,) = h.handle(mavlink2.MAVLink_mission_request_int_message(1, 1, 5, 0))
    assert ack.type == mp.MAV_MISSION_INVALID_SEQUENCE
    (cnt,) = h.handle(mavlink2.MAVLink_mission_request_list_message(1, 1, mp.MAV_MISSION_TYPE_FENCE))
    assert cnt.count == 0 and cnt.mission_type == mp.MAV_MISSION_TYPE_FENCE
    out = h.handle(mavlink2.MAVLink_mission_set_current_message(1, 1, 1))
    cur = of_type(out, "MISSION_CURRENT")[0]
    assert cur.seq == 1 and cur.total == 2
    (ack,) = h.handle(mavlink2.MAVLink_mission_clear_all_message(1, 1, 0))
    assert ack.type == mp.MAV_MISSION_ACCEPTED and h.ap.mission == []


# --- offboard --------------------------------------------------------------------------------
def _local(mask: int, frame: int = 1, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), yaw: float = 0.0) -> Any:
    return mavlink2.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, *pos, *vel, 0, 0, 0,
                                                                  yaw, 0)  # fmt: skip


def test_offboard_type_masks_of_mavsdk(h):
    h.handle(_local(2552, pos=(1.0, 2.0, -5.0), yaw=1.57))  # set_position_ned
    h.handle(_local(2503, vel=(1.0, 0.0, -0.5), yaw=0.0))  # set_velocity_ned
    h.handle(_local(2552 | 1024, pos=(1.0, 2.0, -5.0)))  # yaw ignored -> NaN (keep)
    assert h.ap.called("offboard_position_ned")[0][0] == pytest.approx((1.0, 2.0, -5.0, 1.57))
    assert h.ap.called("offboard_velocity_ned")[0][0] == pytest.approx((1.0, 0.0, -0.5, 0.0))
    assert math.isnan(h.ap.called("offboard_position_ned")[1][0][3])
    h.handle(_local(3135))  # acceleration only: not supported, counted
    assert h.ep.stats.counters["offboard_ignored"] == 1


def test_offboard_body_frame_velocity_is_rotated_by_heading(h):
    h.handle(_local(1479, frame=8, vel=(2.0, 0.0, 0.0)))  # forward while heading east
    (args, _kw), = h.ap.called("offboard_velocity_ned")  # fmt: skip
    assert args[:3] == pytest.approx((0.0, 2.0, 0.0), abs=1e-9)


def test_offboard_global_relative_and_attitude(h):
    lat, lon = HOME[0] + 1e-4, HOME[1]
    x, y = round(lat * 1e7), round(lon * 1e7)
    msg = mavlink2.MAVLink_set_position_target_global_int_message(0, 1, 1, 6, 2552, x, y, 15.0,
                                                                  0, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip
    h.handle(msg)
    (args, _kw), = h.ap.called("offboard_position_ned")  # fmt: skip
    assert args[0] == pytest.approx(11.13, abs=0.05) and args[1] == pytest.approx(0.0, abs=1e-6)
    assert args[2] == pytest.approx(-15.0)
    q = (1.0, 0.0, 0.0, 0.0)
    h.handle(mavlink2.MAVLink_set_attitude_target_message(0, 1, 1, 7, q, 0, 0, 0, 0.6))
    assert h.ap.called("offboard_attitude") == [((q, pytest.approx(0.6)), {})]
    h.handle(mavlink2.MAVLink_set_attitude_target_message(0, 1, 1, 128, q, 0.1, 0, 0, 0.6))  # rates only
    assert len(h.ap.called("offboard_attitude")) == 1


# --- MAVLink FTP: refused at once ------------------------------------------------------------
# OpenFileRO -> FileNotFound (MAVProxy then uses the parameter list); ListDirectory -> UnknownCommand
@pytest.mark.parametrize(("opcode", "error"), [(4, 10), (3, 7)])
def test_ftp_requests_are_naked(h, opcode, error):
    head = struct.pack("<HBBBBBBI", 41, 3, opcode, 0, 0, 0, 0, 0)
    req = list(head + b"@PARAM/param.pck") + [0] * (251 - len(head) - 16)
    (nak,) = h.handle(mavlink2.MAVLink_file_transfer_protocol_message(0, 1, 1, req))
    assert (nak.target_system, nak.target_component) == (GCS_SYS, GCS_COMP)
    seq, session, op, size, req_op = struct.unpack_from("<HBBBB", bytes(nak.payload))
    assert (seq, session, op, size, req_op) == (42, 3, 129, 1, opcode)
    assert nak.payload[12] == error


def test_do_orbit_command_int_and_long_pass_nan_through(h):
    # MAVSDK do_orbit: COMMAND_INT, GLOBAL_INT, p1 radius, p2 velocity, p3 yaw behaviour, z AMSL
    msg = mavlink2.MAVLink_command_int_message(1, 1, 5, mavlink2.MAV_CMD_DO_ORBIT, 0, 0, -5.0, 2.0, 1.0, NAN,
                                               473978000, 85456000, 500.0)  # fmt: skip
    assert of_type(h.handle(msg), "COMMAND_ACK")[0].result == ACCEPTED
    (args, kw), = h.ap.called("orbit")  # fmt: skip
    assert args[:2] == (-5.0, 2.0) and kw == {"yaw_behaviour": 1.0}
    assert args[2:] == (pytest.approx(47.3978), pytest.approx(8.5456), 500.0)
    # NaN everything (INT32_MAX centre): the autopilot decides (current orbit / defaults / position)
    msg = mavlink2.MAVLink_command_int_message(1, 1, 5, mavlink2.MAV_CMD_DO_ORBIT, 0, 0, NAN, NAN, NAN, NAN,
                                               2147483647, 2147483647, NAN)  # fmt: skip
    h.handle(msg)
    args, kw = h.ap.called("orbit")[1]
    assert all(math.isnan(v) for v in args) and math.isnan(kw["yaw_behaviour"])
    # MAVSDK 4.0.5 do_orbit: frame 3 (its CommandInt default) but z AMSL, as PX4 reads it
    msg = mavlink2.MAVLink_command_int_message(1, 1, 3, mavlink2.MAV_CMD_DO_ORBIT, 0, 0, 5.0, 2.0, 0.0, NAN,
                                               473978000, 85456000, 494.0)  # fmt: skip
    h.handle(msg)
    assert h.ap.called("orbit")[2][0][4] == 494.0
    # MAVProxy "long DO_ORBIT 5 2": zeros for the centre and z -> current position and altitude
    h.ap.results["orbit"] = CommandResult(DENIED, "Orbit denied: not flying")
    ack, out = h.command(mavlink2.MAV_CMD_DO_ORBIT, 5, 2)
    assert ack.result == DENIED
    assert [s.text for s in of_type(out, "STATUSTEXT")] == ["Orbit denied: not flying"]
    args, kw = h.ap.called("orbit")[3]
    assert args[:2] == (5.0, 2.0) and all(math.isnan(v) for v in args[2:]) and kw == {"yaw_behaviour": 0.0}
