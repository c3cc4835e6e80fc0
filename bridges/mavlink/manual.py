"""MANUAL_CONTROL (joystick / MAVSDK manual_control) and ground-station HEARTBEATs into the autopilot.

PX4 scales MANUAL_CONTROL as x, y, r / 1000 (-1..1) and z / 1000 (0..1) (mavlink_receiver.cpp
``handle_message_manual_control``); values outside the int16 range MAVLink allows are clamped there.
INT16_MAX on an axis means "not used" (common.xml): it reads as the centre (throttle 0.5). The
latest input is kept on the endpoint (``manual_control``) for the RC_CHANNELS stream. A HEARTBEAT of
type MAV_TYPE_GCS feeds the data-link loss failsafe (COM_DL_LOSS_T / NAV_DLL_ACT).
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

MAV_TYPE_GCS = 6
INT16_MAX = 32767


def _axis(v: Any, centre: float) -> float:
    v = int(v)
    return centre if v == INT16_MAX else max(-1000, min(1000, v)) / 1000.0


def on_manual_control(ctx: Any, origin: Any, msg: Any) -> None:
    target = int(getattr(msg, "target", 0))
    if target not in (0, ctx.sysid):
        ctx.stats.rx_ignored += 1
        return
    x, y, r = _axis(msg.x, 0.0), _axis(msg.y, 0.0), _axis(msg.r, 0.0)
    z = _axis(msg.z, 0.5)
    fn = getattr(ctx.ap, "manual_input", None)
    if fn is None:
        ctx.count("manual_control_ignored")
        return
    fn(x, y, max(0.0, z), r)
    ctx.manual_control = SimpleNamespace(x=x * 1000, y=y * 1000, z=max(0.0, z) * 1000, r=r * 1000,
                                         lost=False)  # fmt: skip


def on_heartbeat(ctx: Any, origin: Any, msg: Any) -> None:
    if int(msg.type) == MAV_TYPE_GCS:
        fn = getattr(ctx.ap, "gcs_heartbeat", None)
        if fn is not None:
            fn()


def on_follow_target(ctx: Any, origin: Any, msg: Any) -> None:
    """FOLLOW_TARGET (MAVSDK follow_me, QGC's follow-me): lat/lon degE7, alt [m AMSL], vel NED [m/s]."""
    fn = getattr(ctx.ap, "follow_target", None)
    if fn is None:
        ctx.count("follow_target_ignored")
        return
    lat, lon = int(msg.lat) * 1e-7, int(msg.lon) * 1e-7
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0) or (lat == 0.0 and lon == 0.0):
        ctx.count("follow_target_bad_position")
        return
    vel = tuple(float(v) for v in msg.vel[:3])
    fn(lat, lon, float(msg.alt), vel)


HANDLERS = {"MANUAL_CONTROL": on_manual_control, "HEARTBEAT": on_heartbeat, "FOLLOW_TARGET": on_follow_target}
