"""ATTITUDE_TARGET: the attitude set-point (w, x, y, z) and collective thrust 0..1 (rates not sent)."""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

NAME = "ATTITUDE_TARGET"
MSG_ID = 83
DEFAULT_RATE_HZ = 2  # PX4 v1.16 mavlink_main.cpp, MAVLINK_MODE_NORMAL
RATES_IGNORED = 0x7  # ATTITUDE_TARGET_TYPEMASK body roll/pitch/yaw rate ignore


def build(t: Any) -> Any:
    q, thrust = t.attitude_setpoint
    return mavlink2.MAVLink_attitude_target_message(
        t.time_us // 1000, RATES_IGNORED, [float(c) for c in q], 0.0, 0.0, 0.0, float(thrust)
    )
