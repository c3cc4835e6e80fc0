"""Inbound MAVLink: one small function per message type, listed once in ``HANDLERS``.

A handler is ``fn(ctx, origin, msg)``; ``ctx`` is the :class:`~bridges.mavlink.endpoint.MavlinkEndpoint`
and ``origin`` says which link/peer/sysid/compid the message came from (replies go back there).
Messages addressed to another system or component are dropped before dispatch. Messages with
no handler (RC, PING, REQUEST_DATA_STREAM, the GCS heartbeat ...) are ignored.

Off-board set-points are checked before they reach the autopilot (bridges/mavlink/limits.py): a
used field that is not finite, a position beyond the vehicle's reach or a velocity beyond
``limits.SPEED_MAX_M_S`` is ignored with a STATUSTEXT (once per 5 s) and counted; the autopilot
keeps flying the last good set-point (and falls back to hold after COM_OF_LOSS_T without one, as
PX4 does). Nothing a client sends is handed to the controller unchecked.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from bridges.mavlink import codec, commands, limits

# SET_POSITION_TARGET_* type_mask bits (POSITION_TARGET_TYPEMASK)
_POS_IGNORE = 0x7
_VEL_IGNORE = 0x38
_YAW_IGNORE = 1024
# SET_ATTITUDE_TARGET type_mask (ATTITUDE_TARGET_TYPEMASK)
_ATT_RATES_IGNORE = 0x7
_ATT_IGNORE = 128
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_BODY_NED = 8
MAV_FRAME_BODY_OFFSET_NED = 9
MAV_FRAME_LOCAL_OFFSET_NED = 7


def on_command_long(ctx: Any, origin: Any, msg: Any) -> None:
    ctx.run_command(origin, commands.from_command_long(msg))


def on_command_int(ctx: Any, origin: Any, msg: Any) -> None:
    ctx.run_command(origin, commands.from_command_int(msg, ctx.home_alt_m()))


def on_set_mode(ctx: Any, origin: Any, msg: Any) -> None:
    """SET_MODE (QGroundControl's mode change): PX4 custom_mode; no ACK (QGC expects none)."""
    if not int(msg.base_mode) & codec.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        ctx.statustext(4, "SET_MODE without a PX4 custom mode refused")
        return
    main, sub = codec.px4_main_sub(int(msg.custom_mode))
    result, reason = commands._res(ctx.ap.set_mode(main, sub))
    if result != commands.ACCEPTED:
        ctx.statustext(4, reason or f"mode {main}/{sub} refused")
    ctx.status_changed()


def on_param_request_list(ctx: Any, origin: Any, msg: Any) -> None:
    """Every PARAM_VALUE to the requester, paced by the endpoint (a repeat restarts, never doubles)."""
    ctx.request_param_list(origin)


def on_param_request_read(ctx: Any, origin: Any, msg: Any) -> None:
    out, warning = ctx.param_server.read(msg)
    for m in out:
        ctx.reply(origin, m)
    if warning:
        ctx.statustext(4, warning)


def on_param_set(ctx: Any, origin: Any, msg: Any) -> None:
    out, warning = ctx.param_server.set(msg)
    for m in out:
        ctx.reply(origin, m)
    if warning:
        ctx.statustext(4, warning)


def on_mission_count(ctx: Any, origin: Any, msg: Any) -> None:
    ctx.missions.on_count(origin, msg, ctx.wall())


def on_mission_item(ctx: Any, origin: Any, msg: Any) -> None:
    ctx.missions.on_item(origin, msg, ctx.wall())


def on_mission_request_list(ctx: Any, origin: Any, msg: Any) -> None:
    ctx.missions.on_request_list(origin, msg)


def on_mission_request(ctx: Any, origin: Any, msg: Any) -> None:
    ctx.missions.on_request(origin, msg)


def on_mission_clear_all(ctx: Any, origin: Any, msg: Any) -> None:
    ctx.missions.on_clear_all(origin, msg)


def on_mission_set_current(ctx: Any, origin: Any, msg: Any) -> None:
    result, reason = commands._res(ctx.ap.set_mission_current(int(msg.seq)))
    if result != commands.ACCEPTED:
        ctx.statustext(4, reason or f"mission item {msg.seq} cannot be made current")
    ctx.send_now("MISSION_CURRENT")  # MAVSDK resends until MISSION_CURRENT.seq matches


def _yaw(msg: Any) -> float:
    """The set-point yaw [rad], NaN = keep (yaw ignored by the type mask); yaw_rate is not supported."""
    return math.nan if int(msg.type_mask) & _YAW_IGNORE or not math.isfinite(msg.yaw) else float(msg.yaw)


def _offboard_refused(ctx: Any, why: str) -> None:
    ctx.refuse("offboard", f"Offboard setpoint ignored, holding the last one: {why}")


def _offboard_ned(ctx: Any, mask: int, pos: tuple[float, float, float] | None, vel: Any, msg: Any) -> None:
    if not (mask & _YAW_IGNORE) and math.isinf(msg.yaw):
        _offboard_refused(ctx, f"yaw {msg.yaw}")
        return
    if pos is not None and (mask & _POS_IGNORE) != _POS_IGNORE:
        why = limits.check_vector(tuple(pos[:2]), limits.REACH_HOR_M, "position north/east [m]")
        why = why or limits.check_vector((pos[2],), limits.REACH_UP_M, "position down [m]")
        if why:
            _offboard_refused(ctx, why)
            return
        ctx.ap.offboard_position_ned(*pos, _yaw(msg))
    elif (mask & _VEL_IGNORE) != _VEL_IGNORE:
        why = limits.check_vector(tuple(vel), limits.SPEED_MAX_M_S, "velocity [m/s]")
        if why:
            _offboard_refused(ctx, why)
            return
        ctx.ap.offboard_velocity_ned(*vel, _yaw(msg))
    else:
        ctx.count("offboard_ignored")  # acceleration/force set-points are not supported


def on_set_position_target_local_ned(ctx: Any, origin: Any, msg: Any) -> None:
    mask = int(msg.type_mask)
    frame = int(msg.coordinate_frame)
    pos = (float(msg.x), float(msg.y), float(msg.z))
    vel = (float(msg.vx), float(msg.vy), float(msg.vz))
    if frame in (MAV_FRAME_BODY_NED, MAV_FRAME_BODY_OFFSET_NED):
        yaw = ctx.yaw_rad()  # body frames: x forward, y right, z down, rotated by the heading
        c, s = math.cos(yaw), math.sin(yaw)
        vel = (c * vel[0] - s * vel[1], s * vel[0] + c * vel[1], vel[2])
        here = ctx.estimate().position_ned_m
        if frame == MAV_FRAME_BODY_OFFSET_NED:
            pos = (here[0] + c * pos[0] - s * pos[1], here[1] + s * pos[0] + c * pos[1], here[2] + pos[2])
        else:
            pos = None
    elif frame == MAV_FRAME_LOCAL_OFFSET_NED:
        here = ctx.estimate().position_ned_m
        pos = (here[0] + pos[0], here[1] + pos[1], here[2] + pos[2])
    elif frame != MAV_FRAME_LOCAL_NED:
        ctx.count("offboard_ignored")
        return
    _offboard_ned(ctx, mask, pos, vel, msg)


def on_set_position_target_global_int(ctx: Any, origin: Any, msg: Any) -> None:
    mask = int(msg.type_mask)
    frame = int(msg.coordinate_frame)
    alt = float(msg.alt)
    if frame in (3, 6, 10, 11):  # relative to home (terrain treated as relative: flat world)
        alt += ctx.home_alt_m()
    pos = None
    if (mask & _POS_IGNORE) != _POS_IGNORE:
        lat, lon = msg.lat_int * 1e-7, msg.lon_int * 1e-7
        why = ctx.check_target(lat, lon, alt, "offboard position")
        if why:
            _offboard_refused(ctx, why)
            return
        pos = ctx.global_to_ned(lat, lon, alt)
    _offboard_ned(ctx, mask, pos, (float(msg.vx), float(msg.vy), float(msg.vz)), msg)


def on_set_attitude_target(ctx: Any, origin: Any, msg: Any) -> None:
    mask = int(msg.type_mask)
    if mask & _ATT_IGNORE:
        ctx.count("offboard_ignored")  # body-rate-only set-points are not supported
        return
    q = tuple(float(c) for c in msg.q)
    thrust = float(msg.thrust)
    if not limits.finite(*q, thrust) or not 0.0 <= thrust <= 1.0 or not sum(c * c for c in q) > 1e-6:
        _offboard_refused(ctx, f"attitude q {q} thrust {thrust}: q must be a rotation, thrust 0..1")
        return
    ctx.ap.offboard_attitude(q, thrust)


def on_setup_signing(ctx: Any, origin: Any, msg: Any) -> None:
    """SETUP_SIGNING (MAVLink signing spec): a new 32-byte key, all zeros = signing off.

    Taken only over a secure channel: when signing is on, the message itself was signed with the
    current key (unsigned frames never get here); when it is off, only from a loopback peer (the
    spec's "USB or another secure link"; a network peer cannot switch on a key nobody else knows)."""
    if ctx.signing_key is None and not _loopback(origin.peer):
        ctx.refuse("signing", "SETUP_SIGNING refused: only from this machine while signing is off")
        return
    key = bytes(bytearray(msg.secret_key))
    ctx.set_signing_key(None if not any(key) else key)
    ctx.statustext(5, "MAVLink signing " + ("off" if not any(key) else "on: unsigned packets refused"))


def _loopback(peer: Any) -> bool:
    return isinstance(peer, tuple) and len(peer) == 2 and str(peer[0]).startswith("127.")


# MAVLink FTP (FILE_TRANSFER_PROTOCOL payload header: seq u16, session, opcode, size, req_opcode,
# burst_complete, padding, offset u32; then data)
_FTP_NAK = 129
_FTP_OPEN_FILE_RO = 4
_FTP_ERR_UNKNOWN_COMMAND = 7
_FTP_ERR_FILE_NOT_FOUND = 10


def on_file_transfer_protocol(ctx: Any, origin: Any, msg: Any) -> None:
    """MAVLink FTP is not served: NAK every request at once (MAVProxy's parameter download tries
    ``@PARAM/param.pck`` first and otherwise waits ~10 s for a timeout before using the list)."""
    hdr = bytes(bytearray(msg.payload[:12]))
    if len(hdr) < 12:
        return
    seq, session, opcode = struct.unpack_from("<HBB", hdr)
    if opcode in (_FTP_NAK, 128):  # a reply, not a request
        return
    error = _FTP_ERR_FILE_NOT_FOUND if opcode == _FTP_OPEN_FILE_RO else _FTP_ERR_UNKNOWN_COMMAND
    head = struct.pack("<HBBBBBBI", (seq + 1) & 0xFFFF, session, _FTP_NAK, 1, opcode, 0, 0, 0)
    payload = list(head) + [error] + [0] * (251 - len(head) - 1)
    nak = mavlink2.MAVLink_file_transfer_protocol_message(0, origin.sysid, origin.compid, payload)
    ctx.reply(origin, nak)
    ctx.count("ftp_nak")


HANDLERS: dict[str, Callable[[Any, Any, Any], None]] = {
    "COMMAND_LONG": on_command_long,
    "COMMAND_INT": on_command_int,
    "SET_MODE": on_set_mode,
    "PARAM_REQUEST_LIST": on_param_request_list,
    "PARAM_REQUEST_READ": on_param_request_read,
    "PARAM_SET": on_param_set,
    "MISSION_COUNT": on_mission_count,
    "MISSION_ITEM_INT": on_mission_item,
    "MISSION_ITEM": on_mission_item,
    "MISSION_REQUEST_LIST": on_mission_request_list,
    "MISSION_REQUEST_INT": on_mission_request,
    "MISSION_REQUEST": on_mission_request,
    "MISSION_CLEAR_ALL": on_mission_clear_all,
    "MISSION_SET_CURRENT": on_mission_set_current,
    "SET_POSITION_TARGET_LOCAL_NED": on_set_position_target_local_ned,
    "SET_POSITION_TARGET_GLOBAL_INT": on_set_position_target_global_int,
    "SET_ATTITUDE_TARGET": on_set_attitude_target,
    "FILE_TRANSFER_PROTOCOL": on_file_transfer_protocol,
    "SETUP_SIGNING": on_setup_signing,
}

# TIMESYNC, the log transfer, PROTOCOL_VERSION, MANUAL_CONTROL, GCS heartbeats (issue 12): their own
# modules, merged here
from bridges.mavlink import manual, protocol  # noqa: E402

HANDLERS.update(protocol.HANDLERS)
HANDLERS.update(manual.HANDLERS)
commands.COMMANDS.update(protocol.COMMANDS)
