"""POSITION_TARGET_LOCAL_NED: the position controller's set-point (NaN components are ignored)."""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

NAME = "POSITION_TARGET_LOCAL_NED"
MSG_ID = 85
DEFAULT_RATE_HZ = 1.5  # PX4 v1.16 mavlink_main.cpp, MAVLINK_MODE_NORMAL
ACCEL_IGNORED = 0x1C0  # POSITION_TARGET_TYPEMASK AX/AY/AZ ignore
YAW_RATE_IGNORED = 0x800


def type_mask(pos: Any, vel: Any, yaw: float) -> int:
    """POSITION_TARGET_TYPEMASK: a bit for each component the set-point leaves free (NaN)."""
    mask = ACCEL_IGNORED | YAW_RATE_IGNORED
    for k in range(3):
        if not math.isfinite(pos[k]):
            mask |= 1 << k
        if not math.isfinite(vel[k]):
            mask |= 8 << k
    if not math.isfinite(yaw):
        mask |= 0x400
    return mask


def build(t: Any) -> Any:
    sp = t.setpoint
    if sp is None:
        return None
    pos, vel, yaw = [float(v) for v in sp.pos], [float(v) for v in sp.vel], float(sp.yaw)
    return mavlink2.MAVLink_position_target_local_ned_message(
        t.time_us // 1000, mavlink2.MAV_FRAME_LOCAL_NED, type_mask(pos, vel, yaw),
        *pos, *vel, 0.0, 0.0, 0.0, yaw, 0.0,
    )  # fmt: skip
