"""POSITION_TARGET_GLOBAL_INT: the set-point position as lat/lon [degE7] and AMSL altitude [m]."""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from bridges.mavlink.streams.position_target_local_ned import type_mask

NAME = "POSITION_TARGET_GLOBAL_INT"
MSG_ID = 87
DEFAULT_RATE_HZ = 1  # PX4 v1.16 mavlink_main.cpp, MAVLINK_MODE_NORMAL


def build(t: Any) -> Any:
    sp, proj = t.setpoint, t.projection
    if sp is None or proj is None:
        return None
    pos, vel, yaw = [float(v) for v in sp.pos], [float(v) for v in sp.vel], float(sp.yaw)
    n, e, d = (v if math.isfinite(v) else 0.0 for v in pos)
    lat, lon, alt = proj.to_geodetic(n, e, d)
    return mavlink2.MAVLink_position_target_global_int_message(
        t.time_us // 1000, mavlink2.MAV_FRAME_GLOBAL_INT, type_mask(pos, vel, yaw),
        round(lat * 1e7), round(lon * 1e7), alt if math.isfinite(pos[2]) else math.nan,
        *vel, 0.0, 0.0, 0.0, yaw, 0.0,
    )  # fmt: skip
