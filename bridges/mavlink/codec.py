"""The one place where the in-process message records become MAVLink 2 messages and back.

The records of :mod:`sitl.messages` carry exactly the MAVLink fields, in pymavlink's field order
and in wire units, so encoding is a positional construction and decoding a field copy. Building
and packing a pymavlink message costs microseconds: do it only where a wire exists.
"""

from __future__ import annotations

from dataclasses import fields
from operator import attrgetter
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from sitl.messages import BatteryStatus, HilActuatorControls, HilGps, HilSensor, HilStateQuaternion

MAVLINK_CLASSES: dict[type, type] = {
    HilSensor: mavlink2.MAVLink_hil_sensor_message,
    HilGps: mavlink2.MAVLink_hil_gps_message,
    HilStateQuaternion: mavlink2.MAVLink_hil_state_quaternion_message,
    BatteryStatus: mavlink2.MAVLink_battery_status_message,
    HilActuatorControls: mavlink2.MAVLink_hil_actuator_controls_message,
}
_FIELD_NAMES: dict[type, tuple[str, ...]] = {
    cls: tuple(f.name for f in fields(cls)) for cls in MAVLINK_CLASSES
}
# one C-level getter per record type: the field values in order (half the cost of a getattr loop)
_FIELD_GETTERS = {cls: attrgetter(*names) for cls, names in _FIELD_NAMES.items()}


def new_link(system_id: int, component_id: int) -> mavlink2.MAVLink:
    """A MAVLink 2 encoder/decoder with the given source ids and no attached file."""
    link = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    link.robust_parsing = True  # garbage between frames is skipped, not fatal
    return link


def to_mavlink(record: Any) -> Any:
    """The pymavlink message of a record from :mod:`sitl.messages`."""
    t = type(record)
    return MAVLINK_CLASSES[t](*_FIELD_GETTERS[t](record))


def encode(link: mavlink2.MAVLink, record: Any) -> bytes:
    """Pack a record as one MAVLink 2 frame with ``link``'s source ids and sequence."""
    return to_mavlink(record).pack(link)


def actuator_controls_from_mavlink(msg: Any) -> HilActuatorControls:
    """A HIL_ACTUATOR_CONTROLS pymavlink message as a record."""
    return HilActuatorControls(int(msg.time_usec), list(msg.controls), int(msg.mode), int(msg.flags))


def battery_status_from_mavlink(msg: Any) -> BatteryStatus:
    """A BATTERY_STATUS pymavlink message as a record."""
    return BatteryStatus(**{name: getattr(msg, name) for name in _FIELD_NAMES[BatteryStatus]})


# --------------------------------------------------------------------------------------------------
# Ground-station endpoint (bridges/mavlink/endpoint.py): SI values -> outbound messages, inbound
# messages -> SI values. Everything below only adds; the HIL conversions above are unchanged.
# --------------------------------------------------------------------------------------------------

import math  # noqa: E402
import struct  # noqa: E402

from bridges.mavlink import esc_messages  # noqa: E402  (registers ESC_INFO / ESC_STATUS)

MAV_TYPE_QUADROTOR = mavlink2.MAV_TYPE_QUADROTOR
MAV_AUTOPILOT_PX4 = mavlink2.MAV_AUTOPILOT_PX4
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
MAV_MODE_FLAG_SAFETY_ARMED = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
MAV_MODE_FLAG_STABILIZE_ENABLED = mavlink2.MAV_MODE_FLAG_STABILIZE_ENABLED
MAV_MODE_FLAG_GUIDED_ENABLED = mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
MAV_MODE_FLAG_AUTO_ENABLED = mavlink2.MAV_MODE_FLAG_AUTO_ENABLED

MAV_PARAM_TYPE_UINT8 = 1
MAV_PARAM_TYPE_INT8 = 2
MAV_PARAM_TYPE_UINT16 = 3
MAV_PARAM_TYPE_INT16 = 4
MAV_PARAM_TYPE_UINT32 = 5
MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9
_PARAM_INT_FORMATS = {
    MAV_PARAM_TYPE_UINT8: "<B3x",
    MAV_PARAM_TYPE_INT8: "<b3x",
    MAV_PARAM_TYPE_UINT16: "<H2x",
    MAV_PARAM_TYPE_INT16: "<h2x",
    MAV_PARAM_TYPE_UINT32: "<I",
    MAV_PARAM_TYPE_INT32: "<i",
}
PARAM_ID_LEN = 16
STATUSTEXT_LEN = 50
ESC_CONNECTION_TYPE_PPM = 0  # ESC_CONNECTION_TYPE (not in pymavlink 2.4.50)
ESC_FAILURE_GENERIC = 64  # ESC_FAILURE_FLAGS
UNIX_US_VALID_MIN = 1_000_000_000_000_000  # SYSTEM_TIME: anything above ~2001 is a real epoch

CAPABILITIES = (
    mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT  # MISSION_ITEM is read too (mission_protocol.py)
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE  # the embedded autopilot's geofence.py
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)  # no FTP (NAKed), no terrain

# SYS_STATUS sensor bits (MAV_SYS_STATUS_SENSOR)
SENSOR_GYRO = mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO
SENSOR_ACCEL = mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
SENSOR_MAG = mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG
SENSOR_BARO = mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
SENSOR_GPS = mavlink2.MAV_SYS_STATUS_SENSOR_GPS
SENSOR_MOTORS = mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
SENSOR_AHRS = mavlink2.MAV_SYS_STATUS_AHRS
SENSOR_BATTERY = mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY
SENSOR_PREARM = mavlink2.MAV_SYS_STATUS_PREARM_CHECK


def px4_custom_mode(main_mode: int, sub_mode: int) -> int:
    """PX4's custom_mode: main << 16 | sub << 24 (reference A.b)."""
    return ((int(main_mode) & 0xFF) << 16) | ((int(sub_mode) & 0xFF) << 24)


def px4_main_sub(custom_mode: int) -> tuple[int, int]:
    """(main_mode, sub_mode) of a PX4 custom_mode."""
    return (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF


def base_mode(armed: bool, main_mode: int) -> int:
    """HEARTBEAT base_mode as PX4 sets it: CUSTOM_MODE_ENABLED, SAFETY_ARMED, and the mode class."""
    bm = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    if main_mode in (4, 6):  # AUTO, OFFBOARD
        bm |= MAV_MODE_FLAG_AUTO_ENABLED | MAV_MODE_FLAG_GUIDED_ENABLED | MAV_MODE_FLAG_STABILIZE_ENABLED
    elif main_mode in (2, 3, 7):  # ALTCTL, POSCTL, STABILIZED
        bm |= MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink2.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    elif main_mode in (1, 5):
        bm |= mavlink2.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    return bm


def param_is_integer(param_type: int) -> bool:
    return param_type in _PARAM_INT_FORMATS


def param_to_wire(value: float, param_type: int) -> float:
    """The PARAM_VALUE float of ``value``; integers byte-wise (PARAM_ENCODE_BYTEWISE)."""
    fmt = _PARAM_INT_FORMATS.get(param_type)
    if fmt is None:
        return float(value)
    return struct.unpack("<f", struct.pack(fmt, int(value)))[0]


def param_from_wire(wire: float, param_type: int) -> float:
    """The value a PARAM_SET float carries for ``param_type`` (byte-wise for the integer types)."""
    fmt = _PARAM_INT_FORMATS.get(param_type)
    if fmt is None:
        return float(wire)
    return struct.unpack(fmt, struct.pack("<f", wire))[0]


def text_field(raw: Any) -> str:
    """A char[] field (bytes or str, NUL padded) as str."""
    if isinstance(raw, (bytes, bytearray)):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0]


def _e7(deg: float) -> int:
    return round(deg * 1e7) if math.isfinite(deg) else 0


def _i16(v: float) -> int:
    v = round(v) if math.isfinite(v) else 0
    return -32768 if v < -32768 else 32767 if v > 32767 else v


def _euler(q: Any) -> tuple[float, float, float]:
    w, x, y, z = (float(c) for c in q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def heartbeat(armed: bool, main_mode: int, sub_mode: int, system_status: int) -> Any:
    return mavlink2.MAVLink_heartbeat_message(
        MAV_TYPE_QUADROTOR,
        MAV_AUTOPILOT_PX4,
        base_mode(armed, main_mode),
        px4_custom_mode(main_mode, sub_mode),
        system_status,
        3,
    )


def sys_status(
    present: int,
    enabled: int,
    health: int,
    voltage_v: float,
    current_a: float,
    remaining_pct: float,
    load: float,
) -> Any:
    """SYS_STATUS: voltage [V] -> mV (UINT16_MAX unknown), current [A] -> cA (-1), remaining [%] (-1)."""
    mv = round(voltage_v * 1000.0) if math.isfinite(voltage_v) else 65535
    ca = _i16(current_a * 100.0) if math.isfinite(current_a) else -1
    pct = max(0, min(100, round(remaining_pct))) if math.isfinite(remaining_pct) else -1
    return mavlink2.MAVLink_sys_status_message(
        present, enabled, health, max(0, min(1000, round(load * 1000))), max(0, min(65535, mv)), ca, pct,
        0, 0, 0, 0, 0, 0,
    )  # fmt: skip


def home_position(lat_deg: float, lon_deg: float, alt_m: float, ned_m: Any, time_us: int) -> Any:
    """HOME_POSITION: lat/lon degE7, alt mm AMSL, local x/y/z [m], identity q, no approach."""
    x, y, z = (float(c) for c in ned_m)
    return mavlink2.MAVLink_home_position_message(
        _e7(lat_deg),
        _e7(lon_deg),
        round(alt_m * 1000.0),
        x,
        y,
        z,
        [1.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
        time_us,
    )


def global_position_int(
    time_us: int, lat_deg: float, lon_deg: float, alt_m: float, rel_alt_m: float, vel_ned: Any, yaw_rad: float
) -> Any:
    """GLOBAL_POSITION_INT: degE7, mm AMSL / mm above home, cm/s NED, heading cdeg (65535 unknown)."""
    vn, ve, vd = (float(c) for c in vel_ned)
    hdg = round(math.degrees(yaw_rad) * 100.0) % 36000 if math.isfinite(yaw_rad) else 65535
    return mavlink2.MAVLink_global_position_int_message(
        time_us // 1000, _e7(lat_deg), _e7(lon_deg), round(alt_m * 1000.0), round(rel_alt_m * 1000.0),
        _i16(vn * 100.0), _i16(ve * 100.0), _i16(vd * 100.0), hdg,
    )  # fmt: skip


def local_position_ned(time_us: int, pos_ned: Any, vel_ned: Any) -> Any:
    x, y, z = (float(c) for c in pos_ned)
    vx, vy, vz = (float(c) for c in vel_ned)
    return mavlink2.MAVLink_local_position_ned_message(time_us // 1000, x, y, z, vx, vy, vz)


def attitude(time_us: int, q_wxyz: Any, rates_frd: Any) -> Any:
    roll, pitch, yaw = _euler(q_wxyz)
    p, q, r = (float(c) for c in rates_frd)
    return mavlink2.MAVLink_attitude_message(time_us // 1000, roll, pitch, yaw, p, q, r)


def attitude_quaternion(time_us: int, q_wxyz: Any, rates_frd: Any) -> Any:
    w, x, y, z = (float(c) for c in q_wxyz)
    p, q, r = (float(c) for c in rates_frd)
    return mavlink2.MAVLink_attitude_quaternion_message(time_us // 1000, w, x, y, z, p, q, r, [0.0] * 4)


def gps_raw_int(gps: HilGps) -> Any:
    """GPS_RAW_INT from the HIL_GPS record the autopilot received (same units)."""
    return mavlink2.MAVLink_gps_raw_int_message(
        gps.time_usec, gps.fix_type, gps.lat, gps.lon, gps.alt, gps.eph, gps.epv, gps.vel, gps.cog,
        gps.satellites_visible, gps.alt, gps.eph * 10, gps.epv * 10, 50, 0, 0,
    )  # fmt: skip


def extended_sys_state(landed_state: int) -> Any:
    return mavlink2.MAVLink_extended_sys_state_message(mavlink2.MAV_VTOL_STATE_UNDEFINED, landed_state)


def vfr_hud(
    airspeed: float, groundspeed: float, yaw_rad: float, throttle: float, alt_m: float, climb: float
) -> Any:
    heading = round(math.degrees(yaw_rad)) % 360 if math.isfinite(yaw_rad) else 0
    return mavlink2.MAVLink_vfr_hud_message(
        airspeed, groundspeed, heading, max(0, min(100, round(throttle * 100.0))), alt_m, climb
    )


def highres_imu(s: HilSensor) -> Any:
    """HIGHRES_IMU from the HIL_SENSOR record (m/s^2, rad/s, gauss, hPa, m, degC: the same units)."""
    return mavlink2.MAVLink_highres_imu_message(
        s.time_usec, s.xacc, s.yacc, s.zacc, s.xgyro, s.ygyro, s.zgyro, s.xmag, s.ymag, s.zmag,
        s.abs_pressure, s.diff_pressure, s.pressure_alt, s.temperature, s.fields_updated & 0x1FFF, 0,
    )  # fmt: skip


def mission_current(seq: int, total: int, mission_state: int, mission_mode: int) -> Any:
    return mavlink2.MAVLink_mission_current_message(max(0, seq), total, mission_state, mission_mode)


def mission_item_reached(seq: int) -> Any:
    return mavlink2.MAVLink_mission_item_reached_message(seq)


def statustext(severity: int, text: str, chunk_id: int) -> list[Any]:
    """STATUSTEXT message(s): texts longer than 50 characters are chunked with ``id`` (common.xml)."""
    raw = text.encode("ascii", errors="replace")
    if len(raw) <= STATUSTEXT_LEN:
        return [mavlink2.MAVLink_statustext_message(severity, raw, 0, 0)]
    chunks = [raw[i : i + STATUSTEXT_LEN] for i in range(0, len(raw), STATUSTEXT_LEN)]
    if len(chunks[-1]) == STATUSTEXT_LEN:
        chunks.append(b"")  # a full last chunk needs a terminating one
    return [mavlink2.MAVLink_statustext_message(severity, c, chunk_id, k) for k, c in enumerate(chunks)]


def system_time(unix_us: int, time_us: int) -> Any:
    return mavlink2.MAVLink_system_time_message(unix_us, time_us // 1000)


def esc_status(time_us: int, rpm: Any, voltage_v: Any, current_a: Any) -> Any:
    """ESC_STATUS of motors 0..3 (PX4 order): rpm [1/min], voltage [V], current [A]."""
    return esc_messages.MAVLink_esc_status_message(
        0,
        time_us,
        [round(float(r)) for r in rpm],
        [float(v) for v in voltage_v],
        [float(i) for i in current_a],
    )


def esc_info(time_us: int, counter: int, failed: Any, temperature_c: Any) -> Any:
    """ESC_INFO of motors 0..3: online bits, failure flags (ESC_FAILURE_GENERIC for a failed motor),
    temperature [degC] of each ESC (one number for all four, or four; NaN = unknown)."""
    info = sum(1 << k for k in range(4))
    flags = [ESC_FAILURE_GENERIC if f else 0 for f in failed]
    temps = [float(temperature_c)] * 4 if isinstance(temperature_c, (int, float)) else list(temperature_c)
    t = [_i16(c * 100.0) if math.isfinite(c) else 32767 for c in (float(v) for v in temps)]
    return esc_messages.MAVLink_esc_info_message(
        0, time_us, counter & 0xFFFF, 4, ESC_CONNECTION_TYPE_PPM, info, flags, [0] * 4, t
    )


def command_ack(command: int, result: int, target_system: int, target_component: int) -> Any:
    return mavlink2.MAVLink_command_ack_message(command, result, 0, 0, target_system, target_component)


def param_id_bytes(name: str) -> bytes:
    """A param_id for the wire: ASCII (anything else as '?'), at most 16 bytes."""
    return name.encode("ascii", errors="replace")[:PARAM_ID_LEN]


def param_value(name: str, value: float, param_type: int, count: int, index: int) -> Any:
    return mavlink2.MAVLink_param_value_message(
        param_id_bytes(name), param_to_wire(value, param_type), param_type, count, index
    )


def param_error(target_system: int, target_component: int, name: str, index: int, error: int) -> Any:
    """PARAM_ERROR (the index clamped to int16: a request may carry any)."""
    return mavlink2.MAVLink_param_error_message(
        target_system, target_component, param_id_bytes(name), max(-32768, min(32767, index)), error
    )


def autopilot_version(sysid: int, flight_sw_version: int) -> Any:
    uid = 0x5349_544C_0000_0000 | sysid  # "SITL" + sysid: stable across runs
    return mavlink2.MAVLink_autopilot_version_message(
        CAPABILITIES, flight_sw_version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, uid, [0] * 18
    )


def message_interval(message_id: int, interval_us: int) -> Any:
    return mavlink2.MAVLink_message_interval_message(message_id, interval_us)


def mission_count(target_system: int, target_component: int, count: int, mission_type: int) -> Any:
    return mavlink2.MAVLink_mission_count_message(target_system, target_component, count, mission_type)


def mission_request_int(target_system: int, target_component: int, seq: int, mission_type: int) -> Any:
    return mavlink2.MAVLink_mission_request_int_message(target_system, target_component, seq, mission_type)


def mission_ack(target_system: int, target_component: int, ack_type: int, mission_type: int) -> Any:
    return mavlink2.MAVLink_mission_ack_message(target_system, target_component, ack_type, mission_type)


# frames whose x/y are latitude/longitude, and the *_INT frame each is stored as
_INT_FRAME_OF = {0: 5, 3: 6, 10: 11, 5: 5, 6: 6, 11: 11}


def mission_item_fields(msg: Any) -> dict[str, Any]:
    """MISSION_ITEM_INT (or legacy float MISSION_ITEM) as MissionItem keyword arguments.

    Global frames are normalised to their ``_INT`` variant with x/y in degE7 (MAVSDK 4.1.0 sends
    frame 3 in MISSION_ITEM_INT, pitfall E.6; legacy MISSION_ITEM carries degrees as floats).
    """
    frame = int(msg.frame)
    x, y = msg.x, msg.y
    if msg.get_type() == "MISSION_ITEM" and frame in _INT_FRAME_OF:
        x, y = _e7(float(x)), _e7(float(y))
    frame = _INT_FRAME_OF.get(frame, frame)
    return dict(
        seq=int(msg.seq),
        command=int(msg.command),
        frame=frame,
        param1=float(msg.param1),
        param2=float(msg.param2),
        param3=float(msg.param3),
        param4=float(msg.param4),
        x=int(x) if frame in _INT_FRAME_OF else float(x),
        y=int(y) if frame in _INT_FRAME_OF else float(y),
        z=float(msg.z),
        autocontinue=int(msg.autocontinue),
        current=int(msg.current),
    )


def mission_item_int(
    item: Any, target_system: int, target_component: int, mission_type: int, current: int
) -> Any:
    """MISSION_ITEM_INT of a mission item (an object with MissionItem's fields)."""
    frame = int(item.frame)
    if frame in _INT_FRAME_OF:
        x, y = int(item.x), int(item.y)
    else:  # local frames: MISSION_ITEM_INT carries metres x 1e4
        x, y = round(float(item.x) * 1e4), round(float(item.y) * 1e4)
    return mavlink2.MAVLink_mission_item_int_message(
        target_system, target_component, int(item.seq), frame, int(item.command), current,
        int(item.autocontinue), float(item.param1), float(item.param2), float(item.param3),
        float(item.param4), x, y, float(item.z), mission_type,
    )  # fmt: skip


# HIL_ACTUATOR_CONTROLS payload in wire order (time_usec, flags, controls[16], mode): the PX4 lockstep
# link decodes one per step, so it skips pymavlink's generic decoder (7 µs) for this one message.
_HIL_ACTUATOR_CONTROLS_STRUCT = mavlink2.MAVLink_hil_actuator_controls_message.unpacker
_HIL_ACTUATOR_CONTROLS_LEN = _HIL_ACTUATOR_CONTROLS_STRUCT.size


def actuator_controls_from_payload(payload: bytes) -> HilActuatorControls:
    """A HIL_ACTUATOR_CONTROLS record from a checked frame's payload (MAVLink 2 zero truncation undone)."""
    if len(payload) < _HIL_ACTUATOR_CONTROLS_LEN:
        payload = payload + bytes(_HIL_ACTUATOR_CONTROLS_LEN - len(payload))
    t = _HIL_ACTUATOR_CONTROLS_STRUCT.unpack_from(payload)
    return HilActuatorControls(t[0], list(t[2:18]), t[18], t[1])
